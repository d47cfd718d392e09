//! The controller methods a scenario can name, registered in one place: each method's keys (a
//! serde struct that refuses keys it does not know), how they become the core controller's own
//! configuration (whose constructor states the defaults), and the built controller.
//!
//! Adding a method touches its module in `smesc-core`, this file (a [`Method`] variant, its keys
//! struct, its arm in [`ControllerTable::spec`], [`ControllerSpec`] and [`AnyController`]), and
//! its documentation.
//!
//! Every method also reads the input bounds `lower`, `upper` and `max_rate` (one number for
//! every input or one per input), checked into [`InputLimits`] by [`ControllerTable::limits`]
//! and enforced by the core's `step_limited`.
//!
//! `[controller]` holds keys shared by every method and optional `[controller.<method>]` tables
//! of keys for one method only. For each method the shared keys that it reads are merged with
//! its own table (which wins), and the result is read once into the method's keys struct.

use serde::de::DeserializeOwned;
use serde::Deserialize;
use smesc_core::{
    BoundedEsConfig, BoundedEsc, ConfigError, Controller, Goal, GradientConfig, GradientEsc,
    GradientUnitVectorEsc, HybridConfig, HybridEsc, Limits, MonitoringConfig, MonitoringEsc,
    MonitoringModulation, MonitoringObserverConfig, MonitoringObserverEsc, NewtonConfig, NewtonEsc,
    NewtonUnitVectorEsc, PeriodRule, Restart, StateError, Step, SwitchingConfig, SwitchingEsc,
    SwitchingLaw, SwitchingModulation,
};

use crate::error::{Checked, KeyError};
use crate::spec::{
    did_you_mean, field_names, float, floats, goal_word, lowpass_key, modulation_table,
    monitoring_gain, reference, sign_memory_word, typed, GoalKey, OneOrMany, PeriodRuleKey,
    SignMemoryKey,
};
use toml::{Table, Value};

/// The registry's methods as the simulator runs them: the [`Method`] enum, its name table, the
/// zero-sized type of each method in [`kind`], the dispatch from a method to its keys and
/// specification ([`MethodKeys`], implemented below once per method) and [`AnyController`].
/// Generated from `smesc_core::for_each_method!`, so a method registered in the core is a
/// method here once its `MethodKeys` and `MethodController` are implemented.
macro_rules! methods {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        /// The controller methods a scenario can name, one per method of the core's registry.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Method {
            $($(#[$doc])* $variant,)*
        }

        /// One zero-sized type per method, for the per-method traits [`MethodController`] (and
        /// the simulator's own reading of the method's keys).
        pub mod kind {
            $(
                #[doc = concat!("The `", $name, "` method.")]
                #[derive(Clone, Copy, Debug)]
                pub struct $variant;
            )*
        }

        impl Method {
            /// Every method, in the order tables list them (the registry's).
            pub const ALL: [Method; [$($name),*].len()] = [$(Method::$variant),*];

            /// The name used in scenario files and on the command line.
            #[must_use]
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name,)*
                }
            }

            /// The controller's own signal, recorded in traces.
            #[must_use]
            pub fn signal(self) -> Signal {
                match self {
                    $(Self::$variant => <kind::$variant as MethodKeys>::SIGNAL,)*
                }
            }

            /// The names of the keys the method reads, in `[controller]` or its own table.
            #[must_use]
            pub fn keys(self) -> &'static [&'static str] {
                match self {
                    $(Self::$variant => field_names::<<kind::$variant as MethodKeys>::Keys>(),)*
                }
            }
        }

        impl ControllerTable {
            /// Checks that every method's keys are of the right types (ranges are checked by
            /// [`ControllerTable::spec`]).
            pub(crate) fn check_types(&self) -> Checked<()> {
                $(self.keys_of::<<kind::$variant as MethodKeys>::Keys>(Method::$variant)?;)*
                Ok(())
            }

            /// `method`'s specification from its keys, before the error is located.
            fn spec_of(&self, method: Method, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
                match method {
                    $(Method::$variant => <kind::$variant as MethodKeys>::spec(self.keys_of(method)?, n, dt_s),)*
                }
            }

            /// `method`'s `lower`, `upper` and `max_rate` as written.
            fn bounds_of(&self, method: Method) -> Checked<[(&'static str, Option<OneOrMany>); 3]> {
                Ok(match method {
                    $(Method::$variant => self.keys_of::<<kind::$variant as MethodKeys>::Keys>(method)?.bounds(),)*
                })
            }
        }

        /// A built controller of any method. Built once per run and stepped in place, so the
        /// largest variant's size costs nothing per step.
        #[derive(Debug)]
        #[allow(clippy::large_enum_variant)]
        pub enum AnyController {
            $($(#[$doc])* $variant(<kind::$variant as MethodController>::Controller),)*
        }
    };
}
smesc_core::for_each_method!(methods!());

/// The simulator's side of one method: how it reads its keys into the core's configuration.
trait MethodKeys {
    /// The method's keys, as a serde struct that refuses keys it does not know.
    type Keys: DeserializeOwned + BoundKeys;
    /// The controller's own signal, recorded in traces.
    const SIGNAL: Signal;
    /// The specification of the controller for `n` inputs sampled every `dt_s`: the keys
    /// given, the core's defaults for the others, every value checked by the controller's
    /// constructor.
    fn spec(keys: Self::Keys, n: usize, dt_s: f64) -> Checked<ControllerSpec>;
}

/// The controller type a method's [`AnyController`] variant holds.
pub trait MethodController {
    /// The controller, concrete for the loops to be monomorphized on it.
    type Controller: Controller + Send + Sync + std::fmt::Debug + 'static;
}

/// The most inputs a dither baseline (or a unit-vector law on one) runs with.
pub const MAX_BASELINE_INPUTS: usize = 128;

/// The capacities the dither controllers are built with above the exact counts 1 to 8: a
/// scenario with `n` inputs runs on the smallest capacity `N >= n`, with `n` inputs in use.
pub const BASELINE_CAPACITIES: [usize; 4] = [16, 32, 64, 128];

/// Evaluates `$body` with the constant `$N` the capacity for `$n` inputs, as `Some`: `$N = $n`
/// for `1..=8` (an exact controller, as fast as before), else the smallest of
/// [`BASELINE_CAPACITIES`] that holds `$n`; `None` above [`MAX_BASELINE_INPUTS`].
macro_rules! with_inputs {
    ($n:expr, $N:ident => $body:expr) => {
        with_inputs!(@ $n, $N, $body, [1 2 3 4 5 6 7 8], [9..=16 => 16, 17..=32 => 32, 33..=64 => 64, 65..=128 => 128])
    };
    (@ $n:expr, $N:ident, $body:expr, [$($k:literal)*], [$($lo:literal..=$hi:literal => $cap:literal),*]) => {
        match $n {
            $($k => {
                const $N: usize = $k;
                Some($body)
            })*
            $($lo..=$hi => {
                const $N: usize = $cap;
                Some($body)
            })*
            _ => None,
        }
    };
}

impl Method {
    /// The thesis' five methods (its two sliding-mode methods, the Salamah–Özgüner law and the
    /// two dither baselines): what `compare` and `sweep` run when no methods are named.
    pub const THESIS: [Method; 5] = [
        Method::Monitoring,
        Method::PeriodicSwitching,
        Method::SalamahOzguner,
        Method::Gradient,
        Method::Newton,
    ];

    /// Parses a method name.
    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let hint = did_you_mean(s, Self::ALL.iter().map(|m| m.name()), |m| {
                    format!("\"{m}\"")
                });
                format!(
                    "unknown method \"{s}\"; {hint}expected one of {}",
                    Self::list()
                )
            })
    }

    /// `"monitoring", "periodic-switching", ...` for messages.
    #[must_use]
    pub fn list() -> String {
        let names: Vec<_> = Self::ALL
            .iter()
            .map(|m| format!("\"{}\"", m.name()))
            .collect();
        names.join(", ")
    }

    /// Name of the controller's own signal in traces: `phi`, `sigma` or `grad_norm`.
    #[must_use]
    pub fn signal_name(self) -> &'static str {
        self.signal().name()
    }

    /// Whether the method moves one input at a time along a tracked reference (the sliding-mode
    /// methods), rather than every input at once around a dither (the baselines).
    #[must_use]
    pub fn is_sliding_mode(self) -> bool {
        matches!(self.signal(), Signal::Phi | Signal::Sigma)
    }
}

/// The name, padded as a format's width asks (`{:<19}`).
impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// A method is written as its name, `"monitoring"`, in every file the tools write (summaries,
/// CSV rows, tunings, checkpoints).
impl serde::Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// A method is read from its name; any other string is refused with the message of
/// [`Method::parse`], which lists the names.
impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Method::parse(&name).map_err(serde::de::Error::custom)
    }
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

/// The controller's own switching signal, as the trace records it ([`Step::signal`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Signal {
    /// The monitoring function `phi` (ch. 2, eq. 2.20).
    #[default]
    Phi,
    /// The sliding variable `sigma` (ch. 3, eq. 3.2).
    Sigma,
    /// The norm of a dither baseline's gradient estimate.
    GradNorm,
    /// The phase `k C` the cost adds to every dither of the bounded ES (rad).
    Phase,
}

impl Signal {
    /// The trace column's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Phi => "phi",
            Self::Sigma => "sigma",
            Self::GradNorm => "grad_norm",
            Self::Phase => "phase",
        }
    }
}

/// `[controller.modulation]`: eqs 2.15/2.17 (`lh`, `gamma`) or eq. 3.11 (`lh`, `delta`).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModulationKeys {
    /// Lower bound `L_h` of the directional derivative.
    pub lh: Option<f64>,
    /// Margin `gamma` (monitoring).
    pub gamma: Option<f64>,
    /// Margin `delta` (periodic switching).
    pub delta: Option<f64>,
}

/// The type of each controller key, stated once for every method that reads it: a key not
/// named here is a number (`f64`). Each key is optional in a keys struct ([`keys!`]).
macro_rules! key_type {
    (goal) => { GoalKey };
    (modulation) => { ModulationKeys };
    (period_rule) => { PeriodRuleKey };
    (restart) => { bool };
    (sign_memory) => { SignMemoryKey };
    (settle_switches) => { u32 };
    (settle_sweeps) => { u32 };
    (amplitudes) => { OneOrMany };
    (frequencies) => { Vec<f64> };
    (lower) => { OneOrMany };
    (upper) => { OneOrMany };
    (max_rate) => { OneOrMany };
    ($number:ident) => { f64 };
}

/// A method's keys struct from the names of its keys, in the order messages list them: every
/// key optional, of its [`key_type!`], and a key it does not name refused. Every method reads
/// the input bounds `lower`, `upper` and `max_rate`, added last.
macro_rules! keys {
    ($($(#[$doc:meta])* struct $name:ident { $($key:ident),* $(,)? })*) => {$(
        $(#[$doc])*
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $name {
            $($key: Option<key_type!($key)>,)*
            lower: Option<key_type!(lower)>,
            upper: Option<key_type!(upper)>,
            max_rate: Option<key_type!(max_rate)>,
        }

        impl BoundKeys for $name {
            fn bounds(self) -> [(&'static str, Option<OneOrMany>); 3] {
                [
                    ("lower", self.lower),
                    ("upper", self.upper),
                    ("max_rate", self.max_rate),
                ]
            }
        }
    )*};
}

/// Another method's keys struct made of the keys `$from` has (moved out of it), the others
/// unset.
macro_rules! keys_from {
    ($from:ident => $target:ident { $($key:ident),*; unset $($none:ident),* }) => {
        $target { $($key: $from.$key,)* $($none: None,)* }
    };
}

keys! {
    /// The keys of `monitoring`.
    struct MonitoringKeys {
        goal, period, ramp, ramp_start, ramp_limit, ramp_lead, lambda, mu, rho, initial_sign,
        modulation, eta, period_rule, restart, sign_memory,
    }

    /// The keys of `periodic-switching` and `salamah-ozguner` (which has no `lambda` term).
    struct SwitchingKeys {
        goal, period, ramp, ramp_start, ramp_limit, ramp_lead, lambda, epsilon, rho, modulation,
        eta, period_rule,
    }

    /// The keys of `monitoring-observer`.
    struct ObserverKeys {
        goal, period, ramp, ramp_start, ramp_limit, ramp_lead, lambda, mu, rho, initial_sign,
        modulation, eta, period_rule, observer_pole, observer_gain,
    }

    /// The keys of `bounded-es`.
    struct BoundedKeys {
        goal, gain, oscillation_size, frequency_low, frequency_high, decay,
    }

    /// The keys of `hybrid`: its search's (`monitoring`'s but the time scaling), its local
    /// law's (`bounded-es`'s; one `goal` for both) and its detector's and fall-back's.
    struct HybridKeys {
        goal, period, ramp, ramp_start, ramp_limit, ramp_lead, lambda, mu, rho, initial_sign,
        modulation, restart, sign_memory, gain, oscillation_size, frequency_low, frequency_high,
        decay, settle_range, settle_switches, settle_sweeps, fallback_window, fallback_drop,
    }

    /// The keys of `gradient` and `gradient-unit-vector`.
    struct GradientKeys {
        goal, gain, amplitudes, frequencies, highpass, lowpass,
    }

    /// The keys of `newton` and `newton-unit-vector`.
    struct NewtonKeys {
        goal, gain, amplitudes, frequencies, highpass, lowpass, hessian_lowpass, riccati_rate,
        initial_gamma, gamma_limit,
    }
}

/// Each method's keys, signal and specification, and the controller it runs.
macro_rules! method {
    ($variant:ident: $keys:ty, $signal:ident, $controller:ty, $spec:expr) => {
        impl MethodKeys for kind::$variant {
            type Keys = $keys;
            const SIGNAL: Signal = Signal::$signal;
            fn spec(keys: $keys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
                let spec: fn($keys, usize, f64) -> Checked<ControllerSpec> = $spec;
                spec(keys, n, dt_s)
            }
        }

        impl MethodController for kind::$variant {
            type Controller = $controller;
        }
    };
}

method!(Monitoring: MonitoringKeys, Phi, MonitoringEsc, monitoring);
method!(PeriodicSwitching: SwitchingKeys, Sigma, SwitchingEsc, |k, n, dt| {
    switching(Method::PeriodicSwitching, k, n, dt)
});
method!(SalamahOzguner: SwitchingKeys, Sigma, SwitchingEsc, |k, n, dt| {
    switching(Method::SalamahOzguner, k, n, dt)
});
method!(Gradient: GradientKeys, GradNorm, Baseline, |k, n, dt| {
    gradient(k, n, dt, GradientConfig::default(), ControllerSpec::Gradient)
});
method!(Newton: NewtonKeys, GradNorm, Baseline, |k, n, dt| {
    newton(k, n, dt, NewtonConfig::default(), ControllerSpec::Newton)
});
method!(MonitoringObserver: ObserverKeys, Phi, MonitoringObserverEsc, observer);
method!(GradientUnitVector: GradientKeys, GradNorm, Baseline, |k, n, dt| {
    let d = GradientUnitVectorEsc::<1>::default_config();
    gradient(k, n, dt, d, ControllerSpec::GradientUnitVector)
});
method!(NewtonUnitVector: NewtonKeys, GradNorm, Baseline, |k, n, dt| {
    let d = NewtonUnitVectorEsc::<1>::default_config();
    newton(k, n, dt, d, ControllerSpec::NewtonUnitVector)
});
method!(BoundedEs: BoundedKeys, Phase, BoundedEsc, bounded);
method!(Hybrid: HybridKeys, Phi, HybridEsc, hybrid);

/// The `[controller]` table, read: the selected method, the shared keys, and the per-method
/// tables.
#[derive(Clone, Debug)]
pub struct ControllerTable {
    method: Method,
    shared: toml::Table,
    own: Vec<(Method, toml::Table)>,
}

impl ControllerTable {
    /// Reads `[controller]`: the method named, every shared key known to some method, and the
    /// per-method tables (which neither name a method nor nest). Values are checked when a
    /// method's controller is specified ([`ControllerTable::spec`]).
    pub(crate) fn read(mut table: toml::Table) -> Checked<Self> {
        let method = match table.remove("method") {
            None => {
                return Err(KeyError::new(
                    "controller.method",
                    format!("missing: name the controller, one of {}", Method::list()),
                ))
            }
            Some(toml::Value::String(name)) => {
                Method::parse(&name).map_err(|m| KeyError::new("controller.method", m))?
            }
            Some(other) => {
                return Err(KeyError::new(
                    "controller.method",
                    format!(
                        "must be a string, one of {}, got {}",
                        Method::list(),
                        other.type_str()
                    ),
                ))
            }
        };
        let mut own = Vec::new();
        for m in Method::ALL {
            let Some(value) = table.remove(m.name()) else {
                continue;
            };
            let key = format!("controller.{}", m.name());
            let toml::Value::Table(t) = value else {
                return Err(KeyError::new(
                    key,
                    format!("must be a table of {} keys", m.name()),
                ));
            };
            if t.contains_key("method") {
                return Err(KeyError::new(
                    format!("{key}.method"),
                    "the method is named once, in [controller]",
                ));
            }
            if let Some(inner) = Method::ALL.iter().find(|i| t.contains_key(i.name())) {
                return Err(KeyError::new(
                    format!("{key}.{}", inner.name()),
                    "per-method tables do not nest",
                ));
            }
            for k in t.keys() {
                if !m.keys().contains(&k.as_str()) {
                    let hint =
                        did_you_mean(k, m.keys().iter().copied(), |n| format!("`{key}.{n}`"));
                    return Err(KeyError::new(
                        format!("{key}.{k}"),
                        format!(
                            "not a key of the {m} method; {hint}its keys are {}",
                            m.keys().join(", ")
                        ),
                    ));
                }
            }
            own.push((m, t));
        }
        for k in table.keys() {
            if !Method::ALL.iter().any(|m| m.keys().contains(&k.as_str())) {
                let mut all: Vec<&str> =
                    Method::ALL.iter().flat_map(|m| m.keys()).copied().collect();
                all.sort_unstable();
                all.dedup();
                let tables = Method::ALL.iter().map(|m| m.name());
                let words = all.iter().copied().chain(["method"]).chain(tables);
                let hint = did_you_mean(k, words, |n| format!("`controller.{n}`"));
                return Err(KeyError::new(
                    format!("controller.{k}"),
                    format!(
                        "unknown key; {hint}the controller keys are method, {} and the per-method tables [controller.<method>]",
                        all.join(", ")
                    ),
                ));
            }
        }
        Ok(Self {
            method,
            shared: table,
            own,
        })
    }

    /// Reads a `[controller]` table given as a TOML table, as a scenario file's is read: the
    /// method, the shared keys and the per-method tables, with every method's keys
    /// type-checked. For callers that build the table themselves (language bindings).
    pub fn from_table(table: toml::Table) -> Result<Self, KeyError> {
        let read = Self::read(table)?;
        read.check_types()?;
        Ok(read)
    }

    /// The method the scenario names.
    #[must_use]
    pub fn method(&self) -> Method {
        self.method
    }

    /// The per-method table of `method`, if the file has one.
    #[must_use]
    pub fn own_table(&self, method: Method) -> Option<&toml::Table> {
        self.own.iter().find(|(m, _)| *m == method).map(|(_, t)| t)
    }

    /// The keys that apply to `method`: the shared ones it reads, overridden by its own table.
    #[must_use]
    pub fn merged(&self, method: Method) -> toml::Table {
        let names = method.keys();
        let mut merged: toml::Table = self
            .shared
            .iter()
            .filter(|(k, _)| names.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if let Some(own) = self.own_table(method) {
            merged.extend(own.iter().map(|(k, v)| (k.clone(), v.clone())));
        }
        merged
    }

    /// Reads `method`'s keys, with the key of an error under its own table when it came from
    /// there (`controller.newton.frequencies`).
    fn keys_of<T: DeserializeOwned>(&self, method: Method) -> Checked<T> {
        typed(self.merged(method), "controller").map_err(|e| self.locate(method, e))
    }

    /// Moves an error on `controller.<key>` to `controller.<method>.<key>` when `method`'s own
    /// table sets that key.
    fn locate(&self, method: Method, mut e: KeyError) -> KeyError {
        if let (Some(own), Some(rest)) = (self.own_table(method), e.key.strip_prefix("controller."))
        {
            let top = rest.split(['.', '[']).next().unwrap_or(rest);
            if own.contains_key(top) {
                e.key = format!("controller.{}.{rest}", method.name());
            }
        }
        e
    }

    /// The configuration of `method`'s controller for `n` inputs sampled every `dt_s`: the keys
    /// given, the core's defaults for the others (the thesis values: ch. 2.8 for `monitoring`,
    /// ch. 3.4 for the switching laws), except that the reference starts at the first
    /// measurement and is not saturated unless `ramp_start` and `ramp_limit` say so (a
    /// saturation level only makes sense for a known map). Every value is checked by the
    /// controller's own constructor, and errors carry the dotted key.
    pub fn spec(&self, method: Method, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
        self.spec_of(method, n, dt_s)
            .map_err(|e| self.locate(method, e))
    }
}

impl ControllerTable {
    /// The input bounds and rate limits of `method` for `n` inputs (`lower`, `upper`,
    /// `max_rate`, each one number for every input or one per input), checked; `None` when the
    /// table gives none of them. A bound left out is open (`-inf`, `+inf`), a rate limit left
    /// out is none.
    pub fn limits(&self, method: Method, n: usize) -> Checked<Option<InputLimits>> {
        let bounds = self.bounds_of(method)?;
        InputLimits::read(bounds, n).map_err(|e| self.locate(method, e))
    }
}

/// The keys structs that carry the input bounds.
trait BoundKeys {
    /// `lower`, `upper`, `max_rate` as written.
    fn bounds(self) -> [(&'static str, Option<OneOrMany>); 3];
}

/// Checked bounds and rate limits on the plant inputs, owned; [`InputLimits::limits`] lends
/// them to the core's `step_limited`.
#[derive(Clone, Debug, PartialEq)]
pub struct InputLimits {
    /// Lower bound of each input (`-inf`: none).
    pub lower: Vec<f64>,
    /// Upper bound of each input (`+inf`: none).
    pub upper: Vec<f64>,
    /// The largest `|d theta_i / dt|` of each input (`+inf`: none); `None` for no rate limit.
    pub max_rate: Option<Vec<f64>>,
}

impl InputLimits {
    /// An open box on `n` inputs, no rate limit.
    #[must_use]
    pub fn open(n: usize) -> Self {
        Self {
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
            max_rate: None,
        }
    }

    /// Checks the three vectors as the core does ([`Limits::new`]); errors name the key
    /// (`controller.lower`, `controller.max_rate`) and the 1-based input.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>, max_rate: Option<Vec<f64>>) -> Checked<Self> {
        let limits = Self {
            lower,
            upper,
            max_rate,
        };
        Limits::new(&limits.lower, &limits.upper, limits.max_rate.as_deref())
            .map_err(limits_error)?;
        Ok(limits)
    }

    fn read(keys: [(&'static str, Option<OneOrMany>); 3], n: usize) -> Checked<Option<Self>> {
        if keys.iter().all(|(_, v)| v.is_none()) {
            return Ok(None);
        }
        let per_input = |key: &str, v: Option<OneOrMany>, default: f64| -> Checked<Vec<f64>> {
            match v {
                None => Ok(vec![default; n]),
                Some(OneOrMany::One(x)) => Ok(vec![x; n]),
                Some(OneOrMany::Many(v)) if v.len() == n => Ok(v),
                Some(OneOrMany::Many(v)) => Err(KeyError::new(
                    format!("controller.{key}"),
                    format!(
                        "has {} elements; give one per input ({n}) or a single number",
                        v.len()
                    ),
                )),
            }
        };
        let [(_, lower), (_, upper), (_, rate)] = keys;
        let lower = per_input("lower", lower, f64::NEG_INFINITY)?;
        let upper = per_input("upper", upper, f64::INFINITY)?;
        let max_rate = rate
            .map(|r| per_input("max_rate", Some(r), f64::INFINITY))
            .transpose()?;
        Self::new(lower, upper, max_rate).map(Some)
    }

    /// Number of inputs.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.lower.len()
    }

    /// The limits as the core borrows them.
    #[must_use]
    pub fn limits(&self) -> Limits<'_> {
        Limits::new(&self.lower, &self.upper, self.max_rate.as_deref()).expect("checked when built")
    }

    /// Whether every input of `theta` lies in its box.
    #[must_use]
    pub fn contains(&self, theta: &[f64]) -> bool {
        self.limits().contains(theta)
    }

    /// These limits with the box narrowed to `[lower_i, upper_i]` as well (a real plant's own
    /// bounds); the rate limits are kept.
    ///
    /// # Errors
    /// The 0-based index of the first input whose two boxes do not meet.
    pub fn intersect(&self, lower: &[f64], upper: &[f64]) -> Result<Self, usize> {
        let mut out = self.clone();
        for i in 0..out.lower.len() {
            let lo = lower.get(i).copied().unwrap_or(f64::NEG_INFINITY);
            let hi = upper.get(i).copied().unwrap_or(f64::INFINITY);
            out.lower[i] = out.lower[i].max(lo);
            out.upper[i] = out.upper[i].min(hi);
            if out.lower[i] > out.upper[i] {
                return Err(i);
            }
        }
        Ok(out)
    }
}

/// The scenario key of a [`Limits::new`] error, with the input named 1-based.
fn limits_error(e: ConfigError) -> KeyError {
    match e {
        ConfigError::InvalidElement {
            name,
            index,
            value,
            allowed,
        } => KeyError::new(
            format!("controller.{name}"),
            format!("input {}: {value} {allowed}", index + 1),
        ),
        ConfigError::LengthMismatch {
            name,
            expected,
            got,
        } => KeyError::new(
            format!("controller.{name}"),
            format!("has {got} elements; give one per input ({expected})"),
        ),
        ConfigError::NoInputs => KeyError::new("plant.x0", e.to_string()),
        other => KeyError::new("controller", other.to_string()),
    }
}

/// A method's controller, fully specified: the core configuration it is built from.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerSpec {
    /// Chapter 2.
    Monitoring(MonitoringConfig),
    /// Chapter 3, either law.
    Switching(SwitchingConfig),
    /// The gradient baseline.
    Gradient(GradientSpec),
    /// The Newton baseline.
    Newton(NewtonSpec),
    /// The monitoring function with a norm observer (arXiv 2405.15879).
    MonitoringObserver(MonitoringObserverConfig),
    /// The gradient unit-vector law (arXiv 2508.08485), on the gradient baseline's parameters.
    GradientUnitVector(GradientSpec),
    /// The Newton unit-vector law (arXiv 2508.08485), on the Newton baseline's parameters.
    NewtonUnitVector(NewtonSpec),
    /// Bounded extremum seeking.
    BoundedEs(BoundedEsConfig),
    /// A monitoring search handing over to bounded ES.
    Hybrid(HybridConfig),
}

/// [`GradientConfig`] for a number of inputs known at run time.
#[derive(Clone, Debug, PartialEq)]
pub struct GradientSpec {
    /// The configuration's scalar fields (its arrays are those of one input).
    pub config: GradientConfig<1>,
    /// Dither amplitudes `a_i`, one per input.
    pub amplitude: Vec<f64>,
    /// Dither frequencies `w_i` (rad/s), one per input.
    pub frequency: Vec<f64>,
}

/// [`NewtonConfig`] for a number of inputs known at run time.
#[derive(Clone, Debug, PartialEq)]
pub struct NewtonSpec {
    /// The configuration's scalar fields (its arrays are those of one input).
    pub config: NewtonConfig<1>,
    /// Dither amplitudes `a_i`, one per input.
    pub amplitude: Vec<f64>,
    /// Dither frequencies `w_i` (rad/s), one per input.
    pub frequency: Vec<f64>,
}

impl ControllerSpec {
    /// The goal.
    #[must_use]
    pub fn goal(&self) -> Goal {
        match self {
            Self::Monitoring(c) => c.goal,
            Self::Switching(c) => c.goal,
            Self::Gradient(g) | Self::GradientUnitVector(g) => g.config.goal,
            Self::Newton(g) | Self::NewtonUnitVector(g) => g.config.goal,
            Self::MonitoringObserver(c) => c.goal,
            Self::BoundedEs(c) => c.goal,
            Self::Hybrid(c) => c.search.goal,
        }
    }

    /// The band width `eps` of a switching law.
    #[must_use]
    pub fn epsilon(&self) -> Option<f64> {
        match self {
            Self::Switching(c) => Some(c.epsilon),
            _ => None,
        }
    }

    /// The cyclic search period `Ts` (s) of a sliding-mode method.
    #[must_use]
    pub fn period_s(&self) -> Option<f64> {
        match self {
            Self::Monitoring(c) => Some(c.period_s),
            Self::Switching(c) => Some(c.period_s),
            Self::MonitoringObserver(c) => Some(c.period_s),
            Self::Hybrid(c) => Some(c.search.period_s),
            _ => None,
        }
    }

    /// The saturation of a sliding-mode method's reference, if it has one.
    #[must_use]
    pub fn ramp_limit(&self) -> Option<f64> {
        match self {
            Self::Monitoring(c) => c.ramp_limit,
            Self::Switching(c) => c.ramp_limit,
            Self::MonitoringObserver(c) => c.ramp_limit,
            Self::Hybrid(c) => c.search.ramp_limit,
            _ => None,
        }
    }

    /// The monitoring controller's configuration, if this is one.
    #[must_use]
    pub fn monitoring(&self) -> Option<&MonitoringConfig> {
        match self {
            Self::Monitoring(c) => Some(c),
            _ => None,
        }
    }

    /// The switching controller's configuration, if this is one.
    #[must_use]
    pub fn switching(&self) -> Option<&SwitchingConfig> {
        match self {
            Self::Switching(c) => Some(c),
            _ => None,
        }
    }

    /// Builds the controller.
    pub fn build(&self) -> Checked<AnyController> {
        Ok(match self {
            Self::Monitoring(c) => {
                AnyController::Monitoring(MonitoringEsc::new(*c).map_err(config_error)?)
            }
            Self::Switching(c) => {
                let c = SwitchingEsc::new(*c).map_err(config_error)?;
                match c.config().law {
                    SwitchingLaw::SalamahOzguner => AnyController::SalamahOzguner(c),
                    SwitchingLaw::Integral { .. } => AnyController::PeriodicSwitching(c),
                }
            }
            Self::Gradient(g) => {
                let n = g.amplitude.len();
                let c =
                    with_inputs!(n, N => boxed(GradientEsc::<N>::with_inputs(g.config::<N>(), n)));
                AnyController::Gradient(Baseline(c.ok_or_else(|| inputs_error(n))??))
            }
            Self::Newton(g) => {
                let n = g.amplitude.len();
                let c =
                    with_inputs!(n, N => boxed(NewtonEsc::<N>::with_inputs(g.config::<N>(), n)));
                AnyController::Newton(Baseline(c.ok_or_else(|| inputs_error(n))??))
            }
            Self::GradientUnitVector(g) => {
                let n = g.amplitude.len();
                let c = with_inputs!(n, N => boxed(GradientUnitVectorEsc::<N>::with_inputs(g.config::<N>(), n)));
                AnyController::GradientUnitVector(Baseline(c.ok_or_else(|| inputs_error(n))??))
            }
            Self::NewtonUnitVector(g) => {
                let n = g.amplitude.len();
                let c = with_inputs!(n, N => boxed(NewtonUnitVectorEsc::<N>::with_inputs(g.config::<N>(), n)));
                AnyController::NewtonUnitVector(Baseline(c.ok_or_else(|| inputs_error(n))??))
            }
            Self::MonitoringObserver(c) => AnyController::MonitoringObserver(
                MonitoringObserverEsc::new(*c).map_err(config_error)?,
            ),
            Self::BoundedEs(c) => {
                AnyController::BoundedEs(BoundedEsc::new(*c).map_err(config_error)?)
            }
            Self::Hybrid(c) => AnyController::Hybrid(HybridEsc::new(*c).map_err(config_error)?),
        })
    }
}

/// The scenario keys of a configuration the reader built (without the time scaling, which the
/// caller adds).
impl ControllerSpec {
    /// The scenario keys that give this specification back when read: every key the method
    /// reads, with the value it took (the defaults included), except the time scaling (`eta`,
    /// `period_rule`), which the specification holds only as its product, the input bounds
    /// (held apart, in [`InputLimits`]) and keys without a value (an unsaturated reference's
    /// `ramp_limit`).
    #[must_use]
    pub fn to_keys(&self) -> Table {
        let mut t = Table::new();
        match self {
            Self::Monitoring(c) => monitoring_keys(&mut t, c),
            Self::Switching(c) => {
                t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
                reference(&mut t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
                lead_key(&mut t, c.ramp_lead);
                if let SwitchingLaw::Integral { lambda } = c.law {
                    t.insert("lambda".into(), float(lambda));
                }
                t.insert("epsilon".into(), float(c.epsilon));
                match c.modulation {
                    SwitchingModulation::Constant(rho) => {
                        t.insert("rho".into(), float(rho));
                    }
                    SwitchingModulation::Bounded { lh, delta } => {
                        t.insert(
                            "modulation".into(),
                            modulation_table([("lh", lh), ("delta", delta)]),
                        );
                    }
                }
            }
            Self::Gradient(g) | Self::GradientUnitVector(g) => {
                let c = &g.config;
                t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
                t.insert("gain".into(), float(c.gain));
                t.insert("amplitudes".into(), floats(&g.amplitude));
                t.insert("frequencies".into(), floats(&g.frequency));
                t.insert("highpass".into(), float(c.highpass));
                t.insert("lowpass".into(), lowpass_key(c.lowpass));
            }
            Self::Newton(g) | Self::NewtonUnitVector(g) => {
                let c = &g.config;
                t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
                t.insert("gain".into(), float(c.gain));
                t.insert("amplitudes".into(), floats(&g.amplitude));
                t.insert("frequencies".into(), floats(&g.frequency));
                t.insert("highpass".into(), float(c.highpass));
                t.insert("lowpass".into(), lowpass_key(c.gradient_lowpass));
                t.insert("hessian_lowpass".into(), float(c.hessian_lowpass));
                t.insert("riccati_rate".into(), float(c.riccati));
                t.insert("initial_gamma".into(), float(c.initial_gamma));
                t.insert("gamma_limit".into(), float(c.gamma_limit));
            }
            Self::MonitoringObserver(c) => {
                t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
                reference(&mut t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
                lead_key(&mut t, c.ramp_lead);
                t.insert("lambda".into(), float(c.lambda));
                t.insert("mu".into(), float(c.mu));
                monitoring_gain(&mut t, c.modulation);
                t.insert("initial_sign".into(), float(c.initial_sign));
                t.insert("observer_pole".into(), float(c.observer_pole));
                t.insert("observer_gain".into(), float(c.observer_gain));
            }
            Self::BoundedEs(c) => bounded_keys(&mut t, c),
            Self::Hybrid(c) => {
                monitoring_keys(&mut t, &c.search);
                bounded_keys(&mut t, &c.local);
                t.insert("settle_range".into(), float(c.settle_range));
                t.insert("settle_switches".into(), c.settle_switches.into());
                t.insert("settle_sweeps".into(), c.settle_sweeps.into());
                t.insert("fallback_window".into(), float(c.fallback_window_s));
                t.insert("fallback_drop".into(), float(c.fallback_drop));
            }
        }
        t
    }
}

/// `ramp_lead`, only when set (the bare ramp has no such key).
fn lead_key(t: &mut Table, lead: Option<f64>) {
    if let Some(lead) = lead {
        t.insert("ramp_lead".into(), float(lead));
    }
}

/// The monitoring function's keys of `c`.
fn monitoring_keys(t: &mut Table, c: &MonitoringConfig) {
    t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
    reference(t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
    lead_key(t, c.ramp_lead);
    t.insert("lambda".into(), float(c.lambda));
    t.insert("mu".into(), float(c.mu));
    monitoring_gain(t, c.modulation);
    t.insert("initial_sign".into(), float(c.initial_sign));
    t.insert(
        "restart".into(),
        Value::Boolean(c.restart == Restart::EveryDirection),
    );
    t.insert(
        "sign_memory".into(),
        Value::String(sign_memory_word(c.sign_memory).into()),
    );
}

/// Bounded ES's keys of `c`.
fn bounded_keys(t: &mut Table, c: &BoundedEsConfig) {
    t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
    t.insert("gain".into(), float(c.gain));
    t.insert("oscillation_size".into(), float(c.oscillation_size));
    t.insert("frequency_low".into(), float(c.frequency_low_rad_s));
    t.insert("frequency_high".into(), float(c.frequency_high_rad_s));
    t.insert("decay".into(), float(c.decay));
}

impl GradientSpec {
    /// The core configuration in arrays of capacity `N` (at least the inputs, which are the
    /// length of the spec's arrays; entries past them are zero and unused).
    #[must_use]
    pub fn config<const N: usize>(&self) -> GradientConfig<N> {
        let c = &self.config;
        GradientConfig {
            dt_s: c.dt_s,
            amplitude: array(&self.amplitude),
            frequency: array(&self.frequency),
            highpass: c.highpass,
            lowpass: c.lowpass,
            gain: c.gain,
            goal: c.goal,
            coincidence_tol: c.coincidence_tol,
        }
    }
}

impl NewtonSpec {
    /// The core configuration in arrays of capacity `N` (at least the inputs, which are the
    /// length of the spec's arrays; entries past them are zero and unused).
    #[must_use]
    pub fn config<const N: usize>(&self) -> NewtonConfig<N> {
        let c = &self.config;
        NewtonConfig {
            dt_s: c.dt_s,
            amplitude: array(&self.amplitude),
            frequency: array(&self.frequency),
            highpass: c.highpass,
            gradient_lowpass: c.gradient_lowpass,
            hessian_lowpass: c.hessian_lowpass,
            riccati: c.riccati,
            initial_gamma: c.initial_gamma,
            gamma_limit: c.gamma_limit,
            gain: c.gain,
            goal: c.goal,
            coincidence_tol: c.coincidence_tol,
        }
    }
}

/// `v` in the first entries of an array of capacity `N` (the rest zero, unused).
fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    for (ai, &vi) in a.iter_mut().zip(v) {
        *ai = vi;
    }
    a
}

type BoxedController = Box<dyn Controller + Send + Sync>;

fn boxed<C: Controller + Send + Sync + 'static>(
    c: Result<C, ConfigError>,
) -> Checked<BoxedController> {
    Ok(Box::new(c.map_err(config_error)?))
}

/// The dither baselines are not built for `n` inputs.
fn inputs_error(n: usize) -> KeyError {
    KeyError::new(
        "plant.x0",
        format!("the dither baselines run 1 to {MAX_BASELINE_INPUTS} inputs, x0 has {n}"),
    )
}

/// Calls `$body` with `$c` bound to the concrete controller inside an [`AnyController`], so the
/// loop is monomorphized per controller type (methods of one type share the instance).
#[macro_export]
#[doc(hidden)]
macro_rules! with_controller {
    ($any:expr, $c:ident => $body:expr) => {
        $crate::__core::for_each_method!($crate::__controller_arms!($any, $c => $body))
    };
}

/// The arms of [`with_controller!`], one per method of the registry.
#[macro_export]
#[doc(hidden)]
macro_rules! __controller_arms {
    (($any:expr, $c:ident => $body:expr) $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        match $any {
            $($crate::methods::AnyController::$variant($c) => $body,)*
        }
    };
}

impl AnyController {
    /// The controller inside, if it is a `C`.
    pub fn take<C: 'static>(self) -> Option<C> {
        with_controller!(self, c => {
            let mut slot = Some(c);
            (&mut slot as &mut dyn std::any::Any)
                .downcast_mut::<Option<C>>()
                .and_then(Option::take)
        })
    }
}

/// A dither-based controller (a baseline or a unit-vector law) of any input count.
pub struct Baseline(BoxedController);

impl std::fmt::Debug for Baseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Baseline(n = {})", self.0.inputs())
    }
}

impl Controller for Baseline {
    fn inputs(&self) -> usize {
        self.0.inputs()
    }
    fn dt_s(&self) -> f64 {
        self.0.dt_s()
    }
    #[inline]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.0.step(y, theta, u)
    }
    #[inline]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        self.0.step_limited(y, theta, u, limits)
    }
    fn reset(&mut self) {
        self.0.reset();
    }
    fn state_len(&self) -> usize {
        self.0.state_len()
    }
    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        self.0.save_state(out)
    }
    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        self.0.restore_state(words)
    }
}

/// The scenario key that a core parameter name comes from.
fn scenario_key(name: &str) -> String {
    match name {
        "dt" => "dt".into(),
        "lh" | "gamma" | "delta" => format!("controller.modulation.{name}"),
        "amplitude" => "controller.amplitudes".into(),
        "frequency" => "controller.frequencies".into(),
        "riccati" => "controller.riccati_rate".into(),
        "gradient_lowpass" => "controller.lowpass".into(),
        other => format!("controller.{other}"),
    }
}

fn config_error(e: ConfigError) -> KeyError {
    let key = match e {
        ConfigError::NotFinite { name }
        | ConfigError::NotPositive { name, .. }
        | ConfigError::OutOfRange { name, .. }
        | ConfigError::InvalidElement { name, .. } => scenario_key(name),
        ConfigError::NoInputs => "plant.x0".into(),
        ConfigError::DitherCoincidence { .. } => "controller.frequencies".into(),
        _ => "controller".into(),
    };
    KeyError::new(key, e.to_string())
}

/// The time scaling `(eta, period rule)` of ch. 4 (Remark 3, eq. 4.19); `eta = 1` by default,
/// no scaling.
fn time_scaling(eta: Option<f64>, rule: Option<PeriodRuleKey>) -> Checked<(f64, PeriodRule)> {
    let eta = eta.unwrap_or(1.0);
    if !(eta.is_finite() && eta > 0.0 && eta <= 1e6) {
        return Err(KeyError::new(
            "controller.eta",
            format!("must be a finite number in (0, 1e6], got {eta}"),
        ));
    }
    Ok((eta, rule.map_or(PeriodRule::default(), Into::into)))
}

fn both_rho() -> KeyError {
    KeyError::new(
        "controller.rho",
        "give either a constant `rho` or a [controller.modulation] table, not both",
    )
}

fn missing(key: &str, method: Method) -> KeyError {
    KeyError::new(
        format!("controller.modulation.{key}"),
        format!("missing: the {method} modulation function needs `{key}` (> 0)"),
    )
}

/// `rho` (a constant gain) or a `modulation` table (eq. 2.17's bounded gain), not both; neither
/// gives the method's default.
fn monitoring_modulation(
    rho: Option<f64>,
    modulation: Option<ModulationKeys>,
    default: MonitoringModulation,
    method: Method,
) -> Checked<MonitoringModulation> {
    Ok(match (rho, modulation) {
        (Some(_), Some(_)) => return Err(both_rho()),
        (Some(rho), None) => MonitoringModulation::Constant(rho),
        (None, None) => default,
        (None, Some(m)) => MonitoringModulation::Bounded {
            lh: m.lh.ok_or_else(|| missing("lh", method))?,
            gamma: m.gamma.ok_or_else(|| missing("gamma", method))?,
        },
    })
}

fn monitoring(k: MonitoringKeys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
    let d = MonitoringConfig::thesis_ch2_8(n);
    monitoring_config(k, n, dt_s, d, Method::Monitoring).map(ControllerSpec::Monitoring)
}

/// The monitoring function's configuration from its keys over the defaults `d`, checked as
/// written and then time scaled (for `method`'s messages).
fn monitoring_config(
    k: MonitoringKeys,
    n: usize,
    dt_s: f64,
    d: MonitoringConfig,
    method: Method,
) -> Checked<MonitoringConfig> {
    let modulation = monitoring_modulation(k.rho, k.modulation, d.modulation, method)?;
    let (eta, rule) = time_scaling(k.eta, k.period_rule)?;
    let cfg = MonitoringConfig {
        inputs: n,
        dt_s,
        period_s: k.period.unwrap_or(d.period_s),
        ramp: k.ramp.unwrap_or(d.ramp),
        ramp_start: k.ramp_start,
        ramp_limit: k.ramp_limit,
        ramp_lead: k.ramp_lead,
        lambda: k.lambda.unwrap_or(d.lambda),
        mu: k.mu.unwrap_or(d.mu),
        modulation,
        goal: k.goal.map_or(d.goal, Into::into),
        initial_sign: k.initial_sign.unwrap_or(d.initial_sign),
        restart: match k.restart {
            None => d.restart,
            Some(true) => Restart::EveryDirection,
            Some(false) => Restart::Never,
        },
        sign_memory: k.sign_memory.map_or(d.sign_memory, Into::into),
    };
    // Check the parameters as written, so errors name the file's values; then scale.
    MonitoringEsc::new(cfg).map_err(config_error)?;
    let cfg = if eta == 1.0 {
        cfg
    } else {
        cfg.time_scaled(eta, rule)
    };
    MonitoringEsc::new(cfg).map_err(config_error)?;
    Ok(cfg)
}

fn switching(method: Method, k: SwitchingKeys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
    let d = SwitchingConfig::thesis_ch3_4(n);
    let law = if method == Method::SalamahOzguner {
        SwitchingLaw::SalamahOzguner
    } else {
        SwitchingLaw::Integral {
            lambda: k.lambda.unwrap_or(match d.law {
                SwitchingLaw::Integral { lambda } => lambda,
                SwitchingLaw::SalamahOzguner => 0.0,
            }),
        }
    };
    let modulation = match (k.rho, k.modulation) {
        (Some(_), Some(_)) => return Err(both_rho()),
        (Some(rho), None) => SwitchingModulation::Constant(rho),
        (None, None) => d.modulation,
        (None, Some(m)) => SwitchingModulation::Bounded {
            lh: m.lh.ok_or_else(|| missing("lh", method))?,
            delta: m.delta.ok_or_else(|| missing("delta", method))?,
        },
    };
    let (eta, rule) = time_scaling(k.eta, k.period_rule)?;
    let cfg = SwitchingConfig {
        inputs: n,
        dt_s,
        period_s: k.period.unwrap_or(d.period_s),
        ramp: k.ramp.unwrap_or(d.ramp),
        ramp_start: k.ramp_start,
        ramp_limit: k.ramp_limit,
        ramp_lead: k.ramp_lead,
        epsilon: k.epsilon.unwrap_or(d.epsilon),
        law,
        modulation,
        goal: k.goal.map_or(d.goal, Into::into),
    };
    SwitchingEsc::new(cfg).map_err(config_error)?;
    let cfg = if eta == 1.0 {
        cfg
    } else {
        cfg.time_scaled(eta, rule)
    };
    SwitchingEsc::new(cfg).map_err(config_error)?;
    Ok(ControllerSpec::Switching(cfg))
}

/// The dither amplitudes and frequencies for `n` inputs: the keys given, or the core's
/// defaults for `N = n`.
fn dither_arrays(
    amplitudes: Option<OneOrMany>,
    frequencies: Option<Vec<f64>>,
    n: usize,
    default: (Vec<f64>, Vec<f64>),
) -> Checked<(Vec<f64>, Vec<f64>)> {
    let amplitude = match amplitudes {
        None => default.0,
        Some(OneOrMany::One(a)) => vec![a; n],
        Some(OneOrMany::Many(v)) if v.len() == n => v,
        Some(OneOrMany::Many(v)) => {
            return Err(KeyError::new(
                "controller.amplitudes",
                format!(
                    "has {} elements; give one per input ({n}) or a single number",
                    v.len()
                ),
            ))
        }
    };
    let frequency = match frequencies {
        None => default.1,
        Some(v) if v.len() == n => v,
        Some(v) => {
            return Err(KeyError::new(
                "controller.frequencies",
                format!("has {} elements; give one per input ({n})", v.len()),
            ))
        }
    };
    Ok((amplitude, frequency))
}

/// `lowpass = 0` turns the low-pass off.
fn lowpass(key: Option<f64>, default: Option<f64>) -> Option<f64> {
    match key {
        None => default,
        Some(0.0) => None,
        Some(w) => Some(w),
    }
}

fn gradient(
    k: GradientKeys,
    n: usize,
    dt_s: f64,
    d: GradientConfig<1>,
    variant: fn(GradientSpec) -> ControllerSpec,
) -> Checked<ControllerSpec> {
    if !(1..=MAX_BASELINE_INPUTS).contains(&n) {
        return Err(inputs_error(n));
    }
    let defaults = GradientConfig::<MAX_BASELINE_INPUTS>::for_inputs(n);
    let (amplitude, frequency) = dither_arrays(
        k.amplitudes,
        k.frequencies,
        n,
        (
            defaults.amplitude[..n].to_vec(),
            defaults.frequency[..n].to_vec(),
        ),
    )?;
    let spec = GradientSpec {
        config: GradientConfig {
            dt_s,
            highpass: k.highpass.unwrap_or(d.highpass),
            lowpass: lowpass(k.lowpass, d.lowpass),
            gain: k.gain.unwrap_or(d.gain),
            goal: k.goal.map_or(d.goal, Into::into),
            coincidence_tol: defaults.coincidence_tol,
            ..d
        },
        amplitude,
        frequency,
    };
    let spec = variant(spec);
    spec.build()?;
    Ok(spec)
}

fn newton(
    k: NewtonKeys,
    n: usize,
    dt_s: f64,
    d: NewtonConfig<1>,
    variant: fn(NewtonSpec) -> ControllerSpec,
) -> Checked<ControllerSpec> {
    if !(1..=MAX_BASELINE_INPUTS).contains(&n) {
        return Err(inputs_error(n));
    }
    let defaults = NewtonConfig::<MAX_BASELINE_INPUTS>::for_inputs(n);
    let (amplitude, frequency) = dither_arrays(
        k.amplitudes,
        k.frequencies,
        n,
        (
            defaults.amplitude[..n].to_vec(),
            defaults.frequency[..n].to_vec(),
        ),
    )?;
    let spec = NewtonSpec {
        config: NewtonConfig {
            dt_s,
            highpass: k.highpass.unwrap_or(d.highpass),
            gradient_lowpass: lowpass(k.lowpass, d.gradient_lowpass),
            hessian_lowpass: k.hessian_lowpass.unwrap_or(d.hessian_lowpass),
            riccati: k.riccati_rate.unwrap_or(d.riccati),
            initial_gamma: k.initial_gamma.unwrap_or(d.initial_gamma),
            gamma_limit: k.gamma_limit.unwrap_or(d.gamma_limit),
            gain: k.gain.unwrap_or(d.gain),
            goal: k.goal.map_or(d.goal, Into::into),
            coincidence_tol: defaults.coincidence_tol,
            ..d
        },
        amplitude,
        frequency,
    };
    let spec = variant(spec);
    spec.build()?;
    Ok(spec)
}

/// `monitoring-observer`: the ch. 2.8 values and the core's observer defaults
/// ([`MonitoringObserverConfig::thesis_ch2_8`]), the reference unsaturated unless told, and
/// the ch. 4 time scaling by `eta`.
fn observer(k: ObserverKeys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
    let d = MonitoringObserverConfig::thesis_ch2_8(n);
    let modulation = monitoring_modulation(
        k.rho,
        k.modulation,
        d.modulation,
        Method::MonitoringObserver,
    )?;
    let (eta, rule) = time_scaling(k.eta, k.period_rule)?;
    let cfg = MonitoringObserverConfig {
        inputs: n,
        dt_s,
        period_s: k.period.unwrap_or(d.period_s),
        ramp: k.ramp.unwrap_or(d.ramp),
        ramp_start: k.ramp_start,
        ramp_limit: k.ramp_limit,
        ramp_lead: k.ramp_lead,
        lambda: k.lambda.unwrap_or(d.lambda),
        mu: k.mu.unwrap_or(d.mu),
        modulation,
        observer_pole: k.observer_pole.unwrap_or(d.observer_pole),
        observer_gain: k.observer_gain.unwrap_or(d.observer_gain),
        goal: k.goal.map_or(d.goal, Into::into),
        initial_sign: k.initial_sign.unwrap_or(d.initial_sign),
    };
    MonitoringObserverEsc::new(cfg).map_err(config_error)?;
    let cfg = if eta == 1.0 {
        cfg
    } else {
        cfg.time_scaled(eta, rule)
    };
    MonitoringObserverEsc::new(cfg).map_err(config_error)?;
    Ok(ControllerSpec::MonitoringObserver(cfg))
}

/// `bounded-es`: Xopt's defaults with its dither layout at the scenario's `dt`
/// ([`BoundedEsConfig::at_dt`]), maximizing unless told.
fn bounded(k: BoundedKeys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
    let d = BoundedEsConfig {
        goal: Goal::Max,
        ..BoundedEsConfig::at_dt(n, dt_s)
    };
    let cfg = bounded_config(k, d);
    BoundedEsc::new(cfg).map_err(config_error)?;
    Ok(ControllerSpec::BoundedEs(cfg))
}

/// Bounded ES's configuration from its keys over the defaults `d` (unchecked).
fn bounded_config(k: BoundedKeys, d: BoundedEsConfig) -> BoundedEsConfig {
    BoundedEsConfig {
        gain: k.gain.unwrap_or(d.gain),
        oscillation_size: k.oscillation_size.unwrap_or(d.oscillation_size),
        frequency_low_rad_s: k.frequency_low.unwrap_or(d.frequency_low_rad_s),
        frequency_high_rad_s: k.frequency_high.unwrap_or(d.frequency_high_rad_s),
        decay: k.decay.unwrap_or(d.decay),
        goal: k.goal.map_or(d.goal, Into::into),
        ..d
    }
}

/// The fewest steps of `dt` the hybrid's default period gives each input's sub-interval.
const HYBRID_MIN_STEPS_PER_INPUT: f64 = 4.0;
/// The fewest steps the hybrid's default fall-back window spans: one period of bounded ES's
/// fastest default dither (ten steps), so the window's best is not a dither's trough.
const HYBRID_MIN_WINDOW_STEPS: f64 = 10.0;

/// `hybrid`: the search's keys read as `monitoring`'s over [`HybridConfig::ch2_8`]'s search
/// (no time scaling: the local law would not follow it), the local law's as `bounded-es`'s
/// over its local law, with the search's goal; then the detector's and fall-back's keys, whose
/// defaults are [`HybridConfig::new`]'s (so `fallback_drop` follows `mu`). The default period,
/// `0.005 n` s, is raised to [`HYBRID_MIN_STEPS_PER_INPUT`] steps per input when `dt` is
/// coarser than 1.25 ms, and the default `fallback_window`, 0.01 s, to
/// [`HYBRID_MIN_WINDOW_STEPS`] steps when `dt` is coarser than 1 ms (at 1 ms and finer both
/// are the core's, bit for bit).
fn hybrid(k: HybridKeys, n: usize, dt_s: f64) -> Checked<ControllerSpec> {
    let mut d = HybridConfig::ch2_8(n);
    d.search.period_s = d
        .search
        .period_s
        .max(n as f64 * HYBRID_MIN_STEPS_PER_INPUT * dt_s);
    let search = monitoring_config(
        keys_from!(k => MonitoringKeys {
            goal, period, ramp, ramp_start, ramp_limit, ramp_lead, lambda, mu, rho, initial_sign,
            modulation, restart, sign_memory; unset eta, period_rule, lower, upper, max_rate
        }),
        n,
        dt_s,
        d.search,
        Method::Hybrid,
    )?;
    let local = bounded_config(
        keys_from!(k => BoundedKeys {
            gain, oscillation_size, frequency_low, frequency_high, decay;
            unset goal, lower, upper, max_rate
        }),
        BoundedEsConfig {
            gain: d.local.gain,
            oscillation_size: d.local.oscillation_size,
            goal: search.goal,
            ..BoundedEsConfig::at_dt(n, dt_s)
        },
    );
    BoundedEsc::new(local).map_err(config_error)?;
    let base = HybridConfig::new(search, local);
    let cfg = HybridConfig {
        settle_range: k.settle_range.unwrap_or(base.settle_range),
        settle_switches: k.settle_switches.unwrap_or(base.settle_switches),
        settle_sweeps: k.settle_sweeps.unwrap_or(base.settle_sweeps),
        fallback_window_s: k
            .fallback_window
            .unwrap_or(base.fallback_window_s.max(HYBRID_MIN_WINDOW_STEPS * dt_s)),
        fallback_drop: k.fallback_drop.unwrap_or(base.fallback_drop),
        ..base
    };
    HybridEsc::new(cfg).map_err(config_error)?;
    Ok(ControllerSpec::Hybrid(cfg))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(method: Method, extra: &[(&str, Value)]) -> ControllerTable {
        let mut t = Table::new();
        t.insert("method".into(), Value::String(method.name().into()));
        for (k, v) in extra {
            t.insert((*k).into(), v.clone());
        }
        ControllerTable::from_table(t).expect("a valid table")
    }

    #[test]
    fn every_method_builds_its_own_variant_and_its_keys_give_its_spec_back() {
        for method in Method::ALL {
            for n in [1, 2, 9] {
                let spec = table(method, &[]).spec(method, n, 1e-4).unwrap();
                let any = spec.build().unwrap();
                let built = with_controller!(&any, c => c.inputs());
                assert_eq!(built, n, "{method}");
                // The variant is the method's own, so a run records the right method.
                let variant = format!("{any:?}");
                assert!(
                    variant.starts_with(&format!("{method:?}(")),
                    "{method}: {variant}"
                );
                let mut keys = spec.to_keys();
                keys.insert("method".into(), Value::String(method.name().into()));
                let again = ControllerTable::from_table(keys)
                    .unwrap()
                    .spec(method, n, 1e-4)
                    .unwrap();
                assert_eq!(again, spec, "{method} at {n} inputs");
            }
        }
    }

    #[test]
    fn the_reference_lead_is_read_written_back_and_refused_out_of_range() {
        for method in [
            Method::Monitoring,
            Method::MonitoringObserver,
            Method::PeriodicSwitching,
            Method::SalamahOzguner,
            Method::Hybrid,
        ] {
            let spec = table(method, &[("ramp_lead", Value::Float(2.0))])
                .spec(method, 2, 1e-4)
                .unwrap();
            let mut keys = spec.to_keys();
            assert_eq!(keys.get("ramp_lead"), Some(&Value::Float(2.0)), "{method}");
            keys.insert("method".into(), Value::String(method.name().into()));
            let again = ControllerTable::from_table(keys)
                .unwrap()
                .spec(method, 2, 1e-4)
                .unwrap();
            assert_eq!(again, spec, "{method}");
            assert_ne!(spec, table(method, &[]).spec(method, 2, 1e-4).unwrap());
            // Unset, no key is written.
            let bare = table(method, &[]).spec(method, 2, 1e-4).unwrap();
            assert!(bare.to_keys().get("ramp_lead").is_none(), "{method}");
            let err = table(method, &[("ramp_lead", Value::Float(0.0))])
                .spec(method, 2, 1e-4)
                .unwrap_err();
            assert!(format!("{err}").contains("ramp_lead"), "{method}: {err}");
        }
    }

    #[test]
    fn the_hybrid_s_default_period_gives_each_input_a_few_steps_at_a_coarse_dt() {
        // At Xopt's step (10 inputs, dt = 0.359 s) the default 0.005 n = 0.05 s would be a
        // sub-interval shorter than one step: the default is raised to 4 steps per input.
        let spec = table(Method::Hybrid, &[])
            .spec(Method::Hybrid, 10, 0.359)
            .unwrap();
        let ControllerSpec::Hybrid(c) = spec else {
            panic!("a hybrid spec")
        };
        assert!(
            (c.search.period_s - 10.0 * 4.0 * 0.359).abs() < 1e-12,
            "{}",
            c.search.period_s
        );
        // Up to dt = 1e-3 the default is the core's 0.005 n, bit for bit.
        for (n, dt) in [(1, 1e-3), (2, 1e-4), (32, 1e-3), (100, 1e-3), (10, 1e-3)] {
            let ControllerSpec::Hybrid(c) = table(Method::Hybrid, &[])
                .spec(Method::Hybrid, n, dt)
                .unwrap()
            else {
                panic!("a hybrid spec")
            };
            let core = HybridConfig::ch2_8(n).search.period_s;
            assert_eq!(
                c.search.period_s.to_bits(),
                core.to_bits(),
                "n = {n}, dt = {dt}"
            );
        }
        // A period given is kept, and one too short is still refused naming the key.
        let err = table(Method::Hybrid, &[("period", Value::Float(0.05))])
            .spec(Method::Hybrid, 10, 0.359)
            .unwrap_err();
        assert!(format!("{err}").contains("period"), "{err}");
    }

    #[test]
    fn a_controller_is_taken_out_only_as_its_own_type() {
        let any = table(Method::SalamahOzguner, &[])
            .spec(Method::SalamahOzguner, 2, 1e-4)
            .unwrap()
            .build()
            .unwrap();
        assert!(matches!(any, AnyController::SalamahOzguner(_)));
        let any = table(Method::Gradient, &[])
            .spec(Method::Gradient, 2, 1e-4)
            .unwrap()
            .build()
            .unwrap();
        let Some(b) = any.take::<Baseline>() else {
            panic!("a gradient controller is a baseline");
        };
        assert_eq!(b.inputs(), 2);
        let any = table(Method::Monitoring, &[("mu", Value::Float(0.2))])
            .spec(Method::Monitoring, 3, 1e-4)
            .unwrap()
            .build()
            .unwrap();
        assert!(any.take::<SwitchingEsc>().is_none());
    }
}
