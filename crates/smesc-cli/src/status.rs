//! What the long commands say on standard error while they run (`--status`, `--status-every`):
//! on a terminal one line rewritten in place about once a second; elsewhere nothing, or a
//! plain line per period when `--status-every` is given; with `--status json` one JSON object
//! per line. Standard output is never touched, and a failed write to standard error is ignored.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use smesc_loop::{short_num, Throttle};

use crate::words::Words;

/// `--status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum StatusMode {
    /// A line rewritten in place when standard error is a terminal; otherwise nothing, or a
    /// plain line per period with --status-every.
    Auto,
    /// Nothing.
    Off,
    /// One JSON object per line on standard error, every period.
    Json,
}

/// The flags of the status, shared by the long commands.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct StatusArgs {
    /// What to say on standard error while it runs: auto (on a terminal a line rewritten in
    /// place about once a second; elsewhere nothing unless --status-every), off, or json (one
    /// JSON object per line, every period, for a supervising program).
    #[arg(long, value_name = "MODE", default_value = "auto", value_parser = Words::<StatusMode>::new())]
    pub status: StatusMode,
    /// The status' period, 0.01 to 86400 s of wall time [default: 1]; given, the status is also
    /// printed when standard error is not a terminal, as one plain line per period.
    #[arg(long, value_name = "SECONDS", value_parser = parse_every, allow_hyphen_values = true)]
    pub status_every: Option<f64>,
}

fn parse_every(v: &str) -> Result<f64, String> {
    let s: f64 = v
        .trim()
        .parse()
        .map_err(|_| "expected a number of seconds, 0.01 to 86400".to_string())?;
    if (0.01..=86_400.0).contains(&s) {
        Ok(s)
    } else {
        Err(format!("{v} s is out of range: expected 0.01 to 86400 s"))
    }
}

enum Shown {
    Off,
    /// On a terminal: the line, through indicatif (it fits the width, and steps aside for
    /// standard output).
    Line(ProgressBar),
    Plain,
    Json,
}

/// Where a command's status goes.
pub(crate) struct Status {
    shown: Shown,
    every: Duration,
}

impl Status {
    /// The status the flags ask for, on this process' standard error.
    pub(crate) fn new(args: &StatusArgs) -> Self {
        Self::with_terminal(args, std::io::stderr().is_terminal())
    }

    fn with_terminal(args: &StatusArgs, terminal: bool) -> Self {
        let every = Duration::from_secs_f64(args.status_every.unwrap_or(1.0));
        let shown = match args.status {
            StatusMode::Off => Shown::Off,
            StatusMode::Json => Shown::Json,
            StatusMode::Auto if terminal => {
                let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
                bar.set_style(ProgressStyle::with_template("{wide_msg}").expect("valid template"));
                Shown::Line(bar)
            }
            StatusMode::Auto if args.status_every.is_some() => Shown::Plain,
            StatusMode::Auto => Shown::Off,
        };
        Self { shown, every }
    }

    /// The period.
    pub(crate) fn every(&self) -> Duration {
        self.every
    }

    /// Whether nothing is shown.
    pub(crate) fn is_off(&self) -> bool {
        matches!(self.shown, Shown::Off)
    }

    /// The terminal's line, for a command that draws its own bar there.
    pub(crate) fn line_bar(&self) -> Option<&ProgressBar> {
        match &self.shown {
            Shown::Line(bar) => Some(bar),
            _ => None,
        }
    }

    /// Shows a status: `line` as text, `json` (made only if asked for) as a JSON line.
    pub(crate) fn show(&self, line: &str, json: impl FnOnce() -> String) {
        match &self.shown {
            Shown::Off => {}
            Shown::Line(bar) => bar.set_message(line.to_string()),
            Shown::Plain => say(line),
            Shown::Json => say(&json()),
        }
    }

    /// Shows the last status and ends the line on a terminal, so what follows starts on a
    /// line of its own.
    pub(crate) fn finish(&self, line: &str, json: impl FnOnce() -> String) {
        match &self.shown {
            Shown::Line(bar) => {
                bar.abandon_with_message(line.to_string());
                // The line stays; the cursor goes to the next one.
                say("");
            }
            _ => self.show(line, json),
        }
    }

    /// Runs `f` (which writes to standard output) with the terminal's line out of its way.
    pub(crate) fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.shown {
            Shown::Line(bar) => bar.suspend(f),
            _ => f(),
        }
    }
}

/// One line on standard error; a failed write (closed, full) is ignored.
fn say(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
    let _ = err.flush();
}

/// The status of `smesc run`: the run's time, its pace and its measurement, fed with every
/// recorded sample.
pub(crate) struct RunStatus<'s> {
    status: &'s Status,
    throttle: Throttle,
    started: Instant,
    t_end: f64,
    dt: f64,
}

impl<'s> RunStatus<'s> {
    pub(crate) fn new(status: &'s Status, t_end: f64, dt: f64) -> Self {
        Self {
            status,
            throttle: Throttle::new(status.every()),
            started: Instant::now(),
            t_end,
            dt,
        }
    }

    /// A recorded sample at time `t`: its status, if the period has passed.
    pub(crate) fn sample(&mut self, t: f64, y: f64, x: &[f64]) {
        if self.status.is_off() {
            return;
        }
        let now = Instant::now();
        if self.throttle.due(now) {
            self.emit(now, t, y, x, false);
        }
    }

    /// The end, at time `t` with `y` at `x`.
    pub(crate) fn finish(&mut self, t: f64, y: f64, x: &[f64]) {
        self.emit(Instant::now(), t, y, x, true);
    }

    fn emit(&self, now: Instant, t: f64, y: f64, x: &[f64], done: bool) {
        let elapsed = now.duration_since(self.started).as_secs_f64();
        let steps = (t / self.dt).round();
        let rate = if elapsed > 0.0 { steps / elapsed } else { 0.0 };
        let line = run_line(t, self.t_end, rate, y, elapsed, done);
        let json = || {
            let finite = |v: f64| v.is_finite().then_some(v);
            serde_json::json!({
                "t": finite(t),
                "t_end": finite(self.t_end),
                "steps": steps as u64,
                "steps_per_s": finite(rate),
                "y": finite(y),
                "x": x.iter().map(|&v| finite(v)).collect::<Vec<_>>(),
                "elapsed_s": elapsed,
                "done": done,
            })
            .to_string()
        };
        if done {
            self.status.finish(&line, json);
        } else {
            self.status.show(&line, json);
        }
    }
}

/// `t 3.2/20 s  y -0.01234  1.25e+06 steps/s  2.6 s`.
fn run_line(t: f64, t_end: f64, rate: f64, y: f64, elapsed: f64, done: bool) -> String {
    format!(
        "t {}/{} s  y {}  {} steps/s  {elapsed:.1} s{}",
        short_num(t),
        short_num(t_end),
        short_num(y),
        short_num(rate.round()),
        if done { "  done" } else { "" }
    )
}

/// A count of jobs done of a total (a sweep's runs, the figures), shown at most once per
/// period from any thread.
pub(crate) struct CountStatus<'s> {
    status: &'s Status,
    throttle: Mutex<Throttle>,
    started: Instant,
    what: &'static str,
    total: usize,
}

impl<'s> CountStatus<'s> {
    pub(crate) fn new(status: &'s Status, what: &'static str, total: usize) -> Self {
        Self {
            status,
            throttle: Mutex::new(Throttle::new(status.every())),
            started: Instant::now(),
            what,
            total,
        }
    }

    /// `done` jobs are done, `current` in progress: its status, if the period has passed.
    pub(crate) fn progress(&self, done: usize, current: Option<&str>) {
        if self.status.is_off() {
            return;
        }
        let now = Instant::now();
        let due = self
            .throttle
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .due(now);
        if due {
            self.emit(now, done, current, false);
        }
    }

    /// `done` jobs are done, `current` in progress: on a terminal, its line at once (it is
    /// rewritten in place); elsewhere nothing (the period's status says it).
    pub(crate) fn changed(&self, done: usize, current: Option<&str>) {
        if self.status.line_bar().is_some() {
            self.emit(Instant::now(), done, current, false);
        }
    }

    /// All done.
    pub(crate) fn finish(&self) {
        self.emit(Instant::now(), self.total, None, true);
    }

    fn emit(&self, now: Instant, done: usize, current: Option<&str>, last: bool) {
        let elapsed = now.duration_since(self.started).as_secs_f64();
        let line = count_line(self.what, done, self.total, current, elapsed);
        let json = || {
            serde_json::json!({
                "done": done,
                "total": self.total,
                "current": current,
                "elapsed_s": elapsed,
            })
            .to_string()
        };
        if last {
            self.status.finish(&line, json);
        } else {
            self.status.show(&line, json);
        }
    }
}

/// `figures: 3 of 17 done, computing Fig. 2.8  4.2 s`.
fn count_line(
    what: &str,
    done: usize,
    total: usize,
    current: Option<&str>,
    elapsed: f64,
) -> String {
    let current = current
        .map(|c| format!(", computing {c}"))
        .unwrap_or_default();
    format!("{what}: {done} of {total} done{current}  {elapsed:.1} s")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(mode: StatusMode, every: Option<f64>) -> StatusArgs {
        StatusArgs {
            status: mode,
            status_every: every,
        }
    }

    #[test]
    fn auto_is_a_line_on_a_terminal_and_quiet_elsewhere_unless_a_period_is_given() {
        let s = |mode, every, tty| Status::with_terminal(&args(mode, every), tty);
        assert!(s(StatusMode::Auto, None, true).line_bar().is_some());
        assert!(s(StatusMode::Auto, None, false).is_off());
        assert!(matches!(
            s(StatusMode::Auto, Some(0.2), false).shown,
            Shown::Plain
        ));
        assert!(s(StatusMode::Off, Some(0.2), true).is_off());
        assert!(matches!(
            s(StatusMode::Json, None, false).shown,
            Shown::Json
        ));
        assert_eq!(
            s(StatusMode::Json, None, false).every(),
            Duration::from_secs(1)
        );
        assert_eq!(
            s(StatusMode::Auto, Some(0.25), false).every(),
            Duration::from_millis(250)
        );
    }

    #[test]
    fn the_period_is_checked() {
        assert_eq!(parse_every("0.2"), Ok(0.2));
        assert_eq!(parse_every("86400"), Ok(86_400.0));
        for bad in ["0", "-1", "0.001", "1e6", "NaN", "inf", "soon"] {
            let e = parse_every(bad).unwrap_err();
            assert!(e.contains("0.01 to 86400"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_lines_say_where_the_command_is() {
        assert_eq!(
            run_line(3.2, 20.0, 1_250_000.4, -0.012_34, 2.56, false),
            "t 3.2/20 s  y -0.01234  1.25e6 steps/s  2.6 s"
        );
        assert!(run_line(20.0, 20.0, 1.0, 0.0, 1.0, true).ends_with("  done"));
        assert_eq!(
            count_line("figures", 3, 17, Some("Fig. 2.8"), 4.23),
            "figures: 3 of 17 done, computing Fig. 2.8  4.2 s"
        );
        assert_eq!(
            count_line("figures", 17, 17, None, 9.0),
            "figures: 17 of 17 done  9.0 s"
        );
    }
}
