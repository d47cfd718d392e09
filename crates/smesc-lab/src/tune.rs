//! Gains from what is known before the first run: the input box, a bound on `|dh/dx_i|` (or a
//! probe of the map that estimates it), the measurement noise, the plant's settling time and the
//! sampling period. Each gain comes from one condition of the theory, and [`Tuning`] says which
//! (`docs/tuning.md`).
//!
//! The rule, with `tau = max(dt, T_settle)` the lag over which `y` may trail the input (one
//! sample for a static map, the settling time for a plant with dynamics):
//!
//! 1. band `b = max(resolution, 8 sigma)` (`epsilon` or `mu`): above the noise band, `+-4 sigma`,
//!    so a noise jump cannot cross a band or trigger a switching on its own; for the switching
//!    laws with a tolerance ([`Knowledge::tolerance`]) the resolution is first lowered to
//!    `tolerance L / (2 sqrt(n))` when that is smaller, the band at which the limit cycle in
//!    `n` inputs can fit the tolerance (4.);
//! 2. `rho = b / (1.25 L tau)`: the discretization condition `rho |dh/dx_i| dt < eps` (ch. 3.4)
//!    and its quasi-static counterpart for a plant that settles in `T_settle` (ch. 4), with 20 %
//!    margin: one sample (or one settling time) moves `y` by at most `0.8 b`;
//! 3. `p = rho L / 12`: the sliding condition `rho |dh/dx_i| > p + lambda` (eqs 2.15, 3.11)
//!    holds wherever `|dh/dx_i| > L / 12 + lambda / rho`, so `y` follows the ramp except near a
//!    directional extremum;
//! 4. `lambda = min(5, p)` (5 is the ch. 3.4 value): the integral term of eq. 3.2, no larger than
//!    `p`, so `lambda / rho <= L / 12` and the sliding condition still holds where
//!    `|dh/dx_i| > L / 6` when a long lag makes `rho` small. For the switching laws, whose limit cycle reaches `A = rho b / (p + lambda)` along each
//!    input and so up to `sqrt(n) A` from `x*` in `n` inputs, `rho` is then lowered (with `p`
//!    and `lambda` kept) until `sqrt(n) A` is the tolerance, but not below `2 (p + lambda) / L`,
//!    where the sliding condition would no longer hold over the steeper half of the slopes.
//!    With noise (`sigma > 0`), the switching laws' ramp is first slowed, if need be, until a
//!    band crossing spans `b / ((p + lambda) dt) >= (6 * 8 sigma / b)^2` samples
//!    ([`NOISE_AVERAGING`]): the noise band averaged over a crossing is at most `b / 6`, so
//!    the noise moves the switching instants little; `lambda` stays `min(5, p)`;
//! 5. `Ts = n max(D / (2 rho), 100 tau)`: in one sub-interval the input can cross half the box
//!    (`D` its widest side), and each sub-interval lasts at least a hundred lags;
//! 6. with `basin = W` (monitoring only, the successors' rule for local extrema, arXiv
//!    2405.15879 and `docs/methods.md`): the oscillation around a directional extremum,
//!    `mu rho / (2 lambda |e|)` with `|e|` growing like `p Ts / n` over a sub-interval, must stay
//!    wider than `W`: `p <= mu rho n / (4 lambda W Ts)` (a factor 2 of margin on that bound).
//!
//! 7. for the hybrid (`Method::Hybrid`) the search is coarse: `mu = max(L D / 72, 8 sigma)`,
//!    its cycle near an extremum `rho mu / p = 12 mu / L` a sixth of the box, then 2.-4. and 6.
//!    as for monitoring, with each sub-interval at least 25 lags; then bounded ES's
//!    `oscillation_size a = min(0.02 D, tol / (2 sqrt(ceil(n / 2))))`, its
//!    `gain = min(D / (L a^2), 1 / (8 sigma))`
//!    and the detector's `settle_range = 1.25 sqrt(n) rho mu / p` (`hybrid_choices`).
//!
//! The predicted reach time is the time the ramp needs to climb from `y(x0)` to the best `y`
//! known (the probe's, or the bound `L D_1 / 2` with `D_1` the sum of the box widths), plus
//! one period.
//!
//! Before the settings are given out, [`self_check`] tests them against every condition above
//! (the noise band, the discretization band, the sliding condition against the bound `L`, the
//! switching interval and the sub-interval against the lag, and with noise the switching
//! laws' averaging of it); a tuning that fails one is refused
//! with the condition and its numbers.

use std::fmt;
use std::path::PathBuf;

use serde::Serialize;
use smesc_sim::{MapSpec, Method, Scenario};

use crate::numfmt::{fmt_num, fmt_vec};
use crate::sweep::Bounds;
use crate::{Field, LabError, Message};

/// The margin of the discretization condition: one lag moves `y` by at most `b / 1.25`.
pub const DISCRETIZATION_MARGIN: f64 = 1.25;
/// The band spans this many noise standard deviations (`+-4 sigma`).
pub const NOISE_SPAN: f64 = 8.0;
/// `p = rho L / RAMP_FRACTION`.
pub const RAMP_FRACTION: f64 = 12.0;
/// The integral gain of the periodic switching law (ch. 3.4) and of the rule's monitoring.
pub const LAMBDA: f64 = 5.0;
/// Each search sub-interval lasts at least this many lags.
pub const MIN_LAGS_PER_DIRECTION: f64 = 100.0;
/// Default band (`epsilon` or `mu`) without noise: the thesis' `mu` of ch. 2.8.
pub const DEFAULT_RESOLUTION: f64 = 0.1;
/// Default sampling period when it is free: the thesis' `dt`.
pub const DEFAULT_DT: f64 = 1e-4;
/// Default probe grid (points per input) when no bound on `|dh/dx_i|` is given.
pub const DEFAULT_PROBE_POINTS: usize = 5;
/// The most points a probe grid may have.
pub const MAX_PROBE_POINTS: usize = 100_000;
/// Without a probe size ([`Request::probe`]), a map whose default grid would exceed this many
/// points is probed at this many points of a Latin hypercube instead (one point in each of as
/// many slices of every input's range), so the probe grows with `n` only through its central
/// differences.
pub const LATIN_HYPERCUBE_POINTS: usize = 3125;
/// The most measurements a probe may take (`1 + points (1 + 2 n)`): above every grid of
/// [`MAX_PROBE_POINTS`] points (at most 2,162,689, two points per input over 16 inputs), and
/// the whole Latin hypercube up to 399 inputs (803,126 measurements at 128); beyond, the
/// hypercube has as many points as fit.
pub const MAX_PROBE_MEASUREMENTS: usize = 2_500_000;
/// With noise, a band crossing of the switching laws spans at least `K = (NOISE_AVERAGING 8
/// sigma / eps)^2` samples: the noise band averaged over the crossing, `8 sigma / sqrt(K)`, is
/// at most `eps / NOISE_AVERAGING`.
pub const NOISE_AVERAGING: f64 = 6.0;
/// Samples a switching law's band crossing spans: the band `band` crossed at the rate
/// `drive = p + lambda`, sampled every `dt`.
fn crossing_samples(band: f64, drive: f64, dt: f64) -> f64 {
    band / (drive * dt)
}

/// Samples a band crossing must span so that the noise band `noise_band = 8 sigma`, averaged
/// over it, is at most `band / NOISE_AVERAGING`: `(NOISE_AVERAGING noise_band / band)^2`.
fn crossing_samples_needed(noise_band: f64, band: f64) -> f64 {
    (NOISE_AVERAGING * noise_band / band).powi(2)
}

/// The fewest points a Latin hypercube probe may have: a map with so many inputs that fewer
/// would fit [`MAX_PROBE_MEASUREMENTS`] must be given its bound.
pub const MIN_LATIN_HYPERCUBE_POINTS: usize = 100;
/// The sliding condition must hold wherever `|dh/dx_i|` exceeds this fraction of `L` at most.
pub const SLIDING_FRACTION: f64 = 0.5;
/// The hybrid's search is coarse: its cycle along each input, `rho mu / p = RAMP_FRACTION mu /
/// L`, is this fraction of the box's widest side `D`, so `mu = L D / (RAMP_FRACTION
/// HYBRID_CYCLE_SLICES)`.
pub const HYBRID_CYCLE_SLICES: f64 = 6.0;
/// Each of the hybrid's search sub-intervals lasts at least this many lags, a quarter of
/// [`MIN_LAGS_PER_DIRECTION`]: the coarse search does not average its residual over a
/// sub-interval (the local law removes it), and half the box at `rho` is then the period.
pub const HYBRID_MIN_LAGS_PER_DIRECTION: f64 = 25.0;
/// The hybrid's dither amplitude is at most this fraction of the box's widest side.
pub const HYBRID_DITHER_FRACTION: f64 = 0.02;
/// The hybrid's detector: `settle_range` is the search's predicted cycle reach in `n` inputs
/// times this margin.
pub const HYBRID_SETTLE_MARGIN: f64 = 1.25;

/// What is known before the first run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Knowledge {
    /// Lower corner of the input box.
    pub lower: Vec<f64>,
    /// Upper corner of the input box.
    pub upper: Vec<f64>,
    /// A bound `L` on `|dh/dx_i|` over the box.
    pub grad_bound: f64,
    /// Standard deviation of the measurement noise (0 without noise).
    pub noise_std: f64,
    /// Settling time of the plant (s); 0 for a static map.
    pub settling_time: f64,
    /// The sampling period (s), `None` when it is free.
    pub dt: Option<f64>,
    /// The band wanted without noise (`epsilon` or `mu`), default [`DEFAULT_RESOLUTION`].
    pub resolution: f64,
    /// Width of a local basin the search must pass (monitoring only).
    pub basin: Option<f64>,
    /// `y` at the initial input, if known.
    pub y0: Option<f64>,
    /// The best `y` known (the probe's), if any.
    pub y_best: Option<f64>,
    /// The distance from `x*` the switching laws' limit cycle should stay within (the
    /// scenario's `[metrics] tolerance`); `None`: the cycle is not sized.
    pub tolerance: Option<f64>,
}

/// One chosen value and the condition it comes from.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Choice {
    /// The scenario key under `[controller.<method>]`, or `dt`.
    pub key: &'static str,
    /// The value.
    pub value: f64,
    /// The condition, with the numbers.
    pub condition: String,
}

/// One condition of the rule, tested on the settings given out.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Check {
    /// The condition's name.
    pub condition: &'static str,
    /// Whether the settings meet it.
    pub holds: bool,
    /// The condition with the settings' numbers.
    pub detail: String,
}

/// A key of the scenario's controller table the rule does not set, as the written scenario has
/// it: kept from the file, or removed because the probe or the tuned gains contradict it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Kept {
    /// The key, as `[controller]` or `[controller.<method>]` names it.
    pub key: String,
    /// Its value in the file.
    pub value: String,
    /// `true` when it is left out of the written scenario.
    pub removed: bool,
    /// Why it was kept or removed, with the numbers.
    pub reason: String,
}

/// The tuned gains of one method.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Tuning {
    /// The method tuned.
    pub method: Method,
    /// What the rule was given.
    pub knowledge: Knowledge,
    /// The chosen values, in the rule's order.
    pub choices: Vec<Choice>,
    /// The rule's conditions tested on the chosen values ([`self_check`]): all hold.
    pub checks: Vec<Check>,
    /// The scenario's other controller keys for this method, kept or removed
    /// ([`tune_scenario`]; empty from [`tune`] alone).
    pub kept: Vec<Kept>,
    /// The predicted reach time (s).
    pub predicted_reach_s: f64,
    /// The switching laws' bound on the final distance from `x*`: their limit cycle reaches
    /// `A = rho b / (p + lambda)` along each input, so at most `sqrt(n) A` in all; `None` for
    /// the monitoring function and the hybrid (whose final error is its dither's).
    pub predicted_final_error: Option<f64>,
    /// What to change when that bound exceeds the scenario's tolerance (the band it allows, and
    /// the noise level under which that band is above the noise band); `None` when it does not.
    /// It names the request's fields `noise` and `resolution`, which a caller spells its own
    /// way ([`Report::text`]); serialized with their keys.
    pub advice: Option<Message>,
    /// How the prediction was made.
    pub prediction: String,
}

impl Tuning {
    /// The value chosen for `key`.
    #[must_use]
    pub fn value(&self, key: &str) -> Option<f64> {
        self.choices.iter().find(|c| c.key == key).map(|c| c.value)
    }
}

/// What a probe of the map found.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Probe {
    /// How the points were placed: `grid` (every combination of `per_axis` values) or
    /// `latin-hypercube` ([`LATIN_HYPERCUBE_POINTS`] points, each input's range cut in as many
    /// slices with one point in each).
    pub design: &'static str,
    /// Points measured (each partial derivative costs two more).
    pub points: usize,
    /// Measurements taken in all.
    pub measurements: usize,
    /// The largest `|dh/dx_i|` found (central differences).
    pub grad_max: f64,
    /// Where it was found.
    pub grad_max_at: Vec<f64>,
    /// The best `y` found (largest when maximizing, smallest when minimizing).
    pub y_best: f64,
    /// Where.
    pub y_best_at: Vec<f64>,
    /// `y` at the initial input.
    pub y0: f64,
}

/// Measures the scenario's static map on a grid of `per_axis` points per input over the box
/// (corners included), with a central difference along every input at each: an estimate of
/// the bound `L` from below (the grid may miss the steepest point), and the best `y` seen.
///
/// # Errors
/// [`LabError::Option`] when the plant is not a static map (a plant with dynamics must be
/// given its bound), the box does not fit the inputs, or the grid would exceed 100,000 points.
pub fn probe(
    scenario: &Scenario,
    lower: &[f64],
    upper: &[f64],
    per_axis: usize,
    maximize: bool,
) -> Result<Probe, LabError> {
    if scenario.plant.model.is_some() || matches!(scenario.plant.map, MapSpec::PlantOutput(_)) {
        return probe_points(scenario, lower, upper, Design::Grid(2), maximize);
    }
    let n = scenario.inputs();
    check_box(lower, upper, n)?;
    if per_axis < 2 {
        return Err(LabError::option(
            Field::Probe,
            format!("needs at least 2 points per input, got {per_axis}"),
        ));
    }
    let points = (per_axis as f64).powi(n as i32);
    if points > MAX_PROBE_POINTS as f64 {
        let most = (MAX_PROBE_POINTS as f64).powf(1.0 / n as f64).floor() as usize;
        let mut message = Message::from(format!(
            "{per_axis} points per input over {n} inputs is {points:.0} points, above the cap of {MAX_PROBE_POINTS}: give "
        ));
        if most >= 2 {
            message = message.field(Field::Probe).text(format!(
                " {most} (at most {most} points per input over {n} inputs), "
            ));
        }
        return Err(LabError::option(
            Field::Probe,
            message
                .text("a bound on |dh/dx_i| over the box with ")
                .field(Field::GradBound)
                .text(" L (then no probe runs), or leave ")
                .field(Field::Probe)
                .text(format!(
                    " out for the Latin-hypercube probe of {LATIN_HYPERCUBE_POINTS} points"
                )),
        ));
    }
    probe_points(scenario, lower, upper, Design::Grid(per_axis), maximize)
}

/// How [`probe_points`] places its points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Design {
    /// Every combination of this many values per input, corners included.
    Grid(usize),
    /// A Latin hypercube of this many points, seeded: each input's range is cut in as many
    /// slices, and every slice holds one point at its centre.
    LatinHypercube(usize),
}

/// The default probe of a map with `n` inputs: the [`DEFAULT_PROBE_POINTS`] grid while it
/// has at most [`LATIN_HYPERCUBE_POINTS`] points, a Latin hypercube of that many beyond, of
/// fewer when that many would take more than [`MAX_PROBE_MEASUREMENTS`] (above 399 inputs).
#[must_use]
pub fn default_design(n: usize) -> Design {
    if (DEFAULT_PROBE_POINTS as f64).powi(n as i32) <= LATIN_HYPERCUBE_POINTS as f64 {
        Design::Grid(DEFAULT_PROBE_POINTS)
    } else {
        let fit = (MAX_PROBE_MEASUREMENTS - 1) / (1 + 2 * n.max(1));
        Design::LatinHypercube(LATIN_HYPERCUBE_POINTS.min(fit))
    }
}

/// The measurements `design` takes on `n` inputs, `1 + points (1 + 2 n)`, known before any
/// is taken; `None` when the count overflows.
#[must_use]
pub fn planned_measurements(design: Design, n: usize) -> Option<usize> {
    let points = match design {
        Design::Grid(per_axis) => per_axis.checked_pow(u32::try_from(n).ok()?)?,
        Design::LatinHypercube(m) => m,
    };
    points
        .checked_mul(n.checked_mul(2)?.checked_add(1)?)?
        .checked_add(1)
}

/// [`probe`] on the points of `design`.
///
/// # Errors
/// As [`probe`]: a plant that is not a static map, a box that does not fit.
pub fn probe_points(
    scenario: &Scenario,
    lower: &[f64],
    upper: &[f64],
    design: Design,
    maximize: bool,
) -> Result<Probe, LabError> {
    let map = &scenario.plant.map;
    if scenario.plant.model.is_some() || matches!(map, MapSpec::PlantOutput(_)) {
        return Err(LabError::option(
            Field::Probe,
            Message::from(format!(
                "the plant is of kind \"{}\", not a static map: give its gradient bound with ",
                scenario.plant.kind_name()
            ))
            .field(Field::GradBound),
        ));
    }
    let n = scenario.inputs();
    check_box(lower, upper, n)?;
    // The work is bounded before anything is allocated.
    let too_few = matches!(design, Design::LatinHypercube(m) if m < MIN_LATIN_HYPERCUBE_POINTS);
    let planned = planned_measurements(
        if too_few {
            Design::LatinHypercube(MIN_LATIN_HYPERCUBE_POINTS)
        } else {
            design
        },
        n,
    );
    if too_few || planned.map_or(true, |m| m > MAX_PROBE_MEASUREMENTS) {
        return Err(LabError::option(
            Field::Probe,
            Message::from(format!(
                "a probe of {n} inputs would take {} measurements{}, above the cap of {MAX_PROBE_MEASUREMENTS}: give a bound on |dh/dx_i| over the box with ",
                planned.map_or_else(|| "too many".to_string(), |m| m.to_string()),
                if too_few {
                    format!(" for the fewest points of a Latin hypercube ({MIN_LATIN_HYPERCUBE_POINTS})")
                } else {
                    String::new()
                }
            ))
            .field(Field::GradBound)
            .text(" L (then no probe runs)"),
        ));
    }
    let (points, name) = match design {
        Design::Grid(per_axis) => (per_axis.pow(n as u32), "grid"),
        Design::LatinHypercube(m) => (m, "latin-hypercube"),
    };
    // The hypercube's slices: for each input, a seeded permutation of 0..m.
    let slices: Vec<Vec<usize>> = match design {
        Design::Grid(_) => Vec::new(),
        Design::LatinHypercube(m) => {
            use rand::seq::SliceRandom;
            use rand::SeedableRng;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
            (0..n)
                .map(|_| {
                    let mut v: Vec<usize> = (0..m).collect();
                    v.shuffle(&mut rng);
                    v
                })
                .collect()
        }
    };
    let sense = if maximize { 1.0 } else { -1.0 };
    let y0 = map.eval(&scenario.plant.x0);
    let mut out = Probe {
        design: name,
        points,
        measurements: 1,
        grad_max: 0.0,
        grad_max_at: scenario.plant.x0.clone(),
        y_best: y0,
        y_best_at: scenario.plant.x0.clone(),
        y0,
    };
    let mut x = vec![0.0; n];
    for k in 0..points {
        match design {
            Design::Grid(per_axis) => {
                let mut rest = k;
                for i in 0..n {
                    let j = rest % per_axis;
                    rest /= per_axis;
                    x[i] = lower[i] + (upper[i] - lower[i]) * j as f64 / (per_axis - 1) as f64;
                }
            }
            Design::LatinHypercube(m) => {
                for i in 0..n {
                    let u = (slices[i][k] as f64 + 0.5) / m as f64;
                    x[i] = lower[i] + (upper[i] - lower[i]) * u;
                }
            }
        }
        let y = map.eval(&x);
        out.measurements += 1 + 2 * n;
        if y.is_finite() && sense * (y - out.y_best) > 0.0 {
            out.y_best = y;
            out.y_best_at.clone_from(&x);
        }
        for i in 0..n {
            let g = map.partial_estimate(&x, i).abs();
            if g.is_finite() && g > out.grad_max {
                out.grad_max = g;
                out.grad_max_at.clone_from(&x);
            }
        }
    }
    Ok(out)
}

fn check_box(lower: &[f64], upper: &[f64], n: usize) -> Result<(), LabError> {
    if lower.len() != n || upper.len() != n {
        return Err(LabError::option(
            Field::Bounds,
            format!(
                "gives {} lower and {} upper bounds; the scenario has {n} inputs",
                lower.len(),
                upper.len()
            ),
        ));
    }
    for i in 0..n {
        if !(lower[i].is_finite() && upper[i].is_finite() && lower[i] < upper[i]) {
            return Err(LabError::option(
                Field::Bounds,
                format!(
                    "input {} needs finite bounds with lower < upper, got {}:{}",
                    i + 1,
                    lower[i],
                    upper[i]
                ),
            ));
        }
    }
    Ok(())
}

fn positive(field: Field, v: f64) -> Result<f64, LabError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(LabError::option(
            field,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

/// The gains of `method` (`periodic-switching`, `salamah-ozguner`, `monitoring`,
/// `monitoring-observer` or `hybrid`) by the rule of this module (for `hybrid`, its item 7).
///
/// # Errors
/// [`LabError::Option`] naming the input out of range, or a method the rule does not cover.
pub fn tune(method: Method, k: &Knowledge) -> Result<Tuning, LabError> {
    let band_key = match method {
        Method::PeriodicSwitching | Method::SalamahOzguner => "epsilon",
        Method::Monitoring | Method::MonitoringObserver | Method::Hybrid => "mu",
        other => {
            return Err(LabError::option(
                Field::Method,
                format!("the rule tunes the sliding-mode methods (periodic-switching, salamah-ozguner, monitoring, monitoring-observer) and the hybrid, not {other}"),
            ))
        }
    };
    let n = k.lower.len();
    check_box(&k.lower, &k.upper, n)?;
    let l = positive(Field::GradBound, k.grad_bound)?;
    if !(k.noise_std.is_finite() && k.noise_std >= 0.0) {
        return Err(LabError::option(
            Field::Noise,
            format!("must be a finite number >= 0, got {}", k.noise_std),
        ));
    }
    if !(k.settling_time.is_finite() && k.settling_time >= 0.0) {
        return Err(LabError::option(
            Field::SettlingTime,
            format!("must be a finite time >= 0 s, got {}", k.settling_time),
        ));
    }
    let resolution = positive(Field::Resolution, k.resolution)?;
    // The switching laws' limit cycle is sized to the tolerance in n dimensions.
    let tolerance = match (k.tolerance, band_key) {
        (Some(tol), "epsilon") if tol.is_finite() && tol > 0.0 => Some(tol),
        (Some(tol), "epsilon") => {
            return Err(LabError::option(
                Field::Tuning,
                format!("the tolerance must be a finite distance > 0, got {tol}"),
            ))
        }
        _ => None,
    };
    let root = (n as f64).sqrt();
    if let Some(w) = k.basin {
        positive(Field::Basin, w)?;
        if band_key != "mu" {
            return Err(LabError::option(
                Field::Basin,
                "the rule for local extrema is the monitoring function's (methods monitoring, monitoring-observer, hybrid)",
            ));
        }
    }
    let mut choices = Vec::new();
    let dt = match k.dt {
        Some(dt) => positive(Field::Dt, dt)?,
        None => {
            let dt = if k.settling_time > 0.0 {
                (k.settling_time / 100.0).min(DEFAULT_DT * 1e3)
            } else {
                DEFAULT_DT
            };
            choices.push(Choice {
                key: "dt",
                value: dt,
                condition: if k.settling_time > 0.0 {
                    format!(
                        "free: a hundredth of the settling time {} s",
                        k.settling_time
                    )
                } else {
                    "free: the thesis' sampling period".to_string()
                },
            });
            dt
        }
    };
    let (tau, lag) = if k.settling_time > dt {
        (
            k.settling_time,
            format!(
                "the settling time {} s (quasi-static, ch. 4)",
                k.settling_time
            ),
        )
    } else {
        (
            dt,
            format!("one sample, dt = {dt} s (discretization, ch. 3.4)"),
        )
    };
    let noise_band = NOISE_SPAN * k.noise_std;
    // At the sliding condition's floor rho = (p + lambda) / (L / 2) the cycle reaches
    // sqrt(n) 2 b / L: the band that keeps it within the tolerance.
    let cycle_band = tolerance.map(|tol| tol * SLIDING_FRACTION * l / root);
    let wanted = cycle_band.map_or(resolution, |c| c.min(resolution));
    let hybrid = method == Method::Hybrid;
    let d_max = k
        .lower
        .iter()
        .zip(&k.upper)
        .map(|(a, b)| b - a)
        .fold(0.0, f64::max);
    // The hybrid's search is coarse: its band is sized to the box and the slope, its cycle a
    // fraction of the box, not to the resolution.
    let coarse = l * d_max / (RAMP_FRACTION * HYBRID_CYCLE_SLICES);
    let wanted = if hybrid { coarse } else { wanted };
    let band = wanted.max(noise_band);
    choices.push(Choice {
        key: band_key,
        value: band,
        condition: if hybrid {
            format!(
                "the coarse search (its residual is the local law's to remove): its cycle along an input, rho mu / p = {RAMP_FRACTION} mu / L, is 1/{HYBRID_CYCLE_SLICES} of the box's widest side D, mu = L D / ({RAMP_FRACTION} * {HYBRID_CYCLE_SLICES}) = {l:.4} * {d_max} / {} = {coarse:.4}; {}",
                RAMP_FRACTION * HYBRID_CYCLE_SLICES,
                if noise_band > coarse {
                    format!("raised to the noise band {NOISE_SPAN} sigma = {NOISE_SPAN} * {} = {band:.4}", k.noise_std)
                } else {
                    format!("the noise band {NOISE_SPAN} sigma = {noise_band:.4} is below it")
                }
            )
        } else if noise_band > wanted {
            format!(
                "above the noise band: {NOISE_SPAN} sigma = {NOISE_SPAN} * {} = {band:.4} > {}",
                k.noise_std,
                if wanted < resolution {
                    format!("the limit cycle's band in {n} inputs, tolerance L / (2 sqrt(n)) = {wanted:.4}")
                } else {
                    format!("resolution {resolution}")
                }
            )
        } else if wanted < resolution {
            format!(
                "the limit cycle in {n} inputs: tolerance L / (2 sqrt(n)) = {} * {l:.4} / (2 sqrt({n})) = {band:.4}, below the resolution asked for ({resolution}), so that sqrt(n) rho {band_key} / (p + lambda) can stay within the tolerance; the noise band {NOISE_SPAN} sigma = {noise_band:.4} is below it",
                tolerance.unwrap_or(f64::NAN)
            )
        } else {
            format!(
                "the resolution asked for ({resolution}); the noise band {NOISE_SPAN} sigma = {noise_band:.4} is below it"
            )
        },
    });
    let rho = band / (DISCRETIZATION_MARGIN * l * tau);
    let rho_at = choices.len();
    choices.push(Choice {
        key: "rho",
        value: rho,
        condition: format!(
            "rho L tau = {band_key} / {DISCRETIZATION_MARGIN} with L = {l:.4}, tau = {lag}: rho |dh/dx_i| tau <= {:.4} < {band_key} = {band}",
            rho * l * tau
        ),
    });
    let mut p = rho * l / RAMP_FRACTION;
    // With a long lag rho is small, and the ch. 3.4 lambda would dominate the sliding
    // condition (lambda / rho > L): lambda is capped at p.
    let mut lambda = LAMBDA.min(p);
    // With noise, the switching laws' switching instants are decided on noisy samples: a band
    // crossing, eps / ((p + lambda) dt) samples, must span enough of them that the noise band
    // averaged over it is at most eps / NOISE_AVERAGING. The ramp is slowed to that (lambda
    // kept at min(5, p)); without noise nothing changes.
    let mut noise_ramp = None;
    if band_key == "epsilon" && noise_band > 0.0 {
        let needed = crossing_samples_needed(noise_band, band);
        let spans = crossing_samples(band, p + lambda, dt);
        if spans < needed {
            let speed = band / (needed * dt);
            (p, lambda) = if speed >= 2.0 * LAMBDA {
                (speed - LAMBDA, LAMBDA)
            } else {
                (speed / 2.0, speed / 2.0)
            };
            noise_ramp = Some((needed, spans, rho * l / RAMP_FRACTION));
        }
    }
    // The switching laws' cycle in n dimensions: sqrt(n) rho b / (p + lambda) within the
    // tolerance, with rho no lower than the sliding condition allows.
    let rho_disc = rho;
    let mut rho = rho;
    if let Some(tol) = tolerance {
        let reach = root * rho * band / (p + lambda);
        if reach > tol {
            let sized = tol * (p + lambda) / (root * band);
            let floor = (p + lambda) / (SLIDING_FRACTION * l);
            let lowered = sized.max(floor);
            choices[rho_at].value = lowered;
            choices[rho_at].condition = if sized >= floor {
                format!(
                    "the limit cycle in {n} inputs: sqrt(n) rho {band_key} / (p + lambda) = {tol} (the tolerance), lowered from {rho:.4} (at which it would reach {reach:.4}); rho |dh/dx_i| tau <= {:.4} < {band_key} = {band}",
                    lowered * l * tau
                )
            } else {
                format!(
                    "the limit cycle in {n} inputs: lowered from {rho:.4} (a reach of {reach:.4}) to the sliding condition's floor (p + lambda) / ({SLIDING_FRACTION} L) = {floor:.4}, where sqrt(n) rho {band_key} / (p + lambda) = {:.4} stays above the tolerance {tol}",
                    root * floor * band / (p + lambda)
                )
            };
            rho = lowered;
        }
    }
    let min_lags = if hybrid {
        HYBRID_MIN_LAGS_PER_DIRECTION
    } else {
        MIN_LAGS_PER_DIRECTION
    };
    let sub = (d_max / (2.0 * rho)).max(min_lags * tau);
    let period = n as f64 * sub;
    let mut ramp_condition = if let Some((needed, spans, sliding)) = noise_ramp {
        format!(
            "the noise: a band crossing spans {band_key} / ((p + lambda) dt) = {needed:.4} samples, (c {NOISE_SPAN} sigma / {band_key})^2 with c = {NOISE_AVERAGING}, so the noise band averaged over it, {NOISE_SPAN} sigma / sqrt({needed:.4}) = {:.4}, is at most {band_key} / {NOISE_AVERAGING} (at the sliding condition's rho_d L / {RAMP_FRACTION} = {sliding:.4} it would span {spans:.4}); sliding condition rho |dh/dx_i| > p + lambda wherever |dh/dx_i| > (p + lambda) / rho = {:.4}",
            noise_band / needed.sqrt(),
            (p + lambda) / rho
        )
    } else if rho < rho_disc {
        format!(
            "rho_d L / {RAMP_FRACTION} with the discretization's rho_d = {rho_disc:.4}, kept when rho is lowered for the cycle: sliding condition rho |dh/dx_i| > p + lambda wherever |dh/dx_i| > (p + lambda) / rho = {:.4}",
            (p + lambda) / rho
        )
    } else {
        format!(
            "sliding condition rho |dh/dx_i| > p + lambda wherever |dh/dx_i| > L / {RAMP_FRACTION} + lambda / rho = {:.4}",
            l / RAMP_FRACTION + lambda / rho
        )
    };
    if let Some(w) = k.basin {
        let cap = band * rho * n as f64 / (4.0 * lambda * w * period);
        if cap < p {
            ramp_condition = format!(
                "local basins of width {w}: the oscillation mu rho / (2 lambda p Ts / n) must stay wider than the basin, p <= mu rho n / (4 lambda W Ts) = {cap:.4} (below the sliding condition's {p:.4})"
            );
            p = cap;
        }
    }
    choices.push(Choice {
        key: "ramp",
        value: p,
        condition: ramp_condition,
    });
    choices.push(Choice {
        key: "lambda",
        value: lambda,
        condition: if noise_ramp.is_some() {
            format!(
                "min({LAMBDA}, p) with the noise's ramp p = {p:.4}: lambda / rho = {:.4}",
                lambda / rho
            )
        } else if lambda < LAMBDA {
            format!(
                "p = rho L / {RAMP_FRACTION}, below the ch. 3.4 value {LAMBDA}: lambda / rho = {:.4} <= L / {RAMP_FRACTION} keeps the sliding condition",
                lambda / rho_disc
            )
        } else {
            format!(
                "the ch. 3.4 value; lambda / rho = {:.4} adds little to the sliding condition",
                lambda / rho_disc
            )
        },
    });
    choices.push(Choice {
        key: "period",
        value: period,
        condition: if sub > min_lags * tau {
            format!("n D / (2 rho) = {n} * {d_max} / (2 * {rho:.4}): half the box per sub-interval, at least {min_lags} lags")
        } else {
            format!(
                "n * {min_lags} tau: each sub-interval lasts {min_lags} lags (half the box, D / (2 rho) = {:.4} s, is shorter)",
                d_max / (2.0 * rho)
            )
        },
    });
    let local = hybrid.then(|| hybrid_choices(k, dt, band, rho, p, d_max));
    let mut local_time = 0.0;
    if let Some((more, t)) = local {
        choices.extend(more);
        local_time = t;
    }
    let (climb, mut prediction) = match (k.y0, k.y_best) {
        (Some(y0), Some(yb)) => (
            (yb - y0).abs(),
            format!("|y_best - y(x0)| / p + Ts = |{yb:.4} - {y0:.4}| / {p:.4} + {period:.4}"),
        ),
        _ => {
            let d1: f64 = k.lower.iter().zip(&k.upper).map(|(a, b)| b - a).sum();
            (
                l * d1 / 2.0,
                format!(
                    "the bound L D_1 / 2 = {:.4} on the climb, / p + Ts",
                    l * d1 / 2.0
                ),
            )
        }
    };
    if hybrid {
        prediction.push_str(&format!(
            ", + the local law's settle_range / (a w_low) = {local_time:.4} s (bounded ES at its full speed a w_low over the hand-over's distance)"
        ));
    }
    let mut tuning = Tuning {
        method,
        knowledge: k.clone(),
        choices,
        checks: Vec::new(),
        kept: Vec::new(),
        predicted_final_error: (band_key == "epsilon").then(|| root * rho * band / (p + lambda)),
        advice: None,
        predicted_reach_s: climb / p + period + local_time,
        prediction,
    };
    tuning.checks = self_check(&tuning, tau);
    if let Some(c) = tuning.checks.iter().find(|c| !c.holds) {
        return Err(LabError::option(
            Field::Tuning,
            Message::from(format!(
                "the tuned settings fail the {}: {}; give a tighter ",
                c.condition, c.detail
            ))
            .field(Field::GradBound)
            .text(", a shorter ")
            .field(Field::SettlingTime)
            .text(" or a wider ")
            .field(Field::Resolution),
        ));
    }
    Ok(tuning)
}

/// The hybrid's local law and detector, after its search (`mu` = `band`, `rho`, `p`) is tuned,
/// with `D` the box's widest side and `tol` the tolerance (0.1 without one):
///
/// 1. `oscillation_size a = min(0.02 D, tol / (2 sqrt(ceil(n / 2))))`: a few % of the box,
///    and the dither's circle (bounded ES dithers the inputs in pairs, cosine and sine at one
///    frequency, so each pair circles at radius `a`) within half the tolerance in `n` inputs;
/// 2. `gain k = min(D / (L a^2), 1 / (8 sigma))`: bounded ES's averaged law moves the input at
///    `k a^2 w / 2 |grad|`, and never faster than the dither's own speed `a w`; with the slope
///    taken to grow linearly from 0 at `x*` to `L` at half the box, `|grad| = 2 L r / D` at a
///    distance `r`, `k` makes the averaged speed reach `a w` at `r = a`: the law moves at its
///    full speed until within its own dither amplitude of `x*`; and the noise band `8 sigma`
///    moves the dither's phase `k C` by at most one radian;
/// 3. `settle_range = 1.25 sqrt(n) rho mu / p`: near a directional extremum the search's input
///    moves at `rho` between switchings that come every `mu / p` (the ramp outrunning a flat
///    `y` by the band), so its cycle reaches `rho mu / p` along each input and `sqrt(n)` times
///    that in `n` inputs; the detector's width is that with 25 % margin.
///
/// Returns the choices and the local law's predicted time over the hand-over's distance,
/// `settle_range / (a w_low)`.
fn hybrid_choices(
    k: &Knowledge,
    dt: f64,
    mu: f64,
    rho: f64,
    p: f64,
    d_max: f64,
) -> (Vec<Choice>, f64) {
    let n = k.lower.len();
    let l = k.grad_bound;
    let (tol, tol_given) = match k.tolerance {
        Some(t) if t.is_finite() && t > 0.0 => (t, true),
        _ => (0.1, false),
    };
    let pairs = n.div_ceil(2) as f64;
    let by_box = HYBRID_DITHER_FRACTION * d_max;
    let by_tol = tol / (2.0 * pairs.sqrt());
    let a = by_box.min(by_tol);
    let by_speed = d_max / (l * a * a);
    let noise_band = NOISE_SPAN * k.noise_std;
    // The noise band moves the dither's phase k C by at most one radian.
    let by_noise = if noise_band > 0.0 {
        1.0 / noise_band
    } else {
        f64::INFINITY
    };
    let gain = by_speed.min(by_noise);
    let reach = rho * mu / p;
    let settle = HYBRID_SETTLE_MARGIN * (n as f64).sqrt() * reach;
    let w_low = smesc_core::BoundedEsConfig::at_dt(n, dt).frequency_low_rad_s;
    let choices = vec![
        Choice {
            key: "oscillation_size",
            value: a,
            condition: format!(
                "min({HYBRID_DITHER_FRACTION} D, tol / (2 sqrt(ceil(n / 2)))) = min({by_box:.4}, {by_tol:.4}): a few % of the box, and the dither's circle of radius a per pair of inputs within half the tolerance {tol}{}",
                if tol_given { "" } else { " (the default, none given)" }
            ),
        },
        Choice {
            key: "gain",
            value: gain,
            condition: if by_noise < by_speed {
                format!(
                    "1 / ({NOISE_SPAN} sigma) = 1 / {noise_band:.4}: the noise band moves the dither's phase k C by at most 1 rad, below D / (L a^2) = {by_speed:.4} (the averaged speed k a^2 w / 2 |grad| at the dither's own speed a w where |grad| = 2 L a / D)"
                )
            } else {
                format!(
                    "D / (L a^2) = {d_max} / ({l:.4} * {a:.4}^2): the averaged speed k a^2 w / 2 |grad| reaches the dither's own speed a w where |grad| = 2 L a / D (a linear slope, L at half the box), at distance a from x*; the noise band moves the phase k C by {:.4} rad",
                    gain * noise_band
                )
            },
        },
        Choice {
            key: "settle_range",
            value: settle,
            condition: format!(
                "{HYBRID_SETTLE_MARGIN} sqrt(n) rho mu / p = {HYBRID_SETTLE_MARGIN} * sqrt({n}) * {rho:.4} * {mu:.4} / {p:.4}: the search's cycle near an extremum (rho for mu / p between switchings) in {n} inputs, with 25 % margin"
            ),
        },
    ];
    (choices, settle / (a * w_low))
}

/// Tests `tuning`'s values against every condition the rule states, with `tau` the lag (one
/// sample, or the settling time): the band above the noise (`b >= 8 sigma`), the
/// discretization band (`rho L tau <= b / 1.25`), the sliding condition against the bound
/// (`(p + lambda) / rho <= L / 2`: sliding holds over the steeper half of the slopes at
/// least), the switching interval against the lag (periodic switching: a band crossed in
/// `b / (p + lambda) >= tau`; monitoring: a switching every `mu n / (lambda p Ts) >= tau`, with
/// `|e|` at most the ramp's climb `p Ts / n` over a sub-interval), the sub-interval
/// (`Ts / n >= 100 tau`) and, for the switching laws with noise, the noise's averaging (a band
/// crossing spans `b / ((p + lambda) dt) >= (6 * 8 sigma / b)^2` samples).
#[must_use]
pub fn self_check(t: &Tuning, tau: f64) -> Vec<Check> {
    let k = &t.knowledge;
    let v = |key: &str| t.value(key).unwrap_or(f64::NAN);
    let monitoring = t.value("mu").is_some();
    let b = if monitoring { v("mu") } else { v("epsilon") };
    let (rho, p, lambda, period) = (v("rho"), v("ramp"), v("lambda"), v("period"));
    let (l, n) = (k.grad_bound, k.lower.len() as f64);
    let slack = 1.0 + 1e-9;
    let mut out = Vec::new();
    let noise = NOISE_SPAN * k.noise_std;
    out.push(Check {
        condition: "noise band",
        holds: b * slack >= noise,
        detail: format!("band {b:.4} >= {NOISE_SPAN} sigma = {noise:.4}"),
    });
    let moved = rho * l * tau;
    out.push(Check {
        condition: "discretization band",
        holds: moved <= b / DISCRETIZATION_MARGIN * slack,
        detail: format!(
            "rho L tau = {rho:.4} * {l:.4} * {tau} = {moved:.4} <= band / {DISCRETIZATION_MARGIN} = {:.4}",
            b / DISCRETIZATION_MARGIN
        ),
    });
    let needs = (p + lambda) / rho;
    out.push(Check {
        condition: "sliding condition",
        holds: needs <= SLIDING_FRACTION * l * slack,
        detail: format!(
            "sliding needs |dh/dx_i| > (p + lambda) / rho = ({p:.4} + {lambda:.4}) / {rho:.4} = {needs:.4}, at most {SLIDING_FRACTION} L = {:.4} (L = {l:.4})",
            SLIDING_FRACTION * l
        ),
    });
    let (interval, how) = if monitoring {
        (
            b * n / (lambda * p * period),
            format!("mu n / (lambda p Ts) = {b:.4} * {n} / ({lambda:.4} * {p:.4} * {period:.4})"),
        )
    } else {
        (
            b / (p + lambda),
            format!("band / (p + lambda) = {b:.4} / ({p:.4} + {lambda:.4})"),
        )
    };
    out.push(Check {
        condition: "switching interval",
        holds: interval * slack >= tau,
        detail: format!("{how} = {interval:.4e} s >= the lag tau = {tau} s"),
    });
    let sub = period / n;
    let lags = if t.method == Method::Hybrid {
        HYBRID_MIN_LAGS_PER_DIRECTION
    } else {
        MIN_LAGS_PER_DIRECTION
    };
    out.push(Check {
        condition: "sub-interval",
        holds: sub * slack >= lags * tau,
        detail: format!("Ts / n = {sub:.4e} s >= {lags} tau = {:.4e} s", lags * tau),
    });
    if !monitoring && noise > 0.0 {
        let dt = t.value("dt").or(k.dt).unwrap_or(f64::NAN);
        let spans = crossing_samples(b, p + lambda, dt);
        let needed = crossing_samples_needed(noise, b);
        out.push(Check {
            condition: "noise averaging",
            holds: spans * slack >= needed,
            detail: format!(
                "a band crossing spans band / ((p + lambda) dt) = {b:.4} / (({p:.4} + {lambda:.4}) * {dt}) = {spans:.4} samples >= ({NOISE_AVERAGING} * {NOISE_SPAN} sigma / band)^2 = {needed:.4}"
            ),
        });
    }
    out
}

/// What is asked of the rule about one scenario (the options of `smesc tune`). Each `None` is
/// filled in from the scenario or by the rule's default, as [`tune_scenario`] says.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// The method to tune; `None`: `periodic-switching`, or `monitoring` when `basin` is given.
    pub method: Option<Method>,
    /// The input box, one range per input (each with lower < upper); `None`: the scenario's
    /// controller `lower`/`upper`.
    pub bounds: Option<Bounds>,
    /// A bound `L` on `|dh/dx_i|` over the box; `None`: the probe's estimate.
    pub grad_bound: Option<f64>,
    /// Probe points per input; `None`: [`DEFAULT_PROBE_POINTS`], or no probe at all when
    /// `grad_bound` is given.
    pub probe: Option<usize>,
    /// Standard deviation of the measurement noise; `None`: the scenario's `noise.std`, or 0.
    pub noise: Option<f64>,
    /// Settling time of the plant (s); 0 for a static map.
    pub settling_time: f64,
    /// Whether the rule chooses `dt` (otherwise the scenario's `dt` is kept).
    pub free_dt: bool,
    /// The band wanted when the noise does not set it ([`Knowledge::resolution`]).
    pub resolution: f64,
    /// Width of the local basins to pass (monitoring only).
    pub basin: Option<f64>,
}

/// A scenario's tuning and the probe it drew on: what `smesc tune` prints. It serializes as
/// the [`Tuning`]'s fields and `probe` (`null` without one); [`Display`](fmt::Display) is the
/// text report, one line per choice with its condition.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    /// The scenario's name (the text report's first word; not serialized).
    #[serde(skip)]
    pub scenario: String,
    /// The tuning.
    #[serde(flatten)]
    pub tuning: Tuning,
    /// The probe of the map, when there was one.
    pub probe: Option<Probe>,
    /// The file the tuned scenario was written to, if any (the text report's last line; not
    /// serialized).
    #[serde(skip)]
    pub wrote: Option<PathBuf>,
}

/// Tunes `scenario` as `request` asks: picks the method, reads the box (from `request.bounds`,
/// or the scenario's controller bounds when all are finite), probes the map unless a bound is
/// given without a probe size, and runs [`tune`] with the scenario's noise and `dt` where the
/// request leaves them open.
///
/// # Errors
/// [`LabError::Option`] naming the field ([`Field::Bounds`] when there is no box or it does
/// not fit, a probe or tuning input out of range); [`LabError::Scenario`] when the scenario's
/// controller keys do not check for the method.
pub fn tune_scenario(scenario: &Scenario, request: &Request) -> Result<Report, LabError> {
    let method = request.method.unwrap_or(if request.basin.is_some() {
        Method::Monitoring
    } else {
        Method::PeriodicSwitching
    });
    let (lower, upper) = match &request.bounds {
        Some(b) => {
            b.check_inputs(scenario.inputs())?;
            b.ranges().iter().copied().unzip()
        }
        None => match scenario.input_limits(method)? {
            Some(l) if l.lower.iter().chain(&l.upper).all(|v| v.is_finite()) => (l.lower, l.upper),
            _ => return Err(LabError::option(
                Field::Bounds,
                "missing: give the input box (the scenario has no finite controller lower/upper)",
            )),
        },
    };
    let maximize = scenario.controller_spec(method)?.goal().sense() > 0.0;
    let probed = match (request.grad_bound, request.probe) {
        (Some(_), None) => None,
        (_, Some(per_axis)) => Some(probe(scenario, &lower, &upper, per_axis, maximize)?),
        (None, None) => Some(probe_points(
            scenario,
            &lower,
            &upper,
            default_design(scenario.inputs()),
            maximize,
        )?),
    };
    let knowledge = Knowledge {
        lower,
        upper,
        grad_bound: (request.grad_bound)
            .or(probed.as_ref().map(|p| p.grad_max))
            .unwrap_or(f64::NAN),
        noise_std: (request.noise).unwrap_or(scenario.noise.map_or(0.0, |s| s.std)),
        settling_time: request.settling_time,
        dt: (!request.free_dt).then_some(scenario.dt_s),
        resolution: request.resolution,
        basin: request.basin,
        y0: probed.as_ref().map(|p| p.y0),
        y_best: probed.as_ref().map(|p| p.y_best),
        tolerance: Some(scenario.metrics.tolerance),
    };
    let mut tuning = tune(method, &knowledge)?;
    tuning.kept = kept_keys(scenario, &tuning, probed.as_ref(), maximize);
    tuning.advice = advice(&tuning, scenario.metrics.tolerance);
    Ok(Report {
        scenario: scenario.name.clone(),
        tuning,
        probe: probed,
        wrote: None,
    })
}

/// When the switching law's limit cycle may end farther from `x*` than `tolerance`
/// ([`Tuning::predicted_final_error`]): the band that keeps it within, and, when the noise band
/// `8 sigma` is wider than that, the noise level it needs (`sigma <= b_tol / 8`). With the
/// cycle sized ([`Knowledge::tolerance`]), `rho` can fall to `2 (p + lambda) / L`, where
/// `sqrt(n) A = 2 sqrt(n) b / L`, so `b_tol = tolerance L / (2 sqrt(n))`; without, the rule's
/// `p = rho L / 12` gives `A <= 12 b / L` and `b_tol = tolerance L / (12 sqrt(n))`.
#[must_use]
pub fn advice(t: &Tuning, tolerance: f64) -> Option<Message> {
    let e = t.predicted_final_error?;
    if e.is_nan() || e <= tolerance * (1.0 + 1e-9) {
        return None;
    }
    let k = &t.knowledge;
    let n = k.lower.len() as f64;
    let (slope, rule) = if k.tolerance.is_some() {
        (
            SLIDING_FRACTION * k.grad_bound,
            "tolerance L / (2 sqrt(n))".to_string(),
        )
    } else {
        (
            k.grad_bound / RAMP_FRACTION,
            format!("tolerance L / ({RAMP_FRACTION} sqrt(n))"),
        )
    };
    // Rounded down to 6 digits, so that the band advised keeps the bound within the tolerance.
    let b_tol = round_sig_down(tolerance * slope / n.sqrt());
    let noise_band = NOISE_SPAN * k.noise_std;
    Some(if noise_band > b_tol {
        let sigma = round_sig_down(b_tol / NOISE_SPAN);
        Message::from(format!(
            "the limit cycle may end up to {} from x*, above the tolerance {tolerance}: that needs a band of at most {rule} = {}, below the noise band {NOISE_SPAN} sigma = {}; filter or average the measurement to a noise std of at most {} and tune with ",
            fmt_num(e),
            fmt_num(b_tol),
            fmt_num(noise_band),
            fmt_num(sigma),
        ))
        .field(Field::Noise)
        .text(format!(" {sigma} "))
        .field(Field::Resolution)
        .text(format!(" {b_tol}"))
    } else {
        Message::from(format!(
            "the limit cycle may end up to {} from x*, above the tolerance {tolerance}: tune with ",
            fmt_num(e),
        ))
        .field(Field::Resolution)
        .text(format!(" {b_tol} ({rule})"))
    })
}

/// `v` > 0 rounded down to 6 significant digits.
fn round_sig_down(v: f64) -> f64 {
    if v <= 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 6 - 1 - v.log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (v * scale).floor() / scale
}

/// The scenario's controller keys for `tuning`'s method that the rule does not set, each kept
/// or removed with the reason: `ramp_limit` on the wrong side of the best `y` the probe
/// measured (the reference would saturate before the search gets there), a
/// `[controller.modulation]` table (it replaces the tuned constant `rho`), and a time scaling
/// (`eta` other than 1, `period_rule`), which rescales the tuned gains, are removed; the others
/// are kept.
fn kept_keys(
    scenario: &Scenario,
    tuning: &Tuning,
    probed: Option<&Probe>,
    maximize: bool,
) -> Vec<Kept> {
    let method = tuning.method;
    let tuned: Vec<&str> = tuning.choices.iter().map(|c| c.key).collect();
    let mut out = Vec::new();
    for (key, value) in scenario.controller.merged(method) {
        if tuned.contains(&key.as_str()) {
            continue;
        }
        let text = value.to_string();
        let (removed, reason) = match key.as_str() {
            "ramp_limit" => match (
                value.as_float().or(value.as_integer().map(|i| i as f64)),
                probed,
            ) {
                (Some(limit), Some(p)) => {
                    let short = if maximize {
                        limit < p.y_best
                    } else {
                        limit > p.y_best
                    };
                    if short {
                        (
                            true,
                            format!(
                                "the reference would saturate at {limit}, {} the best y the probe measured ({} at {}); the written scenario does not saturate it",
                                if maximize { "below" } else { "above" },
                                fmt_num(p.y_best),
                                fmt_vec(&p.y_best_at)
                            ),
                        )
                    } else {
                        (
                            false,
                            format!(
                                "{} the best y the probe measured ({})",
                                if maximize { "above" } else { "below" },
                                fmt_num(p.y_best)
                            ),
                        )
                    }
                }
                _ => (
                    false,
                    "unchecked: without a probe the best y is not known".to_string(),
                ),
            },
            "modulation" => (
                true,
                "a modulated rho would replace the tuned constant rho".to_string(),
            ),
            "eta" if value.as_float() == Some(1.0) || value.as_integer() == Some(1) => {
                (false, "no time scaling: kept".to_string())
            }
            "eta" | "period_rule" => (
                true,
                "a time scaling would rescale the tuned gains and period".to_string(),
            ),
            "ramp_start" => (
                false,
                match probed {
                    Some(p) => format!(
                        "the reference starts there instead of at y(x0) = {}: kept",
                        fmt_num(p.y0)
                    ),
                    None => "the reference starts there instead of at y(x0): kept".to_string(),
                },
            ),
            _ => (false, "not a value the rule sets".to_string()),
        };
        out.push(Kept {
            key,
            value: text,
            removed,
            reason,
        });
    }
    out
}

impl Report {
    /// The text report with each field an advice names spelled by `name` (a command line's
    /// flags); [`Display`](fmt::Display) spells them by their keys.
    #[must_use]
    pub fn text<'a>(&'a self, name: &'a dyn Fn(Field) -> String) -> impl fmt::Display + 'a {
        ReportText { report: self, name }
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.text(&|field| field.key().to_string()).fmt(f)
    }
}

/// [`Report::text`].
struct ReportText<'a> {
    report: &'a Report,
    name: &'a dyn Fn(Field) -> String,
}

impl fmt::Display for ReportText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let report = self.report;
        let (t, k) = (&report.tuning, &report.tuning.knowledge);
        writeln!(
            f,
            "{}: {} tuned for the box {} .. {}",
            report.scenario,
            t.method,
            fmt_vec(&k.lower),
            fmt_vec(&k.upper)
        )?;
        if let Some(p) = &report.probe {
            writeln!(
                f,
                "  probe: {} measurements at {} points; max |dh/dx_i| = {} at {}; best y = {} at {}; y(x0) = {}",
                p.measurements,
                p.points,
                fmt_num(p.grad_max),
                fmt_vec(&p.grad_max_at),
                fmt_num(p.y_best),
                fmt_vec(&p.y_best_at),
                fmt_num(p.y0)
            )?;
        }
        for c in &t.choices {
            writeln!(
                f,
                "  {:<8} = {:<12} {}",
                c.key,
                fmt_num(c.value),
                c.condition
            )?;
        }
        let names: Vec<&str> = t.checks.iter().map(|c| c.condition).collect();
        writeln!(
            f,
            "  self-check: the {} conditions hold ({})",
            t.checks.len(),
            names.join(", ")
        )?;
        for k in &t.kept {
            writeln!(
                f,
                "  {} {} = {}: {}",
                if k.removed { "removed" } else { "kept" },
                k.key,
                k.value,
                k.reason
            )?;
        }
        writeln!(
            f,
            "  predicted reach time: {} s ({})",
            fmt_num(t.predicted_reach_s),
            t.prediction
        )?;
        if let Some(e) = t.predicted_final_error {
            writeln!(
                f,
                "  predicted final error: at most {} (the limit cycle, sqrt(n) rho band / (p + lambda))",
                fmt_num(e)
            )?;
        }
        if let Some(a) = &t.advice {
            writeln!(f, "  advice: {}", a.render(self.name))?;
        }
        match &report.wrote {
            Some(path) => writeln!(f, "  wrote {}", path.display()),
            None => Ok(()),
        }
    }
}

/// The scenario's TOML text with `method` selected and its tuned keys written into
/// `[controller.<method>]` (and `dt` at the top when the rule chose it).
///
/// # Errors
/// [`LabError::Unmeasurable`] if the scenario's `controller` or its method's table is a value
/// rather than a table, or its keys do not write out as TOML.
pub fn tuned_scenario(scenario: &Scenario, tuning: &Tuning) -> Result<String, LabError> {
    let mut table = scenario.document().clone();
    table.insert(
        "name".into(),
        toml::Value::String(format!("{}-tuned", scenario.name)),
    );
    let controller = table
        .entry("controller")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(controller) = controller.as_table_mut() else {
        return Err(LabError::Unmeasurable(
            "the scenario's [controller] is not a table".into(),
        ));
    };
    controller.insert(
        "method".into(),
        toml::Value::String(tuning.method.name().into()),
    );
    let own = controller
        .entry(tuning.method.name())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(own) = own.as_table_mut() else {
        return Err(LabError::Unmeasurable(format!(
            "the scenario's [controller.{}] is not a table",
            tuning.method
        )));
    };
    for c in &tuning.choices {
        if c.key != "dt" {
            own.insert(c.key.into(), toml::Value::Float(round_sig(c.value)));
        }
    }
    for k in tuning.kept.iter().filter(|k| k.removed) {
        own.remove(&k.key);
    }
    if let Some(shared) = table
        .get_mut("controller")
        .and_then(toml::Value::as_table_mut)
    {
        for k in tuning.kept.iter().filter(|k| k.removed) {
            shared.remove(&k.key);
        }
    }
    if let Some(dt) = tuning.value("dt") {
        table.insert("dt".into(), toml::Value::Float(dt));
    }
    let mut text = format!(
        "# Tuned by `smesc tune` from: box {:?}..{:?}, |dh/dx_i| <= {:.4}, noise std {}, settling time {} s.\n# Predicted reach time {:.3} s. The rule and its conditions: docs/tuning.md.\n",
        tuning.knowledge.lower,
        tuning.knowledge.upper,
        tuning.knowledge.grad_bound,
        tuning.knowledge.noise_std,
        tuning.knowledge.settling_time,
        tuning.predicted_reach_s
    );
    text.push_str(&toml::to_string(&table).map_err(|e| LabError::Unmeasurable(e.to_string()))?);
    Ok(text)
}

/// `v` to 6 significant digits, so the written file reads as the printed table.
fn round_sig(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 6 - 1 - v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (v * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(name);
        Scenario::from_file(&path).expect("shipped scenario")
    }

    fn cube(s: &Scenario, half: f64) -> Option<Bounds> {
        Some(Bounds::uniform(-half, half, s.inputs()).unwrap())
    }

    fn request(bounds: Option<Bounds>) -> Request {
        Request {
            method: None,
            bounds,
            grad_bound: None,
            probe: None,
            noise: None,
            settling_time: 0.0,
            free_dt: false,
            resolution: DEFAULT_RESOLUTION,
            basin: None,
        }
    }

    #[test]
    fn the_box_is_probed_on_the_default_grid_unless_a_bound_is_given() {
        let s = scenario("successors-ch2.8.toml");
        let r = tune_scenario(&s, &request(cube(&s, 1.5))).unwrap();
        assert_eq!(r.tuning.method, Method::PeriodicSwitching);
        let p = r.probe.as_ref().expect("probed");
        let (n, points) = (s.inputs(), DEFAULT_PROBE_POINTS.pow(s.inputs() as u32));
        assert_eq!(p.points, points);
        assert_eq!(p.measurements, 1 + points * (1 + 2 * n));
        assert_eq!(r.tuning.knowledge.grad_bound, p.grad_max);
        assert_eq!(r.tuning.knowledge.lower, vec![-1.5; n]);
        assert_eq!(r.tuning.knowledge.dt, Some(s.dt_s));
        let bound = Request {
            grad_bound: Some(3.0),
            free_dt: true,
            ..request(cube(&s, 1.5))
        };
        let r = tune_scenario(&s, &bound).unwrap();
        assert!(r.probe.is_none());
        assert_eq!(r.tuning.knowledge.grad_bound, 3.0);
        assert_eq!(r.tuning.value("dt"), Some(DEFAULT_DT));
    }

    #[test]
    fn a_basin_picks_monitoring_and_no_box_is_an_option_error() {
        let s = scenario("successors-ch2.8.toml");
        let basin = Request {
            basin: Some(0.5),
            ..request(cube(&s, 2.0))
        };
        assert_eq!(
            tune_scenario(&s, &basin).unwrap().tuning.method,
            Method::Monitoring
        );
        let e = tune_scenario(&scenario("thesis-fig-2.8.toml"), &request(None)).unwrap_err();
        assert!(e.is_input());
        assert_eq!(
            e.to_string(),
            "bounds: missing: give the input box (the scenario has no finite controller lower/upper)"
        );
        let e =
            tune_scenario(&s, &request(Some(Bounds::uniform(-1.0, 1.0, 1).unwrap()))).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "bounds: gives 1 ranges; the scenario has {} inputs",
                s.inputs()
            )
        );
        let flat = Some(Bounds::uniform(1.0, 1.0, s.inputs()).unwrap());
        let e = tune_scenario(&s, &request(flat)).unwrap_err().to_string();
        assert_eq!(
            e,
            "bounds: input 1 needs finite bounds with lower < upper, got 1:1"
        );
        let steep = Request {
            probe: Some(1),
            ..request(cube(&s, 1.0))
        };
        let e = tune_scenario(&s, &steep).unwrap_err().to_string();
        assert_eq!(e, "probe: needs at least 2 points per input, got 1");
        let bad = Request {
            grad_bound: Some(-1.0),
            ..request(cube(&s, 1.0))
        };
        let e = tune_scenario(&s, &bad).unwrap_err().to_string();
        assert_eq!(e, "grad_bound: must be a finite number > 0, got -1");
    }

    #[test]
    fn the_text_report_has_a_line_per_choice_and_the_file_written() {
        let s = scenario("successors-ch2.8.toml");
        let mut r = tune_scenario(&s, &request(cube(&s, 1.5))).unwrap();
        r.wrote = Some(PathBuf::from("tuned.toml"));
        let text = r.to_string();
        let lines: Vec<&str> = text.lines().collect();
        // Title, probe, the choices, the self-check, the kept keys, the reach time, the final
        // error, any advice, the file.
        assert_eq!(
            lines.len(),
            1 + 1
                + r.tuning.choices.len()
                + 1
                + r.tuning.kept.len()
                + 1
                + 1
                + usize::from(r.tuning.advice.is_some())
                + 1
        );
        assert!(
            lines.contains(&"  self-check: the 5 conditions hold (noise band, discretization band, sliding condition, switching interval, sub-interval)"),
            "{text}"
        );
        assert_eq!(
            lines[0],
            format!(
                "{}: periodic-switching tuned for the box [-1.500, -1.500] .. [1.500, 1.500]",
                s.name
            )
        );
        assert!(lines[1].starts_with("  probe: "), "{}", lines[1]);
        assert!(
            lines[2].starts_with("  epsilon  = 0.1000       "),
            "{}",
            lines[2]
        );
        assert_eq!(*lines.last().unwrap(), "  wrote tuned.toml");
        let json = serde_json::to_value(&r).unwrap();
        assert!(json.get("scenario").is_none() && json.get("wrote").is_none());
        assert_eq!(json["method"], "periodic-switching");
        assert_eq!(json["probe"]["points"], r.probe.as_ref().unwrap().points);
    }
}
