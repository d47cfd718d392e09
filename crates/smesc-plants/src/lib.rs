#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

pub mod abs;
pub mod chemostat;
mod error;
pub mod linalg;
mod lti;
mod optim;
pub mod pv;
mod schedule;
pub mod steering;
pub mod wind;

pub use error::PlantError;
pub use lti::{thesis_ch4_objective, InitialInput, Integrator, Lti, LtiSpec};
pub use schedule::Schedule;

/// A static objective `y = h(z)`: the simulator compiles user expressions into one.
pub type Objective = Box<dyn Fn(&[f64]) -> f64 + Send + Sync>;

/// An objective `y = h(z, t)` that may change with the time `t` (s): a user expression that
/// uses `t`.
pub type TimedObjective = Box<dyn Fn(&[f64], f64) -> f64 + Send + Sync>;

/// A plant driven by the controller's input `theta` (the `v` of ch. 4), advanced by the loop.
///
/// One loop step at time `t`: `y = output(theta, t)`, the controller updates `theta`, then
/// `advance(theta, t, dt)` integrates the dynamics over `[t, t + dt]` with the new `theta` held.
pub trait Plant: Send {
    /// Number of inputs `n` (the length of `theta`).
    fn inputs(&self) -> usize;

    /// Length of the metric point written by [`Plant::position_into`].
    fn position_dim(&self) -> usize;

    /// The input the plant starts from (`v(0)`), written into `theta`.
    fn initial_input(&self, theta: &mut [f64]);

    /// The objective `y` measured now, with the input `theta` applied: a model evaluates its
    /// output at the current state; a real plant applies `theta` and waits for its measurement
    /// (so this takes `&mut self`).
    fn output(&mut self, theta: &[f64], t: f64) -> f64;

    /// The objective at the end of a run, with the final input `theta` (after the last step,
    /// never measured by the loop). A model evaluates it, which is what the default does; a
    /// real plant decides whether one more measurement is worth taking (it would apply `theta`
    /// and wait) and may answer NaN for "not measured".
    fn final_output(&mut self, theta: &[f64], t: f64) -> f64 {
        self.output(theta, t)
    }

    /// Integrates the dynamics over `[t, t + dt]` with `theta` held. Static plants do nothing.
    fn advance(&mut self, theta: &[f64], t: f64, dt: f64);

    /// Whether the plant's position is its input `theta` (a static map): the loop then
    /// measures the position without copying it.
    fn position_is_input(&self) -> bool {
        false
    }

    /// The point the metrics compare with the optimum: `z` for an LTI plant, `theta` for a
    /// static one, a physical operating point (slip, voltage, tip-speed ratio) otherwise.
    fn position_into(&self, theta: &[f64], out: &mut [f64]);

    /// The known optimum at time `t` (it moves with schedules): writes the optimal position into
    /// `out` (length [`Plant::position_dim`]) and returns the optimal `y`; `None` if unknown.
    fn optimum_into(&self, t: f64, out: &mut [f64]) -> Option<f64>;

    /// Returns the plant to its initial state.
    fn reset(&mut self);
}
