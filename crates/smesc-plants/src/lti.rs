//! Linear dynamics before a static objective (thesis ch. 4, eqs 4.1-4.4 and 4.8):
//! `eta x' = A x + B v`, `z = C x`, `y = h(z)`, with `v = theta` the controller's integrator.

use crate::linalg::{self, Complex};
use crate::{Objective, Plant, PlantError, TimedObjective};

/// How the plant's state is integrated over one loop step `dt`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// One explicit Euler step per loop step.
    Euler,
    /// Classical Runge-Kutta with this many sub-steps per loop step (>= 1), `theta` held.
    Rk4 {
        /// Sub-steps per loop step.
        substeps: u32,
    },
}

/// The controller's initial input `v(0) = theta(0)`; the thesis does not state it.
#[derive(Clone, Debug, PartialEq)]
pub enum InitialInput {
    /// `v(0) = 0`. With `x(0) != 0` the plant then moves by itself towards `x = -A^-1 B 0 = 0`.
    Zero,
    /// The plant at rest at `x0`: `v(0)` solves `B v = -A x0` (least squares if `B` is tall; an
    /// error if the residual is not zero).
    Rest,
    /// A given `v(0)`.
    Given(Vec<f64>),
}

/// Parameters of [`Lti`]. Matrices are given by rows.
#[derive(Clone, Debug, PartialEq)]
pub struct LtiSpec {
    /// `A` (n x n), Hurwitz (A6).
    pub a: Vec<Vec<f64>>,
    /// `B` (n x m); `m` is the number of controller inputs.
    pub b: Vec<Vec<f64>>,
    /// `C` (p x n); `z = C x` has `p` components, the arguments of the objective.
    pub c: Vec<Vec<f64>>,
    /// Initial state `x(0)` (n).
    pub x0: Vec<f64>,
    /// Initial input.
    pub initial: InitialInput,
    /// Singular-perturbation parameter of eq. (4.8), `eta x' = A x + B v` (> 0); `1` is eq. (4.2).
    pub eta: f64,
    /// Integration of the state.
    pub integrator: Integrator,
    /// The objective's known maximizer `z*` and value `y*`, if any (for metrics).
    pub optimum: Option<(Vec<f64>, f64)>,
}

impl LtiSpec {
    /// Scenario 1 of ch. 4.5 (eq. 4.23): `A = [[0,1],[-4,-2]]`, `B = C = I`, `x0 = (3, -1.5)`.
    #[must_use]
    pub fn thesis_scenario_1(initial: InitialInput) -> Self {
        Self {
            a: vec![vec![0.0, 1.0], vec![-4.0, -2.0]],
            b: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            c: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            x0: vec![3.0, -1.5],
            initial,
            eta: 1.0,
            integrator: Integrator::Rk4 { substeps: 1 },
            optimum: Some((vec![0.0, 0.0], 5.0)),
        }
    }

    /// Scenario 2 of ch. 4.5 (eq. 4.28): `A = [[0,1],[-40,-20]]`, `B = 10 I`, `C = I`.
    #[must_use]
    pub fn thesis_scenario_2(initial: InitialInput) -> Self {
        Self {
            a: vec![vec![0.0, 1.0], vec![-40.0, -20.0]],
            b: vec![vec![10.0, 0.0], vec![0.0, 10.0]],
            ..Self::thesis_scenario_1(initial)
        }
    }
}

/// The objective of ch. 4.5, eq. (4.25) with `epsilon = 0.1`: `5 - (z1^2 + z2^2 - 0.2 z1 z2)`.
#[must_use]
pub fn thesis_ch4_objective() -> Objective {
    Box::new(|z: &[f64]| 5.0 - (z[0] * z[0] + z[1] * z[1] - 2.0 * 0.1 * z[0] * z[1]))
}

/// An LTI system before a static objective; see the module docs.
pub struct Lti {
    n: usize,
    m: usize,
    p: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    x0: Vec<f64>,
    v0: Vec<f64>,
    x: Vec<f64>,
    inv_eta: f64,
    integrator: Integrator,
    optimum: Option<(Vec<f64>, f64)>,
    eigenvalues: Vec<Complex>,
    dc_gain: Vec<f64>,
    dc_gain_singular_values: Vec<f64>,
    h: TimedObjective,
    // RK4 scratch.
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
    bv: Vec<f64>,
}

impl std::fmt::Debug for Lti {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lti")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("p", &self.p)
            .field("x", &self.x)
            .field("eigenvalues", &self.eigenvalues)
            .finish_non_exhaustive()
    }
}

/// "3 rows of lengths [2, 2, 3]", listing at most the first 8 lengths.
fn describe_rows(rows: &[Vec<f64>]) -> String {
    const SHOWN: usize = 8;
    let lengths: Vec<String> = rows
        .iter()
        .take(SHOWN)
        .map(|r| r.len().to_string())
        .collect();
    let more = if rows.len() > SHOWN { ", ..." } else { "" };
    format!(
        "{} rows of lengths [{}{more}]",
        rows.len(),
        lengths.join(", ")
    )
}

/// The values themselves when there are at most 8 of them, else their count and the first 8.
fn describe_values(v: &[f64]) -> String {
    const SHOWN: usize = 8;
    if v.len() <= SHOWN {
        format!("{v:?}")
    } else {
        format!("{} values {:?} ...", v.len(), &v[..SHOWN])
    }
}

/// `TooLarge` if `given > cap`.
fn cap(name: &'static str, what: &'static str, given: usize, cap: usize) -> Result<(), PlantError> {
    if given > cap {
        return Err(PlantError::TooLarge {
            name,
            what,
            given: given as u64,
            cap,
        });
    }
    Ok(())
}

fn flatten(
    name: &'static str,
    rows: &[Vec<f64>],
    r: Option<usize>,
    c: Option<usize>,
) -> Result<(Vec<f64>, usize, usize), PlantError> {
    let nr = rows.len();
    let nc = rows.first().map_or(0, Vec::len);
    let shape_err = |expected: String| PlantError::Shape {
        name,
        expected,
        got: describe_rows(rows),
    };
    if nr == 0 || nc == 0 || rows.iter().any(|row| row.len() != nc) {
        return Err(shape_err(
            "a non-empty matrix with rows of equal length".into(),
        ));
    }
    if r.is_some_and(|r| r != nr) || c.is_some_and(|c| c != nc) {
        return Err(shape_err(format!(
            "{} x {}",
            r.map_or("any".into(), |v| v.to_string()),
            c.map_or("any".into(), |v| v.to_string())
        )));
    }
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    if let Some(&v) = flat.iter().find(|v| !v.is_finite()) {
        return Err(PlantError::OutOfRange {
            name,
            value: v,
            allowed: "entries must be finite",
        });
    }
    Ok((flat, nr, nc))
}

/// `A` (n x n) from its rows: at most [`Lti::MAX_STATES`] states, square, finite.
fn state_matrix(a: &[Vec<f64>]) -> Result<(Vec<f64>, usize), PlantError> {
    cap("a", "rows (states)", a.len(), Lti::MAX_STATES)?;
    let (a, n, _) = flatten("a", a, None, Some(a.len()))?;
    Ok((a, n))
}

impl LtiSpec {
    /// The initial state `x(0)` that gives the output `z0 = C x(0)`, for a square, invertible
    /// `C`. Each error names the offending parameter: `a` if `A` is not a square matrix of at
    /// most [`Lti::MAX_STATES`] states with finite entries (it fixes `n`), `c` if `C` is not
    /// `n x n` with finite entries or is singular, `z0` if it does not have `n` finite values.
    pub fn state_from_output(
        a: &[Vec<f64>],
        c: &[Vec<f64>],
        z0: &[f64],
    ) -> Result<Vec<f64>, PlantError> {
        let (_, n) = state_matrix(a)?;
        cap("c", "rows (outputs)", c.len(), Lti::MAX_OUTPUTS)?;
        let (c, p, _) = flatten("c", c, None, Some(n))?;
        if p != n {
            return Err(PlantError::Shape {
                name: "c",
                expected: format!(
                    "{n} x {n}: z0 fixes x(0) only when C is square; give x0 instead"
                ),
                got: format!("{p} x {n}"),
            });
        }
        if z0.len() != n || z0.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Shape {
                name: "z0",
                expected: format!("{n} finite values, one per row of C"),
                got: describe_values(z0),
            });
        }
        linalg::solve(&c, z0, n, 1).ok_or_else(|| PlantError::Singular {
            name: "c",
            reason: "z0 = C x(0) does not fix x(0); give x0 instead".into(),
        })
    }
}

impl Lti {
    /// Relative tolerance on the DC gain's smallest singular value (A7).
    pub const DC_GAIN_TOLERANCE: f64 = 1e-9;

    /// The largest state dimension `n` (rows of `a`). At this size the checks of [`Lti::new`]
    /// take tens of milliseconds and one RK4 step about `4 n^2` multiply-adds.
    pub const MAX_STATES: usize = 200;

    /// The largest number of inputs `m` (columns of `b`).
    pub const MAX_INPUTS: usize = 200;

    /// The largest number of outputs `p` (rows of `c`).
    pub const MAX_OUTPUTS: usize = 200;

    /// Factor of the rounding margin of A6: an eigenvalue counts as stable when its real part is
    /// below `-HURWITZ_MARGIN_FACTOR * n * eps * |D^-1 A D|_F` (`D` the balancing, see
    /// [`linalg::Spectrum::rounding`]), the order of the backward error of the eigenvalue
    /// computation; closer to the imaginary axis the sign of a real part is rounding.
    pub const HURWITZ_MARGIN_FACTOR: f64 = 4.0;

    /// Builds the plant, checking A6 (A Hurwitz) and A7 (C A^-1 B non-singular).
    ///
    /// The sizes are checked against [`Lti::MAX_STATES`], [`Lti::MAX_INPUTS`] and
    /// [`Lti::MAX_OUTPUTS`] before anything is allocated or decomposed; each error names the
    /// offending parameter (`a`, `b`, `c`, `x0`, `v0`, `eta`, `substeps`, `optimum`).
    pub fn new(spec: LtiSpec, h: Objective) -> Result<Self, PlantError> {
        Self::with_timed_objective(spec, Box::new(move |z: &[f64], _t: f64| h(z)))
    }

    /// [`Lti::new`] with an objective `y = h(z, t)` of the output and the time, evaluated at
    /// the time of each measurement.
    pub fn with_timed_objective(spec: LtiSpec, h: TimedObjective) -> Result<Self, PlantError> {
        let (a, n) = state_matrix(&spec.a)?;
        cap(
            "b",
            "columns (inputs)",
            spec.b.first().map_or(0, Vec::len),
            Self::MAX_INPUTS,
        )?;
        let (b, _, m) = flatten("b", &spec.b, Some(n), None)?;
        cap("c", "rows (outputs)", spec.c.len(), Self::MAX_OUTPUTS)?;
        let (c, p, _) = flatten("c", &spec.c, None, Some(n))?;
        if spec.x0.len() != n || spec.x0.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Shape {
                name: "x0",
                expected: format!("{n} finite values"),
                got: describe_values(&spec.x0),
            });
        }
        if !(spec.eta.is_finite() && spec.eta > 0.0) {
            return Err(PlantError::OutOfRange {
                name: "eta",
                value: spec.eta,
                allowed: "must be finite and > 0",
            });
        }
        if let Integrator::Rk4 { substeps: 0 } = spec.integrator {
            return Err(PlantError::OutOfRange {
                name: "substeps",
                value: 0.0,
                allowed: "must be >= 1",
            });
        }
        let spectrum = linalg::try_spectrum(&a, n).ok_or(PlantError::NoConvergence {
            name: "a",
            what: "QR iteration for the eigenvalues of A (assumption A6), in each of its \
                       starting bases,",
            iterations: linalg::schur_iteration_limit(n),
        })?;
        let eigenvalues = spectrum.eigenvalues;
        let worst = eigenvalues[0];
        let margin = Self::HURWITZ_MARGIN_FACTOR * spectrum.rounding;
        if worst.re >= -margin {
            return Err(PlantError::NotHurwitz {
                re: worst.re,
                im: worst.im,
                count: n,
                margin,
            });
        }
        // DC gain of x' = A x + B v, z = C x: z_ss = -C A^-1 B v. A is Hurwitz, so invertible
        // in exact arithmetic; the LU decomposition still refuses a numerically singular A.
        let ainv_b = linalg::solve(&a, &b, n, m).ok_or_else(|| PlantError::Singular {
            name: "a",
            reason: format!(
                "a pivot of its LU decomposition is below {:e} times its largest entry, so the \
                 DC gain C A^-1 B (assumption A7) is not defined in floating point",
                linalg::SOLVE_PIVOT_TOLERANCE
            ),
        })?;
        let mut dc_gain = linalg::matmul(&c, &ainv_b, p, n, m);
        for g in &mut dc_gain {
            *g = -*g;
        }
        let sv = linalg::try_singular_values(&dc_gain, p, m).ok_or(PlantError::NoConvergence {
            name: "b",
            what: "SVD of the DC gain C A^-1 B (assumption A7)",
            iterations: linalg::svd_iteration_limit(p.min(m)),
        })?;
        let (smax, smin) = (sv[0], *sv.last().unwrap_or(&0.0));
        if smin.is_nan() || smin <= Self::DC_GAIN_TOLERANCE * smax {
            return Err(PlantError::SingularDcGain {
                sigma_min: smin,
                sigma_max: smax,
                tolerance: Self::DC_GAIN_TOLERANCE,
            });
        }
        let v0 = match &spec.initial {
            InitialInput::Zero => vec![0.0; m],
            InitialInput::Given(v) => {
                if v.len() != m || v.iter().any(|x| !x.is_finite()) {
                    return Err(PlantError::Shape {
                        name: "v0",
                        expected: format!("{m} finite values"),
                        got: describe_values(v),
                    });
                }
                v.clone()
            }
            InitialInput::Rest => rest_input(&a, &b, &spec.x0, n, m)?,
        };
        if let Some((zs, ys)) = &spec.optimum {
            if zs.len() != p || !ys.is_finite() {
                return Err(PlantError::Shape {
                    name: "optimum",
                    expected: format!("z* with {p} values and a finite y*"),
                    got: format!("{zs:?}, {ys}"),
                });
            }
        }
        Ok(Self {
            n,
            m,
            p,
            a,
            b,
            c,
            x: spec.x0.clone(),
            x0: spec.x0,
            v0,
            inv_eta: 1.0 / spec.eta,
            integrator: spec.integrator,
            optimum: spec.optimum,
            eigenvalues,
            dc_gain,
            dc_gain_singular_values: sv,
            h,
            k: [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            tmp: vec![0.0; n],
            bv: vec![0.0; n],
        })
    }

    /// Eigenvalues of `A`, largest real part first (of `A`, not `A / eta`).
    #[must_use]
    pub fn eigenvalues(&self) -> &[Complex] {
        &self.eigenvalues
    }

    /// The steady-state gain `G = -C A^-1 B` (p x m, row-major): at rest `z = G v`.
    #[must_use]
    pub fn dc_gain(&self) -> &[f64] {
        &self.dc_gain
    }

    /// The singular values of the DC gain `G = -C A^-1 B`, largest first (`min(p, m)` of them):
    /// the numbers A7 was checked on.
    #[must_use]
    pub fn dc_gain_singular_values(&self) -> &[f64] {
        &self.dc_gain_singular_values
    }

    /// The initial input `v(0)` this plant was built with.
    #[must_use]
    pub fn v0(&self) -> &[f64] {
        &self.v0
    }

    /// The state `x`.
    #[must_use]
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// `z = C x` into `out` (p).
    pub fn z_into(&self, out: &mut [f64]) {
        for i in 0..self.p {
            out[i] = (0..self.n)
                .map(|j| self.c[i * self.n + j] * self.x[j])
                .sum();
        }
    }

    /// `d = (A x + B v) / eta`, with `bv = B v` precomputed.
    fn deriv(a: &[f64], n: usize, x: &[f64], bv: &[f64], inv_eta: f64, d: &mut [f64]) {
        for i in 0..n {
            let mut s = bv[i];
            for j in 0..n {
                s += a[i * n + j] * x[j];
            }
            d[i] = s * inv_eta;
        }
    }
}

fn rest_input(
    a: &[f64],
    b: &[f64],
    x0: &[f64],
    n: usize,
    m: usize,
) -> Result<Vec<f64>, PlantError> {
    // Least squares B v = -A x0, from the SVD of B.
    let ax: Vec<f64> = (0..n)
        .map(|i| -(0..n).map(|j| a[i * n + j] * x0[j]).sum::<f64>())
        .collect();
    let v = linalg::least_squares(b, &ax, n, m).ok_or_else(|| PlantError::NoRestInput {
        reason: format!(
            "B has dependent columns (its smallest singular value is at most {:e} times its \
             largest)",
            linalg::RANK_TOLERANCE
        ),
    })?;
    let resid: f64 = (0..n)
        .map(|i| (0..m).map(|j| b[i * m + j] * v[j]).sum::<f64>() - ax[i])
        .map(|r| r * r)
        .sum::<f64>()
        .sqrt();
    let scale = ax.iter().map(|r| r * r).sum::<f64>().sqrt().max(1.0);
    if resid > 1e-9 * scale {
        return Err(PlantError::NoRestInput {
            reason: format!("-A x0 is not in the range of B (residual {resid:e})"),
        });
    }
    Ok(v)
}

impl Plant for Lti {
    fn inputs(&self) -> usize {
        self.m
    }

    fn position_dim(&self) -> usize {
        self.p
    }

    fn initial_input(&self, theta: &mut [f64]) {
        theta[..self.m].copy_from_slice(&self.v0);
    }

    fn output(&mut self, _theta: &[f64], t: f64) -> f64 {
        let mut z = [0.0; 8];
        if self.p <= 8 {
            self.z_into(&mut z[..self.p]);
            (self.h)(&z[..self.p], t)
        } else {
            let mut z = vec![0.0; self.p];
            self.z_into(&mut z);
            (self.h)(&z, t)
        }
    }

    fn advance(&mut self, theta: &[f64], _t: f64, dt: f64) {
        let (n, m) = (self.n, self.m);
        for i in 0..n {
            self.bv[i] = (0..m).map(|j| self.b[i * m + j] * theta[j]).sum();
        }
        match self.integrator {
            Integrator::Euler => {
                let [k1, ..] = &mut self.k;
                Self::deriv(&self.a, n, &self.x, &self.bv, self.inv_eta, k1);
                for i in 0..n {
                    self.x[i] += dt * k1[i];
                }
            }
            Integrator::Rk4 { substeps } => {
                let h = dt / f64::from(substeps);
                for _ in 0..substeps {
                    let [k1, k2, k3, k4] = &mut self.k;
                    let tmp = &mut self.tmp;
                    Self::deriv(&self.a, n, &self.x, &self.bv, self.inv_eta, k1);
                    for i in 0..n {
                        tmp[i] = self.x[i] + 0.5 * h * k1[i];
                    }
                    Self::deriv(&self.a, n, tmp, &self.bv, self.inv_eta, k2);
                    for i in 0..n {
                        tmp[i] = self.x[i] + 0.5 * h * k2[i];
                    }
                    Self::deriv(&self.a, n, tmp, &self.bv, self.inv_eta, k3);
                    for i in 0..n {
                        tmp[i] = self.x[i] + h * k3[i];
                    }
                    Self::deriv(&self.a, n, tmp, &self.bv, self.inv_eta, k4);
                    for i in 0..n {
                        self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    }
                }
            }
        }
    }

    fn position_into(&self, _theta: &[f64], out: &mut [f64]) {
        self.z_into(out);
    }

    fn optimum_into(&self, _t: f64, out: &mut [f64]) -> Option<f64> {
        let (zs, ys) = self.optimum.as_ref()?;
        out[..zs.len()].copy_from_slice(zs);
        Some(*ys)
    }

    fn reset(&mut self) {
        self.x.copy_from_slice(&self.x0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_plants_pass_the_checks_and_have_the_stated_dc_gains() {
        let p = Lti::new(
            LtiSpec::thesis_scenario_1(InitialInput::Zero),
            thesis_ch4_objective(),
        )
        .unwrap();
        for (g, w) in p.dc_gain().iter().zip([0.5, 0.25, -1.0, 0.0]) {
            assert!((g - w).abs() < 1e-12, "{:?}", p.dc_gain());
        }
        let mut p = Lti::new(
            LtiSpec::thesis_scenario_2(InitialInput::Rest),
            thesis_ch4_objective(),
        )
        .unwrap();
        for (g, w) in p.dc_gain().iter().zip([5.0, 0.25, -10.0, 0.0]) {
            assert!((g - w).abs() < 1e-12);
        }
        // At rest at x0 = (3, -1.5): B v = -A x0 = (1.5, 90), v = (0.15, 9).
        assert!((p.v0()[0] - 0.15).abs() < 1e-12 && (p.v0()[1] - 9.0).abs() < 1e-12);
        assert!((p.output(&[0.0; 2], 0.0) - (-7.15)).abs() < 1e-12);
    }

    #[test]
    fn rest_stays_at_rest_and_zero_input_decays_to_the_origin() {
        let mut p = Lti::new(
            LtiSpec::thesis_scenario_1(InitialInput::Rest),
            thesis_ch4_objective(),
        )
        .unwrap();
        let v = p.v0().to_vec();
        for k in 0..1000 {
            p.advance(&v, k as f64 * 0.01, 0.01);
        }
        assert!((p.state()[0] - 3.0).abs() < 1e-9 && (p.state()[1] + 1.5).abs() < 1e-9);
        let mut p = Lti::new(
            LtiSpec::thesis_scenario_1(InitialInput::Zero),
            thesis_ch4_objective(),
        )
        .unwrap();
        for k in 0..2000 {
            p.advance(&[0.0, 0.0], k as f64 * 0.01, 0.01);
        }
        assert!((p.output(&[0.0; 2], 0.0) - 5.0).abs() < 1e-6);
    }

    #[test]
    fn a_timed_objective_is_evaluated_at_the_time_of_the_measurement() {
        // x' = -x + v from x(0) = 1 held at rest by v = 1: z = 1 throughout, so only t moves y.
        let spec = LtiSpec {
            a: vec![vec![-1.0]],
            b: vec![vec![1.0]],
            c: vec![vec![1.0]],
            x0: vec![1.0],
            initial: InitialInput::Given(vec![1.0]),
            eta: 1.0,
            integrator: Integrator::Euler,
            optimum: None,
        };
        let h = |z: &[f64], t: f64| -(z[0] - t.sin()).powi(2);
        let mut p = Lti::with_timed_objective(spec.clone(), Box::new(h)).unwrap();
        for k in 0..50 {
            let t = k as f64 * 0.1;
            assert_eq!(
                p.output(&[1.0], t).to_bits(),
                h(&[1.0], t).to_bits(),
                "t = {t}"
            );
            p.advance(&[1.0], t, 0.1);
        }
        assert_eq!(p.state(), &[1.0]);
        assert_eq!(p.output(&[1.0], std::f64::consts::FRAC_PI_2), 0.0);
        // the untimed constructor ignores t
        let mut q = Lti::new(spec, Box::new(|z: &[f64]| z[0])).unwrap();
        assert_eq!((q.output(&[1.0], 0.0), q.output(&[1.0], 7.0)), (1.0, 1.0));
    }

    #[test]
    fn rk4_matches_the_exact_first_order_response_and_eta_speeds_it_up() {
        // x' = -x + v, v = 1, x(0) = 0: x(t) = 1 - e^-t. With eta = 0.5, x(t) = 1 - e^-2t.
        for (eta, rate) in [(1.0, 1.0), (0.5, 2.0)] {
            let spec = LtiSpec {
                a: vec![vec![-1.0]],
                b: vec![vec![1.0]],
                c: vec![vec![1.0]],
                x0: vec![0.0],
                initial: InitialInput::Zero,
                eta,
                integrator: Integrator::Rk4 { substeps: 2 },
                optimum: None,
            };
            let mut p = Lti::new(spec, Box::new(|z: &[f64]| z[0])).unwrap();
            for k in 0..100 {
                p.advance(&[1.0], k as f64 * 0.01, 0.01);
            }
            let exact = 1.0 - f64::exp(-rate * 1.0);
            assert!((p.state()[0] - exact).abs() < 1e-9, "eta {eta}");
        }
    }

    #[test]
    fn assumption_failures_say_which_and_by_how_much() {
        let mut spec = LtiSpec::thesis_scenario_1(InitialInput::Zero);
        spec.a = vec![vec![0.0, 1.0], vec![4.0, -2.0]]; // s^2 + 2s - 4: roots -1 +- sqrt(5)
        let err = Lti::new(spec.clone(), thesis_ch4_objective()).unwrap_err();
        match &err {
            PlantError::NotHurwitz { re, .. } => assert!((re - (5f64.sqrt() - 1.0)).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().contains("A6"), "{err}");
        spec.a = vec![vec![-1.0, 0.0], vec![0.0, -2.0]];
        spec.b = vec![vec![1.0, 2.0], vec![2.0, 4.0]];
        let err = Lti::new(spec, thesis_ch4_objective()).unwrap_err();
        assert!(matches!(err, PlantError::SingularDcGain { .. }), "{err:?}");
        let text = err.to_string();
        assert!(
            text.contains("A7") && text.contains("smallest singular value"),
            "{text}"
        );
    }
}
