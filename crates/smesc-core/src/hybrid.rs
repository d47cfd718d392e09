//! A hybrid controller: the monitoring-function search of ch. 2 finds the extremum's
//! neighbourhood, bounded extremum seeking (Scheinker) finishes locally, and the search takes
//! over again when the output drops.
//!
//! The sliding-mode search is global in the sense of ch. 2 (it passes local extrema whose basin
//! is narrower than its cycle) but ends in a limit cycle as wide as that basin; the dither law
//! converges fast and closely, but only from inside the basin. The hybrid runs the first until
//! its own cycle says it is near an extremum, then the second.

use crate::error::{positive, ConfigError};
use crate::limits::Limits;
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{
    BoundedEsConfig, BoundedEsc, Controller, Fault, MonitoringConfig, MonitoringEsc, Step,
};

/// Which law a [`HybridEsc`] is running.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HybridPhase {
    /// The monitoring-function search (ch. 2), with its detector of nearness watching.
    Search = 0,
    /// The bounded-ES local law, with the output watched for a drop.
    Local = 1,
}

/// Parameters of [`HybridEsc`]; [`HybridConfig::new`] states the defaults of the detector and
/// of the fall-back, and every field is checked by [`HybridEsc::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridConfig {
    /// The search. Its `inputs`, `dt_s` and `goal` are the hybrid's.
    pub search: MonitoringConfig,
    /// The local law; `inputs`, `dt_s` and `goal` must equal the search's.
    pub local: BoundedEsConfig,
    /// The detector's width (> 0, in the units of `theta`): a direction has settled in a
    /// sub-interval when its input's range over that sub-interval is at most this.
    pub settle_range: f64,
    /// The detector's reversals (>= 1): a settled direction also switched its sign estimate at
    /// least this many times in its sub-interval.
    pub settle_switches: u32,
    /// The detector's persistence (>= 1): the search hands over after this many consecutive
    /// full sweeps in which every direction settled.
    pub settle_sweeps: u32,
    /// The fall-back's window (s, >= `dt`): the local law's output is judged by its best value
    /// over consecutive windows of this length.
    pub fallback_window_s: f64,
    /// The fall-back's margin (> 0, in the units of `y`): the search takes over again when the
    /// best output of a window is worse than the best since the hand-over by more than this.
    pub fallback_drop: f64,
}

impl HybridConfig {
    /// The search and the local law given, with the detector and fall-back defaults:
    /// `settle_range = 0.7`, `settle_switches = 2`, `settle_sweeps = 1`,
    /// `fallback_window_s = 0.01`, `fallback_drop = search.mu`.
    #[must_use]
    pub fn new(search: MonitoringConfig, local: BoundedEsConfig) -> Self {
        Self {
            search,
            local,
            settle_range: 0.7,
            settle_switches: 2,
            settle_sweeps: 1,
            fallback_window_s: 0.01,
            fallback_drop: search.mu,
        }
    }

    /// The settings measured on the thesis' ch. 2.8 map (`docs/methods.md`, "Hybrid"), for `n`
    /// inputs at `dt = 1e-4`: a coarse search (the ch. 2.8 values with `mu = 1`, a constant
    /// `rho = 300`, `ramp = 600`, `lambda = 5`, an unsaturated reference, and the period
    /// `n D / (2 rho)` for the box width `D = 3`, `0.005 n` s: 0.01 s at two inputs)
    /// handing over to bounded ES at Xopt's layout for that `dt` with `k = 5`, `a = 0.05`, both
    /// maximizing; the detector's and fall-back's defaults of [`HybridConfig::new`].
    #[must_use]
    pub fn ch2_8(n: usize) -> Self {
        let search = MonitoringConfig {
            modulation: crate::MonitoringModulation::Constant(300.0),
            mu: 1.0,
            ramp: 600.0,
            lambda: 5.0,
            period_s: 0.005 * n as f64,
            ramp_limit: None,
            ..MonitoringConfig::thesis_ch2_8(n)
        };
        let local = BoundedEsConfig {
            gain: 5.0,
            oscillation_size: 0.05,
            goal: search.goal,
            ..BoundedEsConfig::at_dt(n, search.dt_s)
        };
        Self::new(search, local)
    }
}

/// Global search then local finish (`docs/methods.md`, "Hybrid"). Each step, in the
/// [`HybridPhase::Search`] phase:
///
/// 1. a [`MonitoringEsc`] step;
/// 2. the detector keeps, for the active direction's sub-interval, the range of its input and
///    the number of switchings of the sign estimate. At the end of a full sweep of the `n`
///    directions, the sweep is settled if every direction's range was at most `settle_range`
///    with at least `settle_switches` switchings; after `settle_sweeps` settled sweeps in a
///    row, the next step is the local law's;
///
/// in the [`HybridPhase::Local`] phase:
///
/// 1. a [`BoundedEsc`] step, from the input where the search left it, with the dither's phase
///    and amplitude restarted (`t = 0`, `A = 1`);
/// 2. the best output (in the goal's sense) since the hand-over and over the current window of
///    `fallback_window_s` are kept; at each window's end, if the window's best is worse than
///    the best since the hand-over by more than `fallback_drop`, the next step is the search's,
///    restarted from its initial state at the current input (its ramp from the current `y`
///    unless `ramp_start` fixes it).
///
/// The [`Step`] is the active law's, with `t_s` the hybrid's own clock and, in the local
/// phase, `sign = 0` (the search's `sign` is its estimate `U`, always `+1` or `-1`; a refused
/// step, which carries its fault, reports 0 too), so a trace tells the phases apart;
/// `direction_changed` is set at the first step of each phase.
#[derive(Clone, Debug)]
pub struct HybridEsc {
    config: HybridConfig,
    fingerprint: u64,
    window_steps: u64,
    search: MonitoringEsc,
    local: BoundedEsc,
    k: u64,
    phase: HybridPhase,
    /// Whether the search has stepped since it (re)started: its first step begins the
    /// detector's first sub-interval and ends none.
    begun: bool,
    /// The active direction's input range and switchings in its sub-interval so far.
    lo: f64,
    hi: f64,
    switches: u64,
    /// Whether every direction of the current sweep settled so far.
    sweep_settled: bool,
    /// Consecutive settled sweeps.
    settled_sweeps: u64,
    /// Best output (times the goal's sense) since the hand-over, and in the current window.
    best: f64,
    window_best: f64,
    window_count: u64,
}

/// The code of the hybrid's snapshots.
const KIND: Kind = Kind(9);

/// Words of the hybrid's own state: step count, phase, six of the detector, three of the
/// fall-back.
const OWN_WORDS: usize = 11;

impl HybridEsc {
    /// Words of a snapshot ([`Controller::save_state`]): the frame (tag, inputs, configuration
    /// fingerprint, checksum), the step count, the phase, the detector (started, range, switchings,
    /// sweep flag, settled sweeps), the fall-back (best outputs and window count), then the
    /// search's and the local law's own snapshots, each with its frame.
    pub const STATE_LEN: usize =
        FRAME_WORDS + OWN_WORDS + MonitoringEsc::STATE_LEN + BoundedEsc::STATE_LEN;

    /// Builds the controller. Refused, in this order: a local law of other `inputs`, `dt` or
    /// `goal` than the search (named `local.inputs`, `local.dt`, `local.goal`); any parameter
    /// of the search ([`MonitoringEsc::new`]) or of the local law ([`BoundedEsc::new`]); a
    /// `settle_range` or `fallback_drop` that is not finite and > 0; `settle_switches` or
    /// `settle_sweeps` of 0; a `fallback_window_s` that is not finite or is below `dt`.
    pub fn new(config: HybridConfig) -> Result<Self, ConfigError> {
        let (s, l) = (&config.search, &config.local);
        if l.inputs != s.inputs {
            return Err(ConfigError::LengthMismatch {
                name: "local.inputs",
                expected: s.inputs,
                got: l.inputs,
            });
        }
        if l.dt_s.to_bits() != s.dt_s.to_bits() {
            return Err(ConfigError::OutOfRange {
                name: "local.dt",
                value: l.dt_s,
                allowed: "must equal the search's dt",
            });
        }
        if l.goal != s.goal {
            return Err(ConfigError::OutOfRange {
                name: "local.goal",
                value: l.goal.sense(),
                allowed: "must equal the search's goal (1 maximize, -1 minimize)",
            });
        }
        let search = MonitoringEsc::new(config.search)?;
        let local = BoundedEsc::new(config.local)?;
        positive("settle_range", config.settle_range)?;
        if config.settle_switches == 0 {
            return Err(ConfigError::OutOfRange {
                name: "settle_switches",
                value: 0.0,
                allowed: "must be at least 1",
            });
        }
        if config.settle_sweeps == 0 {
            return Err(ConfigError::OutOfRange {
                name: "settle_sweeps",
                value: 0.0,
                allowed: "must be at least 1",
            });
        }
        positive("fallback_window", config.fallback_window_s)?;
        if config.fallback_window_s < s.dt_s {
            return Err(ConfigError::OutOfRange {
                name: "fallback_window",
                value: config.fallback_window_s,
                allowed: "must be at least one step dt",
            });
        }
        positive("fallback_drop", config.fallback_drop)?;
        let window = config.fallback_window_s / s.dt_s;
        // At most 2^53 steps: a window longer than any run is as good as none.
        let window_steps = if window < 9.0e15 {
            (libm::ceil(window - 1e-9) as u64).max(1)
        } else {
            1 << 53
        };
        let mut h = Fnv::new();
        h.word(sub_fingerprint(&search))
            .word(sub_fingerprint(&local))
            .f64(config.settle_range)
            .word(u64::from(config.settle_switches))
            .word(u64::from(config.settle_sweeps))
            .f64(config.fallback_window_s)
            .f64(config.fallback_drop);
        Ok(Self {
            fingerprint: h.finish(),
            window_steps,
            config,
            search,
            local,
            k: 0,
            phase: HybridPhase::Search,
            begun: false,
            lo: 0.0,
            hi: 0.0,
            switches: 0,
            sweep_settled: true,
            settled_sweeps: 0,
            best: f64::NEG_INFINITY,
            window_best: f64::NEG_INFINITY,
            window_count: 0,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &HybridConfig {
        &self.config
    }

    /// The law the next step will run.
    #[must_use]
    pub fn phase(&self) -> HybridPhase {
        self.phase
    }

    /// Starts the search afresh at the caller's input, with a clean detector and fall-back, so
    /// a snapshot taken in the search holds the same words however the search began.
    fn enter_search(&mut self) {
        self.phase = HybridPhase::Search;
        self.search.reset();
        self.begun = false;
        self.lo = 0.0;
        self.hi = 0.0;
        self.switches = 0;
        self.sweep_settled = true;
        self.settled_sweeps = 0;
        self.best = f64::NEG_INFINITY;
        self.window_best = f64::NEG_INFINITY;
        self.window_count = 0;
    }

    /// Starts the local law at the caller's input, with its dither restarted.
    fn enter_local(&mut self) {
        self.phase = HybridPhase::Local;
        self.local.reset();
        self.best = f64::NEG_INFINITY;
        self.window_best = f64::NEG_INFINITY;
        self.window_count = 0;
    }

    /// The detector, after a search step that moved the inputs to `theta`.
    fn watch_search(&mut self, step: &Step, theta: &[f64]) {
        let x = theta.get(step.direction).copied().unwrap_or(0.0);
        if step.direction_changed {
            if self.begun {
                let settled = self.hi - self.lo <= self.config.settle_range
                    && self.switches >= u64::from(self.config.settle_switches);
                self.sweep_settled &= settled;
                if step.direction == 0 {
                    if self.sweep_settled {
                        self.settled_sweeps += 1;
                    } else {
                        self.settled_sweeps = 0;
                    }
                    self.sweep_settled = true;
                }
            }
            self.lo = x;
            self.hi = x;
            self.switches = 0;
        }
        if x < self.lo {
            self.lo = x;
        }
        if x > self.hi {
            self.hi = x;
        }
        if step.switched {
            self.switches += 1;
        }
        self.begun = true;
        if self.settled_sweeps >= u64::from(self.config.settle_sweeps) {
            self.enter_local();
        }
    }

    /// The fall-back, after a local step that measured `y`.
    fn watch_local(&mut self, y: f64) {
        let v = self.config.search.goal.sense() * y;
        if v > self.best {
            self.best = v;
        }
        if v > self.window_best {
            self.window_best = v;
        }
        self.window_count += 1;
        if self.window_count >= self.window_steps {
            if self.window_best < self.best - self.config.fallback_drop {
                self.enter_search();
            } else {
                self.window_best = f64::NEG_INFINITY;
                self.window_count = 0;
            }
        }
    }

    fn advance(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: Option<&Limits<'_>>,
    ) -> Step {
        let t_s = self.k as f64 * self.config.search.dt_s;
        let phase = self.phase;
        let mut step = match (phase, limits) {
            (HybridPhase::Search, None) => self.search.step(y, theta, u),
            (HybridPhase::Search, Some(l)) => self.search.step_limited(y, theta, u, l),
            (HybridPhase::Local, None) => self.local.step(y, theta, u),
            (HybridPhase::Local, Some(l)) => self.local.step_limited(y, theta, u, l),
        };
        step.t_s = t_s;
        if let Some(Fault::WrongLength { .. }) = step.fault {
            return step;
        }
        self.k = self.k.wrapping_add(1);
        match phase {
            HybridPhase::Search => {
                self.watch_search(&step, theta);
            }
            HybridPhase::Local => {
                step.sign = 0.0;
                if step.fault.is_none() {
                    self.watch_local(y);
                }
            }
        }
        step
    }
}

/// The configuration fingerprint a fresh controller's snapshot carries (its third word).
fn sub_fingerprint<C: Controller>(c: &C) -> u64 {
    let mut words = [0u64; MonitoringEsc::STATE_LEN + BoundedEsc::STATE_LEN];
    match c.save_state(&mut words) {
        Ok(_) => words.get(2).copied().unwrap_or(0),
        Err(_) => 0,
    }
}

impl Controller for HybridEsc {
    fn inputs(&self) -> usize {
        self.config.search.inputs
    }

    fn dt_s(&self) -> f64 {
        self.config.search.dt_s
    }

    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.advance(y, theta, u, None)
    }

    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        self.advance(y, theta, u, Some(limits))
    }

    fn reset(&mut self) {
        self.k = 0;
        self.enter_search();
        self.local.reset();
    }

    fn state_len(&self) -> usize {
        Self::STATE_LEN
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let mut w = Writer::begin(
            out,
            Self::STATE_LEN,
            KIND,
            self.config.search.inputs,
            self.fingerprint,
        )?;
        w.u64(self.k);
        w.u64(self.phase as u64);
        w.bool(self.begun);
        w.f64(self.lo);
        w.f64(self.hi);
        w.u64(self.switches);
        w.bool(self.sweep_settled);
        w.u64(self.settled_sweeps);
        w.f64(self.best);
        w.f64(self.window_best);
        w.u64(self.window_count);
        let mut search = [0u64; MonitoringEsc::STATE_LEN];
        let mut local = [0u64; BoundedEsc::STATE_LEN];
        // Both buffers are their controllers' exact lengths, so neither save can fail.
        let _ = self.search.save_state(&mut search);
        let _ = self.local.save_state(&mut local);
        for &x in search.iter().chain(local.iter()) {
            w.u64(x);
        }
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let mut r = Reader::begin(
            words,
            Self::STATE_LEN,
            KIND,
            self.config.search.inputs,
            self.fingerprint,
        )?;
        let mut next = self.clone();
        let at = r.position();
        next.k = r.u64();
        if next.k > 1 << 53 {
            return Err(StateError::InvalidField {
                name: "k",
                index: at,
            });
        }
        next.phase = match r.u64() {
            0 => HybridPhase::Search,
            1 => HybridPhase::Local,
            _ => {
                return Err(StateError::InvalidField {
                    name: "phase",
                    index: at + 1,
                })
            }
        };
        next.begun = r.bool("begun")?;
        next.lo = r.f64();
        next.hi = r.f64();
        next.switches = r.u64();
        next.sweep_settled = r.bool("sweep_settled")?;
        next.settled_sweeps = r.u64();
        next.best = r.f64();
        next.window_best = r.f64();
        next.window_count = r.u64();
        if next.window_count >= self.window_steps {
            return Err(StateError::InvalidField {
                name: "window_count",
                index: at + 10,
            });
        }
        let mut search = [0u64; MonitoringEsc::STATE_LEN];
        let mut local = [0u64; BoundedEsc::STATE_LEN];
        let inner = r.position();
        for x in search.iter_mut().chain(local.iter_mut()) {
            *x = r.u64();
        }
        let shift = |e: StateError, by: usize| match e {
            StateError::InvalidField { name, index } => StateError::InvalidField {
                name,
                index: index + by,
            },
            // A damaged inner frame is a damaged field of this snapshot.
            _ => StateError::InvalidField {
                name: if by == inner { "search" } else { "local" },
                index: by,
            },
        };
        next.search
            .restore_state(&search)
            .map_err(|e| shift(e, inner))?;
        next.local
            .restore_state(&local)
            .map_err(|e| shift(e, inner + MonitoringEsc::STATE_LEN))?;
        *self = next;
        Ok(())
    }
}
