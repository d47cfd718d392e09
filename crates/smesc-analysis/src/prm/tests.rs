use super::sector::{check, Axis, SectorGrid};
use super::*;
use crate::fit::fit_power_law;

/// A log grid over `beta` in [0.1, 10] and `mu'` in [0.001, 1].
fn pairs() -> impl Iterator<Item = Prm> {
    let b = Axis::log(0.1, 10.0, 25);
    let m = Axis::log(0.001, 1.0, 25);
    (0..b.len())
        .flat_map(move |i| (0..m.len()).map(move |j| Prm::new(b.value(i), m.value(j)).unwrap()))
}

#[test]
fn fixed_point_to_machine_precision() {
    for prm in pairs() {
        let xs = prm.fixed_point();
        assert_eq!(xs, -prm.mu_prime() / (2.0 * prm.beta()));
        let c = prm.cycle(xs).unwrap();
        // The right turning point mirrors the left one, and the cycle closes.
        assert!(
            (c.x1_prime + xs).abs() <= 1e-12 * xs.abs().max(1e-3),
            "{prm:?} {c:?}"
        );
        assert!(
            (c.x2 - xs).abs() <= 1e-12 * xs.abs().max(1e-3),
            "{prm:?} {c:?}"
        );
        assert!((prm.shifted(0.0).unwrap()).abs() <= 1e-12 * xs.abs().max(1e-3));
        // Bisection on f(x) - x finds the same point.
        let found = prm.find_fixed_point(xs - 1.0, xs + 1.0).unwrap();
        assert!(
            (found - xs).abs() <= 1e-12 * xs.abs().max(1e-3),
            "{prm:?} {found}"
        );
    }
}

#[test]
fn roots_solve_the_quadratics_and_follow_the_motion() {
    let xs_grid = Axis::linear(-20.0, 20.0, 401);
    for prm in pairs() {
        let (b, mu) = (prm.beta(), prm.mu_prime());
        for x1 in xs_grid.values() {
            let Cycle { x1_prime, x2, .. } = prm.cycle(x1).unwrap();
            let scale = 1.0 + x1 * x1 + b * b;
            let r32 = x1_prime * x1_prime + b * x1_prime - (x1 * x1 + b * x1 + mu);
            let r33 = x2 * x2 - b * x2 - (x1_prime * x1_prime - b * x1_prime + mu);
            assert!(
                r32.abs() < 1e-13 * scale,
                "(2.32) residual {r32} at {prm:?} {x1}"
            );
            assert!(
                r33.abs() < 1e-13 * scale,
                "(2.33) residual {r33} at {prm:?} {x1}"
            );
            // U = +1 moves right, then U = -1 moves back left.
            assert!(
                x1_prime > x1 && x2 < x1_prime,
                "{prm:?} {x1} {x1_prime} {x2}"
            );
            // The root taken is the first one met: the other root lies behind the start.
            assert!(-b - x1_prime < x1, "{prm:?} {x1}");
            assert!(b - x2 > x1_prime, "{prm:?} {x1}");
        }
    }
}

#[test]
fn printed_reading_has_another_fixed_point() {
    // beta = 2, mu' = 0.1: eq. (2.34) gives -0.025, the printed (2.33) moves it to -0.0488.
    let corrected = Prm::new(2.0, 0.1).unwrap();
    let printed = corrected.with_reading(Reading::AsPrinted);
    let xs = corrected.fixed_point();
    assert_eq!(xs, -0.025);
    let fp = printed.find_fixed_point(-1.0, 0.0).unwrap();
    assert!(
        (fp - -0.048_806_143).abs() < 1e-8,
        "printed fixed point {fp}"
    );
    assert!((printed.map(fp).unwrap() - fp).abs() < 1e-14);
    assert!((printed.map(xs).unwrap() - xs).abs() > 0.02);
    // beta = 1 makes the printed x2 independent of x1' altogether.
    let p1 = Prm::new(1.0, 0.1).unwrap().with_reading(Reading::AsPrinted);
    let fp1 = p1.find_fixed_point(-1.0, 0.0).unwrap();
    assert!((fp1 - (1.0 - 1.4f64.sqrt()) / 2.0).abs() < 1e-14, "{fp1}");
    assert!((fp1 - -0.05).abs() > 0.04);
    // And x2 can be complex: beta = 2, x1' = 3 gives beta^2 + 4 K2 = 4 - 35.6 < 0.
    assert_eq!(printed.backward(3.0), None);
    assert!(corrected.backward(3.0).is_some());
}

/// The independent check's grid: 1.5 million points, largest ratio 0.99996.
#[test]
fn sector_condition_on_the_standard_grid() {
    let grid = SectorGrid::standard();
    assert_eq!(grid.points(), 1_500_000);
    let r = check(&grid).unwrap();
    assert!(r.holds);
    assert_eq!(r.checked, 1_500_000);
    assert_eq!(r.holding, 1_500_000);
    assert_eq!((r.failing, r.undefined, r.skipped_zero), (0, 0, 0));
    assert_eq!((r.pairs_holding, r.pairs), (10_000, 10_000));
    assert!(r.failures.is_empty() && r.first_undefined.is_none());
    let max = r.max_ratio.unwrap();
    // At the smallest m = mu'/beta^2 = 1e-5 (beta = 10, mu' = 0.001) and small chi, where the
    // ratio tends to f'(x*) = ((1 - m)/(1 + m))^2 = 0.99996000080.
    assert!(max.ratio < 1.0);
    assert!((max.ratio - 0.999_960_000_8).abs() < 1e-9, "{max:?}");
    assert_eq!((max.beta, max.mu_prime), (10.0, 0.001));
    assert!(max.chi.abs() < 1e-5);
}

#[test]
fn sector_ratio_approaches_one_as_m_goes_to_zero() {
    let mut last = 0.0;
    for &beta in &[0.5, 1.0, 3.0, 10.0, 30.0] {
        let grid = SectorGrid {
            beta: Axis::log(beta, beta, 1),
            mu_prime: Axis::log(0.001, 0.001, 1),
            chi: Axis::log(1e-6, 1.0, 200),
            both_signs: true,
            reading: Reading::Corrected,
            max_failures: 10,
        };
        let r = check(&grid).unwrap();
        assert!(r.holds);
        let max = r.max_ratio.unwrap().ratio;
        let prm = Prm::new(beta, 0.001).unwrap();
        assert!((max - prm.contraction()).abs() < 1e-6, "{beta}: {max}");
        assert!(max > last && max < 1.0);
        last = max;
    }
}

#[test]
fn sector_condition_fails_with_the_printed_reading() {
    let mut grid = SectorGrid::standard();
    grid.beta.n = 40;
    grid.mu_prime.n = 40;
    grid.reading = Reading::AsPrinted;
    grid.max_failures = 5;
    let r = check(&grid).unwrap();
    assert!(!r.holds);
    assert_eq!(r.failures.len(), 5);
    assert!(r.failing > 100_000, "{}", r.failing);
    let undefined = r.undefined as f64 / grid.points() as f64;
    assert!(undefined > 0.03 && undefined < 0.08, "{undefined}");
    assert_eq!(r.checked + r.undefined, grid.points());
    assert_eq!(r.checked, r.holding + r.failing);
    let u = r.first_undefined.unwrap();
    assert!(u.beta > 1.0, "{u:?}");
    assert!(r.max_ratio.unwrap().ratio > 1.0);
}

#[test]
fn sector_grid_validation() {
    let mut grid = SectorGrid::standard();
    grid.beta = Axis::linear(0.0, 1.0, 3);
    assert!(check(&grid).is_err());
    let mut grid = SectorGrid::standard();
    grid.chi = Axis::log(0.0, 1.0, 3);
    assert!(check(&grid).is_err());
    let mut grid = SectorGrid::standard();
    grid.mu_prime = Axis::linear(1.0, 0.5, 3);
    assert!(check(&grid).is_err());
    // chi = 0 is skipped, not a failure.
    let grid = SectorGrid {
        beta: Axis::linear(1.0, 1.0, 1),
        mu_prime: Axis::linear(0.1, 0.1, 1),
        chi: Axis::linear(0.0, 1.0, 11),
        both_signs: true,
        reading: Reading::Corrected,
        max_failures: 0,
    };
    let r = check(&grid).unwrap();
    assert!(r.holds);
    assert_eq!((r.checked, r.skipped_zero), (20, 2));
}

#[test]
fn axis_values() {
    let a = Axis::log(0.1, 10.0, 3);
    let v: Vec<f64> = a.values().collect();
    assert_eq!(v[0], 0.1);
    assert!((v[1] - 1.0).abs() < 1e-15);
    assert_eq!(v[2], 10.0);
    let l = Axis::linear(-1.0, 1.0, 5);
    assert_eq!(l.values().collect::<Vec<_>>(), [-1.0, -0.5, 0.0, 0.5, 1.0]);
}

/// `((1-m)/(1+m))^2` against the iterated map, on both sides of m = 1.
#[test]
fn contraction_prediction_matches_iteration() {
    for &(beta, mu) in &[
        (1.0, 0.1),
        (10.0, 0.001),
        (0.5, 0.1),
        (3.0, 0.2),
        (0.1, 0.05),
        (0.2, 1.0),
    ] {
        let prm = Prm::new(beta, mu).unwrap();
        let xs = prm.fixed_point();
        let predicted = prm.contraction();
        // Near the fixed point: the geometric mean over up to 20 cycles, stopping before the
        // deviation has shrunk by more than 1e3 (beyond that it drowns in rounding).
        let cycles = ((1e-3f64.ln() / predicted.ln()).floor() as usize).clamp(1, 20);
        let x0 = xs + 1e-5 * xs.abs();
        let measured = prm.measured_contraction(x0, 0, cycles).unwrap();
        assert!(
            (measured - predicted).abs() < 1e-4 * predicted,
            "beta {beta} mu' {mu}: measured {measured}, predicted {predicted}"
        );
        // Central difference of f at x*.
        let h = 1e-6 * xs.abs();
        let d = (prm.map(xs + h).unwrap() - prm.map(xs - h).unwrap()) / (2.0 * h);
        assert!(
            (d - predicted).abs() < 1e-6,
            "{beta} {mu}: {d} vs {predicted}"
        );
    }
}

#[test]
fn orbits_converge_from_far_away() {
    for prm in pairs().step_by(37) {
        let xs = prm.fixed_point();
        // Far out |chi| shrinks by about 2 beta per cycle; near x* by the factor f'(x*).
        let near = (30.0 / (1.0 - prm.contraction())) as usize;
        for &x0 in &[-50.0f64, -1.0, 0.0, 1.0, 50.0] {
            let far = (x0.abs() / prm.beta()) as usize;
            let last = prm.orbit(x0).nth(far + near).unwrap();
            assert!(
                (last - xs).abs() < 1e-9 * xs.abs().max(1.0),
                "{prm:?} {x0}: {last}"
            );
        }
    }
}

/// Thesis ch. 2.8 near the optimum: rho = 5, lambda = 1, mu = 0.1, |e| = 5, r_dot = 0, c = 1.
#[test]
fn thesis_example_in_simulation_units() {
    let u = SimUnits::thesis_ch2_8();
    assert_eq!(
        (u.c, u.rho, u.lambda, u.e_abs, u.r_dot, u.mu),
        (1.0, 5.0, 1.0, 5.0, 0.0, 0.1)
    );
    let p = u.predict().unwrap();
    assert_eq!(p.b, 5.0);
    assert!((p.beta - 1.0).abs() < 1e-15 && (p.mu_prime - 0.1).abs() < 1e-15);
    assert!((p.m - 0.1).abs() < 1e-15);
    assert!((p.fixed_point + 0.05).abs() < 1e-15);
    assert!((p.turning_points[0] + 0.05).abs() < 1e-15);
    assert!((p.turning_points[1] - 0.05).abs() < 1e-15);
    assert!((p.amplitude_y - 0.0025).abs() < 1e-15);
    assert!((p.half_cycle_gain - 0.9 / 1.1).abs() < 1e-15);
    assert!((p.contraction_per_cycle - 0.669_421_487_6).abs() < 1e-9);
    assert!((p.period_s - 0.04).abs() < 1e-15);
    // The independent simulation: turning points +-0.0508, contraction 0.68 per cycle.
    assert!((0.0508 - p.amplitude_x).abs() / 0.0508 < 0.02);
    assert!((0.68 - p.contraction_per_cycle).abs() < 0.015);
    // The map itself, from the directional optimum x~ = 0, contracts by 0.670 the first cycle.
    let prm = u.prm().unwrap();
    let first = prm.measured_contraction(0.0, 0, 1).unwrap();
    assert!((first - 0.669_77).abs() < 1e-5, "{first}");
    // Without rho (the thesis' beta = b / c^2) the turning points would be +-0.01.
    let no_rho = SimUnits { rho: 1.0, ..u }.predict().unwrap();
    assert!((no_rho.amplitude_x - 0.01).abs() < 1e-15);
}

/// Back from the measured limit cycle to (beta, mu'): the simulation's numbers give the
/// example's beta = 1 and mu' = 0.1 within a few percent.
#[test]
fn from_limit_cycle_inverts_the_prediction() {
    let p = SimUnits::thesis_ch2_8().predict().unwrap();
    let back = Prm::from_limit_cycle(p.amplitude_x, p.contraction_per_cycle).unwrap();
    assert!((back.beta() - 1.0).abs() < 1e-12 && (back.mu_prime() - 0.1).abs() < 1e-12);
    let measured = Prm::from_limit_cycle(0.0508, 0.68).unwrap();
    assert!((measured.beta() - 1.0).abs() < 0.06, "{measured:?}");
    assert!((measured.mu_prime() - 0.1).abs() < 0.008, "{measured:?}");
    assert!(Prm::from_limit_cycle(0.05, 1.0).is_err());
    assert!(Prm::from_limit_cycle(-0.05, 0.5).is_err());
}

/// The prediction's own scaling in mu at fixed b: x~ amplitude O(mu), y~ amplitude O(mu^2).
#[test]
fn predicted_residual_scaling() {
    let mus = [0.025, 0.05, 0.1, 0.2, 0.4];
    let (mut ax, mut ay) = (Vec::new(), Vec::new());
    for &mu in &mus {
        let p = SimUnits {
            mu,
            ..SimUnits::thesis_ch2_8()
        }
        .predict()
        .unwrap();
        ax.push(p.amplitude_x);
        ay.push(p.amplitude_y);
    }
    let fx = fit_power_law(&mus, &ax).unwrap();
    let fy = fit_power_law(&mus, &ay).unwrap();
    assert!((fx.k - 1.0).abs() < 1e-12 && (fx.c - 0.5).abs() < 1e-12);
    assert!((fy.k - 2.0).abs() < 1e-12 && (fy.c - 0.25).abs() < 1e-12);
}

#[test]
fn invalid_parameters() {
    assert!(Prm::new(0.0, 0.1).is_err());
    assert!(Prm::new(1.0, -0.1).is_err());
    assert!(Prm::new(f64::NAN, 0.1).is_err());
    let zero_b = SimUnits {
        e_abs: 0.0,
        ..SimUnits::thesis_ch2_8()
    };
    assert!(zero_b.predict().is_err());
    let bad_rho = SimUnits {
        rho: 0.0,
        ..SimUnits::thesis_ch2_8()
    };
    assert!(bad_rho.prm().is_err());
}

#[test]
fn reports_serialize_to_json() {
    let p = SimUnits::thesis_ch2_8().predict().unwrap();
    let v: serde_json::Value = serde_json::to_value(p).unwrap();
    assert_eq!(v["beta"], 1.0);
    assert_eq!(v["turning_points"].as_array().unwrap().len(), 2);
    let mut grid = SectorGrid::standard();
    grid.beta.n = 3;
    grid.mu_prime.n = 3;
    grid.chi.n = 4;
    let r = check(&grid).unwrap();
    let v = serde_json::to_value(&r).unwrap();
    assert_eq!(v["holds"], true);
    assert_eq!(v["grid"]["reading"], "corrected");
    assert_eq!(v["grid"]["chi"]["spacing"], "log");
    assert_eq!(v["checked"], 72);
    let c = Prm::new(1.0, 0.1).unwrap().cycle(0.0).unwrap();
    let v = serde_json::to_value(c).unwrap();
    assert!(v["x1_prime"].as_f64().unwrap() > 0.0);
}

#[test]
fn axis_specs() {
    use super::sector::Spacing;
    let a = Axis::parse_spec("0.1:10:100", Spacing::Log).unwrap();
    assert_eq!(a, Axis::log(0.1, 10.0, 100));
    // The suffix wins over the default; fields may carry spaces.
    assert_eq!(
        Axis::parse_spec(" -2 : 2 : 9 : lin ", Spacing::Log).unwrap(),
        Axis::linear(-2.0, 2.0, 9)
    );
    assert_eq!(
        Axis::parse_spec("1e-6:10:75:log", Spacing::Linear).unwrap(),
        Axis::log(1e-6, 10.0, 75)
    );
    assert_eq!(
        Axis::parse_spec("0:1:11:linear", Spacing::Log).unwrap(),
        Axis::linear(0.0, 1.0, 11)
    );
    assert_eq!(
        Axis::parse_spec("0:1:11", Spacing::Linear).unwrap().spacing,
        Spacing::Linear
    );
    // A single point may have MIN = MAX.
    assert_eq!(Axis::parse_spec("3:3:1", Spacing::Log).unwrap().n, 1);
}

#[test]
fn axis_spec_errors_say_what_is_wrong() {
    use super::sector::{Spacing, MAX_AXIS_POINTS};
    use crate::AxisSpecError as E;
    let err = |s: &str| Axis::parse_spec(s, Spacing::Log).unwrap_err();
    for (spec, want, text) in [
        ("1:2", E::Fields, "needs three or four fields"),
        ("1:2:3:log:5", E::Fields, "needs three or four fields"),
        ("", E::Fields, "needs three or four fields"),
        ("a:2:3", E::NotANumber("a".into()), "`a` is not a number"),
        ("1:b:3", E::NotANumber("b".into()), "`b` is not a number"),
        (
            "1:2:x",
            E::NotACount("x".into()),
            "`x` is not a point count",
        ),
        (
            "1:2:-3",
            E::NotACount("-3".into()),
            "`-3` is not a point count",
        ),
        (
            "1:2:3:foo",
            E::UnknownSpacing("foo".into()),
            "unknown spacing `foo`",
        ),
        ("1:2:0", E::NoPoints, "N must be at least 1"),
        (
            "2:1:3",
            E::BadRange,
            "MIN and MAX must be finite with MIN <= MAX",
        ),
        (
            "1:inf:3",
            E::BadRange,
            "MIN and MAX must be finite with MIN <= MAX",
        ),
        (
            "NaN:1:3",
            E::BadRange,
            "MIN and MAX must be finite with MIN <= MAX",
        ),
        ("0:1:5:log", E::LogNeedsPositive, "a log axis needs MIN > 0"),
        ("-1:1:5", E::LogNeedsPositive, "a log axis needs MIN > 0"),
    ] {
        let e = err(spec);
        assert_eq!(e, want, "{spec}");
        assert_eq!(e.to_string(), text, "{spec}");
    }
    // The per-axis cap, before anything is allocated; the cap itself is allowed.
    let at_cap = format!("1:2:{MAX_AXIS_POINTS}");
    assert_eq!(
        Axis::parse_spec(&at_cap, Spacing::Log).unwrap().n,
        MAX_AXIS_POINTS
    );
    let e = err("1e-6:10:1000000000000000");
    assert_eq!(
        e,
        E::TooManyPoints {
            points: 1_000_000_000_000_000,
            cap: MAX_AXIS_POINTS
        }
    );
    assert_eq!(
        e.to_string(),
        format!("N = 1000000000000000 is more than the cap of {MAX_AXIS_POINTS} points per axis")
    );
}

/// The caps on grid size, at and just past the limit.
#[test]
fn grid_size_caps() {
    use super::sector::{MAX_AXIS_POINTS, MAX_GRID_POINTS};
    let mut grid = SectorGrid::standard();
    // 1000 x 1000 x 50 x 2 = 10^8: exactly the cap.
    (grid.beta.n, grid.mu_prime.n, grid.chi.n) = (1000, 1000, 50);
    assert_eq!(grid.points(), 1000 * 1000 * 50 * 2);
    assert_eq!(grid.points(), MAX_GRID_POINTS);
    assert_eq!(grid.validate(), Ok(()));
    grid.chi.n = 51;
    let err = grid.validate().unwrap_err();
    assert_eq!(
        err,
        PrmError::GridTooLarge {
            beta: 1000,
            mu_prime: 1000,
            chi: 51,
            signs: 2,
            points: 1000 * 1000 * 51 * 2,
            cap: MAX_GRID_POINTS
        }
    );
    assert_eq!(
        err.to_string(),
        "the grid has 1000 x 1000 x 51 x 2 = 102000000 points (beta x mu' x chi x signs of chi), \
         more than the cap of 100000000"
    );
    // The same axes with one sign of chi fit.
    grid.both_signs = false;
    assert_eq!(grid.validate(), Ok(()));
    assert!(check(&SectorGrid {
        chi: Axis::log(1e-6, 10.0, 201),
        ..grid
    })
    .is_err());
    // An axis past its own cap, named.
    let mut grid = SectorGrid::standard();
    grid.mu_prime.n = MAX_AXIS_POINTS + 1;
    assert_eq!(
        check(&grid).unwrap_err(),
        PrmError::AxisTooLong {
            name: "mu_prime",
            points: MAX_AXIS_POINTS + 1,
            cap: MAX_AXIS_POINTS
        }
    );
    // points() saturates instead of overflowing on an unchecked grid.
    grid.beta.n = usize::MAX;
    grid.chi.n = usize::MAX;
    assert_eq!(grid.points(), usize::MAX);
}
