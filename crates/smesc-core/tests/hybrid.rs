//! The hybrid controller (`HybridEsc`): a monitoring-function search hands over to bounded ES
//! near an extremum, and takes over again when the output drops. Benchmarks: P1, the thesis'
//! ch. 2.8 map (maximize), and P3, the JuliaSim quartic (minimize, global minimum at 1 behind a
//! local one at -1), at dt = 1e-4; the reach is the step from which `||theta - x*|| < 0.1` holds
//! for good in a 2e5-step run.
//!
//! The other methods on the same problems (best of a grid or tuned, the same measure):
//!
//! | method | P1 (-1.5,-1.5) / (-1.5,1.5) / (1.5,1.5) | P3 -1.5 / 0 / -2 |
//! |---|---|---|
//! | bounded ES | 636 / 712 / 953 | 11,306 each, for 19 of 144 settings |
//! | monitoring (ch. 2) | | global basin from -1.5, -2, cycle 0.27-0.38 p-p, never within 0.1 |
//! | Newton | 3,766 / 3,976 / 4,153 | never global |
//! | oxictl's gradient | | 2,193 / 881 / 2,256 |

use smesc_core::{
    BoundedEsConfig, BoundedEsc, ConfigError, Controller, Fault, Goal, HybridConfig, HybridEsc,
    HybridPhase, Limits, MonitoringConfig, MonitoringEsc, MonitoringModulation, StateError,
};

const DT: f64 = 1e-4;
const STEPS: usize = 200_000;

/// P1: the thesis' ch. 2.8 map `y = -(x1^2 + (x2 - x1^2)^2)`, maximum 0 at the origin.
fn rosenbrock(x: &[f64]) -> f64 {
    -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2))
}

/// P3: the JuliaSim quartic `y = -3u - 2u^2 + u^3 + u^4`: global minimum -3 at 1, local
/// minimum 1 at -1, barrier at -0.75.
fn quartic(x: &[f64]) -> f64 {
    let u = x[0];
    -3.0 * u - 2.0 * u * u + u.powi(3) + u.powi(4)
}

const P1_STARTS: [[f64; 2]; 3] = [[-1.5, -1.5], [-1.5, 1.5], [1.5, 1.5]];
const P3_STARTS: [f64; 3] = [-1.5, 0.0, -2.0];

/// A coarse, fast search: its residual does not matter, the local law finishes. `rho` from
/// the discretization rule `rho L dt = mu / 1.25` (L the largest `|dh/dx_i|` on the box), the
/// period `n D / (2 rho)` (half the box width `D` per sub-interval).
fn search(n: usize, goal: Goal, mu: f64, rho: f64, ramp: f64, period_s: f64) -> MonitoringConfig {
    MonitoringConfig {
        modulation: MonitoringModulation::Constant(rho),
        mu,
        ramp,
        lambda: 5.0,
        period_s,
        ramp_limit: None,
        goal,
        ..MonitoringConfig::thesis_ch2_8(n)
    }
}

/// The local law: bounded ES at Xopt's layout for dt = 1e-4, `k = 5`, `a = 0.05` (averaged
/// speed `k a^2 w / 2 = 22` times the gradient at w = 3590 rad/s).
fn local(n: usize, goal: Goal) -> BoundedEsConfig {
    BoundedEsConfig {
        gain: 5.0,
        oscillation_size: 0.05,
        goal,
        ..BoundedEsConfig::at_dt(n, DT)
    }
}

/// P1: L = 25.5 on [-1.5, 1.5]^2, mu = 1 gives rho = 300; D = 3, period 0.01 s; the ramp
/// `rho L / 12`, about 600.
fn p1_config() -> HybridConfig {
    HybridConfig::new(
        search(2, Goal::Max, 1.0, 300.0, 600.0, 0.01),
        local(2, Goal::Max),
    )
}

/// P3: L = 33 on [-2, 2], mu = 0.5 gives rho = 120; D = 4, period 0.0165 s; the ramp 100.
fn p3_config() -> HybridConfig {
    HybridConfig::new(
        search(1, Goal::Min, 0.5, 120.0, 100.0, 0.0165),
        local(1, Goal::Min),
    )
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// What a run showed.
#[derive(Debug)]
struct Run {
    /// Steps after which `||theta - x*|| < 0.1` for good.
    reach: usize,
    /// `||theta - x*||` at the end.
    error: f64,
    /// The step after which each phase change took effect, and the new phase.
    changes: Vec<(usize, HybridPhase)>,
}

fn run(config: HybridConfig, f: &dyn Fn(&[f64]) -> f64, x0: &[f64], xs: &[f64]) -> Run {
    let mut c = HybridEsc::new(config).unwrap();
    let (mut theta, mut u) = (x0.to_vec(), vec![0.0; x0.len()]);
    let (mut reach, mut changes, mut phase) = (0, Vec::new(), c.phase());
    for k in 1..=STEPS {
        let y = f(&theta);
        c.step(y, &mut theta, &mut u);
        if dist(&theta, xs) >= 0.1 {
            reach = k;
        }
        if c.phase() != phase {
            phase = c.phase();
            changes.push((k, phase));
        }
    }
    Run {
        reach,
        error: dist(&theta, xs),
        changes,
    }
}

/// P1, the thesis' ch. 2.8 map from its three initial conditions. Measured: reach 1,213 / 650 /
/// 445 steps, hand-over after 501 / 401 / 201, final error 0.050 / 0.051 / 0.050 (the dither
/// amplitude). Against bounded ES's best of a grid, 636 / 712 / 953: faster from the second and
/// third starts, not from the first, where the local law, from the hand-over at (-0.42, 0.42),
/// 0.59 away (0.22 from the other starts), needs 700 steps of its own; against tuned Newton, 3,766 / 3,976 / 4,153,
/// three to nine times fewer.
#[test]
fn p1_thesis_ch2_8_from_each_start() {
    let want = [1_213, 650, 445];
    for (x0, want) in P1_STARTS.iter().zip(want) {
        let r = run(p1_config(), &rosenbrock, x0, &[0.0, 0.0]);
        println!("P1 {x0:?}: {r:?}");
        assert!(r.reach <= want * 11 / 10, "{x0:?}: {r:?}");
        assert!(r.reach >= want * 9 / 10, "{x0:?}: {r:?}");
        assert!(r.error < 0.06, "{x0:?}: {r:?}");
        // One hand-over, and the local law kept.
        assert_eq!(r.changes.len(), 1, "{x0:?}: {r:?}");
        assert_eq!(r.changes[0].1, HybridPhase::Local);
        assert!(r.changes[0].0 <= 600, "{x0:?}: {r:?}");
    }
}

/// P3, the quartic from -1.5, 0 and -2: the global minimum from every start, the search passing
/// the local one at -1 before it hands over. Measured: reach 691 / 526 / 1,020 steps, hand-over
/// after 661 / 496 / 991, final error 0.030 / 0.046 / 0.012. Against oxictl's gradient (2,193 /
/// 881 / 2,256) two to three times fewer; bounded ES needs 11,306 (and from only 19 of 144
/// settings), the monitoring search alone never stays within 0.1, Newton never gets there.
#[test]
fn p3_quartic_global_minimum_from_each_start() {
    let want = [691, 526, 1_020];
    for (&x0, want) in P3_STARTS.iter().zip(want) {
        let r = run(p3_config(), &quartic, &[x0], &[1.0]);
        println!("P3 {x0}: {r:?}");
        assert!(r.reach <= want * 11 / 10, "{x0}: {r:?}");
        assert!(r.reach >= want * 9 / 10, "{x0}: {r:?}");
        assert!(r.error < 0.06, "{x0}: {r:?}");
        assert_eq!(r.changes.len(), 1, "{x0}: {r:?}");
        assert_eq!(r.changes[0].1, HybridPhase::Local);
    }
}

/// P3 from 15 more starts across [-1.9, 2], either side of the barrier and of the global
/// minimum: the global minimum from each. Measured: reach 316-1,516 steps, final error at most
/// 0.050.
#[test]
fn p3_global_minimum_from_starts_across_the_box() {
    for x0 in [
        -1.9, -1.8, -1.7, -1.6, -1.4, -1.3, -1.2, -1.1, -1.0, -0.9, -0.8, -0.5, 0.5, 1.5, 2.0,
    ] {
        let r = run(p3_config(), &quartic, &[x0], &[1.0]);
        assert!(r.reach <= 1_700, "{x0}: {r:?}");
        assert!(r.error < 0.06, "{x0}: {r:?}");
        assert_eq!(r.changes.len(), 1, "{x0}: {r:?}");
    }
}

/// What each law of the hybrid does alone, with the hybrid's gains, on P3 (and the local law
/// on P1). Bounded ES alone: from -1.5 and -2 it stays at the local minimum -1; from 0, inside
/// the global basin, it reaches in 110 steps, where the hybrid's search costs it 526. The coarse
/// search alone: its cycle never settles, it wanders over 3.6 of the input range and is never
/// within 0.1 for good. Bounded ES alone on P1: 927 / 1,323 / 1,512 steps, against the hybrid's
/// 1,213 / 650 / 445.
#[test]
fn neither_law_alone_finishes_on_the_quartic_from_every_start() {
    fn alone<C: Controller>(mut c: C, f: &dyn Fn(&[f64]) -> f64, x0: &[f64], xs: &[f64]) -> Run {
        let (mut theta, mut u) = (x0.to_vec(), vec![0.0; x0.len()]);
        let mut reach = 0;
        for k in 1..=STEPS {
            c.step(f(&theta), &mut theta, &mut u);
            if dist(&theta, xs) >= 0.1 {
                reach = k;
            }
        }
        Run {
            reach,
            error: dist(&theta, xs),
            changes: Vec::new(),
        }
    }
    for (&x0, want) in P3_STARTS.iter().zip([None, Some(110), None]) {
        let r = alone(
            BoundedEsc::new(local(1, Goal::Min)).unwrap(),
            &quartic,
            &[x0],
            &[1.0],
        );
        match want {
            None => {
                assert_eq!(r.reach, STEPS, "{x0}: {r:?}");
                assert!((r.error - 2.0).abs() < 0.06, "{x0}: {r:?}");
            }
            Some(want) => assert!(r.reach.abs_diff(want) <= want / 10, "{x0}: {r:?}"),
        }
        let r = alone(
            MonitoringEsc::new(p3_config().search).unwrap(),
            &quartic,
            &[x0],
            &[1.0],
        );
        assert!(r.reach > STEPS - 1_000, "{x0}: {r:?}");
    }
    for (x0, want) in P1_STARTS.iter().zip([927, 1_323, 1_512]) {
        let r = alone(
            BoundedEsc::new(local(2, Goal::Max)).unwrap(),
            &rosenbrock,
            x0,
            &[0.0, 0.0],
        );
        assert!(r.reach.abs_diff(want) <= want / 10, "{x0:?}: {r:?}");
    }
}

/// P3 with the detector's width at 0.5 instead of 0.7: still global from every start, later
/// hand-overs (991 / 991 / 1,486 steps), reach 1,004 / 1,029 / 1,474.
#[test]
fn p3_a_narrower_detector_hands_over_later_and_still_globally() {
    let config = HybridConfig {
        settle_range: 0.5,
        ..p3_config()
    };
    let want = [1_004, 1_029, 1_474];
    for (&x0, want) in P3_STARTS.iter().zip(want) {
        let r = run(config, &quartic, &[x0], &[1.0]);
        assert!(r.reach <= want * 11 / 10, "{x0}: {r:?}");
        assert!(r.reach >= want * 9 / 10, "{x0}: {r:?}");
        assert!(r.error < 0.06, "{x0}: {r:?}");
    }
}

/// The step reports its phase: `sign` is the search's `U` (+1 or -1) in the search and 0 in
/// the local phase; the hand-over step reports `direction_changed`.
#[test]
fn the_step_tells_the_phases_apart() {
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let (mut theta, mut u) = ([-1.5], [0.0]);
    let mut handed = None;
    for k in 0..3_000 {
        let before = c.phase();
        let s = c.step(quartic(&theta), &mut theta, &mut u);
        assert!((s.t_s - k as f64 * DT).abs() < 1e-12);
        match before {
            HybridPhase::Search => assert!(s.sign == 1.0 || s.sign == -1.0, "{k}: {s:?}"),
            HybridPhase::Local => {
                assert_eq!(s.sign, 0.0, "{k}: {s:?}");
                if handed.is_none() {
                    assert!(s.direction_changed);
                    handed = Some(k);
                }
            }
        }
    }
    assert_eq!(handed, Some(661));
}

/// Snapshots mid-run, in each phase: a controller restored from the words continues bit for
/// bit as the original.
#[test]
fn snapshot_round_trip_in_each_phase_is_bit_exact() {
    for (at, phase) in [(300, HybridPhase::Search), (1_000, HybridPhase::Local)] {
        let mut a = HybridEsc::new(p1_config()).unwrap();
        let (mut theta, mut u) = ([-1.5, 1.5], [0.0; 2]);
        for _ in 0..at {
            a.step(rosenbrock(&theta), &mut theta, &mut u);
        }
        assert_eq!(a.phase(), phase);
        let mut words = vec![0; a.state_len()];
        assert_eq!(a.save_state(&mut words), Ok(HybridEsc::STATE_LEN));
        let mut b = HybridEsc::new(p1_config()).unwrap();
        b.restore_state(&words).unwrap();
        assert_eq!(b.phase(), phase);
        let (mut tb, mut ub) = (theta, u);
        for k in 0..3_000 {
            let sa = a.step(rosenbrock(&theta), &mut theta, &mut u);
            let sb = b.step(rosenbrock(&tb), &mut tb, &mut ub);
            assert_eq!(theta.map(f64::to_bits), tb.map(f64::to_bits), "{at} + {k}");
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"), "{at} + {k}");
        }
        let mut wa = vec![0; a.state_len()];
        let mut wb = vec![0; b.state_len()];
        a.save_state(&mut wa).unwrap();
        b.save_state(&mut wb).unwrap();
        assert_eq!(wa, wb);
    }
}

/// A snapshot is refused by a controller of other parameters, when damaged, and with an
/// impossible phase word (the checksum re-sealed), and the controller is left as it was.
#[test]
fn snapshots_are_refused_by_reason() {
    let mut a = HybridEsc::new(p1_config()).unwrap();
    let (mut theta, mut u) = ([-1.5, 1.5], [0.0; 2]);
    for _ in 0..1_000 {
        a.step(rosenbrock(&theta), &mut theta, &mut u);
    }
    let mut words = vec![0; a.state_len()];
    a.save_state(&mut words).unwrap();
    let mut other = HybridEsc::new(HybridConfig {
        settle_range: 0.5,
        ..p1_config()
    })
    .unwrap();
    assert!(matches!(
        other.restore_state(&words),
        Err(StateError::WrongConfig { .. })
    ));
    assert_eq!(other.phase(), HybridPhase::Search);
    let mut damaged = words.clone();
    damaged[5] ^= 1;
    assert_eq!(a.restore_state(&damaged), Err(StateError::ChecksumMismatch));
    assert_eq!(
        a.restore_state(&words[..words.len() - 1]),
        Err(StateError::WrongLength {
            expected: HybridEsc::STATE_LEN,
            got: HybridEsc::STATE_LEN - 1
        })
    );
    let mut short = [0u64; 3];
    assert_eq!(
        a.save_state(&mut short),
        Err(StateError::BufferTooShort {
            needed: HybridEsc::STATE_LEN,
            got: 3
        })
    );
}

/// FNV-1a over the words' little-endian bytes: the snapshot checksum.
fn fnv(words: &[u64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// Word `i` replaced and the checksum re-sealed: well-formed, but impossible.
fn forged(words: &[u64], i: usize, v: u64) -> Vec<u64> {
    let mut out = words.to_vec();
    out[i] = v;
    let last = out.len() - 1;
    out[last] = fnv(&out[..last]);
    out
}

/// Impossible words are refused by name and index: the phase (word 4), the started flag
/// (word 5), and the search's own snapshot inside (its tag is word 14, its checksum damaged).
#[test]
fn impossible_snapshot_words_are_refused_by_name() {
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let (mut theta, mut u) = ([-1.5], [0.0]);
    for _ in 0..1_000 {
        c.step(quartic(&theta), &mut theta, &mut u);
    }
    let mut words = vec![0; c.state_len()];
    c.save_state(&mut words).unwrap();
    assert_eq!(words[3], 1_000);
    assert_eq!(words[4], HybridPhase::Local as u64);
    let inner = 14;
    for (i, v, name, index) in [
        (4, 2, "phase", 4),
        (5, 7, "begun", 5),
        (inner + 4, words[inner + 4] ^ 1, "search", inner),
    ] {
        assert_eq!(
            c.restore_state(&forged(&words, i, v)),
            Err(StateError::InvalidField { name, index }),
            "word {i}"
        );
    }
    // The forging itself is sound, and a refused restore changed nothing.
    assert_eq!(c.restore_state(&forged(&words, 4, 1)), Ok(()));
    let mut again = vec![0; c.state_len()];
    c.save_state(&mut again).unwrap();
    assert_eq!(again, words);
}

/// `step_limited` on P3 with the box [-1.8, 1.05] and a rate limit of 150 per second (above the
/// search's `rho = 120`, below the dither's `a w = 180`, so it binds in the local phase), in both
/// phases: every input stays in its box and moves at most `150 dt` a step, and the run still
/// ends at the global minimum.
#[test]
fn step_limited_keeps_the_input_in_its_box_and_under_its_rate() {
    let (lower, upper, rate) = ([-1.8], [1.05], [150.0]);
    let limits = Limits::new(&lower, &upper, Some(&rate)).unwrap();
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let (mut theta, mut u) = ([-1.5], [0.0]);
    let mut phases = [0usize; 2];
    for k in 0..20_000 {
        let before = theta[0];
        phases[c.phase() as usize] += 1;
        let s = c.step_limited(quartic(&theta), &mut theta, &mut u, &limits);
        assert!(s.fault.is_none(), "{k}: {s:?}");
        assert!((-1.8..=1.05).contains(&theta[0]), "{k}: {theta:?}");
        assert!(
            (theta[0] - before).abs() <= 150.0 * DT * (1.0 + 1e-12),
            "{k}: {before} -> {}",
            theta[0]
        );
        assert!(u[0].abs() <= 150.0 * (1.0 + 1e-12));
    }
    assert!(phases[0] > 0 && phases[1] > 0, "{phases:?}");
    assert!((theta[0] - 1.0).abs() < 0.1, "{theta:?}");
    // Limits of another length are refused, nothing moved and time not advanced.
    let (l2, u2) = ([-1.0, -1.0], [1.0, 1.0]);
    let two = Limits::new(&l2, &u2, None).unwrap();
    let held = theta;
    let s = c.step_limited(0.0, &mut theta, &mut u, &two);
    assert!(matches!(s.fault, Some(Fault::WrongLength { .. })), "{s:?}");
    assert_eq!(theta, held);
}

/// A non-finite measurement moves nothing, in either phase, and changes no phase.
#[test]
fn a_non_finite_y_moves_nothing() {
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let (mut theta, mut u) = ([-1.5], [0.0]);
    let mut k = 0;
    for (at, phase) in [(200, HybridPhase::Search), (2_000, HybridPhase::Local)] {
        while k < at {
            c.step(quartic(&theta), &mut theta, &mut u);
            k += 1;
        }
        assert_eq!(c.phase(), phase);
        for y in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let held = theta;
            let s = c.step(y, &mut theta, &mut u);
            assert_eq!(theta, held, "{phase:?} {y}");
            assert_eq!(u, [0.0]);
            assert_eq!(s.fault, Some(Fault::NonFiniteMeasurement));
            assert_eq!(c.phase(), phase);
        }
    }
}

/// A changed plant: after 5,000 steps on P3 the quartic is mirrored, `y = quartic(-u)`, so the
/// global minimum moves to -1 and the point the local law holds, 1, becomes the local minimum
/// (its output rises from -3 to 1). Bounded ES alone would stay there; the window's best falls
/// below the best since the hand-over by more than `fallback_drop = mu = 0.5`, the search
/// takes over, passes the barrier at 0.75 and hands over again at the new global minimum.
/// Measured: back to the search 161 steps after the change (at the end of the first window
/// wholly after it: the window the change falls in still holds the old outputs), the second
/// hand-over 657 steps after it, within 0.1 of -1 for good 661 steps after it.
#[test]
fn a_changed_plant_sends_it_back_to_the_search_and_it_reconverges() {
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let (mut theta, mut u) = ([-1.5], [0.0]);
    let moved = 5_000;
    let (mut changes, mut phase, mut reach) = (Vec::new(), c.phase(), 0);
    for k in 1..=60_000 {
        let (y, xs) = if k > moved {
            (quartic(&[-theta[0]]), -1.0)
        } else {
            (quartic(&theta), 1.0)
        };
        c.step(y, &mut theta, &mut u);
        if c.phase() != phase {
            phase = c.phase();
            changes.push((k, phase));
        }
        if k == moved + 300 {
            // Back in the search after the fall-back: its snapshot restores too.
            assert_eq!(c.phase(), HybridPhase::Search);
            let mut words = vec![0; c.state_len()];
            c.save_state(&mut words).unwrap();
            let mut b = HybridEsc::new(p3_config()).unwrap();
            assert_eq!(b.restore_state(&words), Ok(()));
            let mut again = vec![0; b.state_len()];
            b.save_state(&mut again).unwrap();
            assert_eq!(again, words);
        }
        if k > moved && (theta[0] - xs).abs() >= 0.1 {
            reach = k - moved;
        }
    }
    println!("{changes:?}, reach {reach}");
    assert_eq!(changes.len(), 3, "{changes:?}");
    assert_eq!(changes[0].1, HybridPhase::Local);
    assert!(changes[0].0 < moved);
    assert_eq!(changes[1].1, HybridPhase::Search);
    assert_eq!(changes[1].0 - moved, 161, "{changes:?}");
    assert_eq!(changes[2].1, HybridPhase::Local);
    assert!(changes[2].0 - moved <= 657 * 11 / 10, "{changes:?}");
    assert!(reach <= 661 * 11 / 10, "{reach}");
    assert!((theta[0] + 1.0).abs() < 0.06, "{theta:?}");
}

/// `reset` returns to the state before the first step: the same run again, bit for bit.
#[test]
fn reset_repeats_the_run() {
    let mut c = HybridEsc::new(p3_config()).unwrap();
    let trace = |c: &mut HybridEsc| {
        let (mut theta, mut u) = ([-2.0], [0.0]);
        (0..3_000)
            .map(|_| {
                c.step(quartic(&theta), &mut theta, &mut u);
                theta[0].to_bits()
            })
            .collect::<Vec<_>>()
    };
    let first = trace(&mut c);
    assert_eq!(c.phase(), HybridPhase::Local);
    c.reset();
    assert_eq!(c.phase(), HybridPhase::Search);
    assert_eq!(trace(&mut c), first);
}

/// Every parameter outside its range is refused by name.
#[test]
fn bad_parameters_are_refused_by_name() {
    let ok = p1_config();
    assert!(HybridEsc::new(ok).is_ok());
    let name = |c: HybridConfig| match HybridEsc::new(c) {
        Err(ConfigError::NotFinite { name })
        | Err(ConfigError::NotPositive { name, .. })
        | Err(ConfigError::OutOfRange { name, .. })
        | Err(ConfigError::LengthMismatch { name, .. }) => name,
        other => panic!("{other:?}"),
    };
    let mut c = ok;
    c.local.inputs = 3;
    assert_eq!(name(c), "local.inputs");
    let mut c = ok;
    c.local.dt_s = 2e-4;
    assert_eq!(name(c), "local.dt");
    let mut c = ok;
    c.local.goal = Goal::Min;
    assert_eq!(name(c), "local.goal");
    let mut c = ok;
    c.search.mu = -1.0;
    assert_eq!(name(c), "mu");
    let mut c = ok;
    c.local.gain = f64::NAN;
    assert_eq!(name(c), "gain");
    for (c, want) in [
        (
            HybridConfig {
                settle_range: 0.0,
                ..ok
            },
            "settle_range",
        ),
        (
            HybridConfig {
                settle_range: f64::INFINITY,
                ..ok
            },
            "settle_range",
        ),
        (
            HybridConfig {
                settle_switches: 0,
                ..ok
            },
            "settle_switches",
        ),
        (
            HybridConfig {
                settle_sweeps: 0,
                ..ok
            },
            "settle_sweeps",
        ),
        (
            HybridConfig {
                fallback_window_s: 0.5e-4,
                ..ok
            },
            "fallback_window",
        ),
        (
            HybridConfig {
                fallback_window_s: f64::NAN,
                ..ok
            },
            "fallback_window",
        ),
        (
            HybridConfig {
                fallback_drop: -0.1,
                ..ok
            },
            "fallback_drop",
        ),
    ] {
        assert_eq!(name(c), want);
    }
}

/// The defaults are the ones `HybridConfig::new` states.
#[test]
fn the_defaults() {
    let c = p1_config();
    assert_eq!(c.settle_range, 0.7);
    assert_eq!(c.settle_switches, 2);
    assert_eq!(c.settle_sweeps, 1);
    assert_eq!(c.fallback_window_s, 0.01);
    assert_eq!(c.fallback_drop, c.search.mu);
}

/// `HybridConfig::ch2_8`, the registry's and the simulator's defaults, are the settings of the
/// P1 rows above.
#[test]
fn the_ch2_8_settings_are_the_p1_rows() {
    assert_eq!(HybridConfig::ch2_8(2), p1_config());
}
