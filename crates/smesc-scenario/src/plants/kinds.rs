//! The registry of plant kinds and the keys of each. Adding a kind touches its model in
//! `smesc-plants` and this file: a line in [`kinds!`], its keys struct and its `check`.

use serde::de::DeserializeOwned;
use serde::Deserialize;
use smesc_plants::abs::Abs;
use smesc_plants::chemostat::{Chemostat, Measured};
use smesc_plants::pv::{Pv, PvString};
use smesc_plants::steering::{Distance, Steering};
use smesc_plants::wind::WindTurbine;
use smesc_plants::{Plant, PlantError, Schedule};

use super::lti::LtiKeys;
use super::model::{finite_vec, inputs_or, plant_error, positive, KindKeys, Model, Parts};
use super::Quantities;
use crate::error::{Checked, KeyError};
use crate::map::{BuiltinMap, MapSpec, ObjectiveKeys};
use crate::spec::{did_you_mean, field_names, read, words, OneOrMany};

macro_rules! kinds {
    ($($(#[$meta:meta])* $word:literal => $variant:ident($keys:ty)),+ $(,)?) => {
        words! {
            /// `plant.kind`: the plant kinds a scenario can name.
            Kind { $($(#[$meta])* $variant = $word),+ }
        }

        impl Kind {
            /// The keys of `[plant]` this kind reads (besides `kind`).
            #[must_use]
            pub fn keys(self) -> &'static [&'static str] {
                match self {
                    $(Self::$variant => field_names::<$keys>()),+
                }
            }

            /// Reads the rest of `[plant]` as this kind's keys and checks them.
            pub(super) fn read(self, table: toml::Table) -> Checked<Parts> {
                match self {
                    $(Self::$variant => self.keys_struct::<$keys>(table)?.check()),+
                }
            }
        }
    };
}

kinds! {
    /// A static map `y = h(x)` with the controller's integrator in front.
    "static" => Static(StaticKeys),
    /// Linear dynamics before a static map (thesis ch. 4).
    "lti" => Lti(LtiKeys),
    /// A KC200GT PV module at a voltage set-point.
    "pv" => Pv(PvKeys),
    /// KC200GT modules with one voltage set-point each, under partial shading.
    "pv-string" => PvString(PvStringKeys),
    /// A wind turbine with rotor dynamics.
    "wind" => Wind(WindKeys),
    /// A quarter car braking, with an inner slip loop.
    "abs" => Abs(AbsKeys),
    /// A chemostat, productivity over the dilution rate.
    "chemostat" => Chemostat(ChemostatKeys),
    /// Orbit steering: correctors through a seeded response matrix, `-||R x - b||^2`.
    "steering" => Steering(SteeringKeys),
}

impl Kind {
    /// `"static", "lti", ...` for messages.
    #[must_use]
    pub fn list() -> String {
        let names: Vec<_> = Self::ALL.iter().map(|k| format!("\"{k}\"")).collect();
        names.join(", ")
    }

    fn keys_struct<T: DeserializeOwned>(self, table: toml::Table) -> Checked<T> {
        read(table, "plant").map_err(|refused| {
            // A key of the plant table itself that this kind does not read: say which keys it
            // does. One inside a table or list entry gets the entry's keys from serde.
            let Some(field) = refused
                .unknown_key()
                .filter(|f| refused.key.strip_prefix("plant.") == Some(*f))
            else {
                return refused.into_key_error();
            };
            let hint = did_you_mean(field, self.keys().iter().copied(), |k| {
                format!("`plant.{k}`")
            });
            let message = format!(
                "does not apply to kind = \"{self}\"; {hint}its keys are kind, {}",
                self.keys().join(", ")
            );
            KeyError::new(refused.key, message)
        })
    }
}

/// `kind = "static"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct StaticKeys {
    objective: Option<String>,
    map: Option<BuiltinMap>,
    hessian: Option<Vec<Vec<f64>>>,
    peak: Option<f64>,
    x0: Option<Vec<f64>>,
    optimum: Option<Vec<f64>>,
}

impl KindKeys for StaticKeys {
    fn check(self) -> Checked<Parts> {
        let x0 = self
            .x0
            .ok_or_else(|| KeyError::new("plant.x0", "missing: list the initial inputs"))?;
        let n = x0.len();
        if n == 0 {
            return Err(KeyError::new(
                "plant.x0",
                "must list at least one initial input",
            ));
        }
        finite_vec("x0", &x0)?;
        if let Some(opt) = &self.optimum {
            if opt.len() != n {
                return Err(KeyError::new(
                    "plant.optimum",
                    format!("has {} elements but x0 has {n}: one per input", opt.len()),
                ));
            }
            if opt.iter().any(|v| !v.is_finite()) {
                return Err(KeyError::new("plant.optimum", "must hold finite numbers"));
            }
        }
        let map = MapSpec::from_keys(
            ObjectiveKeys {
                objective: self.objective,
                map: self.map,
                hessian: self.hessian,
                peak: self.peak,
                optimum: self.optimum.clone(),
            },
            n,
            'x',
            "plant.x0",
        )?;
        Ok(Parts {
            map,
            x0,
            optimum: self.optimum,
            model: None,
            quantities: None,
        })
    }
}

/// An irradiance step of a PV schedule, `[[plant.schedule]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct IrradianceStep {
    t: f64,
    irradiance: OneOrMany,
}

/// A wind-speed step of a wind schedule, `[[plant.schedule]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WindStep {
    t: f64,
    wind_speed: f64,
}

/// Checks the schedule entries' times: finite, >= 0, increasing.
fn step_times(times: impl Iterator<Item = f64>) -> Checked<()> {
    let mut last = f64::NEG_INFINITY;
    for (i, t) in times.enumerate() {
        if !(t.is_finite() && t >= 0.0 && t > last) {
            return Err(KeyError::new(
                format!("plant.schedule[{}].t", i + 1),
                format!(
                    "entry {} has t = {t}: times must be finite, >= 0 and increasing",
                    i + 1
                ),
            ));
        }
        last = t;
    }
    Ok(())
}

/// Builds a schedule from the value at `t = 0` and the entries' `(t, value)` steps.
fn schedule(key: &str, at_zero: f64, steps: &[(f64, f64)]) -> Checked<Schedule> {
    let mut all = vec![(0.0, at_zero)];
    all.extend_from_slice(steps);
    Schedule::new(all).map_err(|e| KeyError::new(format!("plant.{key}"), e.to_string()))
}

fn irradiance(key: &str, g: f64) -> Checked<f64> {
    if g.is_finite() && g >= 0.0 {
        Ok(g)
    } else {
        Err(KeyError::new(
            key,
            format!("irradiance must be finite and >= 0 W/m^2, got {g}"),
        ))
    }
}

/// Cell temperature in kelvin from `temperature` (C), or the model's own.
fn temperature_k(c: Option<f64>, model_k: f64) -> Checked<f64> {
    match c {
        None => Ok(model_k),
        Some(c) if c.is_finite() && c > -273.15 => Ok(c + 273.15),
        Some(c) => Err(KeyError::new(
            "plant.temperature",
            format!("must be a finite temperature in C above -273.15, got {c}"),
        )),
    }
}

/// Irradiance of a module when the file does not give one (W/m^2, standard test conditions).
const STC_IRRADIANCE: f64 = 1000.0;
/// Starting voltage of a `pv` module when `x0` is not given (V).
const PV_START_V: f64 = 15.0;
/// Starting voltage of each `pv-string` module when `x0` is not given (V).
const PV_STRING_START_V: f64 = 18.0;

/// `kind = "pv"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PvKeys {
    x0: Option<Vec<f64>>,
    irradiance: Option<OneOrMany>,
    temperature: Option<f64>,
    schedule: Option<Vec<IrradianceStep>>,
}

impl KindKeys for PvKeys {
    fn check(self) -> Checked<Parts> {
        let steps = self.schedule.unwrap_or_default();
        step_times(steps.iter().map(|s| s.t))?;
        let one = |key: &str, v: &OneOrMany| -> Checked<f64> {
            match v {
                OneOrMany::One(g) => irradiance(key, *g),
                OneOrMany::Many(v) if v.len() == 1 => irradiance(key, v[0]),
                OneOrMany::Many(v) => Err(KeyError::new(
                    key,
                    format!("one module: give one irradiance, not {}", v.len()),
                )),
            }
        };
        let g0 = match &self.irradiance {
            None => STC_IRRADIANCE,
            Some(v) => one("plant.irradiance", v)?,
        };
        let mut pts = Vec::new();
        for (i, s) in steps.iter().enumerate() {
            let key = format!("plant.schedule[{}].irradiance", i + 1);
            pts.push((s.t, one(&key, &s.irradiance)?));
        }
        let mut model = Pv::kc200gt(schedule("irradiance", g0, &pts)?, PV_START_V);
        model.temperature = temperature_k(self.temperature, model.temperature)?;
        let x0 = inputs_or(1, self.x0, || vec![model.v0])?;
        let change_times = model.irradiance.change_times().collect();
        let model = Model::new("p", change_times, false, move |inputs| {
            Ok(Box::new(Pv {
                v0: inputs[0],
                ..model.clone()
            }))
        });
        Ok(Parts {
            map: MapSpec::PlantOutput("power of a KC200GT module (W)"),
            x0,
            optimum: None,
            model: Some(model),
            quantities: Some(Quantities::of(&[("voltage", "V")], ("power", "W"))),
        })
    }
}

/// `kind = "pv-string"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PvStringKeys {
    x0: Option<Vec<f64>>,
    irradiance: Option<OneOrMany>,
    temperature: Option<f64>,
    modules: Option<i64>,
    schedule: Option<Vec<IrradianceStep>>,
}

impl KindKeys for PvStringKeys {
    fn check(self) -> Checked<Parts> {
        let steps = self.schedule.unwrap_or_default();
        step_times(steps.iter().map(|s| s.t))?;
        // The module count: `modules`, or the length of an irradiance list, or of x0.
        let len_of = |v: &OneOrMany| match v {
            OneOrMany::Many(v) => Some(v.len()),
            OneOrMany::One(_) => None,
        };
        let n = match self.modules {
            Some(m) => PvString::module_count(m).map_err(|e| plant_error(&e))?,
            None => self
                .irradiance
                .as_ref()
                .and_then(len_of)
                .or_else(|| steps.iter().find_map(|s| len_of(&s.irradiance)))
                .or_else(|| self.x0.as_ref().map(Vec::len))
                .ok_or_else(|| {
                    KeyError::new(
                        "plant.modules",
                        "missing: give the number of modules, or one irradiance per module",
                    )
                })?,
        };
        if n > PvString::MAX_MODULES {
            return Err(KeyError::new(
                "plant.modules",
                format!(
                    "the lists give {n} modules; a string has at most {}",
                    PvString::MAX_MODULES
                ),
            ));
        }
        let many = |key: &str, v: &OneOrMany| -> Checked<Vec<f64>> {
            match v {
                OneOrMany::One(g) => Ok(vec![irradiance(key, *g)?; n]),
                OneOrMany::Many(v) if v.len() == n => {
                    v.iter().map(|g| irradiance(key, *g)).collect()
                }
                OneOrMany::Many(v) => Err(KeyError::new(
                    key,
                    format!(
                        "has {} elements; give one irradiance per module ({n}) or one for all",
                        v.len()
                    ),
                )),
            }
        };
        let g0 = match &self.irradiance {
            None => vec![STC_IRRADIANCE; n],
            Some(v) => many("plant.irradiance", v)?,
        };
        let mut per_module: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n];
        for (i, s) in steps.iter().enumerate() {
            let key = format!("plant.schedule[{}].irradiance", i + 1);
            for (m, g) in many(&key, &s.irradiance)?.into_iter().enumerate() {
                per_module[m].push((s.t, g));
            }
        }
        let schedules = per_module
            .iter()
            .zip(&g0)
            .map(|(pts, &g)| schedule("irradiance", g, pts))
            .collect::<Checked<Vec<_>>>()?;
        let mut model =
            PvString::kc200gt(schedules, PV_STRING_START_V).map_err(|e| plant_error(&e))?;
        model.temperature = temperature_k(self.temperature, model.temperature)?;
        let x0 = inputs_or(n, self.x0, || model.v0.clone())?;
        let change_times = model
            .irradiance
            .iter()
            .flat_map(Schedule::change_times)
            .collect();
        let names: Vec<String> = (1..=n).map(|i| format!("voltage of module {i}")).collect();
        let inputs: Vec<(&str, &str)> = names.iter().map(|m| (m.as_str(), "V")).collect();
        let quantities = Quantities::of(&inputs, ("total power", "W"));
        let model = Model::new("p", change_times, false, move |inputs| {
            Ok(Box::new(PvString {
                v0: inputs.to_vec(),
                ..model.clone()
            }))
        });
        Ok(Parts {
            map: MapSpec::PlantOutput(
                "total power of KC200GT modules with module-level set-points (W)",
            ),
            x0,
            optimum: None,
            model: Some(model),
            quantities: Some(quantities),
        })
    }
}

/// `kind = "wind"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WindKeys {
    x0: Option<Vec<f64>>,
    wind_speed: Option<f64>,
    radius: Option<f64>,
    inertia: Option<f64>,
    air_density: Option<f64>,
    lambda0: Option<f64>,
    pitch_unit: Option<f64>,
    schedule: Option<Vec<WindStep>>,
}

impl KindKeys for WindKeys {
    fn check(self) -> Checked<Parts> {
        let steps = self.schedule.unwrap_or_default();
        step_times(steps.iter().map(|s| s.t))?;
        let v0 = positive("wind_speed", self.wind_speed)?.unwrap_or(WindTurbine::WIND_SPEED);
        let mut pts = Vec::new();
        for (i, s) in steps.iter().enumerate() {
            let key = format!("schedule[{}].wind_speed", i + 1);
            pts.push((s.t, positive(&key, Some(s.wind_speed))?.unwrap_or_default()));
        }
        let mut w = WindTurbine::small(schedule("wind_speed", v0, &pts)?);
        if let Some(r) = positive("radius", self.radius)? {
            w.radius = r;
        }
        if let Some(j) = positive("inertia", self.inertia)? {
            w.inertia = j;
        }
        if let Some(rho) = positive("air_density", self.air_density)? {
            w.rho_air = rho;
        }
        let lambda0 =
            positive("lambda0", self.lambda0)?.unwrap_or(WindTurbine::START_TIP_SPEED_RATIO);
        w.omega0 = lambda0 * w.wind.value(0.0) / w.radius;
        if let Some(unit) = positive("pitch_unit", self.pitch_unit)? {
            w.pitch_unit = unit;
        }
        let x0 = inputs_or(2, self.x0, || w.theta0.to_vec())?;
        let pitch_unit = format!("{}°", w.pitch_unit);
        let quantities = Quantities::of(
            &[
                ("torque gain", "0.5 ρ π R^5/1000"),
                ("pitch", pitch_unit.as_str()),
            ],
            ("shaft power", "W"),
        );
        let change_times = w.wind.change_times().collect();
        let model = Model::new("p", change_times, false, move |inputs| {
            let mut w = w.clone();
            w.theta0 = [inputs[0], inputs[1]];
            w.reset();
            Ok(Box::new(w))
        });
        Ok(Parts {
            map: MapSpec::PlantOutput("shaft power of the rotor (W)"),
            x0,
            optimum: None,
            model: Some(model),
            quantities: Some(quantities),
        })
    }
}

/// `kind = "abs"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AbsKeys {
    x0: Option<Vec<f64>>,
    speed: Option<f64>,
    decelerate: Option<bool>,
    mass: Option<f64>,
    radius: Option<f64>,
    inertia: Option<f64>,
    kp: Option<f64>,
    ki: Option<f64>,
}

impl KindKeys for AbsKeys {
    fn check(self) -> Checked<Parts> {
        let mut a = Abs::quarter_car(self.decelerate.unwrap_or(false));
        let x0 = inputs_or(1, self.x0, || vec![a.s_ref0])?;
        if !(0.0..=1.0).contains(&x0[0]) {
            return Err(KeyError::new(
                "plant.x0",
                format!(
                    "the initial slip set-point must be in [0, 1], got {}",
                    x0[0]
                ),
            ));
        }
        for (key, v, field) in [
            ("speed", self.speed, &mut a.v0),
            ("mass", self.mass, &mut a.mass),
            ("radius", self.radius, &mut a.radius),
            ("inertia", self.inertia, &mut a.inertia),
            ("kp", self.kp, &mut a.kp),
            ("ki", self.ki, &mut a.ki),
        ] {
            if let Some(v) = positive(key, v)? {
                *field = v;
            }
        }
        let model = Model::new("p", Vec::new(), false, move |inputs| {
            let mut a = a.clone();
            a.s_ref0 = inputs[0];
            a.reset();
            Ok(Box::new(a))
        });
        Ok(Parts {
            map: MapSpec::PlantOutput("friction coefficient mu(slip), Burckhardt dry asphalt"),
            x0,
            optimum: None,
            model: Some(model),
            quantities: Some(Quantities::of(
                &[("slip set-point", "")],
                ("friction coefficient μ", ""),
            )),
        })
    }
}

words! {
    /// `plant.kinetics` of a chemostat.
    Kinetics { Monod = "monod", Haldane = "haldane" }
}

words! {
    /// `plant.measure` of a chemostat: what `y` is.
    MeasureKey { Growth = "growth", Productivity = "productivity" }
}

/// `kind = "chemostat"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ChemostatKeys {
    x0: Option<Vec<f64>>,
    kinetics: Option<Kinetics>,
    mu_max: Option<f64>,
    km: Option<f64>,
    k1: Option<f64>,
    #[serde(rename = "yield")]
    yield_: Option<f64>,
    feed: Option<f64>,
    measure: Option<MeasureKey>,
}

impl KindKeys for ChemostatKeys {
    fn check(self) -> Checked<Parts> {
        let haldane = self.kinetics == Some(Kinetics::Haldane);
        if !haldane && self.k1.is_some() {
            return Err(KeyError::new(
                "plant.k1",
                "only applies to kinetics = \"haldane\"",
            ));
        }
        let mut c = if haldane {
            Chemostat::wang_krstic_bastin()
        } else {
            Chemostat::monod()
        };
        c.measured = match self.measure {
            None | Some(MeasureKey::Growth) => Measured::Growth,
            Some(MeasureKey::Productivity) => Measured::Productivity,
        };
        for (key, v, field) in [
            ("k1", self.k1, &mut c.k1),
            ("mu_max", self.mu_max, &mut c.mu_max),
            ("km", self.km, &mut c.km),
            ("yield", self.yield_, &mut c.yield_),
            ("feed", self.feed, &mut c.sf),
        ] {
            if let Some(v) = positive(key, v)? {
                *field = v;
            }
        }
        let x0 = inputs_or(1, self.x0, || vec![c.d0])?;
        let (describe, output) = match c.measured {
            Measured::Growth => (
                "biomass production rate mu(S) X (g/l/h)",
                "biomass production rate μ(S) X",
            ),
            Measured::Productivity => ("productivity D X (g/l/h)", "productivity D X"),
        };
        let build = move |inputs: &[f64]| -> Result<Chemostat, PlantError> {
            let mut c = c.clone();
            c.d0 = inputs[0];
            let s = c.steady_substrate(c.d0).ok_or(PlantError::OutOfRange {
                name: "x0",
                value: c.d0,
                allowed: "the initial dilution rate must be below washout",
            })?;
            c.state0 = [s, c.yield_ * (c.sf - s)];
            c.reset();
            Ok(c)
        };
        // The reactor starts at rest at the initial dilution rate: refuse one that washes the
        // biomass out.
        build(&x0).map_err(|e| {
            KeyError::new(
                "plant.x0",
                format!("{e}: D0 = {} /h has no steady state with biomass", x0[0]),
            )
        })?;
        let model = Model::new("p", Vec::new(), false, move |inputs| {
            Ok(Box::new(build(inputs)?))
        });
        Ok(Parts {
            map: MapSpec::PlantOutput(describe),
            x0,
            optimum: None,
            model: Some(model),
            quantities: Some(
                Quantities::of(&[("dilution rate", "1/h")], (output, "g/l/h")).in_time("h"),
            ),
        })
    }
}

words! {
    /// `plant.distance` of a steering problem: what the metrics measure.
    DistanceKey { Inputs = "inputs", Orbit = "orbit" }
}

/// `kind = "steering"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SteeringKeys {
    inputs: Option<i64>,
    seed: Option<i64>,
    condition: Option<f64>,
    x0: Option<Vec<f64>>,
    distance: Option<DistanceKey>,
}

/// The default ratio of the largest to the smallest singular value of a steering problem.
const STEERING_CONDITION: f64 = 100.0;

impl KindKeys for SteeringKeys {
    fn check(self) -> Checked<Parts> {
        let max = Steering::MAX_INPUTS;
        let n = match self.inputs {
            None => {
                return Err(KeyError::new(
                    "plant.inputs",
                    format!("missing: give the number of correctors, 1 to {max}"),
                ))
            }
            Some(k) if (1..=max as i64).contains(&k) => k as usize,
            Some(k) => {
                return Err(KeyError::new(
                    "plant.inputs",
                    format!("must be 1 to {max} correctors, got {k}"),
                ))
            }
        };
        let seed = match self.seed {
            None => 1,
            Some(s) if s >= 0 => s as u64,
            Some(s) => {
                return Err(KeyError::new(
                    "plant.seed",
                    format!("must be an integer >= 0, got {s}"),
                ))
            }
        };
        let condition = self
            .condition
            .unwrap_or(if n == 1 { 1.0 } else { STEERING_CONDITION });
        if !(condition.is_finite() && (1.0..=Steering::MAX_CONDITION).contains(&condition)) {
            return Err(KeyError::new(
                "plant.condition",
                format!(
                    "the ratio of the largest to the smallest singular value must be 1 to 1e6, got {condition}"
                ),
            ));
        }
        let x0 = inputs_or(n, self.x0, || vec![0.0; n])?;
        let mut model = Steering::new(n, seed, condition).map_err(|e| plant_error(&e))?;
        model.distance = match self.distance {
            None | Some(DistanceKey::Inputs) => Distance::Inputs,
            Some(DistanceKey::Orbit) => Distance::Orbit,
        };
        // The optimum of the metric point: x*, or the target orbit b.
        let optimum = match model.distance {
            Distance::Inputs => model.optimum().to_vec(),
            Distance::Orbit => model.target().to_vec(),
        };
        let model = Model::new("p", Vec::new(), false, move |inputs| {
            let mut m = model.clone();
            m.x0 = inputs.to_vec();
            Ok(Box::new(m))
        });
        let names: Vec<String> = (1..=n).map(|i| format!("corrector {i}")).collect();
        let inputs: Vec<(&str, &str)> = names.iter().map(|m| (m.as_str(), "")).collect();
        Ok(Parts {
            map: MapSpec::PlantOutput("-||R x - b||^2 of a seeded response matrix R"),
            x0,
            optimum: Some(optimum),
            model: Some(model),
            quantities: Some(Quantities::of(&inputs, ("-||R x - b||^2", ""))),
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::Scenario;

    fn error(plant: &str) -> String {
        let text = format!(
            "name = \"x\"\nt_end = 1.0\n[controller]\nmethod = \"monitoring\"\n[plant]\n{plant}"
        );
        Scenario::from_toml(&text, "k.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_key_of_another_kind_is_named_with_the_keys_of_this_one() {
        let e = error("kind = \"static\"\nobjective = \"-x1^2\"\nx0 = [1.0]\nirradiance = 1.0");
        assert!(e.contains("plant.irradiance"), "{e}");
        assert!(e.contains("does not apply to kind = \"static\""), "{e}");
        assert!(e.contains("its keys are kind, objective, map"), "{e}");
        let e = error("kind = \"static\"\nobjectve = \"-x1^2\"\nx0 = [1.0]");
        assert!(e.contains("did you mean `plant.objective`?"), "{e}");
    }

    #[test]
    fn a_key_inside_a_schedule_entry_is_named_with_the_keys_of_the_entry() {
        let e = error("kind = \"pv\"\nx0 = [15.0]\n[[plant.schedule]]\nt = 1.0\nirradianc = 600.0");
        assert!(e.contains("plant.schedule[1].irradianc"), "{e}");
        assert!(!e.contains("does not apply"), "{e}");
        assert!(
            e.contains("did you mean `plant.schedule[1].irradiance`?"),
            "{e}"
        );
    }
}
