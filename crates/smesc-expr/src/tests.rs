//! Tests that compare the compiled evaluator with exmex's own evaluation,
//! check derivatives against finite differences, and pin error messages.

use exmex::{Express, FlatEx};
use proptest::prelude::*;

use crate::ir::{NumLiteral, RefOps};
use crate::prog::MAX_REGS;
use crate::{prec, Expr, ExprError};

/// Expressions over up to four variables, compared against exmex.
const EXPRS: &[&str] = &[
    "-(x1^2 + (x2 - x1^2)^2)",
    "5 - (x1^2 + x2^2 - 2*0.1*x1*x2)",
    "x1^4 + x1^3 - 2*x1^2 - 3*x1",
    "sin(cos(x1) * exp(-x2^2/2)) + ln(1 + x1^2)",
    "tanh(atan(sinh(x1 / 3)) * cosh(x2 / 4)) - sqrt(exp(cos(x1 * x2)))",
    "x1 / (1 + x2^2) - x2 / (2 + sin(x1)) + 1 / x1",
    "- - -x1 + -(-(x2)) - (-(-(-x3)))",
    "abs(x1)^2.5 + (1 + x2^2)^-1.5 + x1^-2 + abs(x2)^0.5 + abs(x1)^-0.5",
    "(x1 + x2)^7 - x1^-3 + x2^5 - x1^-4 + x2^0",
    "2^x1 + x2^x1 / (1 + abs(x2)^x1) + abs(x1)^(x2/2)",
    "sqrt(abs(x1*x2)) + (x1^2+1)^0.5 + tanh(x1 - x2) * atan(x2)",
    "max(x1, x2) - min(x1^2, 2) + floor(x1) * ceil(x2) + signum(x1 - x2) + abs(x1)",
    "1e-3*x1^3 + 2.5E+2*x2 - .5 + pi*x1 + e^x2 + PI/E - tau",
    "log10(1 + x1^2) + log2(2 + x2^2) + log(3 + x1^2) + ln(4 + x2^2)",
    "asin(x1/4) + acos(x2/4) + atan2(x1, x2) + cbrt(x1) + exp(-x1^2) * 3",
    "x3^2 + x1*x2 - x3 + (x4 - x1)^3",
    "-((x1-1)^2 + 100*(x2 - x1^2)^2 + (x3 - 0.5)^4 + sin(x1*x2) * exp(-0.1*(x3^2 + x4^2)) + x4^2/(1 + x1^2))",
    "2^3^x1 + x1^2^0.5",
    "-x1^2 - x2^2 + (-x3)^2",
    // fusion forms: (c - a)^2, a*b + k, a*k + b, shared differences
    "(1 - x1)^2 + 3*x2 + x1*x2 + 2 + (x1 - x2)^2 + x1^2 + 5 + 2*x3 + x4",
    "(x1 - x2)^2 + (x1 - x2) + x3*x3 + (x3*x3)*2 + (x4 - 2)^2*(x4 - 2)",
    "-(-x1)",
    "-2.5",
    "x2",
];

/// exmex's value for `src` (after the same precedence pre-pass) at `x`.
fn exmex_eval(src: &str, x: &[f64]) -> f64 {
    let text = prec::rewrite(src).expect("pre-pass");
    let flat = FlatEx::<f64, RefOps, NumLiteral>::parse(&text).expect("exmex parse");
    let vals: Vec<f64> = flat
        .var_names()
        .iter()
        .map(|n| x[n[1..].parse::<usize>().unwrap() - 1])
        .collect();
    flat.eval_relaxed(&vals).expect("exmex eval")
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn compiled_matches_exmex(x in prop::array::uniform4(-3.0f64..3.0)) {
        for src in EXPRS {
            let e = Expr::parse(src, 4).unwrap();
            let (got, want) = (e.eval(&x), exmex_eval(src, &x));
            prop_assert!(close(got, want, 1e-12), "{src} at {x:?}: compiled {got}, exmex {want}");
            // where the pre-pass and the extra literals/constants play no
            // role, exmex with its default operators and literals agrees too
            if prec::rewrite(src).as_deref() == Ok(*src) {
                if let Ok(plain) = FlatEx::<f64>::parse(src) {
                    let vals: Vec<f64> = plain
                        .var_names()
                        .iter()
                        .map(|n| x[n[1..].parse::<usize>().unwrap() - 1])
                        .collect();
                    let want = plain.eval_relaxed(&vals).unwrap();
                    prop_assert!(close(got, want, 1e-12), "{src} at {x:?}: compiled {got}, plain exmex {want}");
                }
            }
            let tree = e.tree.eval(&x, 0.0);
            prop_assert!(close(tree, want, 1e-12), "{src} at {x:?}: tree {tree}, exmex {want}");
        }
    }

    #[test]
    fn partial_matches_central_difference(x in prop::array::uniform4(-2.0f64..2.0)) {
        // smooth expressions only: no kinks or jumps near the sample points
        let smooth = [0, 1, 2, 3, 4, 15, 16];
        for &k in &smooth {
            let e = Expr::parse(EXPRS[k], 4).unwrap();
            for i in 0..4 {
                let d = e.partial(i).unwrap();
                let h = 1e-5;
                let (mut xp, mut xm) = (x, x);
                xp[i] += h;
                xm[i] -= h;
                let fd = (e.eval(&xp) - e.eval(&xm)) / (2.0 * h);
                let got = d.eval(&x);
                prop_assert!(
                    (got - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "d/dx{} of {} at {x:?}: symbolic {got}, central difference {fd}", i + 1, EXPRS[k]
                );
            }
        }
    }

    #[test]
    fn partial_of_everything_else(x in prop::array::uniform2(0.2f64..0.9)) {
        // every function once, on a domain where all are smooth
        let src = "sin(x1) + cos(x1) + tan(x1) + asin(x1) + acos(x2) + atan(x1) + sinh(x2) \
                   + cosh(x1) + tanh(x2) + asinh(x1) + acosh(1 + x2) + atanh(x1) + exp(x2) \
                   + sqrt(x1) + cbrt(x2) + ln(x1) + log2(x2) + log10(x1) + log(x2) \
                   + abs(x1 - 2) + x1^x2 + x2^-1.5 + atan2(x1, x2) + max(x1, 2*x2) \
                   + min(x1, 2*x2) + fract(x1 + 3) + x1 / x2";
        let e = Expr::parse(src, 2).unwrap();
        for i in 0..2 {
            let d = e.partial(i).unwrap();
            let h = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let fd = (e.eval(&xp) - e.eval(&xm)) / (2.0 * h);
            let got = d.eval(&x);
            prop_assume!((x[0] - 2.0 * x[1]).abs() > 1e-3);
            prop_assert!((got - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "d/dx{} at {x:?}: {got} vs {fd}", i + 1);
        }
    }
}

#[test]
fn rosenbrock_values_and_gradient() {
    let e = Expr::parse("-(x1^2 + (x2 - x1^2)^2)", 2).unwrap();
    assert_eq!(e.eval(&[1.5, -0.5]), -(2.25 + 7.5625));
    // d/dx1 = -(2 x1 - 4 x1 (x2 - x1^2)),  d/dx2 = -2 (x2 - x1^2)
    let (x1, x2) = (1.5f64, -0.5f64);
    let g1 = -(2.0 * x1 - 4.0 * x1 * (x2 - x1 * x1));
    let g2 = -2.0 * (x2 - x1 * x1);
    assert!((e.partial(0).unwrap().eval(&[x1, x2]) - g1).abs() < 1e-12);
    assert!((e.partial(1).unwrap().eval(&[x1, x2]) - g2).abs() < 1e-12);
    // x1^2 shared, squares as products, (x2 - x1^2)^2 fused, the outer
    // negation folded into the result: 3 instructions, 2 registers
    assert_eq!(e.prog.len(), 3, "{:?}", e.prog);
    assert_eq!(e.prog.n_regs(), 2, "{:?}", e.prog);
}

#[test]
fn textbook_precedence() {
    let v = |s: &str, x: f64| Expr::parse(s, 1).unwrap().eval(&[x]);
    assert_eq!(v("-x1^2", 3.0), -9.0);
    assert_eq!(v("-x1^2 - x1^2", 3.0), -18.0);
    assert_eq!(v("(-x1)^2", 3.0), 9.0);
    assert_eq!(v("2^3^2", 0.0), 512.0);
    assert_eq!(v("x1^2^3", 2.0), 256.0);
    assert_eq!(v("(x1^2)^3", 2.0), 64.0);
    assert_eq!(v("2^-x1^2", 2.0), 2f64.powi(-4));
    assert_eq!(v("-2^2", 0.0), -4.0);
    assert_eq!(v("exp(-x1^2)", 2.0), (-4f64).exp());
    assert_eq!(v("min(-x1^2, 1)", 2.0), -4.0);
    assert_eq!(v("x1 - 2 - 3", 10.0), 5.0);
    assert_eq!(v("x1 / 2 / 5", 10.0), 1.0);
    assert_eq!(v("x1 / 2 * 5", 10.0), 25.0);
    assert_eq!(v("1e-3 * x1", 2.0), 0.002);
    assert_eq!(v("2.5E+2 + x1", 0.0), 250.0);
    assert_eq!(
        v("pi + PI + e + E + x1", 0.0),
        2.0 * (std::f64::consts::PI + std::f64::consts::E)
    );
    assert_eq!(v("x1^0", f64::NAN), 1.0);
    assert_eq!(v("sin x1", 1.0), 1f64.sin());
    assert_eq!(v("\tx1 *\n 2", 3.0), 6.0);
    assert_eq!(v("{x1} + 1", 3.0), 4.0);
    assert_eq!(v("max(x1, 2) + min(x1, 2)", 5.0), 7.0);
}

#[test]
fn many_live_values_use_the_heap_register_file() {
    // exmex evaluates the innermost parentheses first, so all the `sin(x1 + k)`
    // are computed before either sum, and the second sum shares them: all
    // are alive at once, more than the largest stack register file holds
    let n = 280;
    let terms: Vec<String> = (0..n).map(|k| format!("sin(x1 + {k})")).collect();
    let rev: Vec<String> = terms.iter().rev().cloned().collect();
    let src = format!("({}) * ({})", terms.join(" + "), rev.join(" + "));
    let e = Expr::parse(&src, 1).unwrap();
    assert!(e.prog.n_regs() > MAX_REGS, "{} registers", e.prog.n_regs());
    let s: f64 = (0..n).map(|k| (0.3 + k as f64).sin()).sum();
    for _ in 0..2 {
        // the second call reuses the thread's register file
        let got = e.eval(&[0.3]);
        assert!((got - s * s).abs() < 1e-9 * s * s, "{got} vs {}", s * s);
    }
    assert_eq!(e.eval(&[0.3]).to_bits(), e.tree.eval(&[0.3], 0.0).to_bits());
}

#[test]
fn max_var_used_and_accessors() {
    let e = Expr::parse("x1 + x3^2", 4).unwrap();
    assert_eq!(e.max_var_used(), 3);
    assert_eq!(e.n_vars(), 4);
    assert_eq!(e.source(), "x1 + x3^2");
    assert_eq!(Expr::parse("2 * pi", 2).unwrap().max_var_used(), 0);
    assert_eq!(Expr::parse("x12 - 1", 12).unwrap().max_var_used(), 12);
    // the derivative keeps all variables even if it no longer uses x3
    let d = e.partial(2).unwrap();
    assert_eq!(d.eval(&[0.0, 0.0, 1.5, 0.0]), 3.0);
    assert_eq!(d.n_vars(), 4);
    assert_eq!(e.partial(1).unwrap().eval(&[1.0; 4]), 0.0);
    assert_eq!(d.source(), "d/dx3(x1 + x3^2)");
}

#[test]
fn expr_is_send_sync_clone_debug() {
    fn check<T: Send + Sync + Clone + std::fmt::Debug>() {}
    check::<Expr>();
    check::<ExprError>();
}

/// The moving bowl `-((x1 - sin(0.5 t))^2 + (x2 - cos t)^2) + 0.1 t`, in
/// plain Rust.
fn moving_bowl(x: &[f64], t: f64) -> f64 {
    let (a, b) = (x[0] - (0.5 * t).sin(), x[1] - t.cos());
    -(a * a + b * b) + 0.1 * t
}

#[test]
fn time_is_a_variable_of_every_evaluator() {
    let src = "-((x1 - sin(0.5*t))^2 + (x2 - cos(t))^2) + 0.1*t";
    let e = Expr::parse(src, 2).unwrap();
    assert!(e.uses_time());
    assert_eq!(e.max_var_used(), 2);
    let closure = e.closure_tree_at();
    let points: Vec<[f64; 2]> = (0..37)
        .map(|p| [0.1 * p as f64 - 1.5, 0.7 - 0.05 * p as f64])
        .collect();
    let cols: [Vec<f64>; 2] = [0, 1].map(|i| points.iter().map(|x| x[i]).collect());
    let cols: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    for t in [0.0, 0.7, 3.0, -2.25, 1e4] {
        let mut out = vec![f64::NAN; points.len()];
        e.eval_batch_at(&cols, t, &mut out);
        for (x, &b) in points.iter().zip(&out) {
            let want = moving_bowl(x, t);
            let got = e.eval_at(x, t);
            assert!(
                (got - want).abs() < 1e-12,
                "t = {t}, x = {x:?}: {got} vs {want}"
            );
            assert_eq!(b.to_bits(), got.to_bits(), "batch at t = {t}, x = {x:?}");
            assert!((e.tree.eval(x, t) - want).abs() < 1e-12);
            assert!((closure(x, t) - want).abs() < 1e-12);
        }
    }
    // the maximum moves with t: at t = 3 it is at (sin 1.5, cos 3), y = 0.3
    let top = [1.5f64.sin(), 3f64.cos()];
    assert!((e.eval_at(&top, 3.0) - 0.3).abs() < 1e-15);
    assert!(e.eval_at(&top, 0.0) < -1.0);
    // `eval` is the value at t = 0
    assert_eq!(e.eval(&top).to_bits(), e.eval_at(&top, 0.0).to_bits());
    // `t` alone, and in braces
    let t = Expr::parse("{t} + 2*t", 1).unwrap();
    assert_eq!((t.eval_at(&[9.0], 1.5), t.max_var_used()), (4.5, 0));
    let mut out = [0.0; 3];
    t.eval_batch_at(&[], -1.0, &mut out);
    assert_eq!(out, [-3.0; 3]);
    // the derivatives in x keep t; one independent of x has none
    let d1 = e.partial(0).unwrap();
    assert!(d1.uses_time());
    let want = -2.0 * (0.2 - 1.2f64.sin());
    assert!((d1.eval_at(&[0.2, 0.0], 2.4) - want).abs() < 1e-12);
    let d = Expr::parse("x1 * sin(t) + t^2", 1)
        .unwrap()
        .partial(0)
        .unwrap();
    assert!((d.eval_at(&[5.0], 0.5) - 0.5f64.sin()).abs() < 1e-15);
    assert!(!Expr::parse("t + x1", 1)
        .unwrap()
        .partial(0)
        .unwrap()
        .uses_time());
    // an expression without t reads none
    assert!(!Expr::parse(EXPRS[0], 2).unwrap().uses_time());
    // a program beyond the stack register files reads t too
    let terms: Vec<String> = (0..280).map(|k| format!("sin(x1 + {k}*t)")).collect();
    let rev: Vec<String> = terms.iter().rev().cloned().collect();
    let big_src = format!("({}) * ({})", terms.join(" + "), rev.join(" + "));
    let relaxed = crate::ExprLimits {
        max_tokens: 8192,
        ..crate::ExprLimits::DEFAULT
    };
    let big = Expr::parse_with(&big_src, 1, &relaxed).unwrap();
    assert!(big.prog.n_regs() > MAX_REGS);
    let s: f64 = (0..280).map(|k| (0.3 + k as f64 * 0.01).sin()).sum();
    assert!((big.eval_at(&[0.3], 0.01) - s * s).abs() < 1e-9 * s * s);
    // the heap register file is reused: `eval` after that is still at t = 0
    let s0: f64 = (0..280).map(|_| 0.3f64.sin()).sum();
    assert!((big.eval(&[0.3]) - s0 * s0).abs() < 1e-9 * s0 * s0);
    // and so are the batch's: `eval_batch` after `eval_batch_at` too
    let mut at = [0.0; 20];
    e.eval_batch_at(&cols, 3.0, &mut at);
    e.eval_batch(&cols, &mut at);
    for (x, &b) in points.iter().zip(&at) {
        assert_eq!(b.to_bits(), e.eval_at(x, 0.0).to_bits());
    }
}

fn err(src: &str, n: usize) -> String {
    Expr::parse(src, n).unwrap_err().to_string()
}

#[test]
fn unknown_variable_errors_name_the_identifier() {
    let m = err("x1 + x3", 2);
    assert!(m.contains("`x3`") && m.contains("x1, x2 and t"), "{m}");
    let m = err("x1 * T", 1);
    assert!(m.contains("`T`") && m.contains("are x1 and t"), "{m}");
    let m = err("time + x1", 6);
    assert!(m.contains("`time`") && m.contains("x1..x6 and t"), "{m}");
    let m = err("y - x1", 1);
    assert!(m.contains("`y`") && m.contains("x1"), "{m}");
    let m = err("x0 * 2", 3);
    assert!(m.contains("`x0`") && m.contains("x1, x2, x3"), "{m}");
    let m = err("x01", 5);
    assert!(m.contains("`x01`") && m.contains("x1..x5"), "{m}");
    let m = err("sinn(x1)", 1);
    assert!(
        m.contains("unknown function `sinn`") && m.contains("sin"),
        "{m}"
    );
    let m = err("2 * pi2", 1);
    assert!(m.contains("`pi2`"), "{m}");
}

#[test]
fn syntax_errors_quote_the_source() {
    for src in ["(x1 + 2", "x1 +", "x1 x2", "2 ** x1", "x1 + $"] {
        let e = Expr::parse(src, 2).unwrap_err();
        assert!(matches!(e, ExprError::Syntax { .. }), "{src}: {e:?}");
        let m = e.to_string();
        assert!(m.contains(&format!("`{src}`")), "{m}");
    }
}

#[test]
fn empty_and_no_variables() {
    assert!(err("", 2).contains("empty"));
    assert!(err("  \t", 2).contains("empty"));
    let m = err("x1^2", 0);
    assert!(
        m.contains("`x1^2`") && m.contains("0 input variables"),
        "{m}"
    );
}

#[test]
fn ambiguous_minus_is_rejected() {
    let e = Expr::parse("3 + 2*-x1^2", 1).unwrap_err();
    assert!(matches!(e, ExprError::AmbiguousMinus { .. }));
    let m = e.to_string();
    assert!(m.contains("`-x1^2`") && m.contains("`3 + 2*-x1^2`"), "{m}");
}

#[test]
fn partial_index_out_of_range() {
    let e = Expr::parse("x1 * x2", 2).unwrap();
    let m = e.partial(2).unwrap_err().to_string();
    assert!(
        m.contains("x3") && m.contains("`x1 * x2`") && m.contains("2 variables"),
        "{m}"
    );
}

/// A unary operator in front of a parenthesised sum whose `+` has literals
/// on both sides in exmex's flat list (`x2^2 + 0.3*...`): exmex 0.21 with its
/// default operators applies the operator to part of the sum only.
#[test]
fn unary_in_front_of_parenthesised_sum() {
    let x = [-1.0, 1.0, -1.0];
    let cases = [
        ("-(x1^2 + x2^2 + x3^2 + 0.3*x1*x2)", -2.7),
        ("-(1 + x2^2 + x3^2 + 0.3*x1*x2)", -2.7),
        ("-(x2^2 + x3^2 + 0.3*x1*x2)", -1.7),
        (
            "-((x1-0.5)^2 + (x2+0.5)^2 + (x3-1)^2 + 0.3*(x1-0.5)*(x2+0.5))",
            -7.825,
        ),
        // minimal form found by the differential test: literals on both
        // sides of the second `+`
        ("-(x1 + 2 + 2)", -3.0),
        ("-(x3^2 + 0.3*x1*x2)", -0.7),
        ("-(x1*x1 + x2*x2 + x3*x3 + 0.3*x1*x2)", -2.7),
        ("0-(x1^2 + x2^2 + x3^2 + 0.3*x1*x2)", -2.7),
        ("-1*(x1^2 + x2^2 + x3^2 + 0.3*x1*x2)", -2.7),
        ("+(x2^2 + x3^2 + 0.3*x1*x2)", 1.7),
        ("2*-(x2^2 + x3^2 + 0.3*x1*x2)", -3.4),
        ("-(x2^2 + x3^2 + 2*3*x1)", 4.0),
        ("-(x2^2 + x3^2 + 0.3*x1*x2) + 1", -0.7),
        ("-(-(x2^2 + x3^2 + 0.3*x1*x2))", 1.7),
        ("sin(x2^2 + x3^2 + 0.5*x1)", 1.5f64.sin()),
        ("exp(x2^2 + x3^2 + 0.5*x1*x2)", 1.5f64.exp()),
        ("-sin(x2^2 + x3^2 + 0.5*x1)", -(1.5f64.sin())),
        ("x1 * (x2^2 * 2 * 3 * x3)", 6.0),
    ];
    for (src, want) in cases {
        let e = Expr::parse(src, 3).unwrap();
        let got = e.eval(&x);
        assert!((got - want).abs() < 1e-12, "{src}: {got}, want {want}");
        let tree = e.tree.eval(&x, 0.0);
        assert!(
            (tree - want).abs() < 1e-12,
            "{src}: tree {tree}, want {want}"
        );
        let ex = exmex_eval(src, &x);
        assert!((ex - want).abs() < 1e-12, "{src}: exmex {ex}, want {want}");
    }
}

/// Two-argument calls as operands of `^` and of a leading minus, and nested
/// in a second argument (which exmex's own comma handling cannot balance).
#[test]
fn two_argument_calls_as_operands() {
    let v = |s: &str| Expr::parse(s, 2).unwrap().eval(&[3.0, 2.0]);
    assert_eq!(v("-min(x1, x2)^2"), -4.0);
    assert_eq!(v("-max(x1, x2)^2 + 1"), -8.0);
    assert_eq!(v("2^max(x1, x2)^2"), 512.0);
    assert_eq!(v("max(x1, x2)^2^0.5"), 3f64.powf(2f64.sqrt()));
    assert_eq!(v("min(x1, max(x2, 2.5))"), 2.5);
    assert_eq!(v("max(min(x1, 5), min(x2, 5)) + 1"), 4.0);
    assert_eq!(v("min(-x1^2, -(x2 + 1))"), -9.0);
    assert_eq!(v("atan2(min(x1, x2), max(x1, x2))"), 2f64.atan2(3.0));
    assert_eq!(v("-min(x1 + x2^2 + 0.5*x1, x2)"), -2.0);
    let e = Expr::parse("2*-min(x1, x2)^2", 2).unwrap_err();
    assert!(matches!(e, ExprError::AmbiguousMinus { .. }), "{e:?}");
    for src in ["min(x1)", "min(x1, x2, 3)"] {
        let e = Expr::parse(src, 2).unwrap_err();
        assert!(matches!(e, ExprError::Syntax { .. }), "{src}: {e:?}");
    }
}

/// Forward-mode differentiation over the shared graph adds at most
/// `DERIVATIVE_GROWTH` nodes per node (plus the constants 0 and 1), so
/// derivative size grows linearly, also for repeated differentiation.
#[test]
fn derivative_size_is_linear_in_the_expression() {
    use crate::ir::DERIVATIVE_GROWTH;
    let extra = [
        "atan2(x1, x2) + min(x1, x2) * max(x3, x4) + x1^x2 + x3^2.5",
        "asin(x1) + acos(x1) + cbrt(x2) + log2(x3) + log10(x4) + tan(x1) / sqrt(x2)",
    ];
    for src in EXPRS.iter().chain(&extra) {
        let e = Expr::parse(src, 4).unwrap();
        for i in 0..4 {
            let d = e.partial(i).unwrap();
            let bound = (1 + DERIVATIVE_GROWTH) * e.tree.len() + 2;
            assert!(
                d.tree.len() <= bound,
                "d/dx{} of {src}: {} nodes, bound {bound}",
                i + 1,
                d.tree.len()
            );
            let dd = d.partial(i).unwrap();
            let bound = (1 + DERIVATIVE_GROWTH) * d.tree.len() + 2;
            assert!(dd.tree.len() <= bound, "second d/dx{} of {src}", i + 1);
        }
    }
}

// ---------------------------------------------------------------------------
// Batched evaluation

/// Random expression text over x1..x3 in the documented grammar.
fn expr_text() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        (1usize..=3).prop_map(|i| format!("x{i}")),
        (0u32..50, 0u32..100).prop_map(|(a, b)| format!("{a}.{b}")),
        Just("pi".to_string()),
        Just("0".to_string()),
        Just("1".to_string()),
    ];
    leaf.prop_recursive(6, 48, 3, |inner| {
        let un = prop::sample::select(vec![
            "sin", "cos", "tan", "exp", "ln", "sqrt", "abs", "signum", "floor", "round", "atanh",
            "acosh", "cbrt", "fract", "tanh", "asin",
        ]);
        let bin = prop::sample::select(vec!["+", "-", "*", "/"]);
        let call = prop::sample::select(vec!["min", "max", "atan2"]);
        let exponent = prop::sample::select(vec![
            "2", "3", "4", "-1", "-2", "0.5", "-0.5", "7", "-3", "2.5", "0", "x2", "(x1 - 1)",
        ]);
        prop_oneof![
            (un, inner.clone()).prop_map(|(f, a)| format!("{f}({a})")),
            (inner.clone(), bin, inner.clone()).prop_map(|(a, o, b)| format!("({a} {o} {b})")),
            (call, inner.clone(), inner.clone()).prop_map(|(f, a, b)| format!("{f}({a}, {b})")),
            (inner.clone(), exponent).prop_map(|(a, e)| format!("({a})^{e}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("(({a} - {b})^2 + {a}*{b})")),
            inner.prop_map(|a| format!("-({a})")),
        ]
    })
}

/// Inputs including the special values.
fn input() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -4.0f64..4.0,
        1 => prop::sample::select(vec![
            0.0, -0.0, 1.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY,
            f64::MIN_POSITIVE / 4.0, 1e300, -1e300, f64::MAX,
        ]),
        1 => any::<f64>(),
    ]
}

fn assert_batch_matches(e: &Expr, cols: &[Vec<f64>]) -> Result<(), TestCaseError> {
    let k = cols[0].len();
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    let mut out = vec![0.0; k];
    e.eval_batch(&refs, &mut out);
    for p in 0..k {
        let x: Vec<f64> = cols.iter().map(|c| c[p]).collect();
        let want = e.eval(&x);
        // a NaN's sign and payload are not specified by Rust's arithmetic
        // (the compiler may swap the operands of `*`), only that it is NaN
        let same = out[p].to_bits() == want.to_bits() || (out[p].is_nan() && want.is_nan());
        prop_assert!(
            same,
            "{} at {:?}: batched {}, scalar {}",
            e.source(),
            x,
            out[p],
            want
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn eval_batch_is_bitwise_eval(
        src in expr_text(),
        cols in (0usize..40).prop_flat_map(|k| prop::collection::vec(prop::collection::vec(input(), k), 3)),
    ) {
        let e = Expr::parse(&src, 3).unwrap();
        assert_batch_matches(&e, &cols)?;
        let d = e.partial(0).unwrap();
        assert_batch_matches(&d, &cols)?;
    }
}

#[test]
fn eval_batch_of_fixed_maps_and_lengths() {
    for src in EXPRS {
        let e = Expr::parse(src, 4).unwrap();
        for k in [0, 1, 7, 8, 9, 15, 16, 17, 23, 24, 25, 33, 64, 100] {
            let cols: Vec<Vec<f64>> = (0..4)
                .map(|v| {
                    (0..k)
                        .map(|p| ((p * 7 + v * 3) % 11) as f64 * 0.37 - 1.8)
                        .collect()
                })
                .collect();
            assert_batch_matches(&e, &cols).unwrap();
        }
    }
    // more variables than the scalar tail gathers: the tail runs as lanes
    let wide: Vec<String> = (1..=40).map(|i| format!("{i}*x{i}^2")).collect();
    let e = Expr::parse(&wide.join(" + "), 40).unwrap();
    for k in [1, 3, 17, 19] {
        let cols: Vec<Vec<f64>> = (0..40)
            .map(|v| (0..k).map(|p| (p + v) as f64 * 0.01).collect())
            .collect();
        assert_batch_matches(&e, &cols).unwrap();
    }
    // the heap register file, with a remainder
    let terms: Vec<String> = (0..280).map(|k| format!("sin(x1 + {k})")).collect();
    let rev: Vec<String> = terms.iter().rev().cloned().collect();
    let e = Expr::parse(
        &format!("({}) * ({})", terms.join(" + "), rev.join(" + ")),
        1,
    )
    .unwrap();
    assert!(e.prog.n_regs() > MAX_REGS);
    let cols = vec![(0..21).map(|p| p as f64 * 0.1).collect::<Vec<_>>()];
    assert_batch_matches(&e, &cols).unwrap();
}

#[test]
fn eval_batch_reads_only_used_columns() {
    let e = Expr::parse("x2 * 3", 4).unwrap();
    let (c1, c2) = ([9.0; 2], [1.0, 2.0]);
    let mut out = [0.0; 2];
    e.eval_batch(&[&c1, &c2], &mut out);
    assert_eq!(out, [3.0, 6.0]);
    // a constant needs no column at all
    let e = Expr::parse("2 + pi*0", 1).unwrap();
    e.eval_batch(&[], &mut out);
    assert_eq!(out, [2.0, 2.0]);
}

#[test]
#[should_panic(expected = "column x2 has 1 values, 2 points requested")]
fn eval_batch_short_column_panics_up_front() {
    let e = Expr::parse("x1 + x2", 2).unwrap();
    e.eval_batch(&[&[1.0, 2.0], &[1.0]], &mut [0.0; 2]);
}
