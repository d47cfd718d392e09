//! Caps on expression size: inputs that used to overflow the stack
//! and abort the process, each rejected with the error for its cap, and
//! inputs just under every cap parsed, evaluated and differentiated, all on a
//! thread with a 256 KiB stack (an eighth of the 2 MiB default for spawned
//! threads). The same oversized inputs are also parsed with the caps lifted,
//! still on that stack: the caps bound time and memory, not stack depth,
//! since nothing recurses over an expression.

use smesc_expr::{Expr, ExprError, ExprLimits, QUOTE_PART, QUOTE_SRC};

const SMALL_STACK: usize = 256 * 1024;

/// Runs `f` on a thread with a [`SMALL_STACK`] stack; a stack overflow there
/// aborts the whole test binary, so passing means none occurred.
fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(SMALL_STACK)
        .spawn(f)
        .expect("spawn")
        .join()
        .unwrap_or_else(|e| std::panic::resume_unwind(e))
}

const NO_LIMITS: ExprLimits = ExprLimits {
    max_len: usize::MAX,
    max_tokens: usize::MAX,
    max_depth: usize::MAX,
    max_pow_chain: usize::MAX,
    max_nodes: usize::MAX,
};

/// `x1^2 + x1^2 + ...`, 7 bytes a term: 30 000 terms are the 210 KB
/// objective of the report.
fn sum_of_squares(terms: usize) -> String {
    vec!["x1^2"; terms].join(" + ")
}

fn nested_sin(depth: usize) -> String {
    format!("{}x1{}", "sin(".repeat(depth), ")".repeat(depth))
}

fn pow_chain(operands: usize) -> String {
    vec!["x1"; operands].join("^")
}

/// Error messages quote little of a huge input: at most [`QUOTE_SRC`]
/// characters of the source and [`QUOTE_PART`] of a part of it, next to at
/// most about 230 characters of their own (the list of known functions).
fn assert_short(e: &ExprError) {
    let m = e.to_string();
    assert!(
        m.chars().count() <= 240 + QUOTE_SRC + QUOTE_PART,
        "{} characters: {m}",
        m.len()
    );
}

#[test]
fn sum_of_30_000_terms_is_too_long() {
    let e = on_small_stack(|| Expr::parse(&sum_of_squares(30_000), 2).unwrap_err());
    assert_eq!(
        e,
        ExprError::TooLong {
            len: 30_000 * 7 - 3,
            max: 16 * 1024,
            src: format!("{}…", &sum_of_squares(30_000)[..QUOTE_SRC]),
        }
    );
    assert_short(&e);
    // with the length allowed, the token count stops it: 4 tokens a term
    let limits = ExprLimits {
        max_len: usize::MAX,
        ..ExprLimits::DEFAULT
    };
    let e =
        on_small_stack(move || Expr::parse_with(&sum_of_squares(30_000), 2, &limits)).unwrap_err();
    assert!(
        matches!(e, ExprError::TooManyTokens { count, max: 4096, .. } if count == 4 * 30_000 - 1),
        "{e:?}"
    );
    assert_short(&e);
}

#[test]
fn sum_of_120_000_terms_is_too_long() {
    let e = on_small_stack(|| Expr::parse(&sum_of_squares(120_000), 2).unwrap_err());
    assert!(
        matches!(e, ExprError::TooLong { len, max: 16384, .. } if len == 120_000 * 7 - 3),
        "{e:?}"
    );
    assert_short(&e);
}

#[test]
fn sin_nested_40_000_deep_is_too_long_and_too_deep() {
    let e = on_small_stack(|| Expr::parse(&nested_sin(40_000), 1).unwrap_err());
    assert!(
        matches!(
            e,
            ExprError::TooLong {
                len: 200_002,
                max: 16384,
                ..
            }
        ),
        "{e:?}"
    );
    let limits = ExprLimits {
        max_len: usize::MAX,
        max_tokens: usize::MAX,
        ..ExprLimits::DEFAULT
    };
    let e = on_small_stack(move || Expr::parse_with(&nested_sin(40_000), 1, &limits)).unwrap_err();
    match &e {
        ExprError::TooDeep {
            depth: 40_000,
            max: 64,
            near,
            ..
        } => assert!(near.starts_with("sin(x1)))"), "{near}"),
        e => panic!("{e:?}"),
    }
    assert_short(&e);
}

#[test]
fn pow_chain_of_40_000_is_too_long_and_too_long_a_chain() {
    let e = on_small_stack(|| Expr::parse(&pow_chain(40_000), 1).unwrap_err());
    assert!(
        matches!(
            e,
            ExprError::TooLong {
                len: 119_999,
                max: 16384,
                ..
            }
        ),
        "{e:?}"
    );
    let limits = ExprLimits {
        max_len: usize::MAX,
        max_tokens: usize::MAX,
        ..ExprLimits::DEFAULT
    };
    let e = on_small_stack(move || Expr::parse_with(&pow_chain(40_000), 1, &limits)).unwrap_err();
    assert!(
        matches!(&e, ExprError::PowChainTooLong { len: 39_999, max: 8, near, .. } if near.starts_with("^x1^x1")),
        "{e:?}"
    );
    assert_short(&e);
}

/// The reported inputs with every cap lifted: parse, compile, evaluate and
/// differentiate on the small stack, with the values the formulas give.
#[test]
fn reported_inputs_without_caps_do_not_overflow_the_stack() {
    on_small_stack(|| {
        let x = [0.5, 0.25];
        let e = Expr::parse_with(&sum_of_squares(30_000), 2, &NO_LIMITS).unwrap();
        assert_eq!(e.eval(&x), 30_000.0 * 0.25);
        assert_eq!(e.partial(0).unwrap().eval(&x), 30_000.0);

        let e = Expr::parse_with(&sum_of_squares(120_000), 2, &NO_LIMITS).unwrap();
        assert_eq!(e.eval(&x), 120_000.0 * 0.25);

        let e = Expr::parse_with(&nested_sin(40_000), 1, &NO_LIMITS).unwrap();
        let want = (0..40_000).fold(0.5f64, |v, _| v.sin());
        assert_eq!(e.eval(&x), want);
        let d = e.partial(0).unwrap();
        let (mut v, mut dv) = (0.5f64, 1.0f64);
        for _ in 0..40_000 {
            dv *= v.cos();
            v = v.sin();
        }
        assert!(
            (d.eval(&x) - dv).abs() <= 1e-12 * dv.abs(),
            "{} vs {dv}",
            d.eval(&x)
        );
        let f = e.closure_tree();
        assert_eq!(f(&x), want);

        // right associative: x1^(x1^(...)); at 0.5 the tower converges
        let e = Expr::parse_with(&pow_chain(40_000), 1, &NO_LIMITS).unwrap();
        let want = (1..40_000).fold(0.5f64, |v, _| 0.5f64.powf(v));
        assert_eq!(e.eval(&x), want);
        assert!(e.partial(0).unwrap().eval(&x).is_finite());
    });
}

/// Parses `src` with the default caps, evaluates it and both partial
/// derivatives at `x` on the small stack.
fn parse_eval_diff(src: String) -> (f64, f64, f64) {
    on_small_stack(move || {
        let e = Expr::parse(&src, 2).unwrap_or_else(|e| panic!("{e}"));
        let x = [0.5, 0.25];
        let (d1, d2) = (e.partial(0).unwrap(), e.partial(1).unwrap());
        (e.eval(&x), d1.eval(&x), d2.eval(&x))
    })
}

#[test]
fn length_cap_is_inclusive() {
    // 17 bytes and 4 tokens a term: 963 terms are 16 371 bytes, 3 851 tokens
    let mut src = vec!["0.125000000*x1"; 963].join(" + ");
    let pad = 16 * 1024 - src.len();
    src.push_str(&" ".repeat(pad));
    assert_eq!(src.len(), ExprLimits::DEFAULT.max_len);
    let (f, d1, d2) = parse_eval_diff(src.clone());
    assert_eq!((f, d1, d2), (963.0 * 0.125 * 0.5, 963.0 * 0.125, 0.0));
    src.push(' ');
    let e = Expr::parse(&src, 2).unwrap_err();
    assert!(
        matches!(
            e,
            ExprError::TooLong {
                len: 16385,
                max: 16384,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn token_cap_is_inclusive() {
    // a unary plus and 2 048 terms: 1 + 2*2048 - 1 tokens
    let src = format!("+{}", vec!["x2"; 2048].join("+"));
    let (f, d1, d2) = parse_eval_diff(src.clone());
    assert_eq!((f, d1, d2), (2048.0 * 0.25, 0.0, 2048.0));
    let e = Expr::parse(&format!("{src}+x1"), 2).unwrap_err();
    assert!(
        matches!(
            e,
            ExprError::TooManyTokens {
                count: 4098,
                max: 4096,
                ..
            }
        ),
        "{e:?}"
    );
    let e = Expr::parse(&format!("-{src}"), 2).unwrap_err();
    assert!(
        matches!(
            e,
            ExprError::TooManyTokens {
                count: 4097,
                max: 4096,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn depth_cap_is_inclusive() {
    let (f, d1, _) = parse_eval_diff(nested_sin(64));
    let (mut v, mut dv) = (0.5f64, 1.0f64);
    for _ in 0..64 {
        dv *= v.cos();
        v = v.sin();
    }
    assert_eq!(f, v);
    assert!((d1 - dv).abs() <= 1e-14, "{d1} vs {dv}");
    let e = Expr::parse(&nested_sin(65), 1).unwrap_err();
    assert!(
        matches!(&e, ExprError::TooDeep { depth: 65, max: 64, near, .. } if near.starts_with("sin(x1))")),
        "{e:?}"
    );
    // parentheses, signs and calls all count, a sign or call together with
    // the parenthesis right after it once
    let mixed = format!("{}x2{}", "-(".repeat(64), ")".repeat(64));
    assert_eq!(parse_eval_diff(mixed.clone()).0, 0.25);
    let e = Expr::parse(&format!("-{mixed}"), 2).unwrap_err();
    assert!(
        matches!(
            e,
            ExprError::TooDeep {
                depth: 65,
                max: 64,
                ..
            }
        ),
        "{e:?}"
    );
    let e = Expr::parse(&format!("{}x1", "- ".repeat(65)), 2).unwrap_err();
    assert!(
        matches!(
            e,
            ExprError::TooDeep {
                depth: 65,
                max: 64,
                ..
            }
        ),
        "{e:?}"
    );
    // sequential groups do not add up
    let flat = vec!["sin(cos(x1))"; 100].join(" + ");
    assert!(Expr::parse(&flat, 1).is_ok());
}

#[test]
fn pow_chain_cap_is_inclusive() {
    // 9 operands, 8 `^`
    let (f, _, _) = parse_eval_diff(pow_chain(9).replace("x1", "x2"));
    let want = (1..9).fold(0.25f64, |v, _| 0.25f64.powf(v));
    assert_eq!(f, want);
    let e = Expr::parse(&pow_chain(10), 1).unwrap_err();
    assert!(
        matches!(e, ExprError::PowChainTooLong { len: 9, max: 8, .. }),
        "{e:?}"
    );
    // a parenthesised exponent, or anything but `^` in between, starts a
    // new chain
    assert!(Expr::parse(&format!("{}^({})", pow_chain(8), pow_chain(9)), 1).is_ok());
    assert!(Expr::parse(&format!("{} * {}", pow_chain(9), pow_chain(9)), 1).is_ok());
    // signs and calls in an exponent stay in the chain
    let e = Expr::parse(&format!("{}^-x1^sin(x1)", pow_chain(8)), 1).unwrap_err();
    assert!(
        matches!(e, ExprError::PowChainTooLong { len: 9, max: 8, .. }),
        "{e:?}"
    );
}

/// The largest expressions the default caps allow, built to make the
/// derivative large (every `min`, `atan2` and `x^y` term adds about eight
/// nodes), differentiated twice on the small stack.
#[test]
fn largest_expressions_under_the_caps_differentiate_on_a_small_stack() {
    let mut terms = Vec::new();
    let mut k = 0;
    let mut src = String::new();
    loop {
        let term = match k % 3 {
            0 => format!("min(x1*x2, x2 - {k})"),
            1 => format!("atan2(x1, x2 + {k})"),
            _ => format!("x1^(x2 + {k})"),
        };
        let next = if src.is_empty() {
            term.clone()
        } else {
            format!("{src} + {term}")
        };
        if Expr::parse(&next, 2).is_err() {
            break;
        }
        src = next;
        terms.push(term);
        k += 1;
    }
    let n_terms = terms.len();
    assert!(n_terms > 400, "{n_terms} terms");
    let x = [0.5f64, 0.25];
    let want: f64 = (0..n_terms)
        .map(|k| {
            let kf = k as f64;
            match k % 3 {
                0 => (x[0] * x[1]).min(x[1] - kf),
                1 => x[0].atan2(x[1] + kf),
                _ => x[0].powf(x[1] + kf),
            }
        })
        .sum();
    on_small_stack(move || {
        let e = Expr::parse(&src, 2).unwrap();
        assert!((e.eval(&x) - want).abs() <= 1e-12 * want.abs());
        for i in 0..2 {
            let d = e.partial(i).unwrap();
            assert!(d.eval(&x).is_finite());
            for j in 0..2 {
                let dd = d.partial(j).unwrap();
                assert!(dd.eval(&x).is_finite());
            }
        }
    });
}

#[test]
fn node_cap_bounds_the_derivative() {
    let src = "atan2(x1, x2) * min(x1, x2^2) / (1 + x1^x2)";
    let e = Expr::parse(src, 2).unwrap();
    let limits = ExprLimits {
        max_nodes: 20,
        ..ExprLimits::DEFAULT
    };
    let small = Expr::parse_with(src, 2, &limits).unwrap();
    assert_eq!(small.limits(), &limits);
    let err = small.partial(0).unwrap_err();
    assert!(
        matches!(&err, ExprError::TooLarge { what, nodes, max: 20, .. } if what == "d/dx1" && *nodes > 20),
        "{err:?}"
    );
    assert!(err.to_string().contains("max_nodes"), "{err}");
    // with the default cap the same derivative is fine
    assert!(e.partial(0).is_ok());
    let tiny = ExprLimits {
        max_nodes: 5,
        ..ExprLimits::DEFAULT
    };
    let err = Expr::parse_with(src, 2, &tiny).unwrap_err();
    assert!(
        matches!(err, ExprError::TooLarge { ref what, max: 5, .. } if what == "the expression"),
        "{err:?}"
    );
}

#[test]
fn quotes_in_errors_are_bounded() {
    let long_name = format!("y{}", "z".repeat(10_000));
    let cases = [
        format!("{long_name} + x1"),
        format!("{long_name}(x1)"),
        format!("x1 + {}", "$".repeat(4000)),
        format!("{} 2*-x1^2", "x1 + ".repeat(1000)),
        format!(
            "2*-{}^2",
            "(".repeat(30) + &"x1".repeat(2000) + &")".repeat(30)
        ),
        format!("(x1 + {}", "x1 * ".repeat(2000)),
    ];
    for src in cases {
        let e = Expr::parse(&src, 1).unwrap_err();
        assert!(
            !matches!(
                e,
                ExprError::TooLong { .. } | ExprError::TooManyTokens { .. }
            ),
            "{e:?}"
        );
        assert_short(&e);
    }
}
