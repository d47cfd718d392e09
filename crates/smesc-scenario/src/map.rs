//! Objective maps `y = h(x)` (of a static plant) or `y = h(z)` (of an LTI plant): an
//! expression from the scenario file, or a built-in.

use serde::Deserialize;

use crate::error::{Checked, KeyError};
use crate::spec::words;

words! {
    /// `plant.map`: the built-in maps.
    BuiltinMap { Rosenbrock = "rosenbrock", Quadratic = "quadratic" }
}

/// The keys of `[plant]` that define an objective.
#[derive(Clone, Debug, Default)]
pub struct ObjectiveKeys {
    /// An expression.
    pub objective: Option<String>,
    /// A built-in map.
    pub map: Option<BuiltinMap>,
    /// The quadratic map's Hessian.
    pub hessian: Option<Vec<Vec<f64>>>,
    /// The quadratic map's value at its centre.
    pub peak: Option<f64>,
    /// The optimum (the quadratic map's centre).
    pub optimum: Option<Vec<f64>>,
}

/// A static map, as the scenario names it.
#[derive(Clone, Debug)]
pub enum MapSpec {
    /// An expression over `x1..xn` and the time `t`, compiled once.
    Expression(Box<Expression>),
    /// The thesis' Rosenbrock-type map (eq. 2.39): `y = -(x1^2 + (x2 - x1^2)^2)`, maximum 0 at
    /// the origin.
    Rosenbrock,
    /// A quadratic `y = peak + 1/2 (x - c)^T H (x - c)` (eq. 4.26).
    Quadratic {
        /// Row-major `n x n` symmetric, definite Hessian.
        hessian: Vec<f64>,
        /// The extremum `c`.
        center: Vec<f64>,
        /// `y` at the extremum.
        peak: f64,
    },
    /// The output of a benchmark plant's own model (`kind = "pv"`, `"wind"`, ...), described in
    /// words; it is not a function of the inputs alone, so [`MapSpec::eval`] gives NaN.
    PlantOutput(&'static str),
}

/// An expression map, compiled once, kept with its source text.
#[derive(Clone, Debug)]
pub struct Expression {
    expr: smesc_expr::Expr,
}

impl MapSpec {
    /// Reads the objective of a plant from its keys: an expression over `{var}1..{var}{arity}`
    /// (`x` for a static map, `z` for an LTI plant) or a built-in map. `arity_key` is the key
    /// that fixes the number of arguments (`plant.x0` for a static map, `plant.c` for an LTI
    /// plant), named when a built-in does not fit it.
    pub fn from_keys(
        keys: ObjectiveKeys,
        arity: usize,
        var: char,
        arity_key: &str,
    ) -> Checked<Self> {
        let key = |k: &str| format!("plant.{k}");
        let ObjectiveKeys {
            objective,
            map,
            hessian,
            peak,
            optimum,
        } = keys;
        let hessian_given = hessian.is_some();
        let spec = match (objective, map) {
            (Some(_), Some(_)) => {
                return Err(KeyError::new(
                    key("objective"),
                    "give either `objective` (an expression) or `map` (a built-in), not both",
                ))
            }
            (None, None) => {
                let example = if var == 'x' {
                    "objective = \"-(x1^2 + x2^2)\""
                } else {
                    "objective = \"5 - (z1^2 + z2^2)\""
                };
                return Err(KeyError::new(
                    key("objective"),
                    format!(
                        "missing: write the map as an expression over {var}1..{var}n{} and the time t, e.g. {example}, or name a built-in with `map`",
                        if var == 'x' { "" } else { " (z = C x)" }
                    ),
                ));
            }
            (Some(src), None) => Self::expression_over(&src, arity, var)
                .map_err(|m| KeyError::new(key("objective"), m))?,
            (None, Some(BuiltinMap::Rosenbrock)) if arity == 2 => Self::Rosenbrock,
            (None, Some(BuiltinMap::Rosenbrock)) => {
                return Err(KeyError::new(
                    arity_key,
                    format!("the rosenbrock map has 2 arguments, {var} has {arity}"),
                ))
            }
            (None, Some(BuiltinMap::Quadratic)) => {
                let hessian = hessian.ok_or_else(|| {
                    KeyError::new(
                        key("hessian"),
                        format!("missing: the quadratic map needs its {arity} x {arity} Hessian"),
                    )
                })?;
                let center = optimum.ok_or_else(|| {
                    KeyError::new(
                        key("optimum"),
                        "missing: the quadratic map is centred on the optimum",
                    )
                })?;
                Self::quadratic(hessian, center, peak.unwrap_or(0.0))?
            }
        };
        if !matches!(spec, Self::Quadratic { .. }) {
            for (k, given) in [("hessian", hessian_given), ("peak", peak.is_some())] {
                if given {
                    return Err(KeyError::new(key(k), "only applies to map = \"quadratic\""));
                }
            }
        }
        Ok(spec)
    }

    /// Parses an expression map over `n` inputs (`x1..xn`, `n` from the length of `x0`).
    pub fn expression(src: &str, n: usize) -> Result<Self, String> {
        Self::expression_over(src, n, 'x')
    }

    /// Parses an expression over `{var}1..{var}n`.
    fn expression_over(src: &str, n: usize, var: char) -> Result<Self, String> {
        let renamed;
        let text = if var == 'x' {
            src
        } else {
            let (r, clash) = renumber(src, var, 'x');
            if let Some(word) = clash {
                return Err(format!(
                    "`{word}`: the objective is a function of {var}1..{var}{n} (z = C x), not of the state"
                ));
            }
            renamed = r;
            &renamed
        };
        let expr = smesc_expr::Expr::parse(text, n).map_err(|e| {
            let (text, _) = renumber(&e.to_string(), 'x', var);
            if var != 'x' {
                format!("{text} (C has {n} rows, so the objective takes {var}1..{var}{n} and t)")
            } else if text.contains("unknown identifier") {
                format!("{text} (x0 has {n} elements, so the map takes x1..x{n} and t)")
            } else {
                text
            }
        })?;
        Ok(Self::Expression(Box::new(Expression { expr })))
    }

    /// Checks and builds a quadratic map. Errors carry the key.
    pub fn quadratic(hessian: Vec<Vec<f64>>, center: Vec<f64>, peak: f64) -> Checked<Self> {
        let err = |k: &str, m: String| KeyError::new(k, m);
        let n = center.len();
        if hessian.len() != n || hessian.iter().any(|row| row.len() != n) {
            return Err(err(
                "plant.hessian",
                format!("must be an {n} x {n} matrix (one row per input), as many as the optimum has elements"),
            ));
        }
        if !peak.is_finite() {
            return Err(err("plant.peak", "must be a finite number".into()));
        }
        let flat: Vec<f64> = hessian.into_iter().flatten().collect();
        if flat.iter().any(|v| !v.is_finite()) {
            return Err(err("plant.hessian", "must hold finite numbers".into()));
        }
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (flat[i * n + j], flat[j * n + i]);
                if (a - b).abs() > 1e-12 * (1.0 + a.abs().max(b.abs())) {
                    return Err(err(
                        "plant.hessian",
                        format!(
                            "must be symmetric: element ({}, {}) = {a} but ({}, {}) = {b}",
                            i + 1,
                            j + 1,
                            j + 1,
                            i + 1
                        ),
                    ));
                }
            }
        }
        let negated: Vec<f64> = flat.iter().map(|v| -v).collect();
        if !positive_definite(&flat, n) && !positive_definite(&negated, n) {
            return Err(err(
                "plant.hessian",
                "must be definite (negative definite for a maximum, positive definite for a minimum), so that the extremum is unique".into(),
            ));
        }
        Ok(Self::Quadratic {
            hessian: flat,
            center,
            peak,
        })
    }

    /// Evaluates `h(x)` at `t = 0`: [`MapSpec::eval_at`]`(x, 0.0)`, the value at every time
    /// for a map that does not use the time ([`MapSpec::uses_time`]).
    #[inline]
    #[must_use]
    pub fn eval(&self, x: &[f64]) -> f64 {
        match self {
            Self::Expression(e) => e.eval(x),
            map => map.eval_at(x, 0.0),
        }
    }

    /// Evaluates `h(x, t)` at the time `t` (s); only an expression can depend on it.
    #[inline]
    #[must_use]
    pub fn eval_at(&self, x: &[f64], t: f64) -> f64 {
        match self {
            Self::Expression(e) => e.eval_at(x, t),
            Self::Rosenbrock => rosenbrock(x),
            Self::Quadratic {
                hessian,
                center,
                peak,
            } => quadratic(hessian, center, *peak, x),
            Self::PlantOutput(_) => f64::NAN,
        }
    }

    /// Whether the map changes with the time: an expression that uses `t`.
    #[must_use]
    pub fn uses_time(&self) -> bool {
        matches!(self, Self::Expression(e) if e.uses_time())
    }

    /// A short description for summaries: the expression, or the built-in's formula.
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            Self::Expression(e) => e.expr.source().to_string(),
            Self::Rosenbrock => "-(x1^2 + (x2 - x1^2)^2)".into(),
            Self::Quadratic { peak, .. } => format!("{peak} + 1/2 (x - x*)^T H (x - x*)"),
            Self::PlantOutput(what) => (*what).to_string(),
        }
    }

    /// Central-difference estimate of `dh/dx_i` at `x`; used for diagnostics only, never by a
    /// controller.
    #[must_use]
    pub fn partial_estimate(&self, x: &[f64], i: usize) -> f64 {
        let mut probe = x.to_vec();
        let step = 1e-6 * (1.0 + x[i].abs());
        probe[i] = x[i] + step;
        let up = self.eval(&probe);
        probe[i] = x[i] - step;
        let down = self.eval(&probe);
        (up - down) / (2.0 * step)
    }
}

/// Renames the numbered variables `{from}1, {from}2, ...` of `src` to `{to}1, ...`; returns the
/// renamed text and the first numbered `{to}` variable already in `src`, if any.
fn renumber(src: &str, from: char, to: char) -> (String, Option<String>) {
    let mut out = String::with_capacity(src.len());
    let mut clash = None;
    let chars: Vec<char> = src.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            let numbered = |p: char| {
                word.len() > 1
                    && word.starts_with(p)
                    && word[1..].bytes().all(|b| b.is_ascii_digit())
            };
            if numbered(to) && clash.is_none() {
                clash = Some(word.clone());
            }
            if numbered(from) {
                out.push(to);
                out.push_str(&word[1..]);
            } else {
                out.push_str(&word);
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    (out, clash)
}

impl Expression {
    /// Evaluates the compiled expression (at `t = 0`, see [`Expression::eval_at`]).
    #[inline(always)]
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.expr.eval(x)
    }

    /// Evaluates the compiled expression at the time `t` (s).
    #[inline(always)]
    pub fn eval_at(&self, x: &[f64], t: f64) -> f64 {
        self.expr.eval_at(x, t)
    }

    /// Whether the expression uses the time `t`.
    #[must_use]
    pub fn uses_time(&self) -> bool {
        self.expr.uses_time()
    }

    /// Evaluates it at `out.len()` points given as columns (`cols[i][p]` is `x{i+1}` at point
    /// `p`), each value bit for bit [`Expression::eval`]'s (see `smesc_expr::Expr::eval_batch`).
    #[inline]
    pub fn eval_batch(&self, cols: &[&[f64]], out: &mut [f64]) {
        self.expr.eval_batch(cols, out);
    }

    /// [`Expression::eval_batch`] from owned columns (`Vec`s, arrays), their slices gathered
    /// without an allocation for up to eight inputs: a batch calls it at every step.
    #[inline]
    pub fn eval_columns<C: AsRef<[f64]>>(&self, cols: &[C], out: &mut [f64]) {
        self.eval_columns_at(cols, 0.0, out);
    }

    /// [`Expression::eval_columns`] with every point at the time `t` (s): the runs of a batch
    /// step together, so they share it.
    #[inline]
    pub fn eval_columns_at<C: AsRef<[f64]>>(&self, cols: &[C], t: f64, out: &mut [f64]) {
        const FEW: usize = 8;
        if cols.len() <= FEW {
            let mut refs: [&[f64]; FEW] = [&[]; FEW];
            for (r, c) in refs.iter_mut().zip(cols) {
                *r = c.as_ref();
            }
            self.expr.eval_batch_at(&refs[..cols.len()], t, out);
        } else {
            let refs: Vec<&[f64]> = cols.iter().map(AsRef::as_ref).collect();
            self.expr.eval_batch_at(&refs, t, out);
        }
    }
}

/// The thesis' Rosenbrock-type map, eq. (2.39).
#[inline(always)]
#[must_use]
pub fn rosenbrock(x: &[f64]) -> f64 {
    let (x1, x2) = (x[0], x[1]);
    let a = x2 - x1 * x1;
    -(x1 * x1 + a * a)
}

#[inline]
fn quadratic(h: &[f64], c: &[f64], peak: f64, x: &[f64]) -> f64 {
    let n = c.len();
    let mut acc = 0.0;
    for i in 0..n {
        let di = x[i] - c[i];
        let row = &h[i * n..(i + 1) * n];
        let mut s = 0.0;
        for j in 0..n {
            s += row[j] * (x[j] - c[j]);
        }
        acc += di * s;
    }
    peak + 0.5 * acc
}

fn positive_definite(a: &[f64], n: usize) -> bool {
    // Cholesky: succeeds exactly when `a` is symmetric positive definite.
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_matches_eq_4_25() {
        // Eq. (4.25) with eps = 0.1 is eq. (4.26) with H = [[-2, 0.2], [0.2, -2]], peak 5.
        let m = MapSpec::quadratic(vec![vec![-2.0, 0.2], vec![0.2, -2.0]], vec![0.0, 0.0], 5.0)
            .unwrap();
        let (z1, z2) = (0.7, -1.3);
        let expected = 5.0 - (z1 * z1 + z2 * z2 - 2.0 * 0.1 * z1 * z2);
        assert!((m.eval(&[z1, z2]) - expected).abs() < 1e-12);
    }

    #[test]
    fn quadratic_refuses_bad_hessians() {
        let e = MapSpec::quadratic(vec![vec![-1.0, 0.0], vec![0.0, 1.0]], vec![0.0; 2], 0.0)
            .unwrap_err();
        assert!(e.message.contains("definite"), "{}", e.message);
        let e = MapSpec::quadratic(vec![vec![-1.0, 0.5], vec![0.0, -1.0]], vec![0.0; 2], 0.0)
            .unwrap_err();
        assert!(e.message.contains("symmetric"), "{}", e.message);
        let e = MapSpec::quadratic(vec![vec![-1.0]], vec![0.0; 2], 0.0).unwrap_err();
        assert!(e.message.contains("2 x 2"), "{}", e.message);
    }

    /// A unary minus in front of a parenthesized sum once evaluated wrong (a reordering inside
    /// the expression parser): the three-input scenario of the simulator's tests diverged.
    #[test]
    fn expression_with_a_negated_sum_evaluates_right() {
        let src = "-( (x1-0.5)^2 + (x2+0.5)^2 + (x3-1)^2 + 0.3*(x1-0.5)*(x2+0.5) )";
        let m = MapSpec::expression(src, 3).unwrap();
        let x = [-1.0, 1.0, -1.0];
        let expected = -(1.5f64.powi(2) + 1.5f64.powi(2) + 4.0 + 0.3 * -1.5 * 1.5);
        assert!(
            (m.eval(&x) - expected).abs() < 1e-12,
            "{} vs {expected}",
            m.eval(&x)
        );
    }

    #[test]
    fn partial_estimate_of_rosenbrock() {
        // dh/dx1 = -(2 x1 - 4 x1 (x2 - x1^2)); at (-1.5, -1.5): 25.5.
        let g = MapSpec::Rosenbrock.partial_estimate(&[-1.5, -1.5], 0);
        assert!((g - 25.5).abs() < 1e-5, "{g}");
    }
}
