//! The `[plant]` table: the plant kinds a scenario can name ([`Kind`], registered in
//! `kinds.rs`), each read from its own serde struct that refuses the keys of other kinds, and
//! checked into a [`PlantSpec`]: the objective map, the controller's initial input, the optimum
//! if the file gives it, and for plants with dynamics or a model of their own, a [`Model`] that
//! builds a fresh `smesc-plants` model for every run.
//!
//! A static map is a plant too ([`StaticMap`]): nothing to advance, its position is the input.

mod kinds;
mod lti;
mod model;

pub use kinds::Kind;

pub use model::{Model, StaticMap};
use serde::Serialize;

use crate::error::{Checked, KeyError};
use crate::map::MapSpec;

/// A checked `[plant]` table.
#[derive(Clone)]
pub struct PlantSpec {
    /// The kind.
    pub kind: Kind,
    /// The objective map (over `z` for an LTI plant; [`MapSpec::PlantOutput`] for a benchmark
    /// plant, whose model computes `y`).
    pub map: MapSpec,
    /// The controller's initial input `theta(0)` (the `v(0)` of ch. 4); its length is the
    /// number of inputs `n`. For an LTI plant it is resolved from `initial` when read.
    pub x0: Vec<f64>,
    /// The optimum, when the file gives it: `x*` for a static map, `z*` for an LTI plant (the
    /// benchmark plants know their own). Enables the error metrics.
    pub optimum: Option<Vec<f64>>,
    /// The model of a plant with dynamics or a model of its own; `None` for a static map.
    pub model: Option<Model>,
    /// What the inputs, the output and the time are, in words and units, for plots.
    pub quantities: Quantities,
}

/// A physical quantity as a plot's axis names it: `power` in `W`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Quantity {
    /// What it is (`voltage`, `slip set-point`; `x1` or `y` for a map of no units).
    pub name: String,
    /// Its unit (`V`, `1/h`); empty for a number without one.
    pub unit: String,
}

impl Quantity {
    fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// What a plant's inputs, output and time are: a benchmark plant's physical quantities, or for
/// a map `x1..xn`, `y` and `t` in seconds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Quantities {
    /// The controller's inputs `x1..xn`, in order.
    pub inputs: Vec<Quantity>,
    /// The measured output `y`.
    pub output: Quantity,
    /// The time axis (`t` in `s`; in `h` for the chemostat, whose model runs in hours).
    pub time: Quantity,
}

impl Quantities {
    /// `x1..xn`, `y` and `t` in s: a map whose numbers have no units.
    #[must_use]
    pub fn plain(n: usize) -> Self {
        Self {
            inputs: (1..=n)
                .map(|i| Quantity::new(format!("x{i}"), ""))
                .collect(),
            output: Quantity::new("y", ""),
            time: Quantity::new("t", "s"),
        }
    }

    /// `inputs` (name, unit) and the `output` of a physical plant, in seconds.
    pub(crate) fn of(inputs: &[(&str, &str)], output: (&str, &str)) -> Self {
        Self {
            inputs: inputs.iter().map(|&(n, u)| Quantity::new(n, u)).collect(),
            output: Quantity::new(output.0, output.1),
            time: Quantity::new("t", "s"),
        }
    }

    /// The same with time in `unit`.
    pub(crate) fn in_time(mut self, unit: &str) -> Self {
        self.time.unit = unit.into();
        self
    }
}

impl std::fmt::Debug for PlantSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlantSpec")
            .field("kind", &self.kind)
            .field("map", &self.map.describe())
            .field("x0", &self.x0)
            .field("optimum", &self.optimum)
            .finish_non_exhaustive()
    }
}

impl PlantSpec {
    /// The kind's name in the scenario file.
    #[must_use]
    pub fn kind_name(&self) -> &'static str {
        self.kind.name()
    }

    /// The plant's position columns in traces (`z` for an LTI plant, `p` for a benchmark
    /// plant's operating point); `None` for a static map, whose position is its input.
    #[must_use]
    pub fn position_name(&self) -> Option<&'static str> {
        self.model.as_ref().map(|m| m.position_name)
    }
}

/// Reads and checks the `[plant]` table.
pub(crate) fn read(mut table: toml::Table) -> Checked<PlantSpec> {
    let kind = match table.remove("kind") {
        None => {
            return Err(KeyError::new(
                "plant.kind",
                format!("missing: name the plant kind, one of {}", Kind::list()),
            ))
        }
        Some(toml::Value::String(s)) => Kind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names = Kind::ALL.iter().map(|k| k.name());
                let hint = crate::spec::did_you_mean(&s, names, |k| format!("\"{k}\""));
                KeyError::new(
                    "plant.kind",
                    format!(
                        "unknown plant kind \"{s}\"; {hint}expected one of {}",
                        Kind::list()
                    ),
                )
            })?,
        Some(other) => {
            return Err(KeyError::new(
                "plant.kind",
                format!(
                    "must be a string, one of {}, got {}",
                    Kind::list(),
                    other.type_str()
                ),
            ))
        }
    };
    let parts = kind.read(table)?;
    let quantities = parts
        .quantities
        .unwrap_or_else(|| Quantities::plain(parts.x0.len()));
    Ok(PlantSpec {
        kind,
        map: parts.map,
        x0: parts.x0,
        optimum: parts.optimum,
        model: parts.model,
        quantities,
    })
}
