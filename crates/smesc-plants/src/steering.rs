//! Orbit steering: `n` correctors `x` move a beam's orbit `R x` through a response matrix `R`,
//! and the objective is how far the orbit is from its target `b`, `y = -||R x - b||^2`
//! (maximized; its largest value is `0`, at `x* = R^-1 b`).
//!
//! `R` is square (`n x n`), `R = U diag(s) V^T` with `U`, `V` orthogonal and the singular
//! values `s_k = condition^(-k / (n - 1))`, `k = 0..n-1`: evenly spaced in `log s` from `1`
//! down to `1 / condition`, so strong and weak directions mix as in a real machine. Everything
//! comes from one seed through ChaCha8: the entries of two `n x n` matrices of standard normal
//! draws (Box-Muller over `gen::<f64>()`, row by row, first the one of `U`, then of `V`), each
//! made orthogonal by nalgebra's QR with the columns' signs fixed so that `diag(R_qr) > 0`, then
//! the optimum `x*_i` uniform in `[-0.5, 0.5]`, and `b = R x*`. The optimum is therefore known
//! exactly: `R x* - b` is zero to the bit (the product is computed the same way both times),
//! so `y(x*) = 0`.
//!
//! The metric point ([`Plant::position_into`]) is either the inputs, against `x*`, or the
//! orbit `R x`, against `b` ([`Distance`]): the orbit's distance from its target is
//! `sqrt(-y)`, so a tolerance on it is a tolerance on the output.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Plant, PlantError};

/// What the metrics measure the distance of from the optimum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Distance {
    /// The correctors `x`, against `x* = R^-1 b`.
    Inputs,
    /// The orbit `R x`, against its target `b`: the distance is `sqrt(-y)`.
    Orbit,
}

/// The steering problem; see the module docs.
#[derive(Clone, Debug)]
pub struct Steering {
    n: usize,
    /// `R`, row-major.
    r: Vec<f64>,
    b: Vec<f64>,
    x_star: Vec<f64>,
    singular_values: Vec<f64>,
    /// The metric point.
    pub distance: Distance,
    /// The initial correctors.
    pub x0: Vec<f64>,
}

/// A standard normal draw (Box-Muller, the cosine branch).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 - u in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.gen::<f64>();
    let u2 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// An `n x n` orthogonal matrix: the Q of a QR of normal draws, with `diag(R) > 0`.
fn orthogonal(rng: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
    let draws: Vec<f64> = (0..n * n).map(|_| normal(rng)).collect();
    let qr = DMatrix::from_row_slice(n, n, &draws).qr();
    let mut q = qr.q();
    let r = qr.r();
    for j in 0..n {
        if r[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    q
}

impl Steering {
    /// The most correctors: what the dither methods run, and the response matrix stays small
    /// (128 x 128 entries).
    pub const MAX_INPUTS: usize = 128;
    /// The largest ratio of the largest to the smallest singular value.
    pub const MAX_CONDITION: f64 = 1e6;

    /// The problem of `inputs` correctors from `seed`, with singular values from 1 down to
    /// `1 / condition`, starting from `x0 = 0`.
    ///
    /// # Errors
    /// [`PlantError::TooLarge`] naming `inputs` above [`Self::MAX_INPUTS`] (checked before
    /// anything is allocated), [`PlantError::OutOfRange`] naming `inputs` for 0 or `condition`
    /// outside `[1, 1e6]` (exactly 1 for one corrector).
    pub fn new(inputs: usize, seed: u64, condition: f64) -> Result<Self, PlantError> {
        if inputs > Self::MAX_INPUTS {
            return Err(PlantError::TooLarge {
                name: "inputs",
                what: "correctors",
                given: inputs as u64,
                cap: Self::MAX_INPUTS,
            });
        }
        if inputs == 0 {
            return Err(PlantError::OutOfRange {
                name: "inputs",
                value: 0.0,
                allowed: "the number of correctors is 1 to 128",
            });
        }
        if !(condition.is_finite() && (1.0..=Self::MAX_CONDITION).contains(&condition)) {
            return Err(PlantError::OutOfRange {
                name: "condition",
                value: condition,
                allowed: "the ratio of the largest to the smallest singular value is 1 to 1e6",
            });
        }
        if inputs == 1 && condition != 1.0 {
            return Err(PlantError::OutOfRange {
                name: "condition",
                value: condition,
                allowed: "one corrector has one singular value: the ratio is 1",
            });
        }
        let n = inputs;
        let singular_values: Vec<f64> = if n == 1 {
            vec![1.0]
        } else {
            (0..n)
                .map(|k| condition.powf(-(k as f64) / (n - 1) as f64))
                .collect()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let u = orthogonal(&mut rng, n);
        let v = orthogonal(&mut rng, n);
        let mut r = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                r[i * n + j] = (0..n)
                    .map(|k| u[(i, k)] * singular_values[k] * v[(j, k)])
                    .sum();
            }
        }
        let x_star: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.5..=0.5)).collect();
        let mut b = vec![0.0; n];
        mul(&r, &x_star, &mut b);
        Ok(Self {
            n,
            r,
            b,
            x_star,
            singular_values,
            distance: Distance::Inputs,
            x0: vec![0.0; n],
        })
    }

    /// The response matrix `R`, row-major.
    #[must_use]
    pub fn response(&self) -> &[f64] {
        &self.r
    }

    /// The target orbit `b`.
    #[must_use]
    pub fn target(&self) -> &[f64] {
        &self.b
    }

    /// The optimum `x* = R^-1 b`.
    #[must_use]
    pub fn optimum(&self) -> &[f64] {
        &self.x_star
    }

    /// The singular values of `R`, largest first.
    #[must_use]
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// `y = -||R x - b||^2`.
    #[must_use]
    pub fn objective(&self, x: &[f64]) -> f64 {
        let n = self.n;
        let mut sum = 0.0;
        for i in 0..n {
            let row = &self.r[i * n..(i + 1) * n];
            let ri: f64 = row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() - self.b[i];
            sum += ri * ri;
        }
        // `+ 0.0`: the optimum's -0.0 is written 0.
        -sum + 0.0
    }
}

/// `out = R x` for row-major `r`.
fn mul(r: &[f64], x: &[f64], out: &mut [f64]) {
    let n = x.len();
    for (i, o) in out.iter_mut().enumerate() {
        *o = r[i * n..(i + 1) * n]
            .iter()
            .zip(x)
            .map(|(a, b)| a * b)
            .sum();
    }
}

impl Plant for Steering {
    fn inputs(&self) -> usize {
        self.n
    }
    fn position_dim(&self) -> usize {
        self.n
    }
    fn initial_input(&self, theta: &mut [f64]) {
        theta.copy_from_slice(&self.x0);
    }
    fn output(&mut self, theta: &[f64], _t: f64) -> f64 {
        self.objective(theta)
    }
    fn advance(&mut self, _theta: &[f64], _t: f64, _dt: f64) {}
    fn position_is_input(&self) -> bool {
        self.distance == Distance::Inputs
    }
    fn position_into(&self, theta: &[f64], out: &mut [f64]) {
        match self.distance {
            Distance::Inputs => out.copy_from_slice(&theta[..out.len()]),
            Distance::Orbit => mul(&self.r, theta, out),
        }
    }
    fn optimum_into(&self, _t: f64, out: &mut [f64]) -> Option<f64> {
        out.copy_from_slice(match self.distance {
            Distance::Inputs => &self.x_star,
            Distance::Orbit => &self.b,
        });
        Some(0.0)
    }
    fn reset(&mut self) {}
}
