//! The parts every cyclic-search controller shares: the sample clock, the cyclic search
//! direction (eq. 2.10), the saturated ramp reference (eqs 2.9 and 3.4), and the goal.

use crate::error::{finite, positive, ConfigError};
use crate::limits::Limiter;
use crate::state::{Fnv, Reader, StateError, Writer};
use crate::{Fault, Slice, Step};

/// Whether the controller seeks the maximum or the minimum of `y`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Goal {
    /// Seek the maximum (the thesis' native sense).
    #[default]
    Max,
    /// Seek the minimum: the controller maximizes `-y` internally.
    Min,
}

impl Goal {
    /// `+1` for `Max`, `-1` for `Min`: the factor that turns `y` into the maximized quantity.
    #[inline]
    #[must_use]
    pub fn sense(self) -> f64 {
        match self {
            Self::Max => 1.0,
            Self::Min => -1.0,
        }
    }
}

/// How the cyclic search period `Ts` follows the time scaling of ch. 4 (Remark 3, eq. 4.19),
/// in [`MonitoringConfig::time_scaled`](crate::MonitoringConfig::time_scaled) and
/// [`SwitchingConfig::time_scaled`](crate::SwitchingConfig::time_scaled).
///
/// Under `dt/dtau = eta` (eq. 4.14) the ramp slope, the decay and the gain are multiplied by
/// `eta`. The thesis says the search period is "multiplied by eta" as well; the
/// singular-perturbation reading (the plant `eta x' = A x + B v` seen in its own fast time) calls
/// for dividing it. The [`Default`] is [`PeriodRule::Divide`], the project's reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PeriodRule {
    /// `Ts * eta`, as ch. 4.5 prints it.
    Multiply,
    /// `Ts / eta`: every time constant of the controller dilated by the same factor, the
    /// reading under which the scaled loop is the unscaled loop on a plant `1/eta` times faster.
    #[default]
    Divide,
    /// `Ts` unchanged.
    Keep,
}

impl PeriodRule {
    /// All rules, for sweeps.
    pub const ALL: [Self; 3] = [Self::Multiply, Self::Divide, Self::Keep];

    /// The scaled period.
    #[inline]
    #[must_use]
    pub fn apply(self, period_s: f64, eta: f64) -> f64 {
        match self {
            Self::Multiply => period_s * eta,
            Self::Divide => period_s / eta,
            Self::Keep => period_s,
        }
    }

    /// Short name for tables: `"Ts*eta"`, `"Ts/eta"`, `"Ts"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Multiply => "Ts*eta",
            Self::Divide => "Ts/eta",
            Self::Keep => "Ts",
        }
    }
}

/// Sample clock and cyclic search: the period `Ts` is cut into `n` equal sub-intervals and
/// sub-interval `i` activates direction `i` (eq. 2.10).
///
/// Time is `k * dt` from an integer step count, and the next direction change is kept as a
/// precomputed boundary `(j + 1) * Ts / n`, so a step costs one comparison: no `fmod`, and no
/// drift from summing `dt`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CyclicClock {
    n: usize,
    dt: f64,
    sub_period: f64,
    k: u64,
    boundary: u64,
    next_change: f64,
    direction: usize,
}

impl CyclicClock {
    pub(crate) fn new(n: usize, dt: f64, period: f64) -> Result<Self, ConfigError> {
        if n == 0 {
            return Err(ConfigError::NoInputs);
        }
        positive("dt", dt)?;
        positive("period", period)?;
        let sub_period = period / n as f64;
        if sub_period < dt {
            return Err(ConfigError::OutOfRange {
                name: "period",
                value: period,
                allowed: "each of the n sub-intervals period/n must be at least one step dt",
            });
        }
        let mut clock = Self {
            n,
            dt,
            sub_period,
            k: 0,
            boundary: 0,
            next_change: 0.0,
            direction: 0,
        };
        clock.reset();
        Ok(clock)
    }

    pub(crate) fn reset(&mut self) {
        self.k = 0;
        self.boundary = 1;
        self.next_change = self.sub_period;
        self.direction = 0;
    }

    #[inline(always)]
    pub(crate) fn t(&self) -> f64 {
        crate::math::step_time(self.k, self.dt)
    }

    #[inline(always)]
    pub(crate) fn dt(&self) -> f64 {
        self.dt
    }

    #[inline(always)]
    pub(crate) fn n(&self) -> usize {
        self.n
    }

    /// The direction active at the current time, and whether it differs from the last step's
    /// (always `true` at the first step, which starts a search).
    #[inline(always)]
    pub(crate) fn direction(&mut self) -> (usize, bool) {
        let mut changed = self.k == 0;
        // A half-step tolerance makes `k * dt` land on the boundary it is meant to hit despite
        // rounding in both products.
        let t = self.t() + 0.5 * self.dt;
        // A step crosses at most one boundary (`dt <= Ts / n`, checked at construction; two
        // with rounding). The cap keeps a time that overflowed to infinity (`k dt` beyond
        // `f64::MAX`, with an absurd `dt`) from looping forever.
        let mut crossings = 0;
        while t >= self.next_change && crossings < 4 {
            crossings += 1;
            self.boundary += 1;
            self.next_change = self.boundary as f64 * self.sub_period;
            self.direction += 1;
            if self.direction == self.n {
                self.direction = 0;
            }
            changed = true;
        }
        (self.direction, changed)
    }

    /// Whether no step has been taken.
    #[inline(always)]
    pub(crate) fn first_step(&self) -> bool {
        self.k == 0
    }

    #[inline(always)]
    pub(crate) fn tick(&mut self) {
        // Wrapping: 2^64 steps are never reached, and the step stays free of overflow checks.
        self.k = self.k.wrapping_add(1);
    }

    /// Snapshot words: the step count and the boundary count. The direction and the next
    /// change time follow from the boundary count exactly as [`CyclicClock::direction`] keeps
    /// them: the boundary starts at 1 with direction 0, and each increment moves the direction
    /// on by one.
    pub(crate) const STATE_WORDS: usize = 2;

    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        w.u64(self.k);
        w.u64(self.boundary);
    }

    /// Refuses a step count beyond `2^53` (where `k dt` stops being exact) and a boundary count
    /// more than a step away from the one the step count implies, which would make the next
    /// step loop over many boundaries.
    pub(crate) fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), StateError> {
        let at = r.position();
        let k = r.u64();
        let boundary = r.u64();
        if k > 1 << 53 {
            return Err(StateError::InvalidField {
                name: "k",
                index: at,
            });
        }
        let t = k as f64 * self.dt;
        let consistent = boundary >= 1
            && (boundary - 1) as f64 * self.sub_period <= t + self.dt
            && boundary as f64 * self.sub_period >= t - self.dt;
        if !consistent {
            return Err(StateError::InvalidField {
                name: "boundary",
                index: at + 1,
            });
        }
        self.k = k;
        self.boundary = boundary;
        self.next_change = boundary as f64 * self.sub_period;
        // `n >= 1` (checked at construction); `checked_rem` keeps the step paths free of a
        // division-by-zero panic the compiler cannot rule out.
        self.direction = (boundary - 1).checked_rem(self.n as u64).unwrap_or(0) as usize;
        Ok(())
    }
}

/// The ramp reference `r' = p`, started at a given value or at the first measurement,
/// optionally saturated, and optionally held near the output by a lead `delta` (see
/// [`Tracker::with_lead`]). Works on the internal (maximized) quantity.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ramp {
    start: Option<f64>,
    limit: f64,
    step: f64,
    rate: f64,
    value: f64,
    /// `-delta`, the lowest internal error `e = y - r` the reference may reach before it is
    /// pulled back; `-inf` when off.
    floor: f64,
    /// `kappa dt = p dt / delta`, the share of the excess `r - y - delta` taken off per step.
    leak: f64,
    /// Whether a lead is set.
    leads: bool,
}

impl Ramp {
    /// `rate`, `start` and `limit` in the user's units; `sense` turns them internal.
    pub(crate) fn new(
        rate: f64,
        start: Option<f64>,
        limit: Option<f64>,
        sense: f64,
        dt: f64,
    ) -> Result<Self, ConfigError> {
        positive("ramp", rate)?;
        if let Some(s) = start {
            finite("ramp_start", s)?;
        }
        if let Some(l) = limit {
            finite("ramp_limit", l)?;
        }
        if let (Some(s), Some(l)) = (start, limit) {
            if sense * s > sense * l {
                return Err(ConfigError::OutOfRange {
                    name: "ramp_start",
                    value: s,
                    allowed: "must lie on the near side of ramp_limit (below it when maximizing, above it when minimizing)",
                });
            }
        }
        Ok(Self {
            start: start.map(|s| sense * s),
            limit: limit.map_or(f64::INFINITY, |l| sense * l),
            step: rate * dt,
            rate,
            value: 0.0,
            floor: f64::NEG_INFINITY,
            leak: 0.0,
            leads: false,
        })
    }

    /// The slope `p` (user units, positive).
    #[inline(always)]
    pub(crate) fn rate(&self) -> f64 {
        self.rate
    }

    /// Sets the start value at the first measurement (eq. 2.9: `r(0) = y(0)` by default).
    #[inline(always)]
    pub(crate) fn begin(&mut self, y_internal: f64) {
        self.value = self.first_value(y_internal);
    }

    /// The value the ramp starts from at a first measurement `y_internal`.
    #[inline(always)]
    pub(crate) fn first_value(&self, y_internal: f64) -> f64 {
        self.start.unwrap_or(y_internal)
    }

    /// The value one step after `value`, saturated.
    #[inline(always)]
    pub(crate) fn next_value(&self, value: f64) -> f64 {
        let next = value + self.step;
        if next > self.limit {
            self.limit
        } else {
            next
        }
    }

    #[inline(always)]
    pub(crate) fn value(&self) -> f64 {
        self.value
    }

    #[inline(always)]
    pub(crate) fn advance(&mut self) {
        self.value = self.next_value(self.value);
    }

    /// Whether a lead is set ([`Tracker::with_lead`]).
    #[inline(always)]
    pub(crate) fn leads(&self) -> bool {
        self.leads
    }
}

/// How a step pulls the reference back towards the output (`ramp_lead`): a type, so that a
/// controller may step through one of two bodies chosen by one test per step
/// ([`Tracker::leads`]), the one without the lead having no trace of it.
pub(crate) trait Pull: Copy {
    /// The reference one step on, `next` (the ramp's [`Ramp::next_value`]), after a step whose
    /// internal error was `e = y - value` (`value` before the step): for one run and for each
    /// lane of [`crate::MonitoringLanes`] and [`crate::SwitchingLanes`], whose lanes share the
    /// ramp's constants but not its value.
    fn pulled(self, ramp: &Ramp, next: f64, e: f64) -> f64;

    /// After [`Ramp::advance`] from a step whose internal error was `e`: the ramp's value
    /// becomes [`Pull::pulled`] of the advanced value.
    fn pull(self, ramp: &mut Ramp, e: f64);
}

/// No lead: the ramp as the thesis has it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bare;

/// The lead `delta`: takes `kappa dt (value - y - delta)` off when the reference led the
/// output by more than `delta` (`e < -delta`), which makes the step's value `next - kappa dt
/// excess`. Right with no lead as well: the floor `-delta` is then `-inf`, which no error is
/// below.
///
/// Which body a controller steps through is measured (instructions a step at two inputs, the
/// key off): the monitoring law, whose state the compiler keeps in memory, steps through this
/// one always, where the test and its branch cost one instruction a step (103 against 102;
/// two bodies, 115); the switching law, whose state it keeps in registers, steps through
/// [`Bare`] unless a lead is set: inside its one body the pull took registers from the rest
/// of the step, 7 instructions of 131 whether as a select or as a branch.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lead;

impl Pull for Bare {
    #[inline(always)]
    fn pulled(self, _: &Ramp, next: f64, _: f64) -> f64 {
        next
    }

    #[inline(always)]
    fn pull(self, _: &mut Ramp, _: f64) {}
}

impl Pull for Lead {
    #[inline(always)]
    fn pulled(self, ramp: &Ramp, next: f64, e: f64) -> f64 {
        // `-delta - e` is `-e - delta` bit for bit, and a value the test leaves alone is the
        // value less a zero pull.
        if e < ramp.floor {
            next - ramp.leak * (ramp.floor - e)
        } else {
            next
        }
    }

    /// A store only when the test passes: the single monitoring controller steps through
    /// the lead always, and a store at every step cost it 2.5% of a run's instructions.
    #[inline(always)]
    fn pull(self, ramp: &mut Ramp, e: f64) {
        if e < ramp.floor {
            ramp.value = self.pulled(ramp, ramp.value, e);
        }
    }
}

/// The bookkeeping every cyclic-search controller shares: the clock and search direction, the
/// ramp reference, the goal's sense, and the first-step start of the ramp.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tracker {
    clock: CyclicClock,
    ramp: Ramp,
    sense: f64,
    started: bool,
}

/// Where a step is: its time and search direction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tick {
    pub(crate) t_s: f64,
    pub(crate) direction: usize,
    pub(crate) direction_changed: bool,
}

impl Tracker {
    /// The ramp's `rate`, `start` and `limit` are in the user's units.
    pub(crate) fn new(
        n: usize,
        dt: f64,
        period: f64,
        ramp: (f64, Option<f64>, Option<f64>),
        goal: Goal,
    ) -> Result<Self, ConfigError> {
        let clock = CyclicClock::new(n, dt, period)?;
        let sense = goal.sense();
        Ok(Self {
            clock,
            ramp: Ramp::new(ramp.0, ramp.1, ramp.2, sense, dt)?,
            sense,
            started: false,
        })
    }

    /// Holds the reference near the output (`ramp_lead`, `delta` in the units of `y`, > `p dt`;
    /// `None` leaves the ramp as it is):
    ///
    /// `r_{k+1} = r_k + p dt - kappa dt (r_k - y_k - delta)_+`, with `kappa = p / delta`
    ///
    /// (below the output when minimizing), after the saturation. Under it, with `v` the
    /// largest fall of the output per second (`max(y_k - y_{k+1}) / dt`), the error stays
    /// `e_k = y_k - r_k >= -delta (2 + v / p)` at every step: the excess `s = r - y - delta`
    /// starts at `-delta` and a step takes it from `s <= S = (p + v) / kappa` to at most
    /// `(1 - kappa dt) S + (p + v) dt = S`. The reference cannot run away from an output that
    /// has reached its extremum, as the bare ramp does.
    pub(crate) fn with_lead(mut self, lead: Option<f64>) -> Result<Self, ConfigError> {
        if let Some(lead) = lead {
            positive("ramp_lead", lead)?;
            let leak = self.ramp.step / lead;
            if leak >= 1.0 {
                return Err(ConfigError::OutOfRange {
                    name: "ramp_lead",
                    value: lead,
                    allowed: "must exceed one step of the ramp, ramp * dt",
                });
            }
            self.ramp.floor = -lead;
            self.ramp.leak = leak;
            self.ramp.leads = true;
        }
        Ok(self)
    }

    #[inline(always)]
    pub(crate) fn n(&self) -> usize {
        self.clock.n()
    }

    /// The clock, the ramp and the sense, for a controller that keeps one clock for many runs
    /// ([`crate::MonitoringLanes`]).
    pub(crate) fn into_parts(self) -> (CyclicClock, Ramp, f64) {
        (self.clock, self.ramp, self.sense)
    }

    #[inline(always)]
    pub(crate) fn dt(&self) -> f64 {
        self.clock.dt()
    }

    /// Whether the step in progress is the very first (`k = 0`), finite measurement or not;
    /// valid until [`Tracker::end`].
    #[inline(always)]
    pub(crate) fn first_step(&self) -> bool {
        self.clock.k == 0
    }

    /// The ramp slope `p`.
    #[inline(always)]
    pub(crate) fn rate(&self) -> f64 {
        self.ramp.rate()
    }

    /// `+1` maximizing, `-1` minimizing.
    #[inline(always)]
    pub(crate) fn sense(&self) -> f64 {
        self.sense
    }

    /// Starts a step: its time and direction; clears the rates.
    #[inline(always)]
    pub(crate) fn begin(&mut self, u: &mut [f64]) -> Tick {
        let t_s = self.clock.t();
        let (direction, direction_changed) = self.clock.direction();
        crate::math::clear(u);
        Tick {
            t_s,
            direction,
            direction_changed,
        }
    }

    /// The internal (maximized) error of a finite measurement, and whether this is the first
    /// one, which starts the ramp (eq. 2.9).
    #[inline(always)]
    pub(crate) fn error(&mut self, y: f64) -> (f64, bool) {
        let yi = self.sense * y;
        let first = !self.started;
        if first {
            self.ramp.begin(yi);
            self.started = true;
        }
        (yi - self.ramp.value(), first)
    }

    /// Ends a step: returns this step's reference in the user's units (NaN before the first
    /// finite measurement), then advances the ramp and the clock.
    #[inline(always)]
    pub(crate) fn end(&mut self) -> f64 {
        let reference = if self.started {
            let r = self.sense * self.ramp.value();
            self.ramp.advance();
            r
        } else {
            f64::NAN
        };
        self.clock.tick();
        reference
    }

    /// [`Tracker::end`] for a step whose finite measurement gave the internal error `e`
    /// ([`Tracker::error`]): with [`Lead`], the ramp is pulled back towards the output as well.
    #[inline(always)]
    pub(crate) fn end_after<P: Pull>(&mut self, e: f64, pull: P) -> f64 {
        let reference = self.end();
        pull.pull(&mut self.ramp, e);
        reference
    }

    /// Whether a lead is set: a step runs the body with [`Lead`], else the one with [`Bare`].
    #[inline(always)]
    pub(crate) fn leads(&self) -> bool {
        self.ramp.leads()
    }

    /// Moves the active input by the law's rate through the limiter, and every other input
    /// the limiter wants moved (those outside their box); returns the rate applied to the active
    /// one. `theta` and `u` have length `n` and `direction < n`.
    #[inline(always)]
    pub(crate) fn apply<L: Limiter>(
        &self,
        theta: &mut [f64],
        u: &mut [f64],
        direction: usize,
        law: f64,
        lim: L,
    ) -> f64 {
        let dt = self.clock.dt();
        let mut applied = 0.0;
        if let (Some(th), Some(ui)) = (theta.get_mut(direction), u.get_mut(direction)) {
            applied = lim.advance(direction, th, law, dt);
            *ui = applied;
        }
        lim.settle(theta, u, direction, dt);
        applied
    }

    /// The report of a step refused because `theta` or `u` is shorter than `n`.
    #[cold]
    pub(crate) fn refused_slices(&self, theta_len: usize) -> Step {
        let n = self.clock.n();
        let slice = if theta_len < n {
            Slice::Theta
        } else {
            Slice::U
        };
        Step::refused(self.clock.t(), Fault::WrongLength { slice, expected: n })
    }

    /// The report of a step refused because the limits are for another number of inputs.
    #[cold]
    pub(crate) fn refused_limits(&self) -> Step {
        Step::refused(
            self.clock.t(),
            Fault::WrongLength {
                slice: Slice::Limits,
                expected: self.clock.n(),
            },
        )
    }

    /// The whole step for a non-finite measurement: the caller's input and estimates are held,
    /// only time and the reference move on.
    #[inline]
    pub(crate) fn held(&mut self, tick: Tick, signal: f64, sign: f64, rho: f64) -> Step {
        Step {
            t_s: tick.t_s,
            reference: self.end(),
            e: f64::NAN,
            signal,
            direction: tick.direction,
            u: 0.0,
            sign,
            rho,
            switched: false,
            direction_changed: tick.direction_changed,
            fault: Some(Fault::NonFiniteMeasurement),
        }
    }

    pub(crate) fn reset(&mut self) {
        self.clock.reset();
        self.started = false;
    }

    /// Snapshot words: the clock's, the ramp's value and whether it has started.
    pub(crate) const STATE_WORDS: usize = CyclicClock::STATE_WORDS + 2;

    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        self.clock.save(w);
        w.f64(self.ramp.value);
        w.bool(self.started);
    }

    pub(crate) fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), StateError> {
        self.clock.restore(r)?;
        self.ramp.value = r.f64();
        self.started = r.bool("started")?;
        Ok(())
    }
}

/// Folds a lead into a configuration fingerprint, only when one is set: a configuration
/// without it keeps the fingerprint it had before the lead existed, so its snapshots restore.
pub(crate) fn fingerprint_lead(h: &mut Fnv, lead: Option<f64>) {
    if let Some(lead) = lead {
        h.word(0x6c65_6164).f64(lead);
    }
}

/// Folds a ramp's parameters and the cyclic search into a configuration fingerprint.
pub(crate) fn fingerprint_schedule(
    h: &mut Fnv,
    inputs: usize,
    dt: f64,
    period: f64,
    ramp: (f64, Option<f64>, Option<f64>),
    goal: Goal,
) {
    h.word(inputs as u64)
        .f64(dt)
        .f64(period)
        .f64(ramp.0)
        .opt(ramp.1)
        .opt(ramp.2)
        .word(goal as u64);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_follow_the_sub_intervals() {
        // Ts = 1 s, n = 2, dt = 1e-4: direction 0 on [0, 0.5), 1 on [0.5, 1), 0 again on [1, 1.5).
        let mut c = CyclicClock::new(2, 1e-4, 1.0).unwrap();
        let mut changes = [0u64; 8];
        let mut found = 0;
        for k in 0..30_000u64 {
            let (d, changed) = c.direction();
            let t = k as f64 * 1e-4;
            let expected = ((t + 0.5e-4) / 0.5) as usize % 2;
            assert_eq!(d, expected, "k = {k}");
            if changed {
                changes[found] = k;
                found += 1;
            }
            c.tick();
        }
        assert_eq!(
            &changes[..found],
            &[0, 5_000, 10_000, 15_000, 20_000, 25_000]
        );
    }

    #[test]
    fn ramp_saturates_and_follows_the_goal() {
        let mut r = Ramp::new(3.0, Some(-2.0), Some(5.0), 1.0, 0.5).unwrap();
        r.begin(123.0);
        assert_eq!(r.value(), -2.0);
        for _ in 0..10 {
            r.advance();
        }
        assert_eq!(r.value(), 5.0);
        // Minimizing: user limit 1.0 is internal -1.0; start defaults to the measurement.
        let mut r = Ramp::new(1.0, None, Some(1.0), -1.0, 1.0).unwrap();
        r.begin(-3.0);
        r.advance();
        assert_eq!(r.value(), -2.0);
        r.advance();
        r.advance();
        assert_eq!(r.value(), -1.0);
        assert!(Ramp::new(1.0, Some(2.0), Some(1.0), 1.0, 1.0).is_err());
    }

    #[test]
    fn clock_refuses_bad_parameters() {
        assert_eq!(
            CyclicClock::new(0, 1e-4, 1.0).unwrap_err(),
            ConfigError::NoInputs
        );
        assert!(matches!(
            CyclicClock::new(2, 0.0, 1.0),
            Err(ConfigError::NotPositive { name: "dt", .. })
        ));
        assert!(matches!(
            CyclicClock::new(2, f64::NAN, 1.0),
            Err(ConfigError::NotFinite { name: "dt" })
        ));
        assert!(matches!(
            CyclicClock::new(2, 1e-4, -1.0),
            Err(ConfigError::NotPositive { name: "period", .. })
        ));
    }
}
