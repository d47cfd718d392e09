//! What a command line gives a loop: `--set` overrides, the plant's endpoint, the scenario
//! file, and Ctrl-C / SIGTERM as the interrupt flag.

use std::fmt;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use smesc_link::Endpoint;
use smesc_sim::overrides::parse_assignment;
use smesc_sim::Scenario;

use crate::{Loop, LoopError, LoopField, LoopOptions, LoopReport};

/// `KEY=VALUE` overrides as `(dotted key, TOML value)` pairs, for [`Loop::resume`] and
/// [`Loop::from_file`].
///
/// # Errors
/// [`LoopError::Option`] naming [`LoopField::Sets`] for a text that is not `KEY=VALUE`.
pub fn parse_sets(texts: &[String]) -> Result<Vec<(String, toml::Value)>, LoopError> {
    texts
        .iter()
        .map(|s| parse_assignment(s).map_err(|m| LoopError::option(LoopField::Sets, m)))
        .collect()
}

/// The plant's endpoint from `--plant-cmd COMMAND` (split into words as a shell would; it wins)
/// or `--connect HOST:PORT`; `None` when neither is given (the scenario's `[loop]` says).
///
/// # Errors
/// [`LoopError::Option`] naming [`LoopField::PlantCmd`] for a command line that does not split.
pub fn endpoint(
    plant_cmd: Option<&str>,
    connect: Option<&str>,
) -> Result<Option<Endpoint>, LoopError> {
    Ok(match (plant_cmd, connect) {
        (Some(cmd), _) => Some(
            Endpoint::command_line(cmd)
                .map_err(|e| LoopError::option(LoopField::PlantCmd, e.to_string()))?,
        ),
        (None, Some(addr)) => Some(Endpoint::tcp(addr.trim())),
        (None, None) => None,
    })
}

impl Loop {
    /// A fresh run of the scenario file at `path`, changed by `sets` ([`parse_sets`]).
    ///
    /// # Errors
    /// [`LoopError::ScenarioFile`] when the file cannot be read, is invalid, or an override is
    /// refused; then as [`Loop::new`].
    pub fn from_file(
        path: &Path,
        sets: &[(String, toml::Value)],
        options: LoopOptions,
    ) -> Result<Self, LoopError> {
        let mut scenario = Scenario::from_file(path).map_err(LoopError::ScenarioFile)?;
        if !sets.is_empty() {
            scenario = scenario
                .with_overrides(sets)
                .map_err(LoopError::ScenarioFile)?;
        }
        Self::new(scenario, options)
    }

    /// [`Loop::run_link`] as a command runs it, telling stderr what it does: the scenario's
    /// warnings (`warning: ...`), then, when `announce`, the line of [`Loop::describe`] and
    /// `; Ctrl-C stops safely` once the plant has answered its handshake.
    ///
    /// # Errors
    /// As [`Loop::run_link`].
    pub fn run_announced(
        self,
        endpoint: Option<Endpoint>,
        announce: bool,
    ) -> Result<LoopReport, LoopError> {
        self.run_announced_with(|lp| lp.connect(endpoint), announce)
    }

    /// [`Loop::run_announced`] on the connection that `open` makes (a native connector's, or
    /// any other [`crate::Connection`]).
    ///
    /// # Errors
    /// As `open` and [`Loop::run`].
    pub fn run_announced_with<C: crate::Connection>(
        self,
        open: impl FnOnce(&Loop) -> Result<(C, crate::PlantInfo), LoopError>,
        announce: bool,
    ) -> Result<LoopReport, LoopError> {
        for w in &self.scenario().warnings {
            say(format_args!("warning: {w}"));
        }
        let (connection, info) = open(&self)?;
        if announce {
            say(format_args!(
                "{}; Ctrl-C stops safely",
                self.describe(&info)
            ));
        }
        self.run(connection, info)
    }
}

/// One line on stderr; a stderr that cannot be written (a closed pipe) does not stop the loop.
fn say(line: fmt::Arguments<'_>) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The human summary ([`crate::LoopSummary`]'s) and `  wrote FILE, FILE, ...`.
impl fmt::Display for LoopReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = self.files.iter().map(|p| p.display().to_string()).collect();
        write!(f, "{}", self.summary)?;
        writeln!(f, "  wrote {}", names.join(", "))
    }
}

/// Installs the process's Ctrl-C / SIGTERM handler and returns the flag it sets, for
/// [`crate::LoopOptions::interrupt`]: the first signal stops the loop after the sample in
/// flight, with the plant left as configured; a second one exits the process at once with
/// status 130 (the plant then sees its input close and holds). Each is announced on stderr, as
/// `smesc loop`'s.
///
/// # Errors
/// [`LoopError::Signals`] when the handler cannot be installed (a process has only one, so a
/// second call fails).
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, LoopError> {
    stop_on_signals_as("smesc loop", "the sample in flight")
}

/// [`stop_on_signals`] for another program: its announcements start with `who` and say that it
/// stops after `after` (`smesc serve`: "stopping every live plant safely").
///
/// # Errors
/// As [`stop_on_signals`].
pub fn stop_on_signals_as(
    who: &'static str,
    after: &'static str,
) -> Result<Arc<AtomicBool>, LoopError> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&interrupt);
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            say(format_args!(
                "{who}: interrupted again, exiting without a safe stop"
            ));
            std::process::exit(130);
        }
        say(format_args!(
            "{who}: stopping after {after} (again to exit at once)"
        ));
    })
    .map_err(LoopError::Signals)?;
    Ok(interrupt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_parse_as_toml_values_and_a_bad_one_names_set() {
        let sets = parse_sets(&["loop.t_end=40".into(), "loop.pacing=realtime".into()]).unwrap();
        assert_eq!(sets[0], ("loop.t_end".into(), toml::Value::Integer(40)));
        assert_eq!(sets[1].1, toml::Value::String("realtime".into()));
        let e = parse_sets(&["nonsense".into()]).unwrap_err();
        assert!(e.is_input());
        assert!(
            e.to_string()
                .starts_with("sets: `nonsense` is not KEY=VALUE"),
            "{e}"
        );
    }

    #[test]
    fn the_plant_command_wins_over_connect() {
        let e = endpoint(Some("python3 plant.py"), Some("127.0.0.1:1")).unwrap();
        assert!(matches!(e, Some(Endpoint::Command { .. })), "{e:?}");
        let e = endpoint(None, Some(" 127.0.0.1:7878 ")).unwrap();
        assert!(matches!(e, Some(Endpoint::Tcp { ref addr, .. }) if addr == "127.0.0.1:7878"));
        assert!(endpoint(None, None).unwrap().is_none());
        let e = endpoint(Some("python3 'unclosed"), None).unwrap_err();
        assert!(e.is_input());
        assert!(e.to_string().starts_with("plant_cmd: "), "{e}");
    }

    #[test]
    fn an_unreadable_scenario_file_is_an_input_error() {
        let Err(e) = Loop::from_file(
            Path::new("no/such/scenario.toml"),
            &[],
            LoopOptions::default(),
        ) else {
            panic!("a missing file was read");
        };
        assert!(
            matches!(e, LoopError::ScenarioFile(_)) && e.is_input(),
            "{e:?}"
        );
        assert!(e
            .to_string()
            .starts_with("no/such/scenario.toml: cannot read the scenario"));
    }
}
