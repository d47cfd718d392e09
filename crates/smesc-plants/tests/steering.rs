//! The orbit-steering problem: its optimum, its singular values, its seed, its refusals.

use nalgebra::DMatrix;
use smesc_plants::steering::{Distance, Steering};
use smesc_plants::{Plant, PlantError};

#[test]
fn the_optimum_is_the_largest_output_with_zero_gradient() {
    for n in [1, 2, 7, 32, 100, 128] {
        let s = Steering::new(n, 3, if n == 1 { 1.0 } else { 100.0 }).unwrap();
        let x = s.optimum().to_vec();
        // y(x*) = 0 to the bit: b = R x* is computed as the objective computes R x.
        assert_eq!(s.objective(&x).to_bits(), 0.0_f64.to_bits(), "n = {n}");
        // central differences of the gradient vanish at x* (y is exactly quadratic: the
        // difference of y(x* + h e) and y(x* - h e) is rounding alone)
        let h = 1e-4;
        for i in 0..n {
            let (mut up, mut down) = (x.clone(), x.clone());
            up[i] += h;
            down[i] -= h;
            let g = (s.objective(&up) - s.objective(&down)) / (2.0 * h);
            assert!(g.abs() < 1e-9, "n = {n}, dy/dx{} = {g}", i + 1);
            // and every step away lowers the output, by at least s_min^2 h^2
            let smin = s.singular_values()[n - 1];
            assert!(s.objective(&up) < -0.99 * smin * smin * h * h, "n = {n}");
        }
        // a point away from it is lower; far enough, y(0) = -||b||^2
        let b2: f64 = s.target().iter().map(|v| v * v).sum();
        assert!(
            (s.objective(&vec![0.0; n]) + b2).abs() <= 1e-12 * b2,
            "n = {n}"
        );
        assert!(b2 > 0.0);
    }
}

#[test]
fn the_singular_values_are_log_spaced_from_one_to_one_over_the_condition() {
    for (n, condition) in [(2, 10.0), (32, 100.0), (100, 100.0), (128, 1e4)] {
        let s = Steering::new(n, 11, condition).unwrap();
        let stated = s.singular_values();
        assert_eq!(stated.len(), n);
        assert_eq!(stated[0], 1.0);
        assert!(
            (stated[n - 1] * condition - 1.0).abs() < 1e-12,
            "{}",
            stated[n - 1]
        );
        // evenly spaced in log: each ratio condition^(-1/(n-1))
        let ratio = condition.powf(-1.0 / (n - 1) as f64);
        for k in 1..n {
            assert!(
                (stated[k] / stated[k - 1] - ratio).abs() < 1e-12,
                "n = {n}, k = {k}"
            );
        }
        // and they are R's: an SVD of the matrix built gives them back
        let r = DMatrix::from_row_slice(n, n, s.response());
        let mut found: Vec<f64> = r.singular_values().iter().copied().collect();
        found.sort_by(|a, b| b.total_cmp(a));
        for k in 0..n {
            assert!(
                (found[k] - stated[k]).abs() < 1e-12 * n as f64,
                "n = {n}, s_{k}: {} against {}",
                found[k],
                stated[k]
            );
        }
        // x* = R^-1 b: the solve gives the stated optimum
        let b = nalgebra::DVector::from_column_slice(s.target());
        let x = r.lu().solve(&b).unwrap();
        for (i, v) in x.iter().enumerate() {
            assert!(
                (v - s.optimum()[i]).abs() < 1e-9 * condition,
                "n = {n}, x*_{i}"
            );
        }
    }
}

#[test]
fn a_seed_gives_the_same_problem_every_time() {
    let a = Steering::new(32, 7, 100.0).unwrap();
    let b = Steering::new(32, 7, 100.0).unwrap();
    assert_eq!(a.response(), b.response());
    assert_eq!(a.target(), b.target());
    assert_eq!(a.optimum(), b.optimum());
    let other = Steering::new(32, 8, 100.0).unwrap();
    assert_ne!(a.response(), other.response());
    // pinned: the ChaCha8 stream, the Box-Muller draws and nalgebra's QR
    let r = a.response();
    let pinned = [r[0], r[1], r[32 * 32 - 1], a.optimum()[0], a.optimum()[31]];
    let expected = [
        0.03902568015727596,
        0.051371877241723235,
        -0.059009643895825276,
        0.4202091179225087,
        -0.06292611370298407,
    ];
    for (got, want) in pinned.iter().zip(expected) {
        assert!((got - want).abs() < 1e-12, "{pinned:?}");
    }
}

#[test]
fn out_of_range_sizes_and_conditions_are_refused_naming_the_parameter() {
    let e = Steering::new(129, 1, 100.0).unwrap_err();
    assert!(
        matches!(
            e,
            PlantError::TooLarge {
                given: 129,
                cap: 128,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.parameter(), "inputs");
    // refused before anything is allocated: a size far above the cap answers at once
    let e = Steering::new(usize::MAX, 1, 100.0).unwrap_err();
    assert_eq!(e.parameter(), "inputs");
    let e = Steering::new(0, 1, 100.0).unwrap_err();
    assert_eq!(e.parameter(), "inputs");
    for c in [0.5, 0.0, -1.0, 2e6, f64::NAN, f64::INFINITY] {
        let e = Steering::new(4, 1, c).unwrap_err();
        assert_eq!(e.parameter(), "condition", "{c}");
        assert!(e.to_string().contains("1 to 1e6"), "{e}");
    }
    let e = Steering::new(1, 1, 10.0).unwrap_err();
    assert_eq!(e.parameter(), "condition");
}

#[test]
fn the_orbit_distance_is_the_root_of_the_output_gap() {
    let mut s = Steering::new(16, 2, 100.0).unwrap();
    s.distance = Distance::Orbit;
    let x = vec![0.3; 16];
    let mut p = vec![0.0; 16];
    s.position_into(&x, &mut p);
    let mut opt = vec![0.0; 16];
    assert_eq!(s.optimum_into(0.0, &mut opt), Some(0.0));
    assert_eq!(opt, s.target());
    let d2: f64 = p.iter().zip(&opt).map(|(a, b)| (a - b) * (a - b)).sum();
    let y = s.output(&x, 0.0);
    assert!((d2 + y).abs() < 1e-12 * d2, "{d2} against {y}");
    s.distance = Distance::Inputs;
    s.optimum_into(0.0, &mut opt);
    assert_eq!(opt, s.optimum());
}
