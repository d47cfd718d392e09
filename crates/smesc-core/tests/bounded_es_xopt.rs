//! Bounded ES against Xopt's own `ExtremumSeekingGenerator` (xopt 2.6.5), on one problem from
//! the same start with the same gains.
//!
//! It runs in the test-only environment `target/xopt-venv`, which `scripts/test.sh` makes
//! (xopt 2.6.5 with `--no-deps`, then the pinned `tests/xopt/requirements.txt`; about a minute,
//! see `docs/methods.md`). Without it the test says why and passes, except under CI (`CI` set),
//! where it fails. `SMESC_XOPT_PYTHON` names another interpreter with xopt installed.
//!
//! The problem: minimize `f(x) = sum_i c_i (x_i - x*_i)^2`, `c = (1, 2, 0.5)`,
//! `x* = (0.3, -0.3, 0.3)`, every variable in `[-1, 1]` (so Xopt's normalized coordinates are
//! the variables themselves), from `(-0.5, 0.97, 0.2)`, `k = 2`, `oscillation_size = 0.1`,
//! `decay_rate = 0.995`, 300 steps; the dither first pushes `x1` onto its bound 1, so the
//! clipping is compared too.
//!
//! Tolerance: the two compute the same formula in a different order of the floating-point
//! operations (Xopt's `amplitude * dt * cos(.) * sqrt(alpha w)` with `alpha = w a^2`, ours
//! `dt * (A a w cos(.))`), which differ by a few ulps per step; the difference feeds back only
//! through the phase `k C`, whose sensitivity `k |grad C| |dx|` is of order one, so it grows at
//! most linearly. Every coordinate of every row must agree within 1e-12 (measured: 1.8e-15).

use std::path::PathBuf;
use std::process::Command;

use smesc_core::{BoundedEsConfig, BoundedEsc, Controller, Limits};

fn f(x: &[f64]) -> f64 {
    let mut total = 0.0;
    for (i, xi) in x.iter().enumerate() {
        let c = [1.0, 2.0, 0.5, 1.5][i % 4];
        let target = if i % 2 == 0 { 0.3 } else { -0.3 };
        total += c * (xi - target) * (xi - target);
    }
    total
}

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SMESC_XOPT_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let venv = root.join("target/xopt-venv/bin/python");
    venv.exists().then_some(venv)
}

#[test]
fn bounded_es_follows_xopts_extremum_seeking_generator() {
    let Some(py) = python() else {
        // `scripts/test.sh` makes the environment; under CI a missing one is a failure.
        assert!(
            std::env::var_os("CI").is_none(),
            "no test environment with xopt: run scripts/test.sh, which makes target/xopt-venv"
        );
        println!(
            "skipped: no test environment with xopt (create target/xopt-venv as described in \
             docs/methods.md, or set SMESC_XOPT_PYTHON)"
        );
        return;
    };
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/xopt/bounded_es_xopt.py");
    let (steps, k, size, decay) = (300, 2.0, 0.1, 0.995);
    let x0 = [-0.5, 0.97, 0.2];
    let out = Command::new(&py)
        .arg(&script)
        .args([
            steps.to_string(),
            k.to_string(),
            size.to_string(),
            decay.to_string(),
            "-0.5,0.97,0.2".to_string(),
        ])
        .output()
        .expect("run the xopt script");
    assert!(
        out.status.success(),
        "xopt script failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let version = lines.next().unwrap();
    assert_eq!(
        version, "# xopt 2.6.5",
        "the comparison is pinned to xopt 2.6.5"
    );
    lines.next(); // header
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), steps + 1);

    let mut c = BoundedEsc::new(BoundedEsConfig {
        gain: k,
        oscillation_size: size,
        decay,
        ..BoundedEsConfig::xopt(3)
    })
    .unwrap();
    let (lo, hi) = ([-1.0; 3], [1.0; 3]);
    let limits = Limits::new(&lo, &hi, None).unwrap();
    let (mut x, mut u) = (x0, [0.0; 3]);
    let mut worst: f64 = 0.0;
    let mut clipped = false;
    for (k_step, row) in rows.iter().enumerate() {
        for i in 0..3 {
            worst = worst.max((x[i] - row[i]).abs());
            clipped |= row[i].abs() == 1.0;
        }
        assert!(
            worst < 1e-12,
            "row {k_step}: ours {x:?}, xopt {row:?} (worst {worst})"
        );
        c.step_limited(f(&x), &mut x, &mut u, &limits);
    }
    println!("largest difference from xopt 2.6.5 over {steps} steps: {worst:e}");
    assert!(clipped, "the run should test the clipping at a bound");
    // And both approach the minimum (0.3, -0.3, 0.3) as the amplitude decays.
    let last = rows.last().unwrap();
    assert!(
        f(&last[..3]) < 0.1 * f(&x0),
        "f went from {} to {}",
        f(&x0),
        f(&last[..3])
    );
}
