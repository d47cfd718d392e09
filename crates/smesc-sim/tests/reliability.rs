//! Runs whose size or course the input decides: the trace is not reserved from `t_end / dt`,
//! a run that diverges stops there, a NaN measurement is a fault and not divergence, scenario
//! files have a size cap, and names make safe folder names.

use smesc_sim::scenario::{folder_safe, MAX_SCENARIO_BYTES};
use smesc_sim::{run, run_observed, RunOptions, Scenario, ScenarioError, StopReason};

fn scenario(head: &str, objective: &str, x0: &str, extra: &str) -> Scenario {
    let text = format!(
        "name = \"r\"\n{head}\n[plant]\nkind = \"static\"\nobjective = \"{objective}\"\n\
         x0 = {x0}\n\n[controller]\nmethod = \"monitoring\"\n{extra}"
    );
    Scenario::from_toml(&text, "r.toml").unwrap()
}

#[test]
fn a_long_run_does_not_reserve_its_whole_trace_up_front() {
    // 1e8 steps, every one recorded: 1e8 rows of 8 columns would be 6.4 GB.
    let s = scenario(
        "t_end = 1e4\ndt = 1e-4\nrecord_every = 1",
        "-(x1^2 + x2^2)",
        "[-1.0, 1.0]",
        "",
    );
    assert_eq!(s.steps(), 100_000_000);
    let mut seen = 0;
    let out = run_observed(&s, s.method, RunOptions::default(), |_| {
        seen += 1;
        seen < 5
    })
    .unwrap();
    assert_eq!(out.summary.stop_reason, StopReason::Cancelled);
    assert_eq!(out.trace.t.len(), 5);
    // At most 2^16 rows reserved per column, whatever t_end / dt says.
    assert!(
        out.trace.t.capacity() <= 1 << 16,
        "{}",
        out.trace.t.capacity()
    );
    assert!(out.trace.x[0].capacity() <= 1 << 16);
}

#[test]
fn a_run_whose_input_explodes_stops_as_diverged_and_keeps_its_trace() {
    let s = scenario(
        "t_end = 1.0\ndt = 1e-3",
        "-(x1^2 + x2^2)",
        "[-1.0, 1.0]",
        "rho = 1e300\n",
    );
    let out = run(&s, RunOptions::default()).unwrap();
    assert_eq!(out.summary.stop_reason, StopReason::Diverged);
    assert_eq!(out.summary.stop_reason.name(), "diverged");
    let d = out.divergence.expect("where it diverged");
    assert!(d.what.starts_with('x'), "{d:?}");
    // The bound is 1e9 times the initial scale max(1, |x0|) = 1.
    assert_eq!(d.bound, 1e9);
    assert!(d.value.is_nan() || d.value.abs() > 1e9, "{d:?}");
    assert!(out.summary.steps < 1000);
    assert_eq!(out.summary.steps, d.step + 1);
    assert!(!out.trace.t.is_empty());
}

#[test]
fn the_bound_scales_with_the_initial_input() {
    // A gradient gain of 1e12 throws x far out in the first steps; with factor = 3 the bound
    // is 3 * max(1, max_i |x0_i|): 300 from x0 = 100, 3 from x0 = 0.5.
    let head = "t_end = 0.05\ndt = 1e-3\n[divergence]\nfactor = 3.0\n";
    for (x0, bound) in [("[100.0]", 300.0), ("[0.5]", 3.0)] {
        let text = format!(
            "name = \"r\"\n{head}\n[plant]\nkind = \"static\"\nobjective = \"-(x1^2)\"\n\
             x0 = {x0}\n\n[controller]\nmethod = \"gradient\"\ngain = 1e12\n"
        );
        let s = Scenario::from_toml(&text, "r.toml").unwrap();
        let out = run(&s, RunOptions::default()).unwrap();
        assert_eq!(out.summary.stop_reason, StopReason::Diverged, "{x0}");
        let d = out.divergence.expect("diverged");
        assert_eq!(d.bound, bound, "{x0}");
        assert!(d.value.is_nan() || d.value.abs() > bound, "{d:?}");
    }
}

#[test]
fn a_nan_measurement_is_a_held_fault_not_divergence() {
    // sqrt(x1) at x1 = -1 is NaN at every step: the controller holds its input.
    let s = scenario("t_end = 0.1\ndt = 1e-3", "sqrt(x1)", "[-1.0]", "");
    let out = run(&s, RunOptions::default()).unwrap();
    assert_eq!(out.summary.stop_reason, StopReason::End);
    assert_eq!(out.summary.non_finite_measurements, 100);
    assert_eq!(out.summary.x_final, vec![-1.0]);
}

#[test]
fn scenario_files_over_the_cap_are_refused() {
    let dir = std::env::temp_dir().join(format!("smesc-sim-cap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("big.toml");
    std::fs::write(&path, vec![b'#'; MAX_SCENARIO_BYTES as usize + 1]).unwrap();
    let e = Scenario::from_file(&path).unwrap_err();
    assert!(
        matches!(e, ScenarioError::TooLarge { limit, .. } if limit == MAX_SCENARIO_BYTES),
        "{e}"
    );
    assert!(e.to_string().contains("big.toml"));
    // A device that never ends is not a regular file: refused before it is read.
    let e = Scenario::from_file(std::path::Path::new("/dev/zero")).unwrap_err();
    assert!(
        matches!(e, ScenarioError::NotAFile { limit, .. } if limit == MAX_SCENARIO_BYTES),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A FIFO with no writer would block the reader in `open` for ever: it is refused from its
/// metadata, naming the file, in no time.
#[cfg(unix)]
#[test]
fn a_fifo_is_refused_without_waiting_for_a_writer() {
    let dir = std::env::temp_dir().join(format!("smesc-sim-fifo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe.toml");
    let _ = std::fs::remove_file(&fifo);
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let (tx, rx) = std::sync::mpsc::channel();
    let path = fifo.clone();
    std::thread::spawn(move || {
        let _ = tx.send(
            Scenario::from_file(&path)
                .map(|_| ())
                .map_err(|e| e.to_string()),
        );
    });
    let got = rx.recv_timeout(std::time::Duration::from_secs(10));
    if got.is_err() {
        // The reader is stuck in `open`: a writer lets it go, so the test can end.
        let _ = std::fs::OpenOptions::new().write(true).open(&fifo);
    }
    let err = got.expect("the read returns without a writer").unwrap_err();
    assert!(err.contains("pipe.toml"), "{err}");
    assert!(err.contains("FIFO"), "{err}");
    assert!(err.contains("regular file"), "{err}");
    // A folder is refused the same way.
    let e = Scenario::from_file(&dir).unwrap_err();
    assert!(
        matches!(
            e,
            ScenarioError::NotAFile {
                what: "a folder",
                ..
            }
        ),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn names_become_one_folder_name() {
    assert_eq!(folder_safe("thesis-fig-2.8"), "thesis-fig-2.8");
    assert_eq!(folder_safe("Fig 2.8 (ic2)"), "Fig 2.8 (ic2)");
    assert_eq!(folder_safe("../../x"), ".._.._x");
    assert_eq!(folder_safe("/etc/x"), "_etc_x");
    assert_eq!(folder_safe(".."), "__");
    assert_eq!(folder_safe("."), "_");
    assert_eq!(folder_safe("a\\b:c\nd"), "a_b_c_d");
}

#[test]
fn long_keys_and_lines_are_clipped_in_messages() {
    let key = "k".repeat(1 << 20);
    let text = format!(
        "name = \"r\"\nt_end = 1.0\n[plant]\nkind = \"static\"\nobjective = \"x1\"\n\
         x0 = [0.0]\n[controller]\nmethod = \"monitoring\"\n{key} = 1\n"
    );
    let e = Scenario::from_toml(&text, "r.toml").unwrap_err();
    let m = e.to_string();
    assert!(m.contains("controller.kkk"), "{}", &m[..200]);
    assert!(m.len() < 2048, "{} bytes", m.len());
    let e = Scenario::from_toml(&format!("name = \"{key}"), "r.toml").unwrap_err();
    assert!(e.to_string().len() < 8192);
}
