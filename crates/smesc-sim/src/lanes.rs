//! The sweep's fast path: the runs of a batch on a static map in structure-of-arrays form,
//! [`LANES`] at a time ([`EXPRESSION_LANES`] with an expression map), for the methods whose
//! control law the core writes over lanes: the monitoring function
//! ([`smesc_core::MonitoringLanes`]), with the norm observer
//! ([`smesc_core::MonitoringObserverLanes`]), the periodic switching function, the thesis'
//! law and Salamah and Özgüner's ([`smesc_core::SwitchingLanes`]), the dither baselines and
//! their unit-vector laws ([`smesc_core::GradientLanes`], [`smesc_core::NewtonLanes`],
//! [`smesc_core::GradientUnitVectorLanes`], [`smesc_core::NewtonUnitVectorLanes`]), and bounded
//! ES ([`smesc_core::BoundedEsLanes`]). The dither lanes come in capacities, the first that
//! holds the inputs taken: 2, 8, 32 and 128 inputs for the gradient laws, 2, 8 and 16 for the
//! Newton laws, whose `N x N` matrices per lane (four of them: 256 KiB for a group of 16 lanes
//! at `N = 16`, 1 MiB at `N = 32`) would outgrow what a group should hold; a Newton sweep of
//! more inputs takes the general batch. The report's observers (reach times, residual, effort,
//! switchings, divergence) are kept as arrays beside them, and the map is evaluated for all
//! lanes at once from the columns of their inputs.
//!
//! It covers the common case of a sweep and nothing else: no trace kept, no input limits, one
//! configuration for every run (for the monitoring function, a constant gain and one shared
//! sign); each run's measurement noise is added to its lane, seeded as alone. Within it every
//! run reports what [`crate::run_method`] reports for it alone, bit for bit: the lanes compute
//! each run's step from the single controller's own law, and the observers' arithmetic here is
//! theirs. The first step at which any run of a group leaves the common case (a non-finite
//! output, a skipped band, an input or output beyond the divergence bound) gives the group
//! back, from its start, to the general batch ([`crate::batch`]), which handles it: the lanes
//! return it as a [`Part::General`].

use std::time::Instant;

use smesc_core::{
    BoundedEsLanes, GradientLanes, GradientUnitVectorLanes, LaneError, MonitoringLanes,
    MonitoringObserverLanes, NewtonLanes, NewtonUnitVectorLanes, SwitchingLanes,
};

use crate::engine::{measure, Noise};
use crate::lockstep::{Batch, Ended};
use crate::map::{rosenbrock, MapSpec};
use crate::methods::{AnyController, ControllerSpec, GradientSpec, Method, NewtonSpec};
use crate::observe::{tail_start, Divergence, Metrics};
use crate::report::RunOutput;
use crate::run::faults;
use crate::StopReason;

/// Runs stepped together: enough independent chains to hide one chain's latency, and a whole
/// number of vector registers.
pub(crate) const LANES: usize = 8;

/// Lanes of a group with an expression map: the batched evaluator's width.
pub(crate) const EXPRESSION_LANES: usize = 16;

/// A consecutive part of a batch's runs, in order.
pub(crate) enum Part {
    /// Their outputs, from the lanes.
    Done(Vec<RunOutput>),
    /// Runs the lanes gave back, to be run by the general batch from their start with their
    /// controllers (not stepped).
    General {
        runs: std::ops::Range<usize>,
        controllers: Vec<AnyController>,
    },
}

/// What one step of a group's lanes did that the report counts, per lane: the step's effort
/// `sum_i |u_i|` and whether the lane switched.
struct Moved<const K: usize> {
    effort: [f64; K],
    switched: [bool; K],
}

/// A core controller's lanes, as a group steps them.
trait Stepper<const K: usize>: Clone + Sized {
    /// What every run's controller must share.
    type Config: Clone + PartialEq;
    /// The configuration of a run's controller, if it is of this controller.
    fn config(spec: &ControllerSpec) -> Option<Self::Config>;
    /// Lanes of `config`, if the lanes take it.
    fn new(config: Self::Config) -> Option<Self>;
    fn step(&mut self, y: &[f64; K], theta: &mut [[f64; K]]) -> Result<Moved<K>, LaneError>;
}

/// A core lanes type of a sliding-mode law as a [`Stepper`]: its configuration is that of the
/// controller specifications named, and a step moves one input.
macro_rules! stepper {
    ($lanes:ident, $config:ty, $variant:ident) => {
        impl<const K: usize> Stepper<K> for $lanes<K> {
            type Config = $config;
            fn config(spec: &ControllerSpec) -> Option<Self::Config> {
                match spec {
                    ControllerSpec::$variant(c) => Some(*c),
                    _ => None,
                }
            }
            fn new(config: Self::Config) -> Option<Self> {
                Self::new(config).ok()
            }
            #[inline(always)]
            fn step(
                &mut self,
                y: &[f64; K],
                theta: &mut [[f64; K]],
            ) -> Result<Moved<K>, LaneError> {
                // Metrics::stepped: the other inputs' rates are zero.
                let step = Self::step(self, y, theta)?;
                Ok(Moved {
                    effort: step.u.map(f64::abs),
                    switched: step.switched,
                })
            }
        }
    };
}

stepper!(MonitoringLanes, smesc_core::MonitoringConfig, Monitoring);
stepper!(
    MonitoringObserverLanes,
    smesc_core::MonitoringObserverConfig,
    MonitoringObserver
);
stepper!(SwitchingLanes, smesc_core::SwitchingConfig, Switching);

/// A core lanes type of a law that moves every input at every step: its configuration is that
/// of the controller specifications it takes, and a step writes every input's rate.
trait EveryInputLanes<const K: usize>: Clone {
    /// What every run's controller must share.
    type Config: Clone + PartialEq;
    /// The configuration of a run's controller, if it is of this controller.
    fn config(spec: &ControllerSpec) -> Option<Self::Config>;
    /// Lanes of `config`, if the lanes take it.
    fn new(config: Self::Config) -> Option<Self>;
    /// The inputs in use.
    fn inputs(&self) -> usize;
    fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError>;
}

/// Boxed lanes, for those too large for a worker's stack to carry by value (a Newton group's
/// `N x N` matrices per lane above capacity 8).
impl<L: EveryInputLanes<K>, const K: usize> EveryInputLanes<K> for Box<L> {
    type Config = L::Config;
    fn config(spec: &ControllerSpec) -> Option<Self::Config> {
        L::config(spec)
    }
    fn new(config: Self::Config) -> Option<Self> {
        L::new(config).map(Box::new)
    }
    #[inline(always)]
    fn inputs(&self) -> usize {
        (**self).inputs()
    }
    #[inline(always)]
    fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        (**self).step(y, theta, u)
    }
}

/// The [`Stepper`] of lanes `L` that move every input, with the rates of its last step.
#[derive(Clone)]
struct EveryInput<L, const K: usize> {
    lanes: L,
    u: Vec<[f64; K]>,
}

impl<L: EveryInputLanes<K>, const K: usize> Stepper<K> for EveryInput<L, K> {
    type Config = L::Config;
    fn config(spec: &ControllerSpec) -> Option<Self::Config> {
        L::config(spec)
    }
    fn new(config: Self::Config) -> Option<Self> {
        let lanes = L::new(config)?;
        let n = lanes.inputs();
        Some(Self {
            lanes,
            u: vec![[0.0; K]; n],
        })
    }
    #[inline(always)]
    fn step(&mut self, y: &[f64; K], theta: &mut [[f64; K]]) -> Result<Moved<K>, LaneError> {
        self.lanes.step(y, theta, &mut self.u)?;
        Ok(Moved {
            effort: effort(&self.u),
            switched: [false; K],
        })
    }
}

/// [`EveryInputLanes`] for a dither law's lanes of capacity `N`, whose specification (a
/// [`GradientSpec`] or a [`NewtonSpec`]) gives the inputs in use: a specification of more
/// than `N` inputs is not theirs.
macro_rules! dither_lanes {
    ($lanes:ident, $variant:ident, $spec:ty) => {
        impl<const N: usize, const K: usize> EveryInputLanes<K> for $lanes<N, K> {
            type Config = $spec;
            fn config(spec: &ControllerSpec) -> Option<Self::Config> {
                match spec {
                    ControllerSpec::$variant(c) => Some(c.clone()),
                    _ => None,
                }
            }
            fn new(config: Self::Config) -> Option<Self> {
                let n = config.amplitude.len();
                (n <= N)
                    .then(|| $lanes::new(config.config::<N>(), n).ok())
                    .flatten()
            }
            #[inline(always)]
            fn inputs(&self) -> usize {
                $lanes::inputs(self)
            }
            #[inline(always)]
            fn step(
                &mut self,
                y: &[f64; K],
                theta: &mut [[f64; K]],
                u: &mut [[f64; K]],
            ) -> Result<f64, LaneError> {
                $lanes::step(self, y, theta, u)
            }
        }
    };
}

dither_lanes!(GradientLanes, Gradient, GradientSpec);
dither_lanes!(GradientUnitVectorLanes, GradientUnitVector, GradientSpec);
dither_lanes!(NewtonLanes, Newton, NewtonSpec);
dither_lanes!(NewtonUnitVectorLanes, NewtonUnitVector, NewtonSpec);

impl<const K: usize> EveryInputLanes<K> for BoundedEsLanes<K> {
    type Config = smesc_core::BoundedEsConfig;
    fn config(spec: &ControllerSpec) -> Option<Self::Config> {
        match spec {
            ControllerSpec::BoundedEs(c) => Some(*c),
            _ => None,
        }
    }
    fn new(config: Self::Config) -> Option<Self> {
        Self::new(config).ok()
    }
    #[inline(always)]
    fn inputs(&self) -> usize {
        Self::inputs(self)
    }
    #[inline(always)]
    fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        Self::step(self, y, theta, u)
    }
}

/// Each lane's `sum_i |u_i|`, summed over the inputs in their order as
/// [`crate::observe::Metrics`] sums them.
#[inline(always)]
fn effort<const K: usize>(u: &[[f64; K]]) -> [f64; K] {
    let Some((first, rest)) = u.split_first() else {
        return [0.0; K];
    };
    let mut sum = first.map(f64::abs);
    for column in rest {
        for j in 0..K {
            sum[j] += column[j].abs();
        }
    }
    sum
}

/// The runs through the lanes, if the batch is in their case, as consecutive parts; the
/// controllers back otherwise (and nothing was run).
pub(crate) fn run(
    batch: &Batch<'_>,
    controllers: Vec<AnyController>,
) -> Result<Vec<Part>, Vec<AnyController>> {
    let Some(base) = batch.variants.first() else {
        return Err(controllers);
    };
    let covered = !batch.options.record
        && base.plant.model.is_none()
        && batch.limits.iter().all(Option::is_none);
    if !covered {
        return Err(controllers);
    }
    // An expression's evaluator runs sixteen points per instruction: give it as many.
    let expression = matches!(base.plant.map, MapSpec::Expression(_));
    // The groups of lanes `$ty` of `$k` runs, `$k` as wide as the map wants.
    macro_rules! width {
        ($k:ident => $ty:ty) => {
            if expression {
                const $k: usize = EXPRESSION_LANES;
                groups::<$k, $ty>(batch, controllers)
            } else {
                const $k: usize = LANES;
                groups::<$k, $ty>(batch, controllers)
            }
        };
    }
    // The groups of a dither law's lanes `$lanes`, of the first capacity that holds the inputs
    // (the lanes boxed from the first `$boxed` on).
    macro_rules! dither {
        ($lanes:ident, [$($cap:literal),*], [$($boxed:literal),*]) => {
            match base.inputs() {
                $(n if n <= $cap => width!(K => EveryInput<$lanes<$cap, K>, K>),)*
                $(n if n <= $boxed => width!(K => EveryInput<Box<$lanes<$boxed, K>>, K>),)*
                _ => Err(controllers),
            }
        };
    }
    match batch.method {
        Method::Monitoring => width!(K => MonitoringLanes<K>),
        Method::MonitoringObserver => width!(K => MonitoringObserverLanes<K>),
        Method::PeriodicSwitching | Method::SalamahOzguner => width!(K => SwitchingLanes<K>),
        Method::Gradient => dither!(GradientLanes, [2, 8, 32, 128], []),
        Method::GradientUnitVector => dither!(GradientUnitVectorLanes, [2, 8, 32, 128], []),
        Method::Newton => dither!(NewtonLanes, [2, 8], [16]),
        Method::NewtonUnitVector => dither!(NewtonUnitVectorLanes, [2, 8], [16]),
        Method::BoundedEs => width!(K => EveryInput<BoundedEsLanes<K>, K>),
        _ => Err(controllers),
    }
}

/// The runs in groups of `K` lanes of `L`; the controllers back if they do not share one
/// configuration that the lanes take.
fn groups<const K: usize, L: Stepper<K>>(
    batch: &Batch<'_>,
    controllers: Vec<AnyController>,
) -> Result<Vec<Part>, Vec<AnyController>> {
    let mut configs = batch.specs.iter().map(L::config);
    let Some(Some(config)) = configs.next() else {
        return Err(controllers);
    };
    if !configs.all(|c| c.as_ref() == Some(&config)) {
        return Err(controllers);
    }
    let Some(fresh) = L::new(config) else {
        return Err(controllers);
    };
    let started = Instant::now();
    let runs = batch.variants.len();
    let mut groups = Vec::with_capacity(runs.div_ceil(K));
    for (g, chunk) in batch.variants.chunks(K).enumerate() {
        // A short last group is filled with copies of its last run, whose results are dropped.
        let run = |j: usize| &chunk[j.min(chunk.len() - 1)];
        let starts: [&[f64]; K] = std::array::from_fn(|j| &run(j).plant.x0[..]);
        // Each run's own noise, seeded as alone.
        let noises: [Option<Noise>; K] = std::array::from_fn(|j| Noise::of(run(j).noise));
        let group = Group::run(batch, fresh.clone(), &starts, noises);
        groups.push((g * K, chunk.len(), group));
    }
    let wall_time_s = started.elapsed().as_secs_f64() / runs as f64;

    let mut controllers = controllers.into_iter();
    let parts = groups.into_iter().map(|(first, len, group)| {
        let mine: Vec<AnyController> = controllers.by_ref().take(len).collect();
        match group {
            Some(group) => Part::Done(
                (0..len)
                    .map(|j| group.output(batch, first + j, j, wall_time_s))
                    .collect(),
            ),
            None => Part::General {
                runs: first..first + len,
                controllers: mine,
            },
        }
    });
    Ok(parts.collect())
}

/// What [`crate::observe::Metrics`] and [`crate::observe::Divergence`] keep, one value per
/// lane, and the lanes' inputs.
struct Group<const K: usize> {
    x: Vec<[f64; K]>,
    /// The last time outside the tolerance, NaN for none (a select per lane, not a branch).
    last_outside: [f64; K],
    /// The first time inside, NaN for none.
    first_inside: [f64; K],
    y_lo: [f64; K],
    y_hi: [f64; K],
    x_lo: Vec<[f64; K]>,
    x_hi: Vec<[f64; K]>,
    effort: [f64; K],
    switches: [u64; K],
}

impl<const K: usize> Group<K> {
    /// The whole run of `lanes` (before their first step) from `starts`, or `None` at the
    /// first step a lane leaves the lanes' case.
    fn run(
        batch: &Batch<'_>,
        lanes: impl Stepper<K>,
        starts: &[&[f64]; K],
        noises: [Option<Noise>; K],
    ) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // The one unsafe call of the crate: a function compiled for a processor feature
            // may be called only where the processor has it.
            // SAFETY: the processor has AVX2, as just checked.
            #[allow(unsafe_code)]
            return unsafe { Self::run_avx2(batch, lanes, starts, noises) };
        }
        Self::run_noisy_or_not(batch, lanes, starts, noises)
    }

    /// [`Group::run`] compiled for AVX2: the lanes' arithmetic on four values an instruction
    /// rather than two. The results are the same bit for bit: no operation is fused or
    /// reordered (AVX2 alone has no fused multiply-add, and Rust contracts none), and `libm`'s
    /// functions are the same calls.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(
        batch: &Batch<'_>,
        lanes: impl Stepper<K>,
        starts: &[&[f64]; K],
        noises: [Option<Noise>; K],
    ) -> Option<Self> {
        Self::run_noisy_or_not(batch, lanes, starts, noises)
    }

    /// The whole run of the group, with the loop compiled twice: without noise it has no test
    /// for it.
    #[inline(always)]
    fn run_noisy_or_not(
        batch: &Batch<'_>,
        lanes: impl Stepper<K>,
        starts: &[&[f64]; K],
        noises: [Option<Noise>; K],
    ) -> Option<Self> {
        if noises.iter().any(Option::is_some) {
            Self::run_as::<true>(batch, lanes, starts, noises)
        } else {
            Self::run_as::<false>(batch, lanes, starts, noises)
        }
    }

    /// [`Group::run`], with noise or without (`NOISY`).
    #[inline(always)]
    fn run_as<const NOISY: bool>(
        batch: &Batch<'_>,
        mut lanes: impl Stepper<K>,
        starts: &[&[f64]; K],
        mut noises: [Option<Noise>; K],
    ) -> Option<Self> {
        let s = &batch.variants[0];
        let n = s.inputs();
        let steps = s.steps();
        let dt = s.dt_s;
        let tail = tail_start(steps, s.metrics.tail_fraction);
        let tolerance2 = s.metrics.tolerance * s.metrics.tolerance;
        let optimum = s.plant.optimum.as_deref();
        let divergence = s.divergence;

        let mut x = vec![[0.0; K]; n];
        for (j, x0) in starts.iter().enumerate() {
            for i in 0..n {
                x[i][j] = x0[i];
            }
        }
        let x_bound: [f64; K] =
            std::array::from_fn(|j| Divergence::input_bound(divergence.factor, starts[j]));
        let mut y_bound = [f64::NAN; K];
        let mut g = Self {
            x_lo: vec![[f64::INFINITY; K]; n],
            x_hi: vec![[f64::NEG_INFINITY; K]; n],
            x,
            last_outside: [f64::NAN; K],
            first_inside: [f64::NAN; K],
            y_lo: [f64::INFINITY; K],
            y_hi: [f64::NEG_INFINITY; K],
            effort: [0.0; K],
            switches: [0; K],
        };
        // `y` is the map's true output (what the observers see), `measured` what the
        // controllers are given: the same without noise.
        let (mut y, mut measured) = ([0.0; K], [0.0; K]);
        let mut point = vec![0.0; n];
        for k in 0..steps {
            let t = smesc_core::step_time(k, dt);
            eval(&s.plant.map, &g.x, t, &mut y, &mut point);
            if NOISY {
                for j in 0..K {
                    measured[j] = measure(&mut noises[j], y[j]);
                }
            }
            // A non-finite output is refused by the lanes' step below, and the group given back:
            // what is measured here before it is then dropped.
            if k == 0 {
                for j in 0..K {
                    y_bound[j] = Divergence::output_bound(divergence.factor, y[j]);
                }
            }
            // Metrics::measured, per lane.
            if let Some(opt) = optimum {
                let mut d2 = [0.0; K];
                for (col, &o) in g.x.iter().zip(opt) {
                    for j in 0..K {
                        d2[j] += (col[j] - o) * (col[j] - o);
                    }
                }
                for j in 0..K {
                    let near = d2[j] < tolerance2;
                    g.last_outside[j] = if near { g.last_outside[j] } else { t };
                    let first = near && g.first_inside[j].is_nan();
                    g.first_inside[j] = if first { t } else { g.first_inside[j] };
                }
            }
            if k >= tail {
                for j in 0..K {
                    g.y_lo[j] = g.y_lo[j].min(y[j]);
                    g.y_hi[j] = g.y_hi[j].max(y[j]);
                }
                for i in 0..n {
                    for j in 0..K {
                        g.x_lo[i][j] = g.x_lo[i][j].min(g.x[i][j]);
                        g.x_hi[i][j] = g.x_hi[i][j].max(g.x[i][j]);
                    }
                }
            }
            let step = lanes
                .step(if NOISY { &measured } else { &y }, &mut g.x)
                .ok()?;
            // Metrics::stepped.
            for j in 0..K {
                g.switches[j] += u64::from(step.switched[j]);
                g.effort[j] += step.effort[j];
            }
            // Divergence::stepped, on the inputs after the step.
            if divergence.enabled {
                let mut outside = false;
                for j in 0..K {
                    outside |= y[j].abs() > y_bound[j];
                }
                for col in &g.x {
                    for j in 0..K {
                        // NaN counts as outside, as in `Divergence`.
                        let inside = col[j].abs() <= x_bound[j];
                        outside |= !inside;
                    }
                }
                if outside {
                    return None;
                }
            }
        }
        Some(g)
    }

    /// Lane `lane`'s report as run `j` of `batch`.
    fn output(&self, batch: &Batch<'_>, j: usize, lane: usize, wall_time_s: f64) -> RunOutput {
        let s = &batch.variants[j];
        let n = s.inputs();
        let steps = s.steps();
        let tail = tail_start(steps, s.metrics.tail_fraction);
        let column = |c: &[[f64; K]]| c.iter().map(|v| v[lane]).collect::<Vec<f64>>();
        let time = |t: f64| (!t.is_nan()).then_some(t);
        let metrics = Metrics::new(n, s.metrics.tolerance, tail).with_measured(
            time(self.last_outside[lane]),
            time(self.first_inside[lane]),
            (self.y_lo[lane], self.y_hi[lane]),
            (column(&self.x_lo), column(&self.x_hi)),
            self.effort[lane],
            self.switches[lane],
        );
        let faults = faults(s, &batch.specs[j], true);
        let ended = Ended {
            x: column(&self.x),
            steps,
            stop: StopReason::End,
            wall_time_s,
        };
        batch.output(j, ended, &metrics, &faults, None, None)
    }
}

/// `y[j] = h(x_j, t)` for every lane, from the columns of the inputs: the lanes step together,
/// so they share the time `t`.
#[inline(always)]
fn eval<const K: usize>(
    map: &MapSpec,
    x: &[[f64; K]],
    t: f64,
    y: &mut [f64; K],
    point: &mut [f64],
) {
    match map {
        MapSpec::Rosenbrock => {
            for j in 0..K {
                y[j] = rosenbrock(&[x[0][j], x[1][j]]);
            }
        }
        MapSpec::Expression(e) if e.uses_time() => e.eval_columns_at(x, t, y),
        MapSpec::Expression(e) => e.eval_columns(x, y),
        map => {
            for j in 0..K {
                for (p, col) in point.iter_mut().zip(x) {
                    *p = col[j];
                }
                y[j] = map.eval(point);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::overrides::parse_assignment;
    use crate::{RunOptions, Scenario};

    fn scenario(sets: &[&str]) -> Scenario {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/compare-ch2.8.toml"
        );
        let s = Scenario::from_file(std::path::Path::new(path)).unwrap();
        let sets: Vec<_> = sets.iter().map(|a| parse_assignment(a).unwrap()).collect();
        s.with_overrides(&sets).unwrap()
    }

    /// The groups the lanes ran through to the end (`Some`) or gave back (`None`), for runs of
    /// `method` on `s` from `x0s`.
    fn groups<X: AsRef<[f64]>>(
        s: &Scenario,
        method: Method,
        x0s: &[X],
        record: bool,
    ) -> Option<Vec<bool>> {
        let variants: Vec<Scenario> = x0s
            .iter()
            .map(|x0| {
                let mut v = s.clone();
                v.plant.x0 = x0.as_ref().to_vec();
                v
            })
            .collect();
        let specs: Vec<_> = variants
            .iter()
            .map(|v| v.controller_spec(method).unwrap())
            .collect();
        let limits = vec![None; variants.len()];
        let controllers = specs.iter().map(|sp| sp.build().unwrap()).collect();
        let batch = Batch {
            variants: &variants,
            specs: &specs,
            limits: &limits,
            method,
            options: RunOptions { record },
        };
        // One part per group, in order: done in lanes, or given back.
        let parts = run(&batch, controllers).ok()?;
        Some(parts.iter().map(|p| matches!(p, Part::Done(_))).collect())
    }

    #[test]
    fn a_sweep_runs_in_lanes_with_or_without_noise_and_a_group_that_diverges_goes_back() {
        let x0s: Vec<[f64; 2]> = (0..11)
            .map(|i| [-1.5 + 0.3 * f64::from(i), 1.2 - 0.2 * f64::from(i)])
            .collect();
        let s = scenario(&["t_end=1.0"]);
        assert_eq!(
            groups(&s, Method::Monitoring, &x0s, false),
            Some(vec![true, true])
        );
        assert_eq!(
            groups(&s, Method::MonitoringObserver, &x0s, false),
            Some(vec![true, true])
        );
        // Keeping the trace is not the lanes' case.
        assert_eq!(groups(&s, Method::Monitoring, &x0s, true), None);
        // Measurement noise is: each lane adds its run's own.
        assert_eq!(
            groups(
                &scenario(&["t_end=1.0", "noise.std=0.01"]),
                Method::Monitoring,
                &x0s,
                false
            ),
            Some(vec![true, true])
        );
        // With the bound at 1.1 times the start's scale, a run of the first group (starts
        // from (-1.5, 1.2) to (0.6, -0.2)) leaves it: that group goes back to the general
        // batch; the second (from (0.9, -0.4) on) stays inside and in the lanes.
        let tight = scenario(&["t_end=1.0", "divergence.factor=1.1"]);
        assert_eq!(
            groups(&tight, Method::Monitoring, &x0s, false),
            Some(vec![false, true])
        );
    }

    /// Eleven starts near the ch. 3.4 one, (-1.5, 1.5), from which both switching laws keep
    /// every band.
    fn near_ch3_4() -> Vec<[f64; 2]> {
        (0..11)
            .map(|i| [-1.5 + 0.1 * f64::from(i), 1.5 - 0.05 * f64::from(i)])
            .collect()
    }

    #[test]
    fn a_sweep_of_the_periodic_switching_laws_runs_in_lanes_and_a_skipped_band_goes_back() {
        let x0s = near_ch3_4();
        let s = scenario(&["t_end=1.0"]);
        for m in [Method::PeriodicSwitching, Method::SalamahOzguner] {
            assert_eq!(groups(&s, m, &x0s, false), Some(vec![true, true]), "{m:?}");
        }
        // Bands far too narrow for dt: every group skips one, and goes back to the general
        // batch.
        let narrow = scenario(&["t_end=1.0", "controller.periodic-switching.epsilon=2e-5"]);
        assert_eq!(
            groups(&narrow, Method::PeriodicSwitching, &x0s, false),
            Some(vec![false, false])
        );
        // The hybrid is not in lanes.
        assert_eq!(groups(&s, Method::Hybrid, &x0s, false), None);
    }

    #[test]
    fn a_sweep_with_a_lead_or_per_direction_sign_memory_runs_in_lanes() {
        let x0s = near_ch3_4();
        let lead = scenario(&["t_end=1.0", "controller.ramp_lead=0.05"]);
        for m in [
            Method::Monitoring,
            Method::MonitoringObserver,
            Method::PeriodicSwitching,
            Method::SalamahOzguner,
        ] {
            assert_eq!(
                groups(&lead, m, &x0s, false),
                Some(vec![true, true]),
                "{m:?}"
            );
        }
        let per = scenario(&["t_end=1.0", "controller.sign_memory=\"per-direction\""]);
        assert_eq!(
            groups(&per, Method::Monitoring, &x0s, false),
            Some(vec![true, true])
        );
    }

    #[test]
    fn a_sweep_of_the_laws_that_move_every_input_runs_in_lanes_and_one_keeping_its_trace_does_not()
    {
        let x0s: Vec<[f64; 2]> = (0..11)
            .map(|i| [-1.5 + 0.3 * f64::from(i), 1.2 - 0.2 * f64::from(i)])
            .collect();
        let s = scenario(&["t_end=1.0"]);
        for m in [
            Method::Gradient,
            Method::GradientUnitVector,
            Method::Newton,
            Method::NewtonUnitVector,
            Method::BoundedEs,
        ] {
            assert_eq!(groups(&s, m, &x0s, false), Some(vec![true, true]), "{m:?}");
            assert_eq!(groups(&s, m, &x0s, true), None, "{m:?}");
        }
    }

    /// The bowl `-sum x_i^2` of `n` inputs from `x_i = 0.1` for 0.05 s, an expression map (so
    /// the groups are of sixteen lanes), with each method's defaults.
    fn bowl(n: usize) -> Scenario {
        let terms: Vec<String> = (1..=n).map(|i| format!("x{i}^2")).collect();
        let text = format!(
            "name = \"bowl\"\nt_end = 0.05\n[plant]\nkind = \"static\"\n\
             objective = \"-({})\"\nx0 = {:?}\n[controller]\nmethod = \"gradient\"\n",
            terms.join(" + "),
            vec![0.1; n]
        );
        Scenario::from_toml(&text, "bowl.toml").unwrap()
    }

    #[test]
    fn a_dither_sweep_runs_in_the_lanes_of_the_first_capacity_that_holds_its_inputs() {
        // 17 runs: a whole group of sixteen lanes and a short one.
        let starts = |n: usize| -> Vec<Vec<f64>> {
            (0..17)
                .map(|r| {
                    (0..n)
                        .map(|i| 0.01 * (r as f64) - 0.002 * (i as f64))
                        .collect()
                })
                .collect()
        };
        let both = Some(vec![true, true]);
        for n in [1, 2, 3, 8, 9, 32, 33, 128] {
            for m in [Method::Gradient, Method::GradientUnitVector] {
                assert_eq!(
                    groups(&bowl(n), m, &starts(n), false),
                    both,
                    "{m:?}, n = {n}"
                );
            }
        }
        for m in [Method::Newton, Method::NewtonUnitVector] {
            for n in [1, 2, 3, 8, 9, 16] {
                assert_eq!(
                    groups(&bowl(n), m, &starts(n), false),
                    both,
                    "{m:?}, n = {n}"
                );
            }
            // Beyond the Newton lanes' largest capacity: the general batch.
            assert_eq!(groups(&bowl(17), m, &starts(17), false), None, "{m:?}");
        }
    }
}
