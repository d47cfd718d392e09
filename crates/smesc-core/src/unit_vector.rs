//! Gradient- and Newton-based unit-vector extremum seeking (R. Luo, V. H. P. Rodrigues,
//! T. R. Oliveira, M. Krstic, "Gradient- and Newton-based unit vector extremum seeking
//! control", arXiv 2508.08485, 2025).
//!
//! The classic dither laws move the estimate proportionally to the estimated gradient,
//! `theta_hat' = k G_hat` (gradient) or `theta_hat' = -k Gamma G_hat` (Newton, `Gamma ~ H^-1`),
//! so their average systems converge exponentially and slow down near the optimum. The
//! unit-vector laws keep the direction and drop the magnitude, a relay in the sense of sliding
//! modes:
//!
//! - gradient: `theta_hat' = k G_hat / |G_hat|`;
//! - Newton: `theta_hat' = -k Gamma G_hat / |Gamma G_hat|`;
//!
//! so `theta_hat` moves at the constant speed `k` along the estimated ascent (or Newton)
//! direction, and the average system reaches the optimum of a quadratic map in finite time
//! (`|theta_hat(0) - theta*| / k` for the Newton law, whose average direction points straight
//! at the optimum). The price is a residual: near the optimum the estimate's direction is set
//! by the ripple of the demodulated gradient and `theta_hat` keeps moving at speed `k`, so it
//! dithers in a ball whose size grows with `k` and with the estimate's lag.
//!
//! The gradient, Hessian and inverse-Hessian estimates are exactly those of [`GradientEsc`] and
//! [`NewtonEsc`]: each unit-vector controller runs one of them with its gain at zero (an
//! estimator whose own `theta_hat` stays at the origin, so its output is the dither alone) and
//! moves its own `theta_hat` with the unit-vector law.

use crate::dither::{self, fingerprint_dither, DitherStep};
use crate::error::ConfigError;
use crate::lane::Lane;
use crate::limits::{Limiter, Limits};
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Fault, GradientConfig, GradientEsc, NewtonConfig, NewtonEsc, Slice, Step};

/// The estimator under a unit-vector law: a dither baseline run with gain zero.
trait Estimator<const N: usize>: Controller + DitherStep<N> {
    type Config: Copy;
    const KIND: Kind;
    fn build(config: &Self::Config, n: usize) -> Result<Self, ConfigError>;
    fn relay_gain(config: &Self::Config) -> f64;
    fn amplitude(config: &Self::Config) -> [f64; N];
    fn fingerprint(config: &Self::Config, n: usize) -> u64;
    /// The direction the law moves `theta_hat` along, in the maximized sense, over the inputs
    /// marked free (the others, and those past the `n` in use, get zero).
    fn direction(&self, free: &[bool; N], n: usize) -> [f64; N];
    /// Words of the estimator's own snapshot.
    const INNER_LEN: usize;
    /// The unit-vector defaults (see the controllers' `default_config`).
    fn default_config() -> Self::Config;
}

impl<const N: usize> Estimator<N> for GradientEsc<N> {
    type Config = GradientConfig<N>;
    const KIND: Kind = Kind::GradientUnitVector;
    const INNER_LEN: usize = GradientEsc::<N>::STATE_LEN;

    fn default_config() -> Self::Config {
        GradientConfig {
            gain: DEFAULT_SPEED,
            ..GradientConfig::default()
        }
    }

    fn build(config: &Self::Config, n: usize) -> Result<Self, ConfigError> {
        relay_gain(config.gain)?;
        GradientEsc::with_inputs(
            GradientConfig {
                gain: 0.0,
                ..*config
            },
            n,
        )
    }

    fn relay_gain(config: &Self::Config) -> f64 {
        config.gain
    }

    fn amplitude(config: &Self::Config) -> [f64; N] {
        config.amplitude
    }

    fn fingerprint(c: &Self::Config, n: usize) -> u64 {
        let mut h = Fnv::new();
        fingerprint_dither(
            &mut h,
            c.dt_s,
            &c.amplitude,
            &c.frequency,
            c.highpass,
            c.goal,
            c.coincidence_tol,
            n,
        );
        h.opt(c.lowpass).f64(c.gain);
        h.finish()
    }

    #[inline(always)]
    fn direction(&self, free: &[bool; N], n: usize) -> [f64; N] {
        // The internal gradient times the sense is the user's `dy/dtheta`; the ascent
        // direction of the maximized quantity is `sense * dy/dtheta`.
        let sense = self.config().goal.sense();
        let g = self.front().internal_gradient();
        let mut d = [0.0; N];
        for ((di, &gi), &f) in d.iter_mut().zip(g).zip(free).take(n) {
            *di = if f { ascent(gi, sense) } else { 0.0 };
        }
        d
    }
}

impl<const N: usize> Estimator<N> for NewtonEsc<N> {
    type Config = NewtonConfig<N>;
    const KIND: Kind = Kind::NewtonUnitVector;
    const INNER_LEN: usize = NewtonEsc::<N>::STATE_LEN;

    fn default_config() -> Self::Config {
        NewtonConfig {
            gain: DEFAULT_SPEED,
            gradient_lowpass: Some(DEFAULT_GRADIENT_LOWPASS),
            ..NewtonConfig::default()
        }
    }

    fn build(config: &Self::Config, n: usize) -> Result<Self, ConfigError> {
        relay_gain(config.gain)?;
        NewtonEsc::with_inputs(
            NewtonConfig {
                gain: 0.0,
                ..*config
            },
            n,
        )
    }

    fn relay_gain(config: &Self::Config) -> f64 {
        config.gain
    }

    fn amplitude(config: &Self::Config) -> [f64; N] {
        config.amplitude
    }

    fn fingerprint(c: &Self::Config, n: usize) -> u64 {
        let mut h = Fnv::new();
        fingerprint_dither(
            &mut h,
            c.dt_s,
            &c.amplitude,
            &c.frequency,
            c.highpass,
            c.goal,
            c.coincidence_tol,
            n,
        );
        h.opt(c.gradient_lowpass)
            .f64(c.hessian_lowpass)
            .f64(c.riccati)
            .f64(c.initial_gamma)
            .f64(c.gamma_limit)
            .f64(c.gain);
        h.finish()
    }

    #[inline(always)]
    fn direction(&self, free: &[bool; N], n: usize) -> [f64; N] {
        // Internal estimates are the user's times the sense, so `Gamma G` is the same product
        // in either units: `-Gamma G` is the Newton step of the maximized quantity. With inputs
        // held, the free ones move with their own block of `Gamma` on their own gradient, as
        // the classic Newton law does at a bound: the coupling through a held input's gradient
        // would push the free ones off the constrained optimum.
        let g = self.gradient();
        let gamma = self.inverse_hessian();
        let mut d = [0.0; N];
        for ((di, row), &fi) in d.iter_mut().zip(&gamma).zip(free).take(n) {
            if fi {
                *di = newton_ascent(row, &g, free, n);
            }
        }
        d
    }
}

/// The gradient law's ascent direction of one input, from its internal (maximized) gradient
/// estimate `g`: the estimate in the user's units, `sense g`, times the sense.
#[inline(always)]
pub(crate) fn ascent<L: Lane>(g: L, sense: f64) -> L {
    g.mul(L::splat(sense)).mul(L::splat(sense))
}

/// The Newton law's direction of one input, `-sum_j Gamma_ij G_j` over the free inputs `j`,
/// from its row of `Gamma` and the gradient estimate `G`, both in the user's units; for one
/// run or for lanes.
#[inline(always)]
pub(crate) fn newton_ascent<L: Lane, const N: usize>(
    row: &[L; N],
    g: &[L; N],
    free: &[bool; N],
    n: usize,
) -> L {
    let mut acc = L::splat(0.0);
    for ((a, b), &fj) in row.iter().zip(g).zip(free).take(n) {
        if fj {
            acc = acc.add(a.mul(*b));
        }
    }
    acc.neg()
}

/// The relay gain `k` of the defaults: `theta_hat` moves at 0.5 units per second.
pub const DEFAULT_SPEED: f64 = 0.5;

/// The gradient low-pass (rad/s) of the Newton unit-vector default. The classic Newton law
/// integrates the raw demodulated gradient and its integrator averages the dither harmonics out;
/// the unit vector of the raw product is a relay on a signal those harmonics dominate, whose
/// average is not the direction of the average gradient (with it, the default run of the tests
/// does not reach the optimum of a quadratic in 15 s; with this low-pass it does in 4.9 s).
pub const DEFAULT_GRADIENT_LOWPASS: f64 = 10.0;

/// The relay gain must be finite and >= 0 (zero holds `theta_hat` still).
fn relay_gain(gain: f64) -> Result<f64, ConfigError> {
    crate::dither::nonnegative_gain(gain)
}

/// The state both unit-vector controllers share.
#[derive(Clone, Debug)]
struct UnitVector<E, C, const N: usize> {
    config: C,
    estimator: E,
    gain: f64,
    amplitude: [f64; N],
    theta_hat: [f64; N],
    started: bool,
}

impl<E: Estimator<N, Config = C>, C: Copy, const N: usize> UnitVector<E, C, N> {
    fn new(config: C, n: usize) -> Result<Self, ConfigError> {
        Ok(Self {
            estimator: E::build(&config, n)?,
            gain: E::relay_gain(&config),
            amplitude: E::amplitude(&config),
            config,
            theta_hat: [0.0; N],
            started: false,
        })
    }

    const STATE_LEN: usize = FRAME_WORDS + 1 + N + E::INNER_LEN;

    /// The inputs in use, `1..=N`.
    #[inline(always)]
    fn inputs(&self) -> usize {
        self.estimator.inputs().min(N)
    }

    /// Words of the law's own part of a snapshot, for the `n` inputs in use.
    #[inline]
    fn own_len(&self) -> usize {
        FRAME_WORDS + 1 + self.inputs()
    }

    /// Words of a snapshot for the `n` inputs in use.
    fn state_len(&self) -> usize {
        self.own_len() + self.estimator.state_len()
    }

    fn save(&self, out: &mut [u64], fingerprint: u64) -> Result<usize, StateError> {
        let (n, own_len, total) = (self.inputs(), self.own_len(), self.state_len());
        if out.len() < total {
            return Err(StateError::BufferTooShort {
                needed: total,
                got: out.len(),
            });
        }
        let (own, inner) = out.split_at_mut(own_len.min(out.len()));
        let mut w = Writer::begin(own, own_len, E::KIND, n, fingerprint)?;
        w.bool(self.started);
        w.f64s(&self.theta_hat[..n]);
        let own_len = w.finish();
        let inner_len = self.estimator.save_state(inner)?;
        Ok(own_len + inner_len)
    }

    fn restore(&mut self, words: &[u64], fingerprint: u64) -> Result<(), StateError> {
        let (n, own_len, total) = (self.inputs(), self.own_len(), self.state_len());
        let head = words.get(..own_len).unwrap_or(words);
        let mut r = Reader::begin(head, own_len, E::KIND, n, fingerprint).map_err(|e| match e {
            StateError::WrongLength { .. } => StateError::WrongLength {
                expected: total,
                got: words.len(),
            },
            e => e,
        })?;
        if words.len() != total {
            return Err(StateError::WrongLength {
                expected: total,
                got: words.len(),
            });
        }
        let started = r.bool("started")?;
        let mut theta_hat = [0.0; N];
        r.f64s(&mut theta_hat[..n]);
        let mut estimator = self.estimator.clone();
        estimator.restore_state(words.get(own_len..).unwrap_or(&[]))?;
        self.estimator = estimator;
        self.started = started;
        self.theta_hat = theta_hat;
        Ok(())
    }

    fn reset(&mut self) {
        self.estimator.reset();
        self.theta_hat = [0.0; N];
        self.started = false;
    }
}

impl<E: Estimator<N, Config = C>, C: Copy, const N: usize> DitherStep<N> for UnitVector<E, C, N> {
    #[inline(always)]
    fn inputs_in_use(&self) -> usize {
        self.inputs()
    }

    #[inline(always)]
    fn take_state(&mut self, other: &Self) {
        self.estimator.take_state(&other.estimator);
        self.theta_hat = other.theta_hat;
        self.started = other.started;
    }

    #[inline(always)]
    fn advance_n<L: Limiter>(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        lim: L,
        n: usize,
    ) -> Step {
        // What the constructor checked, restated for the optimizer (and a no-op for n = N).
        let n = n.min(N);
        let theta_len = theta.len();
        let (Some(theta), Some(u)) = (theta.get_mut(..n), u.get_mut(..n)) else {
            let slice = if theta_len < n {
                Slice::Theta
            } else {
                Slice::U
            };
            return self.refused(Fault::WrongLength { slice, expected: n });
        };
        u.fill(0.0);
        if y.is_finite() && !self.started {
            for (th, &t) in self.theta_hat.iter_mut().zip(theta.iter()) {
                *th = t;
            }
            self.started = true;
        }
        // The estimator's `theta_hat` stays at zero, so what it writes is the dither S(t + dt).
        let mut dither = [0.0; N];
        let mut unused = [0.0; N];
        let mut report = self.estimator.step(y, &mut dither, &mut unused);
        if report.fault == Some(Fault::NonFiniteMeasurement) {
            report.rho = self.gain;
            return report;
        }
        let mut free = [true; N];
        let dt = self.estimator.dt_s();
        let mut rates = unit(&self.estimator.direction(&free, n), self.gain, n);
        // At a bound the held inputs drop out and the free ones keep the full speed along
        // their own direction.
        let mut held = false;
        for (i, fi) in free.iter_mut().enumerate().take(n) {
            if lim.holds(i, self.theta_hat[i], rates[i], self.amplitude[i]) {
                *fi = false;
                held = true;
            }
        }
        if held {
            rates = unit(&self.estimator.direction(&free, n), self.gain, n);
        }
        for i in 0..n {
            let (th, ui) = lim.estimate(i, self.theta_hat[i], rates[i], dt, self.amplitude[i]);
            self.theta_hat[i] = th;
            u[i] = ui;
            theta[i] = lim.input(i, theta[i], th + dither[i], dt);
        }
        report.u = u.first().copied().unwrap_or(0.0);
        report.rho = self.gain;
        report
    }

    /// The report of a step not taken, with the time it would have had: the estimator's own
    /// refusal of empty slices (which moves nothing), with `fault` in place of its own.
    #[cold]
    fn refused(&mut self, fault: Fault) -> Step {
        let mut s = self.estimator.step(f64::NAN, &mut [], &mut []);
        s.fault = Some(fault);
        s
    }
}

/// `gain * d / |d|` over the first `n` entries, or zero when `d` is zero or not finite (the
/// sum of squares from `-0`, as `Iterator::sum` starts it); for one run.
#[inline(always)]
pub(crate) fn unit<L: Lane, const N: usize>(d: &[L; N], gain: f64, n: usize) -> [L; N] {
    let mut out = [L::splat(0.0); N];
    unit_into(d, gain, n, &mut out);
    out
}

/// [`unit`] into the first `n` entries of `out`, the rest untouched; for one run or for lanes
/// (whose arrays of `N` columns it would cost a step to zero and copy).
#[inline(always)]
pub(crate) fn unit_into<L: Lane, const N: usize>(
    d: &[L; N],
    gain: f64,
    n: usize,
    out: &mut [L; N],
) {
    let zero = L::splat(0.0);
    let mut sq = L::splat(-0.0);
    for x in d.iter().take(n) {
        sq = sq.add(x.mul(*x));
    }
    let norm = sq.sqrt();
    // `0 < norm <= MAX`: positive and finite (NaN fails both).
    let (positive, finite) = (norm.gt(zero), L::splat(f64::MAX).ge(norm));
    for (o, di) in out.iter_mut().zip(d).take(n) {
        let v = L::splat(gain).mul(*di).div(norm);
        *o = L::select(positive, L::select(finite, v, zero), zero);
    }
}

macro_rules! unit_vector_controller {
    (
        $(#[$meta:meta])*
        $name:ident, $estimator:ident, $config:ident
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug)]
        pub struct $name<const N: usize>(UnitVector<$estimator<N>, $config<N>, N>);

        impl<const N: usize> $name<N> {
            /// Builds the controller from the parameters of the classic law, whose `gain` is
            /// here the relay gain `k` (the speed of `theta_hat`, in units of `theta` per
            /// second). Refuses what the classic controller's constructor refuses.
            pub fn new(config: $config<N>) -> Result<Self, ConfigError> {
                UnitVector::new(config, N).map(Self)
            }

            /// Builds the controller for `n` inputs, `1 <= n <= N`: `N` is a capacity and
            /// only the first `n` entries of the config's arrays are read. Every step works on
            /// them in the order an exact controller for `n` inputs does, so the two give the
            /// same trajectory bit for bit. Refuses what `new` refuses, and `n = 0` or `n > N`.
            pub fn with_inputs(config: $config<N>, n: usize) -> Result<Self, ConfigError> {
                UnitVector::new(config, n).map(Self)
            }

            /// The defaults of the unit-vector law: the classic controller's [`Default`] with the
            /// relay gain [`DEFAULT_SPEED`](crate::unit_vector::DEFAULT_SPEED) and a gradient
            /// low-pass of [`DEFAULT_GRADIENT_LOWPASS`](crate::unit_vector::DEFAULT_GRADIENT_LOWPASS)
            /// rad/s where the classic one has none.
            #[must_use]
            pub fn default_config() -> $config<N> {
                <$estimator<N> as Estimator<N>>::default_config()
            }

            /// The parameters this controller was built with.
            #[must_use]
            pub fn config(&self) -> &$config<N> {
                &self.0.config
            }

            /// The estimate `theta_hat` of the optimizer (the plant input without the dither);
            /// with `n < N` inputs the entries past `n` stay zero.
            #[must_use]
            pub fn estimate(&self) -> &[f64; N] {
                &self.0.theta_hat
            }

            /// The estimator the law runs on (the classic controller with gain zero).
            #[must_use]
            pub fn estimator(&self) -> &$estimator<N> {
                &self.0.estimator
            }

            /// Words of a snapshot ([`Controller::save_state`]) at the capacity, `n = N`:
            /// this controller's frame (tag, inputs, configuration fingerprint, whether
            /// started, `theta_hat`, checksum), then the estimator's own snapshot. A snapshot
            /// holds the `n` inputs in use ([`Controller::state_len`]), so a buffer of
            /// `STATE_LEN` words fits any `n`.
            pub const STATE_LEN: usize = UnitVector::<$estimator<N>, $config<N>, N>::STATE_LEN;

            fn fingerprint(&self) -> u64 {
                <$estimator<N> as Estimator<N>>::fingerprint(&self.0.config, self.0.inputs())
            }
        }

        impl<const N: usize> Controller for $name<N> {
            fn inputs(&self) -> usize {
                self.0.inputs()
            }

            fn dt_s(&self) -> f64 {
                self.0.estimator.dt_s()
            }

            #[inline]
            fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
                dither::step(&mut self.0, y, theta, u)
            }

            #[inline]
            fn step_limited(
                &mut self,
                y: f64,
                theta: &mut [f64],
                u: &mut [f64],
                limits: &Limits<'_>,
            ) -> Step {
                dither::step_limited(&mut self.0, y, theta, u, limits)
            }

            fn reset(&mut self) {
                self.0.reset();
            }

            fn state_len(&self) -> usize {
                self.0.state_len()
            }

            fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
                self.0.save(out, self.fingerprint())
            }

            fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
                let fp = self.fingerprint();
                self.0.restore(words, fp)
            }
        }
    };
}

unit_vector_controller!(
    /// Gradient-based unit-vector ESC: the estimates of [`GradientEsc`], the law
    /// `theta_hat' = k G_hat / |G_hat|` (arXiv 2508.08485, the gradient scheme). Each step, with
    /// `y` measured at `theta = theta_hat + S(t)`:
    ///
    /// 1. the estimator's step: high-pass, demodulation `G_hat_i = (2 / a_i) sin(w_i t) y_hp`,
    ///    optional low-pass (see [`GradientEsc`]);
    /// 2. `u = k G_hat / |G_hat|` (zero while `G_hat = 0`), `theta_hat += dt u`;
    /// 3. `theta = theta_hat + S(t + dt)`.
    ///
    /// The [`Step`] report is the estimator's (`e = y_hp`, `signal = |G_hat|`, ...) with
    /// `u = u_0` and `rho = k`. A non-finite `y` holds `theta`, `theta_hat` and every filter.
    /// With limits, `theta_hat` is kept where the dither fits in the box, as for the classic
    /// law, and an input held at its bound drops out of the unit vector, so the others keep the
    /// speed `k`.
    GradientUnitVectorEsc,
    GradientEsc,
    GradientConfig
);

unit_vector_controller!(
    /// Newton-based unit-vector ESC: the estimates of [`NewtonEsc`] (gradient, Hessian, the
    /// Riccati inverse `Gamma` with its guard), the law
    /// `theta_hat' = -k Gamma G_hat / |Gamma G_hat|` (arXiv 2508.08485, the Newton scheme):
    /// the speed is `k` along the Newton direction, which on a quadratic map points straight at
    /// the optimum whatever the Hessian. Steps as [`GradientUnitVectorEsc`], with the direction
    /// `-Gamma G_hat`; a [`Fault::RiccatiGuard`] of the estimator is reported as it is.
    NewtonUnitVectorEsc,
    NewtonEsc,
    NewtonConfig
);
