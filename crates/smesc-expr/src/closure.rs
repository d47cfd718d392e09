//! Tree-of-closures evaluator, kept as the alternative to the register
//! program so the two can be compared in the benchmark.
//!
//! The closures are built node by node in topological order (no recursion
//! while building), but calling one calls its operands' closures, so the
//! call depth is the expression's depth: [`crate::Expr::closure_tree`] builds
//! closures only for expressions at most [`MAX_DEPTH`] deep.

use std::sync::Arc;

use crate::ir::{Bin, Tree, Un, N};

/// Deepest expression given a closure tree.
pub(crate) const MAX_DEPTH: usize = 64;

/// Compiled closure.
/// Its arguments are the inputs and the time.
pub(crate) type F = Arc<dyn Fn(&[f64], f64) -> f64 + Send + Sync>;

macro_rules! bin {
    ($a:expr, $b:expr, $fa:expr, $fb:expr, |$u:ident, $v:ident| $body:expr) => {{
        match ($a, $b) {
            (N::Var(i), N::Var(j)) => {
                let (i, j) = (i as usize, j as usize);
                Arc::new(move |x: &[f64], _: f64| {
                    let ($u, $v) = (x[i], x[j]);
                    $body
                }) as F
            }
            (N::Var(i), N::Const(c)) => {
                let (i, c) = (i as usize, f64::from_bits(c));
                Arc::new(move |x: &[f64], _: f64| {
                    let ($u, $v) = (x[i], c);
                    $body
                })
            }
            (N::Const(c), N::Var(j)) => {
                let (c, j) = (f64::from_bits(c), j as usize);
                Arc::new(move |x: &[f64], _: f64| {
                    let ($u, $v) = (c, x[j]);
                    $body
                })
            }
            (N::Var(i), _) => {
                let (i, fb) = (i as usize, $fb.clone());
                Arc::new(move |x: &[f64], t: f64| {
                    let ($u, $v) = (x[i], fb(x, t));
                    $body
                })
            }
            (_, N::Var(j)) => {
                let (fa, j) = ($fa.clone(), j as usize);
                Arc::new(move |x: &[f64], t: f64| {
                    let ($u, $v) = (fa(x, t), x[j]);
                    $body
                })
            }
            (_, N::Const(c)) => {
                let (fa, c) = ($fa.clone(), f64::from_bits(c));
                Arc::new(move |x: &[f64], t: f64| {
                    let ($u, $v) = (fa(x, t), c);
                    $body
                })
            }
            (N::Const(c), _) => {
                let (c, fb) = (f64::from_bits(c), $fb.clone());
                Arc::new(move |x: &[f64], t: f64| {
                    let ($u, $v) = (c, fb(x, t));
                    $body
                })
            }
            _ => {
                let (fa, fb) = ($fa.clone(), $fb.clone());
                Arc::new(move |x: &[f64], t: f64| {
                    let ($u, $v) = (fa(x, t), fb(x, t));
                    $body
                })
            }
        }
    }};
}

macro_rules! un {
    ($a:expr, $fa:expr, |$u:ident| $body:expr) => {{
        match $a {
            N::Var(i) => {
                let i = i as usize;
                Arc::new(move |x: &[f64], _: f64| {
                    let $u = x[i];
                    $body
                }) as F
            }
            _ => {
                let fa = $fa.clone();
                Arc::new(move |x: &[f64], t: f64| {
                    let $u = fa(x, t);
                    $body
                })
            }
        }
    }};
}

/// Closure evaluating `t`, built node by node.
pub(crate) fn build(t: &Tree) -> F {
    let nodes = t.nodes();
    let mut fs: Vec<F> = Vec::with_capacity(nodes.len());
    for n in nodes {
        let f: F = match *n {
            N::Const(bits) => {
                let c = f64::from_bits(bits);
                Arc::new(move |_, _| c)
            }
            N::Var(i) => {
                let i = i as usize;
                Arc::new(move |x, _| x[i])
            }
            N::Time => Arc::new(move |_, t| t),
            N::Un(op, a) => {
                let (na, fa) = (nodes[a as usize], &fs[a as usize]);
                match op {
                    Un::Neg => un!(na, fa, |u| -u),
                    Un::Sqrt => un!(na, fa, |u| u.sqrt()),
                    Un::Abs => un!(na, fa, |u| u.abs()),
                    op => {
                        let f = op.func();
                        un!(na, fa, |u| f(u))
                    }
                }
            }
            N::Bin(Bin::Pow, a, b) if matches!(nodes[b as usize], N::Const(_)) => {
                let N::Const(bits) = nodes[b as usize] else {
                    unreachable!()
                };
                let (na, fa) = (nodes[a as usize], &fs[a as usize]);
                match f64::from_bits(bits) {
                    0.5 => un!(na, fa, |u| u.sqrt()),
                    2.0 => un!(na, fa, |u| u * u),
                    3.0 => un!(na, fa, |u| u * u * u),
                    4.0 => un!(na, fa, |u| {
                        let s = u * u;
                        s * s
                    }),
                    -1.0 => un!(na, fa, |u| 1.0 / u),
                    -2.0 => un!(na, fa, |u| 1.0 / (u * u)),
                    c if c.fract() == 0.0 && c.abs() <= 64.0 => {
                        let n = c as i32;
                        un!(na, fa, |u| u.powi(n))
                    }
                    c => un!(na, fa, |u| u.powf(c)),
                }
            }
            N::Bin(op, a, b) => {
                let (na, nb) = (nodes[a as usize], nodes[b as usize]);
                let (fa, fb) = (&fs[a as usize], &fs[b as usize]);
                match op {
                    Bin::Add => bin!(na, nb, fa, fb, |u, v| u + v),
                    Bin::Sub => bin!(na, nb, fa, fb, |u, v| u - v),
                    Bin::Mul => bin!(na, nb, fa, fb, |u, v| u * v),
                    Bin::Div => bin!(na, nb, fa, fb, |u, v| u / v),
                    op => bin!(na, nb, fa, fb, |u, v| op.apply(u, v)),
                }
            }
        };
        fs.push(f);
    }
    fs.pop().expect("a tree has a root")
}
