//! What every kind's keys check into ([`Parts`], with a [`Model`] for plants with dynamics),
//! the static map as a plant ([`StaticMap`]), and what every kind's keys share: the
//! [`KindKeys`] trait and the value checks.

use std::sync::Arc;

use serde::de::DeserializeOwned;
use smesc_plants::{Plant, PlantError};

use crate::error::{Checked, KeyError};
use crate::map::MapSpec;

/// What every kind's keys struct does: check itself into the parts of a [`PlantSpec`].
pub(super) trait KindKeys: DeserializeOwned {
    fn check(self) -> Checked<Parts>;
}

/// A checked plant, before it is named by its kind: the fields of a `PlantSpec`.
pub(super) struct Parts {
    pub map: MapSpec,
    pub x0: Vec<f64>,
    pub optimum: Option<Vec<f64>>,
    pub model: Option<Model>,
    /// The physical quantities of a benchmark plant; `None`: `x1..xn` and `y`.
    pub quantities: Option<super::Quantities>,
}

/// Builds a fresh model of a plant for a run, from the controller's initial input.
type Factory = dyn Fn(&[f64]) -> Result<Box<dyn Plant>, PlantError> + Send + Sync;

/// A plant with dynamics or a model of its own, checked; [`Model::build`] makes a fresh one.
#[derive(Clone)]
pub struct Model {
    /// Letter of the position columns in traces.
    pub position_name: &'static str,
    /// Times (s) at which a schedule moves the plant's optimum, sorted, all > 0.
    pub change_times: Vec<f64>,
    /// Whether runs also report the open loop (the same plant with the input held), which
    /// tells whether the closed loop beat what the plant does by itself.
    pub open_loop: bool,
    factory: Arc<Factory>,
}

impl Model {
    pub(super) fn new(
        position_name: &'static str,
        mut change_times: Vec<f64>,
        open_loop: bool,
        factory: impl Fn(&[f64]) -> Result<Box<dyn Plant>, PlantError> + Send + Sync + 'static,
    ) -> Self {
        change_times.retain(|v| *v > 0.0);
        change_times.sort_by(f64::total_cmp);
        change_times.dedup();
        Self {
            position_name,
            change_times,
            open_loop,
            factory: Arc::new(factory),
        }
    }

    /// A fresh model, started from the controller's initial input `inputs`.
    pub fn build(&self, inputs: &[f64]) -> Checked<Box<dyn Plant>> {
        (self.factory)(inputs).map_err(|e| plant_error(&e))
    }
}

/// The scenario key a [`PlantError`] refers to, and its message.
pub(crate) fn plant_error(e: &PlantError) -> KeyError {
    let key = match e.parameter() {
        // The initial input of an LTI plant is written `initial`.
        "v0" => "initial",
        name => name,
    };
    KeyError::new(format!("plant.{key}"), e.to_string())
}

/// A static map `y = h(x, t)` as a plant: nothing to advance, its position is its input, and its
/// optimum is the one the scenario gives. `h` takes the input and the time of the measurement
/// (a map that does not change with time ignores the latter).
pub struct StaticMap<H> {
    h: H,
    n: usize,
    optimum: Option<(Vec<f64>, f64)>,
}

impl<H: Fn(&[f64], f64) -> f64> StaticMap<H> {
    /// The map `h` over `n` inputs, with its maximizer (or minimizer) `x*` if known (its `y*`
    /// is the value at `t = 0`).
    pub fn new(h: H, n: usize, optimum: Option<&[f64]>) -> Self {
        // `+ 0.0` turns a -0.0 at the optimum into 0.0, as written in summaries.
        let optimum = optimum.map(|x| (x.to_vec(), h(x, 0.0) + 0.0));
        Self { h, n, optimum }
    }
}

impl<H: Fn(&[f64], f64) -> f64 + Send> Plant for StaticMap<H> {
    fn inputs(&self) -> usize {
        self.n
    }
    fn position_dim(&self) -> usize {
        self.n
    }
    #[inline(always)]
    fn position_is_input(&self) -> bool {
        true
    }
    fn initial_input(&self, _theta: &mut [f64]) {}
    #[inline(always)]
    fn output(&mut self, theta: &[f64], t: f64) -> f64 {
        (self.h)(theta, t)
    }
    #[inline(always)]
    fn advance(&mut self, _theta: &[f64], _t: f64, _dt: f64) {}
    fn position_into(&self, theta: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&theta[..out.len()]);
    }
    fn optimum_into(&self, _t: f64, out: &mut [f64]) -> Option<f64> {
        let (x, y) = self.optimum.as_ref()?;
        out.copy_from_slice(x);
        Some(*y)
    }
    fn reset(&mut self) {}
}

/// `v` (or the default), checked finite and > 0.
pub(super) fn positive(key: &str, v: Option<f64>) -> Checked<Option<f64>> {
    match v {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(KeyError::new(
            format!("plant.{key}"),
            format!("must be a finite number > 0, got {v}"),
        )),
        v => Ok(v),
    }
}

pub(super) fn finite_vec(key: &str, v: &[f64]) -> Checked<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(KeyError::new(
            format!("plant.{key}"),
            format!("element {} is not a finite number", i + 1),
        )),
        None => Ok(()),
    }
}

/// The initial inputs `x0` (or `default`), checked to have `n` finite values.
pub(super) fn inputs_or(
    n: usize,
    x0: Option<Vec<f64>>,
    default: impl FnOnce() -> Vec<f64>,
) -> Checked<Vec<f64>> {
    let v = x0.unwrap_or_else(default);
    if v.len() != n {
        return Err(KeyError::new(
            "plant.x0",
            format!("has {} elements; this plant has {n} input(s)", v.len()),
        ));
    }
    finite_vec("x0", &v)?;
    Ok(v)
}
