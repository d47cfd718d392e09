//! What a running loop says about itself while it runs: [`LoopStatus`], handed to a
//! [`StatusHook`] at most once per period of the wall clock ([`Throttle`]), and once more when
//! the run stops. A command line prints it (one line rewritten in place on a terminal, or one
//! JSON object per line for a supervising program); the loop itself never waits for it and never
//! fails because of it.

use std::fmt;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use serde::Serialize;
use smesc_sim::numfmt::fmt_num;

use crate::checkpoint::LoopState;

/// The state of a running loop, as its status reports it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopStatus {
    /// Samples of the run so far (across resumes; the ramp's not counted).
    pub samples: u64,
    /// The run's time of the last sample, `k dt` (s).
    pub t: f64,
    /// The run's planned end (s): `[loop] t_end`.
    pub t_end: f64,
    /// The last sample's measurement; `None` when it failed.
    pub y: Option<f64>,
    /// The best measurement so far.
    pub best_y: Option<f64>,
    /// The input the last sample was measured at.
    pub x: Vec<f64>,
    /// Failed samples so far, of every kind.
    pub faults: u64,
    /// Failed samples in a row, up to the last one.
    pub faults_in_a_row: u64,
    /// Samples whose tick came late (real-time pacing; always 0 in lockstep).
    pub late: u64,
    /// Grid points skipped after late ticks.
    pub skipped: u64,
    /// `lockstep` or `realtime`.
    pub pacing: &'static str,
    /// Wall time of this session's run so far (s), from its first sample.
    pub elapsed_s: f64,
    /// This session's samples per second of wall time.
    pub samples_per_s: f64,
    /// The stop kind (the summary's `stop_reason`) on the last status of a run; `None` before.
    pub stop: Option<&'static str>,
}

impl LoopStatus {
    /// The status as one line of text for a terminal, e.g.
    /// `samples 1200  t 0.12/20 s  y -0.8131  best -0.8131  faults 0  1.0 s  lockstep`
    /// (`faults 3 (2 in a row)` while samples fail, `late K` before the wall time in real time,
    /// `stopped: KIND` at the end of the last).
    #[must_use]
    pub fn line(&self) -> String {
        let opt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), short_num);
        let mut s = format!(
            "samples {}  t {}/{} s  y {}  best {}  faults {}",
            self.samples,
            short_num(self.t),
            short_num(self.t_end),
            opt(self.y),
            opt(self.best_y),
            self.faults,
        );
        if self.faults_in_a_row > 0 {
            s.push_str(&format!(" ({} in a row)", self.faults_in_a_row));
        }
        if self.pacing == "realtime" {
            s.push_str(&format!("  late {}", self.late));
        }
        s.push_str(&format!("  {:.1} s  {}", self.elapsed_s, self.pacing));
        if let Some(stop) = self.stop {
            s.push_str(&format!("  stopped: {stop}"));
        }
        s
    }

    /// The status as one JSON object on one line (no trailing newline); non-finite numbers are
    /// `null`.
    #[must_use]
    pub fn to_json(&self) -> String {
        // serde_json writes a non-finite number as `null`.
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// A number for a status line: 4 significant digits as in every printed summary, without the
/// trailing zeros (`0.12`, `20`, `-0.8131`, `1.25e6`).
#[must_use]
pub fn short_num(x: f64) -> String {
    let s = fmt_num(x);
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        None if s.contains('.') => s.trim_end_matches('0').trim_end_matches('.').to_string(),
        _ => s,
    }
}

impl fmt::Display for LoopStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.line())
    }
}

/// Where a loop's status goes: a callback, shared (so [`crate::LoopOptions`] stays `Clone`),
/// called on the loop's thread. It should not block: the loop waits for it.
#[derive(Clone)]
pub struct StatusHook(Arc<Mutex<HookFn>>);

/// The callback behind a [`StatusHook`].
type HookFn = dyn FnMut(&LoopStatus) + Send;

impl StatusHook {
    /// A hook calling `f` with every status.
    pub fn new(f: impl FnMut(&LoopStatus) + Send + 'static) -> Self {
        Self(Arc::new(Mutex::new(f)))
    }

    /// Calls the hook with `status`.
    pub fn call(&self, status: &LoopStatus) {
        let mut f = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        f(status);
    }
}

impl fmt::Debug for StatusHook {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("StatusHook(..)")
    }
}

/// A rate limit by the wall clock: due at the first call, then once `period` has passed since
/// the last time it was due.
#[derive(Clone, Debug)]
pub struct Throttle {
    period: Duration,
    next: Option<Instant>,
}

impl Throttle {
    /// Due at most once per `period`.
    #[must_use]
    pub fn new(period: Duration) -> Self {
        Self { period, next: None }
    }

    /// Whether the period has passed at `now` (the first call always is); if so, the next
    /// period starts at `now`.
    pub fn due(&mut self, now: Instant) -> bool {
        if self.next.is_some_and(|next| now < next) {
            return false;
        }
        self.next = Some(now + self.period);
        true
    }
}

/// The loop's side of its status: the hook, the rate limit and what the status needs besides
/// the loop's state.
pub(crate) struct StatusFeed {
    hook: StatusHook,
    throttle: Throttle,
    started: Option<Instant>,
    samples_at_start: u64,
    /// The last sample's measurement, for a stop without a final one.
    last_y: f64,
    t_end: f64,
    pacing: &'static str,
}

impl StatusFeed {
    pub(crate) fn new(hook: StatusHook, every: Duration, t_end: f64, pacing: &'static str) -> Self {
        Self {
            hook,
            throttle: Throttle::new(every),
            started: None,
            samples_at_start: 0,
            last_y: f64::NAN,
            t_end,
            pacing,
        }
    }

    fn status(
        &self,
        now: Instant,
        state: &LoopState,
        t: f64,
        y: f64,
        x: &[f64],
        stop: Option<&'static str>,
    ) -> LoopStatus {
        let elapsed = self
            .started
            .map_or(0.0, |s| now.duration_since(s).as_secs_f64());
        let done = state.samples.saturating_sub(self.samples_at_start);
        LoopStatus {
            samples: state.samples,
            t,
            t_end: self.t_end,
            y: y.is_finite().then_some(y),
            best_y: state.best.as_ref().map(|b| b.y),
            x: x.to_vec(),
            faults: state.faults.values().sum(),
            faults_in_a_row: state.faults_in_a_row,
            late: state.late,
            skipped: state.skipped,
            pacing: self.pacing,
            elapsed_s: elapsed,
            samples_per_s: if elapsed > 0.0 {
                done as f64 / elapsed
            } else {
                0.0
            },
            stop,
        }
    }

    /// After a sample at the run's time `t`, measured as `y` at `x`: the status, if its period
    /// has passed.
    pub(crate) fn sampled(&mut self, state: &LoopState, t: f64, y: f64, x: &[f64]) {
        let now = Instant::now();
        self.last_y = y;
        if self.started.is_none() {
            self.started = Some(now);
            // This sample is the session's first.
            self.samples_at_start = state.samples.saturating_sub(1);
        }
        if self.throttle.due(now) {
            self.hook.call(&self.status(now, state, t, y, x, None));
        }
    }

    /// The last status of the run, whatever the period: it stopped with `stop` at the run's
    /// time `t` and input `x`, its final measurement `y` (NaN when none was taken: the last
    /// sample's is reported).
    pub(crate) fn stopped(
        &mut self,
        state: &LoopState,
        t: f64,
        y: f64,
        x: &[f64],
        stop: &'static str,
    ) {
        let y = if y.is_finite() { y } else { self.last_y };
        let status = self.status(Instant::now(), state, t, y, x, Some(stop));
        self.hook.call(&status);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::Best;

    fn example() -> LoopStatus {
        LoopStatus {
            samples: 1200,
            t: 0.12,
            t_end: 20.0,
            y: Some(-0.813_125),
            best_y: Some(-0.5),
            x: vec![-1.25, f64::NAN],
            faults: 3,
            faults_in_a_row: 1,
            late: 2,
            skipped: 4,
            pacing: "lockstep",
            elapsed_s: 1.04,
            samples_per_s: 1153.8,
            stop: None,
        }
    }

    #[test]
    fn the_line_says_samples_time_measurements_faults_and_pacing() {
        let s = example();
        assert_eq!(
            s.line(),
            "samples 1200  t 0.12/20 s  y -0.8131  best -0.5  faults 3 (1 in a row)  1.0 s  lockstep"
        );
        let rt = LoopStatus {
            pacing: "realtime",
            y: None,
            stop: Some("faults"),
            ..example()
        };
        assert_eq!(
            rt.line(),
            "samples 1200  t 0.12/20 s  y -  best -0.5  faults 3 (1 in a row)  late 2  1.0 s  \
             realtime  stopped: faults"
        );
        assert!(!s.line().contains(['\n', '\r']));
        let calm = LoopStatus {
            faults_in_a_row: 0,
            ..example()
        };
        assert!(calm.line().contains("  faults 3  1.0 s"), "{}", calm.line());
    }

    #[test]
    fn short_numbers_keep_four_digits_and_drop_trailing_zeros() {
        assert_eq!(short_num(0.12), "0.12");
        assert_eq!(short_num(20.0), "20");
        assert_eq!(short_num(-0.813_125), "-0.8131");
        assert_eq!(short_num(1_250_000.0), "1.25e6");
        assert_eq!(short_num(1.0e-7), "1e-7");
        assert_eq!(short_num(0.0), "0");
        assert_eq!(short_num(f64::NAN), "NaN");
    }

    #[test]
    fn the_json_object_has_every_key_and_null_for_what_is_not_finite() {
        let v: serde_json::Value = serde_json::from_str(&example().to_json()).unwrap();
        for key in [
            "samples",
            "t",
            "t_end",
            "y",
            "best_y",
            "x",
            "faults",
            "faults_in_a_row",
            "late",
            "skipped",
            "pacing",
            "elapsed_s",
            "samples_per_s",
            "stop",
        ] {
            assert!(v.get(key).is_some(), "{key} missing from {v}");
        }
        assert_eq!(v["samples"], 1200);
        assert_eq!(v["y"], -0.813_125);
        assert_eq!(v["x"], serde_json::json!([-1.25, null]));
        assert_eq!(v["faults_in_a_row"], 1);
        assert_eq!(v["stop"], serde_json::Value::Null);
        assert!(!example().to_json().contains('\n'));
    }

    #[test]
    fn the_throttle_is_due_first_then_once_per_period() {
        let mut th = Throttle::new(Duration::from_millis(100));
        let t0 = Instant::now();
        assert!(th.due(t0));
        assert!(!th.due(t0));
        assert!(!th.due(t0 + Duration::from_millis(99)));
        assert!(th.due(t0 + Duration::from_millis(100)));
        assert!(!th.due(t0 + Duration::from_millis(150)));
        // A long gap gives one status, not a burst.
        assert!(th.due(t0 + Duration::from_millis(1000)));
        assert!(!th.due(t0 + Duration::from_millis(1050)));
        let due = (0..=1000)
            .filter(|ms| th.due(t0 + Duration::from_millis(1000 + ms)))
            .count();
        assert_eq!(due, 10);
    }

    #[test]
    fn the_feed_reports_the_state_at_most_once_per_period_and_always_at_the_stop() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let hook = StatusHook::new({
            let seen = Arc::clone(&seen);
            move |s: &LoopStatus| seen.lock().unwrap().push(s.clone())
        });
        let mut feed = StatusFeed::new(hook, Duration::from_secs(3600), 2.0, "realtime");
        let mut state = LoopState {
            samples: 10, // resumed after 10 samples
            ..LoopState::default()
        };
        for k in 10..20u64 {
            state.samples += 1;
            state.late = k - 10;
            state.best = Some(Best {
                y: -(k as f64),
                x: vec![0.0],
                t: 0.0,
            });
            feed.sampled(&state, k as f64 * 0.1, 1.0, &[k as f64]);
        }
        state.faults.insert("timeout".into(), 2);
        state.faults_in_a_row = 2;
        feed.stopped(&state, 2.0, f64::NAN, &[20.0], "faults");
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 2, "{seen:?}");
        assert_eq!(seen[0].samples, 11);
        assert_eq!(seen[0].x, vec![10.0]);
        assert_eq!(seen[0].late, 0);
        assert_eq!(seen[0].pacing, "realtime");
        assert_eq!(seen[0].stop, None);
        let last = &seen[1];
        assert_eq!(last.samples, 20);
        assert_eq!((last.faults, last.faults_in_a_row), (2, 2));
        // No final measurement: the last sample's.
        assert_eq!(last.y, Some(1.0));
        assert_eq!(last.best_y, Some(-19.0));
        assert_eq!(last.late, 9);
        assert_eq!(last.stop, Some("faults"));
        assert!(last.elapsed_s >= seen[0].elapsed_s);
    }
}
