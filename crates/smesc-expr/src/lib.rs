#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod closure;
mod ir;
mod limits;
mod prec;
mod prog;
#[cfg(test)]
mod tests;

use std::cell::RefCell;
use std::fmt;
use std::sync::Arc;

use exmex::{Express, FlatEx};

use ir::{NumLiteral, TraceOps, Tree, H};
use limits::{excerpt, quote, quote_near, QUOTE_REASON};
pub use limits::{ExprLimits, QUOTE_PART, QUOTE_SRC};
use prog::{Program, HEAP_REGS, LANES, MAX_REGS, NARROW_LANES};

/// Errors from parsing an objective expression or differentiating it.
///
/// Every message quotes at most [`QUOTE_SRC`] characters of the source and
/// [`QUOTE_PART`] of a name or fragment of it (longer text is cut and ends
/// in `…`), so an error about a huge input stays short.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExprError {
    /// The source text is empty or only whitespace.
    #[error(
        "the objective expression is empty; write a formula in x1..xn and t such as `-(x1^2 + x2^2)`"
    )]
    Empty,
    /// `n_vars` was zero, so no variable could be referenced.
    #[error("expression `{src}` was given 0 input variables; an objective map needs at least x1")]
    NoVariables {
        /// The source text (shortened).
        src: String,
    },
    /// An identifier that is neither an allowed variable nor a known
    /// function or constant.
    #[error("unknown identifier `{name}` in `{src}`; allowed variables are {allowed}")]
    UnknownIdentifier {
        /// The identifier as written (shortened).
        name: String,
        /// The source text (shortened).
        src: String,
        /// Human-readable list of the allowed variables, e.g. `x1, x2 and t`.
        allowed: String,
    },
    /// A name written like a function call, `name(...)`, that is not a known
    /// function.
    #[error("unknown function `{name}` in `{src}`; known functions are {known}")]
    UnknownFunction {
        /// The name as written (shortened).
        name: String,
        /// The source text (shortened).
        src: String,
        /// Comma-separated list of the known functions.
        known: String,
    },
    /// exmex could not parse the text.
    #[error(
        "cannot parse `{src}` (check for a missing operator, operand or parenthesis): {reason}"
    )]
    Syntax {
        /// The source text (shortened).
        src: String,
        /// exmex's description of the problem (shortened).
        reason: String,
    },
    /// A minus sign directly in front of a power in a position where its
    /// meaning is not obvious, e.g. `2*-x^2`.
    #[error(
        "`{fragment}` in `{src}` is ambiguous: write the minus with parentheses, \
         -(x^2) for the negated square or (-x)^2 for the square of the negation"
    )]
    AmbiguousMinus {
        /// The offending part of the source (shortened).
        fragment: String,
        /// The source text (shortened).
        src: String,
    },
    /// `partial(i)` was asked for a variable the expression does not have.
    #[error("partial derivative index {index} (variable x{var}) is out of range for `{src}` with {n_vars} variables")]
    PartialIndex {
        /// Zero-based index that was requested.
        index: usize,
        /// The corresponding one-based variable number.
        var: usize,
        /// Number of variables of the expression.
        n_vars: usize,
        /// The source text (shortened).
        src: String,
    },
    /// The source is longer than [`ExprLimits::max_len`].
    #[error(
        "the objective expression `{src}` is {len} bytes long, more than the {max} allowed \
         (limit max_len)"
    )]
    TooLong {
        /// Length of the source in bytes.
        len: usize,
        /// The limit.
        max: usize,
        /// The beginning of the source (shortened).
        src: String,
    },
    /// The source has more tokens than [`ExprLimits::max_tokens`].
    #[error(
        "`{src}` has {count} tokens (numbers, names, operators, parentheses, commas), more than \
         the {max} allowed (limit max_tokens)"
    )]
    TooManyTokens {
        /// Number of tokens.
        count: usize,
        /// The limit.
        max: usize,
        /// The source text (shortened).
        src: String,
    },
    /// Parentheses, function calls and signs are nested deeper than
    /// [`ExprLimits::max_depth`].
    #[error(
        "`{src}` nests {depth} levels deep (parentheses, function calls and signs), more than \
         the {max} allowed (limit max_depth), reaching that depth at `{near}`"
    )]
    TooDeep {
        /// The deepest nesting in the source.
        depth: usize,
        /// The limit.
        max: usize,
        /// The source from where that depth is reached (shortened).
        near: String,
        /// The source text (shortened).
        src: String,
    },
    /// A chain `a^b^c^...` has more `^` than [`ExprLimits::max_pow_chain`].
    #[error(
        "`{src}` has a chain of {len} `^` operators, more than the {max} allowed \
         (limit max_pow_chain), at `{near}`"
    )]
    PowChainTooLong {
        /// Number of `^` in the longest chain.
        len: usize,
        /// The limit.
        max: usize,
        /// The source from the chain's first `^` on (shortened).
        near: String,
        /// The source text (shortened).
        src: String,
    },
    /// The expression or one of its derivatives has more nodes than
    /// [`ExprLimits::max_nodes`] (equal subexpressions counted once), or its
    /// compiled program would need more than 65 534 registers.
    #[error("{what} of `{src}` has more than {max} nodes (limit max_nodes; {nodes} counted)")]
    TooLarge {
        /// `"the expression"`, `"d/dx1"`, ...
        what: String,
        /// The node count reached (for a derivative, where building it
        /// stopped).
        nodes: usize,
        /// The limit.
        max: usize,
        /// The source text (shortened).
        src: String,
    },
    /// The compiled program would need more registers than its register
    /// index holds (many hundreds of values alive at once are needed to come
    /// near).
    #[error(
        "{what} of `{src}` needs {registers} registers, more than the {max} a program can address"
    )]
    TooManyRegisters {
        /// `"the expression"`, `"d/dx1"`, ...
        what: String,
        /// Registers needed.
        registers: usize,
        /// The most a program can address.
        max: usize,
        /// The source text (shortened).
        src: String,
    },
}

/// A parsed and compiled objective expression over `x1..x{n_vars}` and the
/// time `t` (seconds).
///
/// Cloning is cheap for the expression graph (shared) and copies the
/// compiled program.
#[derive(Clone)]
pub struct Expr {
    source: Arc<str>,
    n_vars: usize,
    tree: Arc<Tree>,
    prog: Program,
    limits: ExprLimits,
    /// [`Expr::max_var_used`], kept for the checks of `eval_batch`.
    max_var: usize,
}

impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Expr")
            .field("source", &self.source)
            .field("n_vars", &self.n_vars)
            .field("nodes", &self.tree.len())
            .field("instructions", &self.prog.len())
            .field("registers", &self.prog.n_regs())
            .finish()
    }
}

fn allowed_vars(n: usize) -> String {
    match n {
        0 => "t".to_string(),
        1..=3 => {
            let xs = (1..=n)
                .map(|i| format!("x{i}"))
                .collect::<Vec<_>>()
                .join(", ");
            format!("{xs} and t")
        }
        _ => format!("x1..x{n} and t"),
    }
}

/// The name of the time variable.
const TIME: &str = "t";

/// One-based index of a variable name `x<k>`, if it has that form.
fn var_number(name: &str) -> Option<usize> {
    let digits = name.strip_prefix('x')?;
    if digits.is_empty() || digits.starts_with('0') || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

thread_local! {
    /// Register file for programs beyond [`MAX_REGS`] registers, made on
    /// first use on a thread and reused.
    static HEAP_FILE: RefCell<Option<Box<[f64; HEAP_REGS]>>> = const { RefCell::new(None) };
    /// Register files of the batched evaluator (wide and narrow lanes), grown
    /// on demand and reused, so that no call allocates or zeroes them.
    #[allow(clippy::type_complexity)]
    static BATCH_FILE: RefCell<(Vec<[f64; LANES]>, Vec<[f64; NARROW_LANES]>)> =
        const { RefCell::new((Vec::new(), Vec::new())) };
}

/// Points [`Expr::eval_batch`] evaluates together. The points of a batch
/// beyond its last multiple of `BATCH_LANES` go in groups of
/// [`BATCH_NARROW_LANES`], the last one possibly partly filled.
pub const BATCH_LANES: usize = LANES;

/// Width of the groups that finish a batch (see [`BATCH_LANES`]).
pub const BATCH_NARROW_LANES: usize = NARROW_LANES;

/// A last group of fewer points than this is evaluated point by point.
const SCALAR_TAIL: usize = 4;

/// Most variables for which a point is gathered into a stack row for that.
const ROW: usize = 32;

impl Expr {
    /// Parses `src` over variables `x1..x{n_vars}` and the time `t` with the
    /// default [`ExprLimits`].
    ///
    /// Unknown identifiers (e.g. `x3` when `n_vars = 2`, `y`, `x0`) are an
    /// error naming the identifier and the allowed variables.
    pub fn parse(src: &str, n_vars: usize) -> Result<Expr, ExprError> {
        Expr::parse_with(src, n_vars, &ExprLimits::DEFAULT)
    }

    /// Parses `src` over variables `x1..x{n_vars}` and `t`, rejecting a source that
    /// exceeds `limits` before parsing it. Derivatives taken with
    /// [`Expr::partial`] are held to the same limits.
    pub fn parse_with(src: &str, n_vars: usize, limits: &ExprLimits) -> Result<Expr, ExprError> {
        if src.len() > limits.max_len {
            return Err(ExprError::TooLong {
                len: src.len(),
                max: limits.max_len,
                src: quote(src),
            });
        }
        if src.trim().is_empty() {
            return Err(ExprError::Empty);
        }
        if n_vars == 0 {
            return Err(ExprError::NoVariables { src: quote(src) });
        }
        check_measure(src, limits)?;
        let tree = trace(src, n_vars)?;
        if tree.len() > limits.max_nodes {
            return Err(ExprError::TooLarge {
                what: "the expression".into(),
                nodes: tree.len(),
                max: limits.max_nodes,
                src: quote(src),
            });
        }
        Expr::from_tree(src.into(), n_vars, tree, *limits, "the expression")
    }

    fn from_tree(
        source: Arc<str>,
        n_vars: usize,
        tree: Tree,
        limits: ExprLimits,
        what: &str,
    ) -> Result<Expr, ExprError> {
        let prog = Program::compile(&tree).map_err(|registers| ExprError::TooManyRegisters {
            what: what.to_string(),
            registers,
            max: prog::MAX_ADDRESSABLE,
            src: quote(&source),
        })?;
        Ok(Expr {
            source,
            n_vars,
            max_var: tree.max_var().map_or(0, |i| i + 1),
            tree: Arc::new(tree),
            prog,
            limits,
        })
    }

    /// Evaluates the expression at `x` and time `t = 0`; `x[0]` is `x1`.
    /// The same as [`Expr::eval_at`]`(x, 0.0)`, and for an expression that
    /// does not use `t` ([`Expr::uses_time`]) the value at every time.
    ///
    /// Does not allocate, except once per thread for a program needing more
    /// than 256 registers (hundreds of values alive at once), which then
    /// uses a reusable register file on the heap.
    ///
    /// # Panics
    /// If `x` is shorter than the highest variable used (see
    /// [`Expr::max_var_used`]).
    #[inline]
    pub fn eval(&self, x: &[f64]) -> f64 {
        // the stack register files start zeroed: the time's register, not
        // written, holds t = 0
        self.eval_with::<false>(x, 0.0)
    }

    /// Evaluates the expression at `x` and time `t` (seconds); `x[0]` is
    /// `x1`. Allocation and panics as [`Expr::eval`].
    #[inline]
    pub fn eval_at(&self, x: &[f64], t: f64) -> f64 {
        self.eval_with::<true>(x, t)
    }

    /// The time is written into its register only with `T`.
    #[inline(always)]
    fn eval_with<const T: bool>(&self, x: &[f64], t: f64) -> f64 {
        let n = self.prog.n_regs();
        if n <= 8 {
            self.prog.run::<8, T>(x, t)
        } else if n <= 32 {
            self.prog.run::<32, T>(x, t)
        } else if n <= MAX_REGS {
            self.prog.run::<MAX_REGS, T>(x, t)
        } else {
            self.eval_heap(x, t)
        }
    }

    /// On the reused heap file the time is always written (`eval` passes 0).
    #[cold]
    fn eval_heap(&self, x: &[f64], t: f64) -> f64 {
        HEAP_FILE.with(|file| {
            let mut file = file.borrow_mut();
            let regs = file.get_or_insert_with(|| {
                vec![0.0; HEAP_REGS]
                    .into_boxed_slice()
                    .try_into()
                    .expect("length is HEAP_REGS")
            });
            self.prog.exec::<HEAP_REGS, true>(x, t, regs)
        })
    }

    /// Evaluates the expression at `out.len()` points given as columns:
    /// `cols[k][p]` is `x{k+1}` at point `p`, and the value at point `p` is
    /// written to `out[p]`. Every value is bit for bit what [`Expr::eval`]
    /// gives for that point.
    ///
    /// This is the structure-of-arrays layout: each instruction of the
    /// compiled program runs over [`BATCH_LANES`] points at once (the rest
    /// of a batch [`BATCH_NARROW_LANES`] at once) from contiguous memory, which the compiler turns into vector
    /// instructions, and the cost of dispatching an instruction is shared by
    /// those points. Only the columns of variables the expression uses are
    /// read, so `cols` may be shorter than [`Expr::n_vars`] down to
    /// [`Expr::max_var_used`], and a column may be longer than `out`.
    ///
    /// Does not allocate: the register files are per thread, allocated on
    /// first use (grown for a larger program) and reused; registers are
    /// always written before they are read, so they are not cleared between
    /// calls. For batched partial derivatives call this on
    /// [`Expr::partial`]'s result.
    ///
    /// # Panics
    /// If `cols` has fewer than [`Expr::max_var_used`] columns or a used
    /// column is shorter than `out`.
    pub fn eval_batch(&self, cols: &[&[f64]], out: &mut [f64]) {
        // the batch register files are reused uncleared: a program that
        // reads the time gets it written
        if self.prog.uses_time() {
            self.batch::<true>(cols, 0.0, out);
        } else {
            self.batch::<false>(cols, 0.0, out);
        }
    }

    /// [`Expr::eval_batch`] with every point at time `t` (seconds): the
    /// value at point `p` is bit for bit [`Expr::eval_at`]`(point p, t)`.
    ///
    /// # Panics
    /// As [`Expr::eval_batch`].
    pub fn eval_batch_at(&self, cols: &[&[f64]], t: f64, out: &mut [f64]) {
        self.batch::<true>(cols, t, out);
    }

    /// [`Expr::eval_batch_at`], writing the time only with `T`.
    #[inline(always)]
    fn batch<const T: bool>(&self, cols: &[&[f64]], t: f64, out: &mut [f64]) {
        let used = self.max_var;
        assert!(
            cols.len() >= used,
            "eval_batch: {} columns given, the expression uses x1..x{used}",
            cols.len()
        );
        if let Some((k, c)) = cols[..used]
            .iter()
            .enumerate()
            .find(|(_, c)| c.len() < out.len())
        {
            panic!(
                "eval_batch: column x{} has {} values, {} points requested",
                k + 1,
                c.len(),
                out.len()
            );
        }
        BATCH_FILE.with(|file| {
            let (wide, narrow) = &mut *file.borrow_mut();
            let len = self.prog.n_regs().next_power_of_two();
            if wide.len() < len {
                wide.resize(len, [0.0; LANES]);
                narrow.resize(len, [0.0; NARROW_LANES]);
            }
            let used = self.max_var;
            let tail = if used <= ROW { SCALAR_TAIL } else { 0 };
            let done =
                self.prog
                    .run_batch::<T>(cols, t, out, &mut wide[..len], &mut narrow[..len], tail);
            // a group of lanes costs about as much as four to six scalar
            // evaluations: the last few points go one by one (the same
            // operations, so the same values)
            let mut row = [0.0; ROW];
            for (p, o) in out.iter_mut().enumerate().skip(done) {
                for (r, c) in row.iter_mut().zip(&cols[..used]) {
                    *r = c[p];
                }
                *o = self.eval_with::<T>(&row, t);
            }
        })
    }

    /// Comparison backend (closure tree), for the benchmark only.
    ///
    /// Nested closures call each other, so their recursion follows the
    /// expression's depth; an expression deeper than 64 nodes gets a
    /// closure running the compiled program instead.
    #[doc(hidden)]
    pub fn closure_tree(&self) -> impl Fn(&[f64]) -> f64 + Send + Sync {
        let f = self.closure_tree_at();
        move |x: &[f64]| f(x, 0.0)
    }

    /// [`Expr::closure_tree`] taking the time as well, for the benchmark
    /// only.
    #[doc(hidden)]
    pub fn closure_tree_at(&self) -> impl Fn(&[f64], f64) -> f64 + Send + Sync {
        let f = if self.tree.depth() <= closure::MAX_DEPTH {
            Some(closure::build(&self.tree))
        } else {
            None
        };
        let fallback = self.clone();
        move |x: &[f64], t: f64| match &f {
            Some(f) => f(x, t),
            None => fallback.eval_at(x, t),
        }
    }

    /// Number of input variables the expression was parsed for.
    pub fn n_vars(&self) -> usize {
        self.n_vars
    }

    /// The source text as given to [`Expr::parse`].
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The limits the expression was parsed with (and its derivatives are
    /// held to).
    pub fn limits(&self) -> &ExprLimits {
        &self.limits
    }

    /// Partial derivative `d/dx_{i+1}` (so `i` is zero-based) as another
    /// compiled expression over the same variables.
    ///
    /// The derivative is taken symbolically, in forward mode over the
    /// expression graph: each node adds at most ten nodes, so the result has
    /// at most eleven times the nodes of `self`, and building it stops with
    /// [`ExprError::TooLarge`] once it has added more than
    /// [`ExprLimits::max_nodes`]. Its [`Expr::source`] reads
    /// `d/dx<k>(<original source>)`.
    pub fn partial(&self, i: usize) -> Result<Expr, ExprError> {
        if i >= self.n_vars {
            return Err(ExprError::PartialIndex {
                index: i,
                var: i + 1,
                n_vars: self.n_vars,
                src: quote(&self.source),
            });
        }
        let what = format!("d/dx{}", i + 1);
        let max = self.limits.max_nodes;
        let too_large = |nodes| ExprError::TooLarge {
            what: what.clone(),
            nodes,
            max,
            src: quote(&self.source),
        };
        let d = self.tree.derivative(i, max).map_err(too_large)?;
        if d.len() > max {
            return Err(too_large(d.len()));
        }
        let source = format!("d/dx{}({})", i + 1, self.source);
        Expr::from_tree(source.into(), self.n_vars, d, self.limits, &what)
    }

    /// Highest one-based variable number actually used (`3` if `x3` is the
    /// highest), `0` if the expression uses no input variable at all (the
    /// time `t` is not counted).
    pub fn max_var_used(&self) -> usize {
        self.max_var
    }

    /// Whether the time `t` occurs in the expression (for a derivative taken
    /// with [`Expr::partial`], in the derivative). An expression without it
    /// evaluates exactly as before `t` existed: no time is copied in.
    pub fn uses_time(&self) -> bool {
        self.prog.uses_time()
    }
}

/// Checks the token count, nesting depth and `^` chains of `src`.
fn check_measure(src: &str, limits: &ExprLimits) -> Result<(), ExprError> {
    let m = prec::measure(src);
    if m.tokens > limits.max_tokens {
        return Err(ExprError::TooManyTokens {
            count: m.tokens,
            max: limits.max_tokens,
            src: quote(src),
        });
    }
    if m.depth > limits.max_depth {
        return Err(ExprError::TooDeep {
            depth: m.depth,
            max: limits.max_depth,
            near: quote_near(src, m.depth_at),
            src: quote(src),
        });
    }
    if m.pow_chain > limits.max_pow_chain {
        return Err(ExprError::PowChainTooLong {
            len: m.pow_chain,
            max: limits.max_pow_chain,
            near: quote_near(src, m.pow_chain_at),
            src: quote(src),
        });
    }
    Ok(())
}

/// Parses with exmex (after the precedence pre-pass) and traces the parsed
/// expression into a graph.
fn trace(src: &str, n_vars: usize) -> Result<Tree, ExprError> {
    if let Some(name) = prec::unknown_function(src) {
        return Err(ExprError::UnknownFunction {
            name: excerpt(name, QUOTE_PART),
            src: quote(src),
            known: ir::UNARY_NAMES
                .iter()
                .chain(&["min", "max", "atan2"])
                .copied()
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let text = prec::rewrite(src).map_err(|fragment| ExprError::AmbiguousMinus {
        fragment: excerpt(&fragment, QUOTE_PART),
        src: quote(src),
    })?;
    // exmex skips only plain spaces
    let text: String = text
        .chars()
        .map(|c| if c.is_whitespace() { ' ' } else { c })
        .collect();
    let syntax = |e: exmex::ExError| ExprError::Syntax {
        src: quote(src),
        reason: excerpt(e.msg(), QUOTE_REASON),
    };
    let (root, graph) = ir::trace_graph(|| -> Result<H, ExprError> {
        let flat = FlatEx::<H, TraceOps, NumLiteral>::parse(&text).map_err(syntax)?;
        let vars = flat
            .var_names()
            .iter()
            .map(|name| match var_number(name) {
                Some(k) if k <= n_vars => Ok(H(ir::with_trace(|g| g.var(k - 1)))),
                _ if name == TIME => Ok(H(ir::with_trace(|g| g.time()))),
                _ => Err(ExprError::UnknownIdentifier {
                    name: excerpt(name, QUOTE_PART),
                    src: quote(src),
                    allowed: allowed_vars(n_vars),
                }),
            })
            .collect::<Result<Vec<_>, _>>()?;
        flat.eval_relaxed(&vars).map_err(syntax)
    });
    Ok(graph.finish(root?.0))
}
