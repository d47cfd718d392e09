//! Golden hashes of whole runs: every trace column's f64 bits and every summary field except the
//! wall-clock ones, for static maps (with and without band skips and noise, all five methods)
//! and dynamic plants (LTI, PV, wind), plus runs stopped early by an observer.
//!
//! The constants were recorded from the loops as they stood; a change to the simulation loops
//! that is meant to preserve behaviour must reproduce them bit for bit. When a change is meant
//! to alter results, run `cargo test -p smesc-sim --test golden_loop -- --nocapture` and copy
//! the printed table.
//!
//! `compare/gradient` and `compare/newton` were re-recorded when the dither baselines' sines
//! moved from a `sin` per input and step to a resynchronized oscillator (see
//! `smesc-core/src/dither.rs` and `smesc-core/tests/golden.rs` for the bound on the change).

use std::path::PathBuf;

use smesc_sim::overrides::parse_assignment;
use smesc_sim::{
    run_method, run_observed, Discretization, Method, Residual, RunOptions, Sample, Scenario,
    Summary, Trace,
};

/// FNV-1a over 64-bit words.
struct Hasher(u64);

impl Hasher {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    fn f(&mut self, v: f64) {
        self.word(v.to_bits());
    }

    fn fs(&mut self, v: &[f64]) {
        self.word(v.len() as u64);
        for &x in v {
            self.f(x);
        }
    }

    fn of(&mut self, v: Option<f64>) {
        match v {
            None => self.word(0xdead),
            Some(x) => {
                self.word(1);
                self.f(x);
            }
        }
    }

    fn ofs(&mut self, v: Option<&[f64]>) {
        match v {
            None => self.word(0xdead),
            Some(x) => {
                self.word(1);
                self.fs(x);
            }
        }
    }

    fn s(&mut self, s: &str) {
        self.word(s.len() as u64);
        for b in s.bytes() {
            self.word(u64::from(b));
        }
    }
}

/// The trace's columns, hashed as the CSV lays them out: the samples, then the end state as a
/// last row whose reference, error, rates and signal are NaN and direction 0 (the layout the
/// hashes were recorded in, when the end state was stored as such a row).
fn trace_hash(t: &Trace) -> u64 {
    let end = t.end.as_ref();
    let col = |c: &[f64], last: Option<f64>| -> Vec<f64> {
        let mut v = c.to_vec();
        v.extend(last);
        v
    };
    let nan = end.map(|_| f64::NAN);
    let mut h = Hasher::new();
    h.s(t.signal_name());
    h.s(t.position_name);
    h.fs(&col(&t.t, end.map(|e| e.t)));
    h.fs(&col(&t.y, end.map(|e| e.y)));
    h.ofs(
        t.y_true
            .as_deref()
            .map(|c| col(c, end.map(|e| e.y)))
            .as_deref(),
    );
    h.fs(&col(&t.reference, nan));
    h.fs(&col(&t.e, nan));
    h.word(t.x.len() as u64);
    for (i, c) in t.x.iter().enumerate() {
        h.fs(&col(c, end.map(|e| e.x[i])));
    }
    h.word(t.u.len() as u64);
    for c in &t.u {
        h.fs(&col(c, nan));
    }
    h.fs(&col(&t.signal, nan));
    h.word((t.direction.len() + usize::from(end.is_some())) as u64);
    for &d in t.direction.iter().chain(end.map(|_| &0)) {
        h.word(u64::from(d));
    }
    h.word(t.position.len() as u64);
    for (i, c) in t.position.iter().enumerate() {
        h.fs(&col(c, end.map(|e| e.position[i])));
    }
    h.0
}

fn summary_hash(s: &Summary) -> u64 {
    let mut h = Hasher::new();
    h.s(&s.name);
    h.s(s.method.name());
    h.word(s.n as u64);
    h.word(s.steps);
    h.f(s.t_end);
    h.f(s.dt);
    h.fs(&s.x_final);
    h.f(s.y_final);
    h.ofs(s.optimum.as_deref());
    h.of(s.y_optimum);
    h.of(s.error_final);
    h.of(s.y_error_final);
    h.of(s.reach_time);
    h.of(s.first_reach_time);
    h.f(s.tolerance);
    let Residual {
        from_t,
        y_ptp,
        x_ptp,
    } = &s.residual;
    h.f(*from_t);
    h.f(*y_ptp);
    h.fs(x_ptp);
    h.f(s.control_effort);
    h.word(s.switches);
    h.word(s.non_finite_measurements);
    match &s.discretization {
        None => h.word(0xdead),
        Some(Discretization {
            band_skips,
            first_t,
            max_jump,
            epsilon,
            rho_grad_dt,
            suggested_dt,
            message,
        }) => {
            h.word(1);
            h.word(*band_skips);
            h.f(*first_t);
            h.f(*max_jump);
            h.f(*epsilon);
            h.f(*rho_grad_dt);
            h.f(*suggested_dt);
            h.s(message);
        }
    }
    h.word(s.trace_rows as u64);
    h.word(s.record_every as u64);
    h.word(u64::from(s.cancelled));
    h.s(&s.plant);
    h.ofs(s.z_final.as_deref());
    h.of(s.open_loop_y_final);
    match &s.tracking {
        None => h.word(0xdead),
        Some(tr) => {
            h.word(1);
            h.fs(&tr.change_times);
            h.word(tr.reacquire_times.len() as u64);
            for &r in &tr.reacquire_times {
                h.of(r);
            }
            h.s(&tr.criterion);
            h.f(tr.mean_loss);
            h.f(tr.tail_mean_loss);
        }
    }
    h.0
}

fn sample_hash(h: &mut Hasher, s: &Sample<'_>) {
    h.f(s.t);
    h.f(s.y);
    h.f(s.reference);
    h.f(s.e);
    h.fs(s.x);
    h.fs(s.u);
    h.f(s.signal);
    h.word(u64::from(s.direction));
}

fn load(name: &str, sets: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    if sets.is_empty() {
        return s;
    }
    let sets: Vec<_> = sets.iter().map(|s| parse_assignment(s).unwrap()).collect();
    s.with_overrides(&sets).unwrap_or_else(|e| panic!("{e}"))
}

/// One golden case: a label and the scenario with its method and options.
struct Case {
    label: &'static str,
    scenario: Scenario,
    method: Method,
    record: bool,
    /// Stop after this many observed samples.
    cancel_after: Option<u64>,
}

fn case(label: &'static str, name: &str, sets: &[&str], method: Option<Method>) -> Case {
    let scenario = load(name, sets);
    Case {
        label,
        method: method.unwrap_or(scenario.method),
        scenario,
        record: true,
        cancel_after: None,
    }
}

fn cases() -> Vec<Case> {
    let mut v = vec![
        case("fig-2.8", "thesis-fig-2.8", &[], None),
        case("fig-3.2", "thesis-fig-3.2", &[], None),
        case("discretization-ch3.4", "discretization-ch3.4", &[], None),
    ];
    let labels = [
        "compare/monitoring",
        "compare/periodic-switching",
        "compare/salamah-ozguner",
        "compare/gradient",
        "compare/newton",
    ];
    for (label, m) in labels.into_iter().zip(Method::ALL) {
        v.push(case(label, "compare-ch2.8", &["t_end=8.0"], Some(m)));
    }
    v.push(case(
        "fig-2.8/noise",
        "thesis-fig-2.8",
        &["noise.std=0.01", "noise.seed=3"],
        None,
    ));
    v.push(case("bench-pv", "bench-pv", &[], None));
    v.push(case(
        "bench-pv/noise",
        "bench-pv",
        &["t_end=15.0", "noise.std=0.01", "noise.seed=3"],
        None,
    ));
    v.push(case("bench-wind", "bench-wind", &["t_end=120.0"], None));
    v.push(case("ch4-s1", "thesis-ch4-s1", &["t_end=12.0"], None));
    let mut c = case("fig-2.8/unrecorded", "thesis-fig-2.8", &[], None);
    c.record = false;
    v.push(c);
    let mut c = case("fig-3.2/cancelled", "thesis-fig-3.2", &[], None);
    c.cancel_after = Some(7_777);
    v.push(c);
    let mut c = case("ch4-s1/cancelled", "thesis-ch4-s1", &["t_end=12.0"], None);
    c.cancel_after = Some(333);
    v.push(c);
    v
}

/// `(label, trace hash, summary hash, observed samples hash)`.
const GOLDEN: &[(&str, u64, u64, u64)] = &[
    (
        "fig-2.8",
        0xeff857d882b5e279,
        0xcddec96ef97431b7,
        0x2a6de45a6bdd626d,
    ),
    (
        "fig-3.2",
        0xb0922cce6133e481,
        0x5e0826fff6470635,
        0xf6768eb37aaba2fd,
    ),
    (
        "discretization-ch3.4",
        0xd9943ff2be28f66d,
        0x5b85ff1a4ddedae0,
        0xacf33aca9f0f43e2,
    ),
    (
        "compare/monitoring",
        0x423ea924c213c346,
        0x0873745f909b423f,
        0xae6d8069675205fd,
    ),
    (
        "compare/periodic-switching",
        0x20e0ab8e4820da3a,
        0xdd414071723072d9,
        0xda69c60e705f7f7e,
    ),
    (
        "compare/salamah-ozguner",
        0xb56556008d79d4c6,
        0x36976fe9bff152c7,
        0xf41de85808ec530d,
    ),
    (
        "compare/gradient",
        0x586374fe372a0fc1,
        0xa16dde0b962d5c42,
        0x062217b41c9f24cf,
    ),
    (
        "compare/newton",
        0x7b75c7784d5add12,
        0xa8407e6946d47971,
        0xf6892bceb76c8ffa,
    ),
    (
        "fig-2.8/noise",
        0x7e448cb4ef5d9d45,
        0x36c8cac8eff831da,
        0x3f7db76e1fc0bb0f,
    ),
    (
        "bench-pv",
        0x6429e83fc758c371,
        0xea61fa9c81d06c2d,
        0xb3f86356295fbebb,
    ),
    (
        "bench-pv/noise",
        0xa2370037472e9338,
        0xf6c90726374767b6,
        0x587eb3050058f434,
    ),
    (
        "bench-wind",
        0x1a254e5ef4284cda,
        0x69ba1a886fd9e595,
        0x364f5ed4167a813f,
    ),
    (
        "ch4-s1",
        0x8eac04c1034bd710,
        0xdafd78ef771bd48a,
        0xc9a3f320ceac8fe9,
    ),
    (
        "fig-2.8/unrecorded",
        0x54a751858808c4b5,
        0xbb62c11500050540,
        0x2a6de45a6bdd626d,
    ),
    (
        "fig-3.2/cancelled",
        0x0351f916a7e19c10,
        0xf3b378247386a5be,
        0x69b6835425a0446a,
    ),
    (
        "ch4-s1/cancelled",
        0x9de21bcc4c44ac3a,
        0x4c17e020ff57e7ad,
        0xae478a78d0ea51be,
    ),
];

#[test]
fn loops_reproduce_the_golden_hashes() {
    let mut got = Vec::new();
    for c in cases() {
        let mut seen = Hasher::new();
        let mut count = 0u64;
        let out = run_observed(
            &c.scenario,
            c.method,
            RunOptions { record: c.record },
            |s| {
                sample_hash(&mut seen, s);
                count += 1;
                c.cancel_after.map_or(true, |n| count < n)
            },
        )
        .unwrap_or_else(|e| panic!("{}: {e}", c.label));
        // The cases cover what they are named for.
        let sm = &out.summary;
        assert_eq!(
            sm.discretization.is_some(),
            c.label == "discretization-ch3.4",
            "{}",
            c.label
        );
        assert_eq!(
            out.trace.y_true.is_some(),
            c.label.ends_with("/noise"),
            "{}",
            c.label
        );
        assert_eq!(sm.cancelled, c.cancel_after.is_some(), "{}", c.label);
        assert_eq!(sm.plant == "static", sm.z_final.is_none(), "{}", c.label);
        if c.cancel_after.is_none() && c.record {
            // `run_method` is the same loop with an observer that never stops it.
            let again = run_method(&c.scenario, c.method, RunOptions { record: true }).unwrap();
            assert_eq!(
                summary_hash(&again.summary),
                summary_hash(&out.summary),
                "{}",
                c.label
            );
        }
        got.push((
            c.label,
            trace_hash(&out.trace),
            summary_hash(&out.summary),
            seen.0,
        ));
    }
    let table: String = got
        .iter()
        .map(|(l, t, s, o)| format!("    (\"{l}\", {t:#018x}, {s:#018x}, {o:#018x}),\n"))
        .collect();
    println!("const GOLDEN: &[(&str, u64, u64, u64)] = &[\n{table}];");
    assert_eq!(got.len(), GOLDEN.len(), "golden table out of date");
    for (g, want) in got.iter().zip(GOLDEN) {
        assert_eq!(g, want, "run {} differs from its golden hashes", g.0);
    }
}
