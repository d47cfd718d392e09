//! `kind = "lti"`: linear dynamics before a static objective (thesis ch. 4),
//! `eta x' = A x + B v`, `z = C x`, `y = h(z)`.

use serde::Deserialize;
use smesc_plants::{InitialInput, Integrator, Lti, LtiSpec};

use super::model::{finite_vec, plant_error, positive, KindKeys, Model, Parts};
use crate::error::{Checked, KeyError};
use crate::map::{BuiltinMap, MapSpec, ObjectiveKeys};
use crate::spec::words;

words! {
    /// `plant.integrator` of an LTI plant.
    IntegratorKey { Euler = "euler", Rk4 = "rk4" }
}

/// `initial = "rest" | "zero" | [v1, ...]`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum InitialKey {
    Name(String),
    Given(Vec<f64>),
}

/// At most this many RK4 sub-steps per loop step.
const MAX_SUBSTEPS: i64 = 10_000;

/// `kind = "lti"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LtiKeys {
    objective: Option<String>,
    map: Option<BuiltinMap>,
    hessian: Option<Vec<Vec<f64>>>,
    peak: Option<f64>,
    optimum: Option<Vec<f64>>,
    a: Option<Vec<Vec<f64>>>,
    b: Option<Vec<Vec<f64>>>,
    c: Option<Vec<Vec<f64>>>,
    x0: Option<Vec<f64>>,
    z0: Option<Vec<f64>>,
    initial: Option<InitialKey>,
    eta: Option<f64>,
    integrator: Option<IntegratorKey>,
    substeps: Option<i64>,
}

fn matrix(key: &str, m: Option<Vec<Vec<f64>>>) -> Checked<Vec<Vec<f64>>> {
    let m = m.ok_or_else(|| {
        KeyError::new(
            format!("plant.{key}"),
            "missing: the LTI plant needs `a` (n x n) and `b` (n x m), by rows",
        )
    })?;
    for row in &m {
        finite_vec(key, row)?;
    }
    Ok(m)
}

impl KindKeys for LtiKeys {
    fn check(self) -> Checked<Parts> {
        let a = matrix("a", self.a)?;
        let b = matrix("b", self.b)?;
        // The state count fixes the default C (the identity): refuse more states than the
        // plant model takes before building it.
        let n = a.len();
        if n > Lti::MAX_STATES {
            return Err(KeyError::new(
                "plant.a",
                format!(
                    "has {n} rows; an LTI plant has at most {} states",
                    Lti::MAX_STATES
                ),
            ));
        }
        let c = match self.c {
            Some(c) => matrix("c", Some(c))?,
            None => (0..n)
                .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
                .collect(),
        };
        let x0 = match (self.x0, self.z0) {
            (Some(_), Some(_)) => {
                return Err(KeyError::new(
                    "plant.z0",
                    "give either the state `x0` or the output `z0`, not both",
                ))
            }
            (None, None) => {
                return Err(KeyError::new(
                    "plant.x0",
                    "missing: give the initial state `x0` (n values) or the initial output `z0` (z = C x)",
                ))
            }
            (Some(x0), None) => {
                finite_vec("x0", &x0)?;
                x0
            }
            (None, Some(z0)) => LtiSpec::state_from_output(&a, &c, &z0).map_err(|e| plant_error(&e))?,
        };
        let eta = positive("eta", self.eta)?.unwrap_or(1.0);
        let integrator = match (self.integrator, self.substeps) {
            (Some(IntegratorKey::Euler), Some(_)) => {
                return Err(KeyError::new(
                    "plant.substeps",
                    "only applies to integrator = \"rk4\"",
                ))
            }
            (Some(IntegratorKey::Euler), None) => Integrator::Euler,
            (None | Some(IntegratorKey::Rk4), None) => Integrator::Rk4 { substeps: 1 },
            (None | Some(IntegratorKey::Rk4), Some(s)) if (1..=MAX_SUBSTEPS).contains(&s) => {
                Integrator::Rk4 { substeps: s as u32 }
            }
            (None | Some(IntegratorKey::Rk4), Some(s)) => {
                return Err(KeyError::new(
                    "plant.substeps",
                    format!("must be an integer in 1..={MAX_SUBSTEPS}, got {s}"),
                ))
            }
        };
        let initial = match self.initial {
            None => InitialInput::Rest,
            Some(InitialKey::Name(s)) if s == "rest" => InitialInput::Rest,
            Some(InitialKey::Name(s)) if s == "zero" => InitialInput::Zero,
            Some(InitialKey::Name(s)) => {
                let hint = crate::spec::did_you_mean(&s, ["rest", "zero"], |w| format!("\"{w}\""));
                return Err(KeyError::new(
                    "plant.initial",
                    format!(
                        "unknown initial input \"{s}\"; {hint}expected \"rest\", \"zero\" or a list of inputs"
                    ),
                ));
            }
            Some(InitialKey::Given(v)) => {
                finite_vec("initial", &v)?;
                InitialInput::Given(v)
            }
        };
        // The objective is over z1..zp, p the rows of C.
        let p = c.len();
        let map = MapSpec::from_keys(
            ObjectiveKeys {
                objective: self.objective,
                map: self.map,
                hessian: self.hessian,
                peak: self.peak,
                optimum: self.optimum.clone(),
            },
            p,
            'z',
            "plant.c",
        )?;
        if let Some(opt) = &self.optimum {
            if opt.len() != p {
                return Err(KeyError::new(
                    "plant.optimum",
                    format!("has {} elements; z* has one per row of C ({p})", opt.len()),
                ));
            }
            finite_vec("optimum", opt)?;
        }
        let optimum = self.optimum;
        let spec = LtiSpec {
            a,
            b,
            c,
            x0,
            initial,
            eta,
            integrator,
            optimum: optimum.as_ref().map(|z| (z.clone(), map.eval(z))),
        };
        // Build once with the initial input as written: checks shapes, A6, A7 and the rest input.
        let lti =
            Lti::with_timed_objective(spec.clone(), timed(&map)).map_err(|e| plant_error(&e))?;
        let x0 = lti.v0().to_vec();
        let h = map.clone();
        let model = Model::new("z", Vec::new(), true, move |inputs| {
            let spec = LtiSpec {
                initial: InitialInput::Given(inputs.to_vec()),
                ..spec.clone()
            };
            Ok(Box::new(Lti::with_timed_objective(spec, timed(&h))?))
        });
        Ok(Parts {
            quantities: None,
            map,
            x0,
            optimum,
            model: Some(model),
        })
    }
}

/// The objective `h(z, t)` of the plant: a map of the time gets it, one without never reads it.
fn timed(map: &MapSpec) -> smesc_plants::TimedObjective {
    let h = map.clone();
    if h.uses_time() {
        Box::new(move |z: &[f64], t: f64| h.eval_at(z, t))
    } else {
        Box::new(move |z: &[f64], _t: f64| h.eval(z))
    }
}
