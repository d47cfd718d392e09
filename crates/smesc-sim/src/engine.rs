//! The one simulation loop: a controller, a plant and observers, stepped at a fixed `dt`.
//!
//! Each step `k` at `t = k dt`: the plant's output `y = h(...)` with the input `x` it holds,
//! plus the measurement noise; the observers see the measurement; the controller steps (it
//! writes the rate `u` and moves `x`); the plant is advanced over `[t, t + dt]` with the new `x`
//! held; the observers see the step. A static map is a plant whose position is its input and
//! which has nothing to advance ([`crate::plants::StaticMap`]); the open loop is the same loop
//! with a controller that holds its input ([`Hold`]).
//!
//! A run may start at a later step than 0 ([`Setup::first_step`], when it resumes from a
//! checkpoint), may bound the inputs ([`Setup::limits`], enforced by the controller's
//! `step_limited`), and ends with the plant's [`Plant::final_output`] at the final input.
//!
//! Everything here is generic and `#[inline(always)]` on the per-step path, so the loop is
//! monomorphized per controller, plant and observer set: a built-in map inlines into the step.

use std::ops::ControlFlow;
use std::time::Instant;

use serde::Serialize;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use smesc_core::{Controller, Limits, Step};
use smesc_plants::Plant;

use crate::scenario::NoiseSpec;

/// What the observers see of one step before the controller acts.
#[derive(Clone, Copy, Debug)]
pub struct Measurement<'a> {
    /// Step index.
    pub k: u64,
    /// Time (s).
    pub t: f64,
    /// The measurement the controller gets (with noise, if any).
    pub y: f64,
    /// The noise-free output.
    pub y_true: f64,
    /// The input the plant holds.
    pub x: &'a [f64],
    /// The plant's position (its input, for a static map).
    pub position: &'a [f64],
    /// The known optimum now: the optimal position and `y*`.
    pub optimum: Option<(&'a [f64], f64)>,
    /// How many schedule changes of the optimum have happened by now.
    pub changes: usize,
}

/// What the observers see of one step after the controller acted.
#[derive(Clone, Copy)]
pub struct Stepped<'a> {
    /// Step index.
    pub k: u64,
    /// Time of the measurement (s).
    pub t: f64,
    /// The measurement the controller used.
    pub y: f64,
    /// The controller's report.
    pub step: &'a Step,
    /// The input after the step.
    pub x: &'a [f64],
    /// The rate the step applied.
    pub u: &'a [f64],
    /// The controller after its step, read-only: an observer that checkpoints a run saves its
    /// state here ([`Controller::save_state`]).
    pub controller: &'a dyn Controller,
}

impl std::fmt::Debug for Stepped<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stepped")
            .field("k", &self.k)
            .field("t", &self.t)
            .field("y", &self.y)
            .field("step", self.step)
            .field("x", &self.x)
            .field("u", &self.u)
            .finish_non_exhaustive()
    }
}

/// Why a run ended, as the summary's `stop_reason` says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum StopReason {
    /// It ran the steps it was given (`t_end` reached).
    #[default]
    End,
    /// Whoever watched it asked it to stop (a closed web page, a user).
    Cancelled,
    /// A real-plant loop took the number of samples it was given (`[loop] samples`).
    Samples,
    /// A measurement reached the target value of `y` (`[loop] target`).
    Target,
    /// The best `y` did not improve by more than the tolerance over the stall window.
    Stall,
    /// Too many samples in a row failed (timeouts, non-finite or malformed answers).
    Faults,
    /// The link to a real plant ended: the plant exited, closed the connection, stopped
    /// reading, reported an error or left.
    PlantLost,
    /// A signal (Ctrl-C, SIGTERM) asked the run to stop.
    Interrupted,
    /// The trace or a checkpoint could not be written, so the run could not go on without
    /// losing what it measured.
    WriteFailed,
    /// An input or the output left the divergence bound (`[divergence]`): non-finite, or
    /// beyond its multiple of the initial scale.
    Diverged,
}

impl StopReason {
    /// The word the summary writes.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::End => "end",
            Self::Cancelled => "cancelled",
            Self::Samples => "samples",
            Self::Target => "target",
            Self::Stall => "stall",
            Self::Faults => "faults",
            Self::PlantLost => "plant-lost",
            Self::Interrupted => "interrupted",
            Self::WriteFailed => "write-failed",
            Self::Diverged => "diverged",
        }
    }
}

/// What an observer tells the loop after a step: go on, or stop for a reason.
pub type Flow = ControlFlow<StopReason>;

/// Something that watches the loop: metrics, the trace, live streaming. Every method has a
/// default that does nothing, so an observer implements only what it needs; tuples of
/// observers are observers.
pub trait Observer {
    /// Before the controller's step.
    #[inline(always)]
    fn measured(&mut self, _m: &Measurement<'_>) {}

    /// After the controller's step and the plant's advance. Breaking stops the run after this
    /// step, for the reason given.
    #[inline(always)]
    fn stepped(&mut self, _s: &Stepped<'_>) -> Flow {
        Flow::Continue(())
    }
}

impl Observer for () {}

macro_rules! tuple_observer {
    ($($name:ident)+) => {
        impl<$($name: Observer),+> Observer for ($($name,)+) {
            #[inline(always)]
            #[allow(non_snake_case)]
            fn measured(&mut self, m: &Measurement<'_>) {
                let ($($name,)+) = self;
                $($name.measured(m);)+
            }

            #[inline(always)]
            #[allow(non_snake_case)]
            fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
                let ($($name,)+) = self;
                // Every observer sees the step; the first to ask for a stop gives the reason.
                let mut flow = Flow::Continue(());
                $(
                    let f = $name.stepped(s);
                    if flow.is_continue() {
                        flow = f;
                    }
                )+
                flow
            }
        }
    };
}
tuple_observer!(A);
tuple_observer!(A B);
tuple_observer!(A B C);
tuple_observer!(A B C D);
tuple_observer!(A B C D E);
tuple_observer!(A B C D E F);

impl<O: Observer + ?Sized> Observer for &mut O {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        (**self).measured(m);
    }
    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        (**self).stepped(s)
    }
}

/// Additive Gaussian measurement noise from a seeded generator.
pub struct Noise {
    rng: ChaCha8Rng,
    normal: Normal<f64>,
}

impl Noise {
    /// The noise of `spec`, or `None` when there is none (or `std = 0`).
    #[must_use]
    pub fn of(spec: Option<NoiseSpec>) -> Option<Self> {
        spec.filter(|s| s.std > 0.0).map(|s| Self {
            rng: ChaCha8Rng::seed_from_u64(s.seed),
            normal: Normal::new(0.0, s.std).expect("std checked finite and >= 0"),
        })
    }
}

/// `y_true` with the next noise sample added, if there is noise.
#[inline(always)]
pub(crate) fn measure(noise: &mut Option<Noise>, y_true: f64) -> f64 {
    match noise {
        Some(nz) => y_true + nz.normal.sample(&mut nz.rng),
        None => y_true,
    }
}

/// How long to run and what to start from.
#[derive(Clone, Debug)]
pub struct Setup<'a> {
    /// The input at `t = 0`.
    pub x0: &'a [f64],
    /// Steps to take (unless an observer stops the run).
    pub steps: u64,
    /// Fixed step (s).
    pub dt_s: f64,
    /// Measurement noise.
    pub noise: Option<NoiseSpec>,
    /// Times (s, sorted) at which the plant's optimum moves and is evaluated again.
    pub change_times: &'a [f64],
    /// The index of the first step (0, unless the run resumes from a checkpoint taken after
    /// `first_step` steps, with the controller restored and `x0` the input it had then).
    pub first_step: u64,
    /// Bounds and rate limits on the inputs, enforced by the controller
    /// ([`Controller::step_limited`]); `None` for none.
    pub limits: Option<Limits<'a>>,
}

/// The state at the end of a run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Steps taken, counted from step 0 (so a resumed run counts the steps before it).
    pub steps: u64,
    /// Simulated time at the end, `steps * dt` (s).
    pub t_end: f64,
    /// The input at the end.
    pub x: Vec<f64>,
    /// The noise-free output at the end.
    pub y: f64,
    /// The plant's position at the end.
    pub position: Vec<f64>,
    /// The optimum at the end: its position and `y*`.
    pub optimum: Option<(Vec<f64>, f64)>,
    /// Why the run ended.
    pub stop: StopReason,
    /// Wall-clock time of the loop (s).
    pub wall_time_s: f64,
}

/// Runs `controller` on `plant` from `setup.x0`, with `observer` watching every step.
pub fn simulate<C, P, O>(
    controller: &mut C,
    plant: &mut P,
    setup: &Setup<'_>,
    observer: &mut O,
) -> Outcome
where
    C: Controller,
    P: Plant + ?Sized,
    O: Observer + ?Sized,
{
    // One loop for each rule, so the run without limits carries no trace of them per step.
    match &setup.limits {
        None => simulate_with(controller, plant, setup, observer, Unlimited),
        Some(l) => simulate_with(controller, plant, setup, observer, l),
    }
}

/// How the loop asks the controller for a step: plainly, or within limits.
trait StepRule {
    fn step<C: Controller>(&self, c: &mut C, y: f64, x: &mut [f64], u: &mut [f64]) -> Step;
}

/// No limits: [`Controller::step`].
struct Unlimited;

impl StepRule for Unlimited {
    #[inline(always)]
    fn step<C: Controller>(&self, c: &mut C, y: f64, x: &mut [f64], u: &mut [f64]) -> Step {
        c.step(y, x, u)
    }
}

impl StepRule for &Limits<'_> {
    #[inline(always)]
    fn step<C: Controller>(&self, c: &mut C, y: f64, x: &mut [f64], u: &mut [f64]) -> Step {
        c.step_limited(y, x, u, self)
    }
}

#[inline(always)]
fn simulate_with<C, P, O, R>(
    controller: &mut C,
    plant: &mut P,
    setup: &Setup<'_>,
    observer: &mut O,
    rule: R,
) -> Outcome
where
    C: Controller,
    P: Plant + ?Sized,
    O: Observer + ?Sized,
    R: StepRule,
{
    let dt = setup.dt_s;
    let n = setup.x0.len();
    let dim = plant.position_dim();
    let own_position = !plant.position_is_input();
    let changes = setup.change_times;
    let mut noise = Noise::of(setup.noise);

    let mut x = setup.x0.to_vec();
    let mut u = vec![0.0; n];
    let mut pos = vec![0.0; if own_position { dim } else { 0 }];
    // The optimum is piecewise constant between schedule changes: evaluate it once per segment
    // (a PV optimum is a golden-section search).
    let mut opt = vec![0.0; dim];
    let mut y_star = plant.optimum_into(0.0, &mut opt);
    let mut next_change = 0usize;
    let mut steps = setup.first_step;
    let mut stop = StopReason::End;

    let started = Instant::now();
    for k in setup.first_step..setup.steps {
        let t = smesc_core::step_time(k, dt);
        while next_change < changes.len() && t >= changes[next_change] {
            y_star = plant.optimum_into(t, &mut opt);
            next_change += 1;
        }
        let y_true = plant.output(&x, t);
        let y = measure(&mut noise, y_true);
        if own_position {
            plant.position_into(&x, &mut pos);
        }
        observer.measured(&Measurement {
            k,
            t,
            y,
            y_true,
            x: &x,
            position: if own_position { &pos } else { &x },
            optimum: y_star.map(|ys| (&opt[..], ys)),
            changes: next_change,
        });

        let step = rule.step(controller, y, &mut x, &mut u);
        plant.advance(&x, t, dt);

        steps = k + 1;
        if let Flow::Break(reason) = observer.stepped(&Stepped {
            k,
            t,
            y,
            step: &step,
            x: &x,
            u: &u,
            controller: &*controller,
        }) {
            stop = reason;
            break;
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();

    let t_end = steps as f64 * dt;
    let y = plant.final_output(&x, t_end);
    let mut position = vec![0.0; dim];
    plant.position_into(&x, &mut position);
    let optimum = plant.optimum_into(t_end, &mut opt).map(|ys| (opt, ys));
    Outcome {
        steps,
        t_end,
        x,
        y,
        position,
        optimum,
        stop,
        wall_time_s,
    }
}

/// A controller that holds its input: the open loop.
#[derive(Clone, Copy, Debug)]
pub struct Hold {
    inputs: usize,
    dt_s: f64,
    k: u64,
}

impl Hold {
    /// Holds `inputs` inputs, sampled every `dt_s`.
    #[must_use]
    pub fn new(inputs: usize, dt_s: f64) -> Self {
        Self { inputs, dt_s, k: 0 }
    }
}

impl Controller for Hold {
    fn inputs(&self) -> usize {
        self.inputs
    }
    fn dt_s(&self) -> f64 {
        self.dt_s
    }
    #[inline(always)]
    fn step(&mut self, y: f64, _theta: &mut [f64], u: &mut [f64]) -> Step {
        let t_s = self.k as f64 * self.dt_s;
        self.k += 1;
        u.iter_mut().for_each(|v| *v = 0.0);
        Step {
            t_s,
            reference: y,
            e: 0.0,
            signal: 0.0,
            direction: 0,
            u: 0.0,
            sign: 0.0,
            rho: 0.0,
            switched: false,
            direction_changed: false,
            fault: None,
        }
    }
    fn reset(&mut self) {
        self.k = 0;
    }
}
