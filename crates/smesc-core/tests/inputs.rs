//! The dither controllers with a capacity `N` and `n <= N` inputs in use: the same trajectory
//! as an exact controller for `n`, snapshots sized by `n`, and the refusals.

use smesc_core::{
    ConfigError, Controller, GradientConfig, GradientEsc, GradientUnitVectorEsc, Limits,
    NewtonConfig, NewtonEsc, NewtonUnitVectorEsc, Step,
};

/// A coupled concave map of any number of inputs, its maximum away from the start: every
/// input's estimate moves and talks to its neighbour.
fn map(x: &[f64]) -> f64 {
    let mut y = 0.0;
    for (i, &xi) in x.iter().enumerate() {
        let c = 0.1 * (i as f64 + 1.0);
        y -= (xi - c) * (xi - c);
        if let Some(&next) = x.get(i + 1) {
            y -= 0.3 * (xi - c) * next;
        }
    }
    y
}

/// `steps` steps of `c` from `x0`, every report and plant input kept.
fn trajectory<C: Controller>(c: &mut C, x0: &[f64], steps: usize) -> Vec<(Step, Vec<f64>)> {
    let mut x = x0.to_vec();
    let mut u = vec![0.0; x0.len()];
    (0..steps)
        .map(|_| {
            let s = c.step(map(&x), &mut x, &mut u);
            (s, x.clone())
        })
        .collect()
}

fn same_bits(a: &[(Step, Vec<f64>)], b: &[(Step, Vec<f64>)], what: &str) {
    assert_eq!(a.len(), b.len());
    for (k, ((sa, xa), (sb, xb))) in a.iter().zip(b).enumerate() {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(xa), bits(xb), "{what}: theta at step {k}");
        assert_eq!(sa.e.to_bits(), sb.e.to_bits(), "{what}: e at step {k}");
        assert_eq!(
            sa.signal.to_bits(),
            sb.signal.to_bits(),
            "{what}: signal at {k}"
        );
        assert_eq!(sa.u.to_bits(), sb.u.to_bits(), "{what}: u at step {k}");
        assert_eq!(sa.fault, sb.fault, "{what}: fault at step {k}");
    }
}

/// The defaults for 5 inputs in a config of capacity 16 (the rest of its arrays filled with
/// values that would be refused, to show they are never read).
fn gradient16() -> GradientConfig<16> {
    let mut c = GradientConfig::<16>::for_inputs(5);
    c.amplitude[5..].fill(-1.0);
    c.frequency[5..].fill(f64::NAN);
    c
}

fn newton16() -> NewtonConfig<16> {
    let mut c = NewtonConfig::<16>::for_inputs(5);
    c.amplitude[5..].fill(-1.0);
    c.frequency[5..].fill(f64::NAN);
    c
}

#[test]
fn runtime_inputs_follow_the_exact_controller_bit_for_bit() {
    let x0 = [-0.4, 0.3, 0.2, -0.1, 0.5];
    let steps = 30_000;
    assert_eq!(
        GradientConfig::<5>::default().frequency[..],
        gradient16().frequency[..5]
    );
    assert_eq!(
        NewtonConfig::<5>::default().frequency[..],
        newton16().frequency[..5]
    );

    let mut exact = GradientEsc::<5>::new(GradientConfig::default()).unwrap();
    let mut cap = GradientEsc::<16>::with_inputs(gradient16(), 5).unwrap();
    assert_eq!(cap.inputs(), 5);
    let (a, b) = (
        trajectory(&mut exact, &x0, steps),
        trajectory(&mut cap, &x0, steps),
    );
    same_bits(&a, &b, "gradient");
    // The estimate moved: the comparison is not of two idle controllers.
    assert!(exact
        .estimate()
        .iter()
        .zip(&x0)
        .all(|(e, x)| (e - x).abs() > 1e-3));
    assert_eq!(&cap.estimate()[..5], &exact.estimate()[..]);
    assert!(cap.estimate()[5..].iter().all(|&v| v == 0.0));

    let mut exact = NewtonEsc::<5>::new(NewtonConfig::default()).unwrap();
    let mut cap = NewtonEsc::<16>::with_inputs(newton16(), 5).unwrap();
    same_bits(
        &trajectory(&mut exact, &x0, steps),
        &trajectory(&mut cap, &x0, steps),
        "newton",
    );
    let (he, hc) = (exact.hessian(), cap.hessian());
    for i in 0..5 {
        assert_eq!(he[i][..], hc[i][..5]);
    }

    let mut exact =
        GradientUnitVectorEsc::<5>::new(GradientUnitVectorEsc::default_config()).unwrap();
    let cfg = GradientConfig {
        gain: 0.5,
        ..gradient16()
    };
    let mut cap = GradientUnitVectorEsc::<16>::with_inputs(cfg, 5).unwrap();
    same_bits(
        &trajectory(&mut exact, &x0, steps),
        &trajectory(&mut cap, &x0, steps),
        "gradient unit vector",
    );

    let mut exact = NewtonUnitVectorEsc::<5>::new(NewtonUnitVectorEsc::default_config()).unwrap();
    let cfg = NewtonConfig {
        gain: 0.5,
        gradient_lowpass: Some(10.0),
        ..newton16()
    };
    let mut cap = NewtonUnitVectorEsc::<16>::with_inputs(cfg, 5).unwrap();
    same_bits(
        &trajectory(&mut exact, &x0, steps),
        &trajectory(&mut cap, &x0, steps),
        "newton unit vector",
    );
}

#[test]
fn runtime_inputs_take_limits_and_slices_of_n() {
    let mut exact = GradientEsc::<5>::new(GradientConfig::default()).unwrap();
    let mut cap = GradientEsc::<16>::with_inputs(gradient16(), 5).unwrap();
    let (lower, upper) = ([-0.2; 5], [0.25; 5]);
    let limits = Limits::new(&lower, &upper, None).unwrap();
    let (mut xa, mut xb) = ([-0.1; 5], [-0.1; 5]);
    let mut u = [0.0; 5];
    for _ in 0..20_000 {
        let sa = exact.step_limited(map(&xa), &mut xa, &mut u, &limits);
        let sb = cap.step_limited(map(&xb), &mut xb, &mut u, &limits);
        assert_eq!(sa.fault, None);
        assert_eq!(sb.fault, None);
        assert_eq!(xa.map(f64::to_bits), xb.map(f64::to_bits));
    }
    // Inputs 3 and 4 (optimum 0.4 and 0.5) end at the upper bound 0.25, less the dither.
    assert!(cap.estimate()[4] <= 0.25 && cap.estimate()[4] > 0.15);
    // Fewer than n entries is refused and reports n.
    let mut short = [0.0; 4];
    let s = cap.step(-1.0, &mut short, &mut [0.0; 5]);
    assert!(
        matches!(
            s.fault,
            Some(smesc_core::Fault::WrongLength { expected: 5, .. })
        ),
        "{:?}",
        s.fault
    );
    let wrong = Limits::new(&[-1.0; 6], &[1.0; 6], None).unwrap();
    let s = cap.step_limited(-1.0, &mut [0.0; 5], &mut [0.0; 5], &wrong);
    assert!(matches!(
        s.fault,
        Some(smesc_core::Fault::WrongLength { expected: 5, .. })
    ));
}

#[test]
fn a_capacity_refuses_zero_inputs_and_more_than_it_holds() {
    let c = GradientConfig::<16>::default();
    assert_eq!(
        GradientEsc::<16>::with_inputs(c, 0).unwrap_err(),
        ConfigError::NoInputs
    );
    assert_eq!(
        GradientEsc::<16>::with_inputs(c, 17).unwrap_err(),
        ConfigError::TooManyInputs {
            name: "inputs",
            inputs: 17,
            max: 16
        }
    );
    let e = NewtonEsc::<16>::with_inputs(NewtonConfig::default(), 17).unwrap_err();
    assert!(e.to_string().contains("at most 16"), "{e}");
    assert!(NewtonUnitVectorEsc::<16>::with_inputs(NewtonConfig::default(), 0).is_err());
    assert!(GradientUnitVectorEsc::<16>::with_inputs(GradientConfig::default(), 40).is_err());
    // The entries in use are still checked: a bad amplitude among the first n is refused.
    let mut bad = GradientConfig::<16>::for_inputs(4);
    bad.amplitude[3] = 0.0;
    assert!(matches!(
        GradientEsc::<16>::with_inputs(bad, 4).unwrap_err(),
        ConfigError::InvalidElement {
            name: "amplitude",
            index: 3,
            ..
        }
    ));
}

/// A snapshot of `c` after `first` steps, restored into `fresh`; both then run `then` steps
/// and must agree bit for bit. Returns the snapshot's length.
fn round_trip<C: Controller>(
    mut c: C,
    mut fresh: C,
    x0: &[f64],
    first: usize,
    then: usize,
) -> usize {
    let mut x = x0.to_vec();
    let mut u = vec![0.0; x0.len()];
    for _ in 0..first {
        c.step(map(&x), &mut x, &mut u);
    }
    let mut words = vec![0; c.state_len() + 3];
    let len = c.save_state(&mut words).unwrap();
    assert_eq!(len, c.state_len());
    // A snapshot of exactly its length is required back.
    assert!(fresh.restore_state(&words[..len + 1]).is_err());
    fresh.restore_state(&words[..len]).unwrap();
    let mut y = x.clone();
    let a = trajectory(&mut c, &x, then);
    let b = trajectory(&mut fresh, &y, then);
    same_bits(&a, &b, "restored");
    y.clone_from(&a.last().unwrap().1);
    assert!(y.iter().all(|v| v.is_finite()));
    len
}

#[test]
fn snapshots_hold_the_inputs_in_use_round_trip_at_32() {
    let x0: Vec<f64> = (0..32).map(|i| 0.3 * ((i % 5) as f64 - 2.0)).collect();
    let n = 32;
    let g = || GradientEsc::<64>::with_inputs(GradientConfig::for_inputs(n), n).unwrap();
    let len = round_trip(g(), g(), &x0, 5_000, 3_000);
    // Frame 4, step count, started, high-pass, theta_hat and gradient: 4 + 3 + 2 n.
    assert_eq!(len, 4 + 3 + 2 * n);
    assert!(len < GradientEsc::<64>::STATE_LEN);

    let nw = || NewtonEsc::<64>::with_inputs(NewtonConfig::for_inputs(n), n).unwrap();
    let len = round_trip(nw(), nw(), &x0, 2_000, 1_000);
    assert_eq!(len, 4 + 3 + 2 * n + 2 * n * n);

    let uv = || {
        let c = GradientConfig {
            gain: 0.5,
            ..GradientConfig::for_inputs(n)
        };
        GradientUnitVectorEsc::<64>::with_inputs(c, n).unwrap()
    };
    let len = round_trip(uv(), uv(), &x0, 5_000, 3_000);
    assert_eq!(len, (4 + 1 + n) + (4 + 3 + 2 * n));

    let nuv = || {
        let c = NewtonConfig {
            gain: 0.5,
            gradient_lowpass: Some(10.0),
            ..NewtonConfig::for_inputs(n)
        };
        NewtonUnitVectorEsc::<64>::with_inputs(c, n).unwrap()
    };
    let len = round_trip(nuv(), nuv(), &x0, 2_000, 1_000);
    assert_eq!(len, (4 + 1 + n) + (4 + 3 + 2 * n + 2 * n * n));

    // A snapshot of a capacity-64 controller with 32 inputs restores into an exact one for 32:
    // same frame, fingerprint and words.
    let mut c = g();
    let mut x = x0.clone();
    let mut u = vec![0.0; n];
    for _ in 0..1000 {
        c.step(map(&x), &mut x, &mut u);
    }
    let mut words = vec![0; GradientEsc::<32>::STATE_LEN];
    c.save_state(&mut words).unwrap();
    let mut exact = GradientEsc::<32>::new(GradientConfig::default()).unwrap();
    exact.restore_state(&words).unwrap();
    assert_eq!(&exact.estimate()[..], &c.estimate()[..32]);
    // ...but not into one running another number of inputs.
    let mut other = GradientEsc::<64>::with_inputs(GradientConfig::for_inputs(31), 31).unwrap();
    assert!(other.restore_state(&words).is_err());
}

#[test]
fn defaults_above_eight_inputs_are_an_even_grid_the_controllers_accept() {
    let g = GradientConfig::<128>::for_inputs(128);
    assert_eq!(g.frequency[0], 1000.0);
    assert_eq!(g.frequency[64], 1500.0);
    assert!(g.frequency[127] < 2000.0);
    assert_eq!(g.coincidence_tol, 0.25 / 128.0);
    let w = NewtonConfig::<32>::for_inputs(20).frequency;
    assert_eq!(w[0], 10_000.0);
    assert_eq!(w[10], 15_000.0);
    assert!(w[20..].iter().all(|&v| v == 0.0));
    // Up to eight inputs nothing changed: the coincidence-free set at 1%.
    let d = GradientConfig::<8>::default();
    assert_eq!(d.coincidence_tol, 0.01);
    assert_eq!(d.frequency[..2], [100.0, 130.0]);
    assert_eq!(
        GradientConfig::<128>::for_inputs(8).frequency[..8],
        d.frequency[..]
    );
    for n in [9, 16, 33, 100, 128] {
        GradientEsc::<128>::with_inputs(GradientConfig::for_inputs(n), n).unwrap();
    }
    // The gradient's relations are still checked above eight inputs: a pair sum on a
    // frequency in use is refused.
    let mut bad = GradientConfig::<16>::for_inputs(12);
    bad.frequency[11] = bad.frequency[0] + bad.frequency[1];
    assert!(matches!(
        GradientEsc::<16>::with_inputs(bad, 12).unwrap_err(),
        ConfigError::DitherCoincidence { .. }
    ));
}

/// The memory per controller docs/baselines.md states for each capacity the simulator builds
/// (16 to 128, and 8, the largest exact one): Newton's is dominated by its Hessian estimate and
/// `Gamma`, `2 N^2` numbers.
#[test]
fn memory_per_controller_is_what_the_docs_state() {
    use core::mem::size_of;
    let sizes = |n: usize| -> [usize; 4] {
        match n {
            8 => [
                size_of::<GradientEsc<8>>(),
                size_of::<NewtonEsc<8>>(),
                size_of::<GradientUnitVectorEsc<8>>(),
                size_of::<NewtonUnitVectorEsc<8>>(),
            ],
            16 => [
                size_of::<GradientEsc<16>>(),
                size_of::<NewtonEsc<16>>(),
                size_of::<GradientUnitVectorEsc<16>>(),
                size_of::<NewtonUnitVectorEsc<16>>(),
            ],
            32 => [
                size_of::<GradientEsc<32>>(),
                size_of::<NewtonEsc<32>>(),
                size_of::<GradientUnitVectorEsc<32>>(),
                size_of::<NewtonUnitVectorEsc<32>>(),
            ],
            64 => [
                size_of::<GradientEsc<64>>(),
                size_of::<NewtonEsc<64>>(),
                size_of::<GradientUnitVectorEsc<64>>(),
                size_of::<NewtonUnitVectorEsc<64>>(),
            ],
            _ => [
                size_of::<GradientEsc<128>>(),
                size_of::<NewtonEsc<128>>(),
                size_of::<GradientUnitVectorEsc<128>>(),
                size_of::<NewtonUnitVectorEsc<128>>(),
            ],
        }
    };
    assert_eq!(sizes(8), [896, 1896, 1224, 2256]);
    assert_eq!(sizes(16), [1664, 5672, 2248, 6288]);
    assert_eq!(sizes(32), [3200, 19368, 4296, 20496]);
    assert_eq!(sizes(64), [6272, 71336, 8392, 73488]);
    assert_eq!(sizes(128), [12416, 273576, 16584, 277776]);
    assert!(sizes(128)[1] > 2 * 128 * 128 * 8);
}
