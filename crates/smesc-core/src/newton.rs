//! Newton-based multivariable ESC (thesis ch. 1.2.2, Fig. 1.6, eq. 1.8): the gradient
//! baseline plus a demodulated Hessian estimate whose inverse a Riccati filter tracks, so the
//! convergence rate no longer depends on the Hessian.

use crate::dither::{
    self, fingerprint_dither, lowpass, nonnegative_gain, pole, Dither, DitherFront, DitherStep,
    COINCIDENCE_FREE_INPUTS,
};
use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Limiter, Limits};
use crate::schedule::Goal;
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Fault, Step};

/// Parameters of [`NewtonEsc`]; every field is checked by [`NewtonEsc::new`].
///
/// The [`Default`] values work on the thesis' ch. 2.8 map `y = -(x1^2 + (x2 - x1^2)^2)`:
/// `dt = 1e-4 s`, `a_i = 0.05`, `w = (1000, 1300) rad/s` for two inputs (more inputs get further
/// frequencies, see [`NewtonConfig::frequency`]), high-pass `50 rad/s`, no gradient low-pass,
/// Hessian low-pass `10 rad/s`, Riccati `w_r = 10 rad/s`, `k = 10`, `Gamma(0) = -0.005 I`,
/// guard `|Gamma|_F <= 5`, maximize, coincidence tolerance 1%.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonConfig<const N: usize> {
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Dither amplitudes `a_i` (> 0), in the units of `theta`.
    pub amplitude: [f64; N],
    /// Dither frequencies `w_i` (rad/s, > 0, below `pi / dt`). The default is
    /// `1000 * (1, 1.3, r_2, ...)`: each further ratio is the smallest multiple of 0.01 at least
    /// 0.3 above the previous one that avoids every coincidence [`NewtonEsc::new`] checks.
    pub frequency: [f64; N],
    /// Cut-off `w_h` (rad/s, > 0, below every dither frequency) of the high-pass `s/(s + w_h)`
    /// on `y`.
    pub highpass: f64,
    /// Cut-off (rad/s, > 0) of an optional low-pass on the gradient estimate; `None` uses the
    /// raw demodulated product.
    pub gradient_lowpass: Option<f64>,
    /// Cut-off (rad/s, > 0) of the low-pass on the Hessian estimate `N(t) y_hp`.
    pub hessian_lowpass: f64,
    /// `w_r` (rad/s, > 0) of the Riccati filter `Gamma' = w_r Gamma - w_r Gamma H_hat Gamma`.
    pub riccati: f64,
    /// `Gamma(0) = initial_gamma * I` (< 0: `Gamma` estimates the inverse of the Hessian of the
    /// maximized quantity, which is negative definite at the maximum).
    pub initial_gamma: f64,
    /// The guard (> 0): the bound on the Frobenius norm of `Gamma`; above it `Gamma` restarts
    /// from `Gamma(0)` and the step reports [`Fault::RiccatiGuard`] (see [`NewtonEsc`]).
    pub gamma_limit: f64,
    /// Integrator gain `k` (>= 0): `theta_hat' = -k Gamma G_hat`. Zero holds `theta_hat` still,
    /// which leaves a pure gradient and Hessian estimator.
    pub gain: f64,
    /// Maximize or minimize.
    pub goal: Goal,
    /// Relative tolerance of the dither-coincidence checks, in `[0, 1)`.
    pub coincidence_tol: f64,
}

impl<const N: usize> NewtonConfig<N> {
    /// FNV-1a of every field, each `f64` by its bits: the fingerprint a snapshot carries.
    pub(crate) fn fingerprint(&self, n: usize) -> u64 {
        let mut h = Fnv::new();
        fingerprint_dither(
            &mut h,
            self.dt_s,
            &self.amplitude,
            &self.frequency,
            self.highpass,
            self.goal,
            self.coincidence_tol,
            n,
        );
        h.opt(self.gradient_lowpass)
            .f64(self.hessian_lowpass)
            .f64(self.riccati)
            .f64(self.initial_gamma)
            .f64(self.gamma_limit)
            .f64(self.gain);
        h.finish()
    }
}

impl<const N: usize> Default for NewtonConfig<N> {
    /// The defaults for `N` inputs, [`NewtonConfig::for_inputs`]`(N)`.
    fn default() -> Self {
        Self::for_inputs(N)
    }
}

impl<const N: usize> NewtonConfig<N> {
    /// The defaults for `n` inputs in a config of capacity `N` (for
    /// [`NewtonEsc::with_inputs`]): the first `n` entries of the arrays hold the default
    /// amplitudes and frequencies for `n` inputs, the rest are unused. Up to
    /// [`COINCIDENCE_FREE_INPUTS`](crate::COINCIDENCE_FREE_INPUTS) inputs these are the
    /// coincidence-free frequencies and the 1% tolerance; above, the even grid in
    /// `[10 w_0, 20 w_0)` with the tolerance `0.25 / n` (see the crate's docs). `n` above `N`
    /// is taken as `N`.
    #[must_use]
    pub fn for_inputs(n: usize) -> Self {
        let n = n.min(N);
        Self {
            dt_s: 1e-4,
            amplitude: [0.05; N],
            frequency: crate::dither::default_frequencies(1000.0, n),
            highpass: 50.0,
            gradient_lowpass: None,
            hessian_lowpass: 10.0,
            riccati: 10.0,
            initial_gamma: -0.005,
            gamma_limit: 5.0,
            gain: 10.0,
            goal: Goal::Max,
            coincidence_tol: crate::dither::default_coincidence_tol(n),
        }
    }
}

/// Newton-based multivariable ESC (Fig. 1.6, eq. 1.8). Each step `k`, at `t = k dt`, with `y`
/// the measurement at `theta = theta_hat + S(t)` (maximized; `-y` when minimizing):
///
/// 1. `y_hp = HP(y)`, the high-pass `s/(s + w_h)`;
/// 2. `G_hat_i = (2 / a_i) sin(w_i t) y_hp`, optionally low-passed;
/// 3. `H_hat = N(t) y_hp` with `N_ii = 16 / a_i^2 (sin^2(w_i t) - 1/2)` and
///    `N_ij = 4 / (a_i a_j) sin(w_i t) sin(w_j t)`, then low-passed;
/// 4. the Riccati filter `Gamma += dt w_r (Gamma - Gamma H_hat Gamma)` (forward Euler), whose
///    equilibrium is `H_hat^-1`; then the guard;
/// 5. `u = -k Gamma G_hat`, `theta_hat += dt u` (forward Euler);
/// 6. `theta = theta_hat + S(t + dt)`, `S_i = a_i sin(w_i t)`, for the next measurement.
///
/// **The guard.** The inverse `X = Gamma^-1` of the Riccati solution obeys the linear filter
/// `X' = w_r (H_hat - X)`, so `Gamma` passes through infinity (a finite escape) whenever the
/// filtered `H_hat` passes near a singular matrix: it starts at zero, it is dominated by ripple
/// while `theta_hat` moves fast on a stiff map, and it crosses singular matrices on maps that are
/// not concave along the path. When `|Gamma|_F` exceeds `gamma_limit` (or is not finite) the step
/// restarts `Gamma` from `Gamma(0)`, which also restarts the cautious small-gain phase of the
/// transient, and reports [`Fault::RiccatiGuard`] with the norm that tripped it. Scaling `Gamma`
/// back onto the bound instead was tried and kept diverging on the stiff quadratic of the tests:
/// a `Gamma` at the bound along a direction of large true curvature still multiplies the
/// gradient ripple into steps far faster than the dither. The bound amounts to assuming
/// `|H^-1|_F <= gamma_limit` along the path (on the ch. 2.8 map it is 2.5 at (1.5, 1.5)).
///
/// Like [`GradientEsc`](crate::GradientEsc), this controller **sets** `theta` rather than
/// adding `dt u`, because the plant input carries the dither; the optimizer estimate is
/// `theta_hat`, read with [`NewtonEsc::estimate`]. The first step takes the caller's `theta` as
/// `theta_hat(0)` (and `S(0) = 0`). The `u` slice receives the rate of `theta_hat`.
///
/// The filters are the exact zero-order-hold discretization of the first-order transfer
/// functions (pole `exp(-w dt)`); the high-pass starts from `y(0)` so `y_hp(0) = 0`, and the
/// Hessian low-pass starts at zero.
///
/// In the [`Step`] report: `e = y_hp` and `reference = y - y_hp`, in the user's units;
/// `signal = |G_hat|`; `direction = 0`; `u = u_0`; `sign` is the goal's sense; `rho = k`;
/// `switched = false`; `direction_changed` only at the first step; `fault` is
/// [`Fault::RiccatiGuard`] when the guard acted.
///
/// A non-finite `y` leaves `theta`, `theta_hat`, `Gamma` and every filter untouched (`u = 0`)
/// and is reported as [`Fault::NonFiniteMeasurement`]; time still advances.
#[derive(Clone, Debug)]
pub struct NewtonEsc<const N: usize> {
    config: NewtonConfig<N>,
    front: DitherFront<N>,
    hessian_pole: f64,
    hessian: [[f64; N]; N],
    gamma: [[f64; N]; N],
}

impl<const N: usize> NewtonEsc<N> {
    /// Builds the controller, refusing any parameter outside its range: everything
    /// [`GradientEsc::new`](crate::GradientEsc::new) refuses, plus non-positive Hessian and
    /// Riccati cut-offs or `gamma_limit`, a non-negative `initial_gamma` or one whose `Gamma(0)`
    /// lies outside the guard, and the coincidences that bias the Hessian estimate:
    /// `w_i + w_j = w_k + w_l` (pairs sharing no index, `i = j` allowed) and
    /// `w_i + w_j + w_k = w_l`.
    pub fn new(config: NewtonConfig<N>) -> Result<Self, ConfigError> {
        Self::with_inputs(config, N)
    }

    /// Builds the controller for `n` inputs, `1 <= n <= N`: `N` is a capacity and only the
    /// first `n` entries of the config's arrays (and the leading `n x n` block of the Hessian
    /// and `Gamma`) are used. Every step works on them in the order an exact
    /// `NewtonEsc::<n>` does, so the two give the same trajectory bit for bit. Refuses what
    /// [`NewtonEsc::new`] refuses, and `n = 0` or `n > N`.
    pub fn with_inputs(config: NewtonConfig<N>, n: usize) -> Result<Self, ConfigError> {
        let dither = Dither::new(
            config.dt_s,
            config.amplitude,
            config.frequency,
            config.highpass,
            config.coincidence_tol,
            true,
            n,
        )?;
        let front = DitherFront::new(
            dither,
            config.highpass,
            config.gradient_lowpass,
            "gradient_lowpass",
            config.goal,
        )?;
        let hessian_pole = pole(
            positive("hessian_lowpass", config.hessian_lowpass)?,
            config.dt_s,
        );
        positive("riccati", config.riccati)?;
        positive("gamma_limit", config.gamma_limit)?;
        if finite("initial_gamma", config.initial_gamma)? >= 0.0 {
            return Err(ConfigError::OutOfRange {
                name: "initial_gamma",
                value: config.initial_gamma,
                allowed: "must be < 0 (Gamma estimates the inverse Hessian at a maximum)",
            });
        }
        if -config.initial_gamma * libm::sqrt(n as f64) > config.gamma_limit {
            return Err(ConfigError::OutOfRange {
                name: "initial_gamma",
                value: config.initial_gamma,
                allowed: "Gamma(0) = initial_gamma I must satisfy |Gamma(0)|_F <= gamma_limit",
            });
        }
        nonnegative_gain(config.gain)?;
        Ok(Self {
            gamma: scaled_identity(config.initial_gamma, n),
            config,
            front,
            hessian_pole,
            hessian: [[0.0; N]; N],
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &NewtonConfig<N> {
        &self.config
    }

    /// The estimate `theta_hat` of the optimizer (the plant input without the dither).
    #[must_use]
    pub fn estimate(&self) -> &[f64; N] {
        self.front.estimate()
    }

    /// The gradient estimate `G_hat` used at the last step, in the user's units (it estimates
    /// `dy/dtheta` whichever the goal).
    #[must_use]
    pub fn gradient(&self) -> [f64; N] {
        self.front.gradient()
    }

    /// The low-passed Hessian estimate `H_hat` used at the last step, in the user's units.
    #[must_use]
    pub fn hessian(&self) -> [[f64; N]; N] {
        self.scaled(&self.hessian)
    }

    /// The Riccati estimate `Gamma` of the inverse Hessian, in the user's units (the inverse of
    /// [`NewtonEsc::hessian`] at the filter's equilibrium).
    #[must_use]
    pub fn inverse_hessian(&self) -> [[f64; N]; N] {
        self.scaled(&self.gamma)
    }

    /// Words of a snapshot ([`Controller::save_state`]) at the capacity, `n = N`: the frame
    /// (tag, inputs, configuration fingerprint, checksum), the step count, whether started,
    /// the high-pass state, `theta_hat`, the gradient estimate, the Hessian estimate and
    /// `Gamma`: `4 + 3 + 2 N + 2 N^2`. A snapshot holds the `n` inputs in use,
    /// `4 + 3 + 2 n + 2 n^2` words ([`Controller::state_len`]), so a buffer of `STATE_LEN`
    /// words fits any `n`.
    pub const STATE_LEN: usize = FRAME_WORDS + DitherFront::<N>::STATE_WORDS + 2 * N * N;

    /// The front end, for the lanes to read the parameters it checked.
    #[inline(always)]
    pub(crate) fn front(&self) -> &DitherFront<N> {
        &self.front
    }

    /// The pole of the Hessian estimate's low-pass.
    #[inline(always)]
    pub(crate) fn hessian_pole(&self) -> f64 {
        self.hessian_pole
    }

    fn scaled(&self, m: &[[f64; N]; N]) -> [[f64; N]; N] {
        let mut out = *m;
        for row in &mut out {
            for v in row {
                *v *= self.front.sense();
            }
        }
        out
    }

    /// One Euler step of eq. (1.8), then the guard, over the `n` inputs in use. Returns the
    /// fault if the guard acted.
    #[inline]
    fn riccati(&mut self, n: usize) -> Option<Fault> {
        if n == N {
            self.riccati_n(N)
        } else {
            self.riccati_n(n)
        }
    }

    #[inline(always)]
    fn riccati_n(&mut self, n: usize) -> Option<Fault> {
        let n = n.min(N);
        let g = &self.gamma;
        let h = &self.hessian;
        // P = H Gamma, then Gamma H Gamma = Gamma P, kept symmetric by computing the upper
        // triangle and mirroring it; over the leading `n x n` block. Each entry is the sum
        // over `m` in ascending order from 0.0 either way: small capacities take the dot
        // products as written (fastest when unrolled), larger ones run `m` outside `j` so the
        // inner loop walks rows (contiguous, independent entries) rather than columns.
        let c = self.front.dt() * self.config.riccati;
        let mut next = [[0.0; N]; N];
        let sq = if N <= COINCIDENCE_FREE_INPUTS {
            riccati_next(g, h, c, &mut [[0.0; N]; N], &mut next, n)
        } else {
            let mut p = [[0.0; N]; N];
            let mut total = 0.0;
            for (p_row, h_row) in p.iter_mut().zip(h).take(n) {
                for (&him, g_row) in h_row.iter().zip(g).take(n) {
                    for (pij, &gmj) in p_row.iter_mut().zip(g_row).take(n) {
                        *pij += him * gmj;
                    }
                }
            }
            let mut ghg = [0.0; N];
            for i in 0..n {
                ghg.fill(0.0);
                for (&gim, p_row) in g[i].iter().zip(&p).take(n) {
                    for (acc, &pmj) in ghg[i..n].iter_mut().zip(&p_row[i..n]) {
                        *acc += gim * pmj;
                    }
                }
                for j in i..n {
                    let v = g[i][j] + c * (g[i][j] - ghg[j]);
                    next[i][j] = v;
                    next[j][i] = v;
                    total += if i == j { v * v } else { 2.0 * v * v };
                }
            }
            total
        };
        let norm = libm::sqrt(sq);
        if guard_acts(norm, self.config.gamma_limit) {
            self.gamma = scaled_identity(self.config.initial_gamma, n);
            Some(Fault::RiccatiGuard { norm })
        } else {
            self.gamma = next;
            None
        }
    }
}

/// The demodulation signals at one step from the sines `s_i = sin(w_i t)`: `d_i = s_i / a_i`,
/// which serves both estimates, and the gradient's `M_i = 2 d_i`.
#[inline(always)]
pub(crate) fn demodulation<const N: usize>(
    s: &[f64; N],
    a: &[f64; N],
    n: usize,
) -> ([f64; N], [f64; N]) {
    let mut d = [0.0; N];
    let mut m = [0.0; N];
    for i in 0..n.min(N) {
        d[i] = s[i] / a[i];
        m[i] = 2.0 * d[i];
    }
    (d, m)
}

/// The demodulated Hessian estimate `H_ii = 16 (d_i^2 - 1 / (2 a_i^2)) y_hp`,
/// `H_ij = 4 d_i d_j y_hp`, each through the low-pass of pole `pole`, kept symmetric, over the
/// leading `n x n` block; for one run or for lanes.
#[inline(always)]
pub(crate) fn hessian_update<L: Lane, const N: usize>(
    hessian: &mut [[L; N]; N],
    d: &[f64; N],
    a: &[f64; N],
    pole: f64,
    y_hp: L,
    n: usize,
) {
    for i in 0..n.min(N) {
        let hii = L::splat(16.0 * (d[i] * d[i] - 0.5 / (a[i] * a[i]))).mul(y_hp);
        lowpass(&mut hessian[i][i], pole, hii);
        for j in i + 1..n.min(N) {
            let hij = L::splat(4.0 * d[i] * d[j]).mul(y_hp);
            lowpass(&mut hessian[i][j], pole, hij);
            hessian[j][i] = hessian[i][j];
        }
    }
}

/// One Euler step of eq. (1.8), `next = Gamma + c (Gamma - Gamma H Gamma)`, over the leading
/// `n x n` block, as dot products (the form for small capacities): `P = H Gamma`, then the upper
/// triangle of `Gamma P`, mirrored (`p` is scratch: every entry read is written first).
/// Returns the squared Frobenius norm of `next`. For one run or for lanes.
#[inline(always)]
pub(crate) fn riccati_next<L: Lane, const N: usize>(
    g: &[[L; N]; N],
    h: &[[L; N]; N],
    c: f64,
    p: &mut [[L; N]; N],
    next: &mut [[L; N]; N],
    n: usize,
) -> L {
    let n = n.min(N);
    for i in 0..n {
        for j in 0..n {
            let mut acc = L::splat(0.0);
            for m in 0..n {
                acc = acc.add(h[i][m].mul(g[m][j]));
            }
            p[i][j] = acc;
        }
    }
    let mut sq = L::splat(0.0);
    for i in 0..n {
        for j in i..n {
            let mut ghg = L::splat(0.0);
            for m in 0..n {
                ghg = ghg.add(g[i][m].mul(p[m][j]));
            }
            let v = g[i][j].add(L::splat(c).mul(g[i][j].sub(ghg)));
            next[i][j] = v;
            next[j][i] = v;
            let vv = if i == j {
                v.mul(v)
            } else {
                L::splat(2.0).mul(v).mul(v)
            };
            sq = sq.add(vv);
        }
    }
    sq
}

/// The Newton law's rate of one input, `u_i = -k sum_j Gamma_ij G_hat_j` over the `n` inputs
/// (the sum from `-0`, as `Iterator::sum` starts it); for one run or for lanes.
#[inline(always)]
pub(crate) fn newton_rate<L: Lane, const N: usize>(
    row: &[L; N],
    gradient: &[L; N],
    gain: f64,
    n: usize,
) -> L {
    let mut acc = L::splat(-0.0);
    for (g, d) in row.iter().zip(gradient).take(n) {
        acc = acc.add(g.mul(*d));
    }
    L::splat(-gain).mul(acc)
}

/// Whether the guard acts on a `Gamma` of Frobenius norm `norm`: above `limit`, or NaN.
#[inline(always)]
pub(crate) fn guard_acts(norm: f64, limit: f64) -> bool {
    norm.is_nan() || norm > limit
}

/// `v I` on the leading `n x n` block, zero elsewhere.
pub(crate) fn scaled_identity<const N: usize>(v: f64, n: usize) -> [[f64; N]; N] {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate().take(n) {
        row[i] = v;
    }
    m
}

impl<const N: usize> DitherStep<N> for NewtonEsc<N> {
    #[inline(always)]
    fn inputs_in_use(&self) -> usize {
        self.front.inputs()
    }

    #[inline(always)]
    fn at_capacity(&self) -> bool {
        self.front.at_capacity()
    }

    #[inline(always)]
    fn take_state(&mut self, other: &Self) {
        self.front.take_state(&other.front);
        self.hessian = other.hessian;
        self.gamma = other.gamma;
    }

    #[inline]
    fn refused(&mut self, fault: Fault) -> Step {
        self.front.refused(fault)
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
            return self.front.refused_slices(theta_len);
        };
        let gain = self.config.gain;
        let tick = self.front.begin(y, theta, u);
        let Some(measured) = tick.measured else {
            return self.front.held(&tick, gain, n);
        };
        let (y_hp, s) = (measured.y_hp, &measured.sines);
        let a = *self.front.amplitude();
        let (d, m) = demodulation(s, &a, n);
        self.front.demodulate_gradient(&m, y_hp, n);
        hessian_update(&mut self.hessian, &d, &a, self.hessian_pole, y_hp, n);
        let fault = self.riccati(n);

        let gradient = self.front.internal_gradient();
        for (ui, row) in u.iter_mut().zip(&self.gamma) {
            *ui = newton_rate(row, gradient, gain, n);
        }
        // At a bound, the projected Newton step: an estimate its bound holds drops out, and the
        // free ones move with their own block of `Gamma` on their own gradient, so they settle
        // where their gradient vanishes (the constrained optimum) instead of where the coupling
        // through `Gamma` to the held input's gradient balances it.
        let mut held = [false; N];
        let mut any = false;
        for i in 0..n {
            held[i] = lim.holds(i, self.front.estimate()[i], u[i], self.front.amplitude()[i]);
            any |= held[i];
        }
        if any {
            let gradient = self.front.internal_gradient();
            for i in 0..n {
                let mut acc = 0.0;
                if !held[i] {
                    for j in 0..n {
                        if !held[j] {
                            acc += self.gamma[i][j] * gradient[j];
                        }
                    }
                }
                u[i] = -gain * acc;
            }
        }
        self.front
            .finish(&tick, &measured, u, theta, gain, fault, lim, n)
    }
}

impl<const N: usize> NewtonEsc<N> {
    /// Tests only: the shared front end, to switch its dither to the exact reference.
    #[cfg(test)]
    pub(crate) fn front_mut(&mut self) -> &mut DitherFront<N> {
        &mut self.front
    }
}

impl<const N: usize> Controller for NewtonEsc<N> {
    fn inputs(&self) -> usize {
        self.front.inputs()
    }

    fn dt_s(&self) -> f64 {
        self.front.dt()
    }

    #[inline]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        dither::step(self, y, theta, u)
    }

    #[inline]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        dither::step_limited(self, y, theta, u, limits)
    }

    fn state_len(&self) -> usize {
        let n = self.front.inputs();
        FRAME_WORDS + self.front.state_words() + 2 * n * n
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let n = self.front.inputs();
        let mut w = Writer::begin(
            out,
            self.state_len(),
            Kind::Newton,
            n,
            self.config.fingerprint(n),
        )?;
        self.front.save(&mut w);
        for row in self.hessian[..n].iter().chain(&self.gamma[..n]) {
            w.f64s(&row[..n]);
        }
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let n = self.front.inputs();
        let mut r = Reader::begin(
            words,
            self.state_len(),
            Kind::Newton,
            n,
            self.config.fingerprint(n),
        )?;
        let mut front = self.front;
        front.restore(&mut r)?;
        self.front = front;
        for row in self.hessian[..n]
            .iter_mut()
            .chain(self.gamma[..n].iter_mut())
        {
            r.f64s(&mut row[..n]);
        }
        Ok(())
    }

    fn reset(&mut self) {
        self.front.reset();
        self.hessian = [[0.0; N]; N];
        self.gamma = scaled_identity(self.config.initial_gamma, self.front.inputs());
    }
}
