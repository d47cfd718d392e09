//! Expression graph produced from exmex's parse, plus simplification and
//! symbolic differentiation.
//!
//! The graph is obtained by *tracing*: exmex parses the source with operator
//! functions that, instead of computing numbers, add nodes to a graph (one
//! per thread, see [`trace_graph`]) and return handles ([`H`]) to them.
//! Evaluating the parsed exmex expression with the variables' handles as
//! inputs then returns the root, structured exactly as exmex's precedence
//! rules structured it.

use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::{LN_10, LN_2};
use std::fmt;
use std::str::FromStr;

use exmex::{BinOp, MakeOperators, MatchLiteral, Operator};

/// Unary functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Un {
    Neg,
    Abs,
    Signum,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Asinh,
    Acosh,
    Atanh,
    Floor,
    Round,
    Ceil,
    Trunc,
    Fract,
    Exp,
    Sqrt,
    Cbrt,
    Ln,
    Log2,
    Log10,
}

impl Un {
    /// The plain function, used for folding and by the evaluator.
    pub(crate) fn func(self) -> fn(f64) -> f64 {
        match self {
            Un::Neg => |a| -a,
            Un::Abs => f64::abs,
            Un::Signum => f64::signum,
            Un::Sin => f64::sin,
            Un::Cos => f64::cos,
            Un::Tan => f64::tan,
            Un::Asin => f64::asin,
            Un::Acos => f64::acos,
            Un::Atan => f64::atan,
            Un::Sinh => f64::sinh,
            Un::Cosh => f64::cosh,
            Un::Tanh => f64::tanh,
            Un::Asinh => f64::asinh,
            Un::Acosh => f64::acosh,
            Un::Atanh => f64::atanh,
            Un::Floor => f64::floor,
            Un::Round => f64::round,
            Un::Ceil => f64::ceil,
            Un::Trunc => f64::trunc,
            Un::Fract => f64::fract,
            Un::Exp => f64::exp,
            Un::Sqrt => f64::sqrt,
            Un::Cbrt => f64::cbrt,
            Un::Ln => f64::ln,
            Un::Log2 => f64::log2,
            Un::Log10 => f64::log10,
        }
    }
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Min,
    Max,
    Atan2,
}

impl Bin {
    pub(crate) fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Bin::Add => a + b,
            Bin::Sub => a - b,
            Bin::Mul => a * b,
            Bin::Div => a / b,
            Bin::Pow => a.powf(b),
            Bin::Min => a.min(b),
            Bin::Max => a.max(b),
            Bin::Atan2 => a.atan2(b),
        }
    }
}

/// Index of a node in a [`Graph`] or [`Tree`].
pub(crate) type Id = u32;

/// One node. Operands are indices of earlier nodes, so every node list here
/// is in topological order (operands before their users) and every pass over
/// it is a loop, never a recursion: no input, however deeply nested, can
/// exhaust the stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum N {
    /// Bit pattern of the constant (so that nodes can be hashed).
    Const(u64),
    /// Zero-based variable index (`x1` is `Var(0)`).
    Var(u32),
    /// The time `t`.
    Time,
    Un(Un, Id),
    Bin(Bin, Id, Id),
}

impl N {
    /// Operand ids and their count.
    pub(crate) fn operands(&self) -> ([Id; 2], usize) {
        match *self {
            N::Const(_) | N::Var(_) | N::Time => ([0; 2], 0),
            N::Un(_, a) => ([a, 0], 1),
            N::Bin(_, a, b) => ([a, b], 2),
        }
    }
}

/// A growing node list with hash-consing: equal subexpressions are stored
/// once. Every constructor folds constants and applies the rewrites that are
/// exact in IEEE arithmetic.
#[derive(Debug)]
pub(crate) struct Graph {
    nodes: Vec<N>,
    ids: HashMap<N, Id>,
}

impl Graph {
    /// A graph whose node 0 is the constant 0 (the `Default` of [`H`]).
    pub(crate) fn new() -> Graph {
        let mut g = Graph {
            nodes: Vec::new(),
            ids: HashMap::new(),
        };
        g.konst(0.0);
        g
    }

    /// A graph holding the nodes of `t` under the same ids.
    fn from_tree(t: &Tree) -> Graph {
        let ids = t
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (*n, i as Id))
            .collect();
        Graph {
            nodes: t.nodes.clone(),
            ids,
        }
    }

    /// Number of nodes, reachable or not.
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    fn push(&mut self, n: N) -> Id {
        if let Some(&id) = self.ids.get(&n) {
            return id;
        }
        // ids stay below u32::MAX: the node count is capped far lower
        let id = self.nodes.len() as Id;
        self.nodes.push(n);
        self.ids.insert(n, id);
        id
    }

    pub(crate) fn konst(&mut self, c: f64) -> Id {
        self.push(N::Const(c.to_bits()))
    }

    pub(crate) fn var(&mut self, i: usize) -> Id {
        self.push(N::Var(i as u32))
    }

    pub(crate) fn time(&mut self) -> Id {
        self.push(N::Time)
    }

    fn cval(&self, id: Id) -> Option<f64> {
        match self.nodes[id as usize] {
            N::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    fn is_zero(&self, id: Id) -> bool {
        self.cval(id) == Some(0.0)
    }

    /// The operand of a negation.
    fn negated(&self, id: Id) -> Option<Id> {
        match self.nodes[id as usize] {
            N::Un(Un::Neg, a) => Some(a),
            _ => None,
        }
    }

    /// Unary node with constant folding and removal of double negation.
    pub(crate) fn un(&mut self, op: Un, a: Id) -> Id {
        if let Some(c) = self.cval(a) {
            return self.konst(op.func()(c));
        }
        match (op, self.negated(a)) {
            (Un::Neg, Some(inner)) => inner,
            _ => self.push(N::Un(op, a)),
        }
    }

    /// Binary node with constant folding and rewrites that are exact in IEEE
    /// arithmetic (up to the sign of a zero result). The rewrites call `bin`
    /// again at most twice in a row (a negation is never negated), so this
    /// does not recurse with the input.
    pub(crate) fn bin(&mut self, op: Bin, a: Id, b: Id) -> Id {
        let (ca, cb) = (self.cval(a), self.cval(b));
        if let (Some(x), Some(y)) = (ca, cb) {
            return self.konst(op.apply(x, y));
        }
        match (op, ca, cb) {
            (Bin::Add, _, Some(0.0)) => return a,
            (Bin::Add, Some(0.0), _) => return b,
            (Bin::Sub, _, Some(0.0)) => return a,
            (Bin::Sub, Some(0.0), _) => return self.un(Un::Neg, b),
            (Bin::Mul, _, Some(1.0)) => return a,
            (Bin::Mul, Some(1.0), _) => return b,
            (Bin::Mul, _, Some(-1.0)) => return self.un(Un::Neg, a),
            (Bin::Mul, Some(-1.0), _) => return self.un(Un::Neg, b),
            (Bin::Div, _, Some(1.0)) => return a,
            (Bin::Pow, _, Some(1.0)) => return a,
            _ => {}
        }
        match (op, self.negated(a), self.negated(b)) {
            (Bin::Add, _, Some(nb)) => self.bin(Bin::Sub, a, nb),
            (Bin::Sub, _, Some(nb)) => self.bin(Bin::Add, a, nb),
            (Bin::Add, Some(na), None) => self.bin(Bin::Sub, b, na),
            _ => self.push(N::Bin(op, a, b)),
        }
    }

    // Constructors used while differentiating: they may drop terms multiplied
    // by an exact zero, which is what the derivative means even where the
    // dropped factor would be infinite.
    fn mul(&mut self, a: Id, b: Id) -> Id {
        if self.is_zero(a) || self.is_zero(b) {
            self.konst(0.0)
        } else {
            self.bin(Bin::Mul, a, b)
        }
    }
    fn div(&mut self, a: Id, b: Id) -> Id {
        if self.is_zero(a) {
            self.konst(0.0)
        } else {
            self.bin(Bin::Div, a, b)
        }
    }
    fn add(&mut self, a: Id, b: Id) -> Id {
        self.bin(Bin::Add, a, b)
    }
    fn sub(&mut self, a: Id, b: Id) -> Id {
        self.bin(Bin::Sub, a, b)
    }
    fn sq(&mut self, a: Id) -> Id {
        let two = self.konst(2.0);
        self.bin(Bin::Pow, a, two)
    }
    fn recip(&mut self, a: Id) -> Id {
        let one = self.konst(1.0);
        self.bin(Bin::Div, one, a)
    }

    /// The nodes reachable from `root`, renumbered in the same order.
    pub(crate) fn finish(&self, root: Id) -> Tree {
        let root = root as usize;
        let mut keep = vec![false; root + 1];
        keep[root] = true;
        for i in (0..=root).rev() {
            if keep[i] {
                let (ops, n) = self.nodes[i].operands();
                for &o in &ops[..n] {
                    keep[o as usize] = true;
                }
            }
        }
        let mut new_id = vec![Id::MAX; root + 1];
        let mut nodes = Vec::with_capacity(keep.iter().filter(|&&k| k).count());
        for i in 0..=root {
            if !keep[i] {
                continue;
            }
            let m = |o: Id| new_id[o as usize];
            let node = match self.nodes[i] {
                N::Un(op, a) => N::Un(op, m(a)),
                N::Bin(op, a, b) => N::Bin(op, m(a), m(b)),
                leaf => leaf,
            };
            new_id[i] = nodes.len() as Id;
            nodes.push(node);
        }
        Tree { nodes }
    }
}

/// A parsed expression (or a derivative): the nodes reachable from the root,
/// in topological order, with the root last. Equal subexpressions are
/// shared, so this is a DAG.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Tree {
    nodes: Vec<N>,
}

impl Tree {
    pub(crate) fn nodes(&self) -> &[N] {
        &self.nodes
    }

    /// Number of nodes (each shared subexpression once).
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Length of the longest path from the root to a leaf, in nodes.
    pub(crate) fn depth(&self) -> usize {
        let mut depth = vec![0usize; self.nodes.len()];
        for (i, n) in self.nodes.iter().enumerate() {
            let (ops, k) = n.operands();
            depth[i] = 1 + ops[..k]
                .iter()
                .map(|&o| depth[o as usize])
                .max()
                .unwrap_or(0);
        }
        depth.last().copied().unwrap_or(0)
    }

    /// Direct evaluation at `x` and time `t`, node by node, for checking the
    /// compiled program. Allocates one value per node.
    #[cfg(test)]
    pub(crate) fn eval(&self, x: &[f64], t: f64) -> f64 {
        let mut v = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            let val = match *n {
                N::Const(bits) => f64::from_bits(bits),
                N::Var(i) => x[i as usize],
                N::Time => t,
                N::Un(op, a) => op.func()(v[a as usize]),
                N::Bin(op, a, b) => op.apply(v[a as usize], v[b as usize]),
            };
            v.push(val);
        }
        v.last().copied().unwrap_or(0.0)
    }

    /// Largest zero-based variable index used, if any.
    pub(crate) fn max_var(&self) -> Option<usize> {
        self.nodes
            .iter()
            .filter_map(|n| match n {
                N::Var(i) => Some(*i as usize),
                _ => None,
            })
            .max()
    }

    /// Partial derivative with respect to the zero-based variable `var`.
    ///
    /// Forward mode over the DAG: each node's derivative is built once from
    /// its operands' derivatives, adding at most [`DERIVATIVE_GROWTH`] nodes
    /// per node, so the result has at most `(1 + DERIVATIVE_GROWTH) * len()`
    /// nodes (the original nodes it refers to included).
    ///
    /// Stops with `Err(nodes added)` once more than `budget` nodes have been
    /// added.
    pub(crate) fn derivative(&self, var: usize, budget: usize) -> Result<Tree, usize> {
        let base = self.nodes.len();
        let mut g = Graph::from_tree(self);
        let zero = g.konst(0.0);
        let one = g.konst(1.0);
        let mut d: Vec<Id> = Vec::with_capacity(self.nodes.len());
        for node in &self.nodes {
            let di = match *node {
                // the inputs and the time are independent
                N::Const(_) | N::Time => zero,
                N::Var(i) => {
                    if i as usize == var {
                        one
                    } else {
                        zero
                    }
                }
                N::Un(op, a) => {
                    let da = d[a as usize];
                    if g.is_zero(da) {
                        zero
                    } else {
                        un_derivative(&mut g, op, a, da)
                    }
                }
                N::Bin(op, a, b) => {
                    let (da, db) = (d[a as usize], d[b as usize]);
                    if g.is_zero(da) && g.is_zero(db) {
                        zero
                    } else {
                        bin_derivative(&mut g, op, a, b, da, db)
                    }
                }
            };
            d.push(di);
            if g.len() - base > budget {
                return Err(g.len() - base);
            }
        }
        Ok(g.finish(d.last().copied().unwrap_or(zero)))
    }
}

/// Upper bound on the nodes one node's derivative adds (the `min`/`max` and
/// `atan2` rules are the largest, at nine).
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) const DERIVATIVE_GROWTH: usize = 10;

/// `d/dx op(a)` given `da = d/dx a` (not zero).
fn un_derivative(g: &mut Graph, op: Un, a: Id, da: Id) -> Id {
    let one = g.konst(1.0);
    let inner = match op {
        Un::Neg => return g.un(Un::Neg, da),
        Un::Abs => g.un(Un::Signum, a),
        Un::Signum | Un::Floor | Un::Round | Un::Ceil | Un::Trunc => return g.konst(0.0),
        Un::Fract => return da,
        Un::Sin => g.un(Un::Cos, a),
        Un::Cos => {
            let s = g.un(Un::Sin, a);
            g.un(Un::Neg, s)
        }
        // 1 / cos(a)^2
        Un::Tan => {
            let c = g.un(Un::Cos, a);
            let c2 = g.sq(c);
            g.bin(Bin::Div, one, c2)
        }
        Un::Asin | Un::Acos => {
            let a2 = g.sq(a);
            let s = g.sub(one, a2);
            let r = g.un(Un::Sqrt, s);
            let q = g.recip(r);
            if op == Un::Acos {
                g.un(Un::Neg, q)
            } else {
                q
            }
        }
        Un::Atan => {
            let a2 = g.sq(a);
            let s = g.add(one, a2);
            g.recip(s)
        }
        Un::Sinh => g.un(Un::Cosh, a),
        Un::Cosh => g.un(Un::Sinh, a),
        Un::Tanh => {
            let t = g.un(Un::Tanh, a);
            let t2 = g.sq(t);
            g.sub(one, t2)
        }
        Un::Asinh => {
            let a2 = g.sq(a);
            let s = g.add(a2, one);
            let r = g.un(Un::Sqrt, s);
            g.recip(r)
        }
        Un::Acosh => {
            let a2 = g.sq(a);
            let s = g.sub(a2, one);
            let r = g.un(Un::Sqrt, s);
            g.recip(r)
        }
        Un::Atanh => {
            let a2 = g.sq(a);
            let s = g.sub(one, a2);
            g.recip(s)
        }
        Un::Exp => g.un(Un::Exp, a),
        Un::Sqrt => {
            let two = g.konst(2.0);
            let r = g.un(Un::Sqrt, a);
            let p = g.mul(two, r);
            g.recip(p)
        }
        Un::Cbrt => {
            let three = g.konst(3.0);
            let r = g.un(Un::Cbrt, a);
            let r2 = g.sq(r);
            let p = g.mul(three, r2);
            g.recip(p)
        }
        Un::Ln => g.recip(a),
        Un::Log2 | Un::Log10 => {
            let k = g.konst(if op == Un::Log2 { LN_2 } else { LN_10 });
            let p = g.mul(a, k);
            g.recip(p)
        }
    };
    g.mul(inner, da)
}

/// `d/dx op(a, b)` given the operands' derivatives (not both zero).
fn bin_derivative(g: &mut Graph, op: Bin, a: Id, b: Id, da: Id, db: Id) -> Id {
    match op {
        Bin::Add => g.add(da, db),
        Bin::Sub => g.sub(da, db),
        Bin::Mul => {
            let l = g.mul(da, b);
            let r = g.mul(a, db);
            g.add(l, r)
        }
        // da/b - a*db/b^2
        Bin::Div => {
            let l = g.div(da, b);
            let adb = g.mul(a, db);
            let b2 = g.sq(b);
            let r = g.div(adb, b2);
            g.sub(l, r)
        }
        Bin::Pow => {
            if let Some(c) = g.cval(b) {
                // c * a^(c-1) * da
                let cm1 = g.konst(c - 1.0);
                let p = g.bin(Bin::Pow, a, cm1);
                let k = g.konst(c);
                let kp = g.mul(k, p);
                g.mul(kp, da)
            } else {
                // a^b * (db*ln(a) + b*da/a)
                let pow = g.bin(Bin::Pow, a, b);
                let ln = g.un(Un::Ln, a);
                let t1 = g.mul(db, ln);
                let bda = g.mul(b, da);
                let t2 = g.div(bda, a);
                let s = g.add(t1, t2);
                g.mul(pow, s)
            }
        }
        // min(a,b)' = (da+db)/2 + signum(a-b) (db-da)/2, and the mirror
        // image for max; exact away from a == b.
        Bin::Min | Bin::Max => {
            let amb = g.sub(a, b);
            let s = g.un(Un::Signum, amb);
            let diff = if op == Bin::Min {
                g.sub(db, da)
            } else {
                g.sub(da, db)
            };
            let sum = g.add(da, db);
            let sd = g.mul(s, diff);
            let t = g.add(sum, sd);
            let half = g.konst(0.5);
            g.mul(half, t)
        }
        // atan2(a, b)' = (b da - a db) / (a^2 + b^2)
        Bin::Atan2 => {
            let bda = g.mul(b, da);
            let adb = g.mul(a, db);
            let num = g.sub(bda, adb);
            let a2 = g.sq(a);
            let b2 = g.sq(b);
            let den = g.add(a2, b2);
            g.div(num, den)
        }
    }
}

// ---------------------------------------------------------------------------
// Tracing

thread_local! {
    /// The graph that exmex's operator calls build while one expression is
    /// traced on this thread (see [`trace_graph`]).
    static TRACE: RefCell<Graph> = RefCell::new(Graph::new());
}

/// The value type exmex computes with while tracing: a handle to a node of
/// this thread's trace graph. `Default` is node 0, the constant 0.
#[derive(Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct H(pub(crate) Id);

impl fmt::Debug for H {
    // exmex quotes parsed tokens in some errors: show a literal as a number
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let node = TRACE.with(|t| {
            t.try_borrow()
                .ok()
                .and_then(|g| g.nodes.get(self.0 as usize).copied())
        });
        match node {
            Some(N::Const(bits)) => write!(f, "{}", f64::from_bits(bits)),
            _ => f.write_str("<subexpression>"),
        }
    }
}

impl FromStr for H {
    type Err = std::num::ParseFloatError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let c = s.parse::<f64>()?;
        Ok(H(with_trace(|g| g.konst(c))))
    }
}

/// Runs `f` on this thread's trace graph.
pub(crate) fn with_trace<R>(f: impl FnOnce(&mut Graph) -> R) -> R {
    TRACE.with(|t| f(&mut t.borrow_mut()))
}

/// Runs `f` with a fresh trace graph on this thread and returns its result
/// with the graph; the thread's graph is emptied again afterwards, also if
/// `f` panics.
pub(crate) fn trace_graph<R>(f: impl FnOnce() -> R) -> (R, Graph) {
    struct Reset;
    impl Drop for Reset {
        fn drop(&mut self) {
            TRACE.with(|t| *t.borrow_mut() = Graph::new());
        }
    }
    with_trace(|g| *g = Graph::new());
    let reset = Reset;
    let r = f();
    let g = with_trace(|g| std::mem::replace(g, Graph::new()));
    drop(reset);
    (r, g)
}

/// Operator set handed to exmex for tracing. Same representations and
/// priorities as exmex's `FloatOpsFactory`, plus lower-case `pi` and `tau`,
/// but every binary operator is declared non-commutative.
///
/// The flag is not about algebra: exmex 0.21 uses it only to order the
/// evaluation of its flat operator list, moving a commutative operator whose
/// two *neighbouring list entries* are both literals ahead of the other
/// operators of the same priority (so that `compile` can fold them). Those
/// neighbours need not be its operands: in `x2^2 + x3^2 + 0.3*x1*x2` the
/// second `+` sits between the `2` of `x3^2` and the `0.3`. A unary operator
/// in front of a parenthesised group (`-( ... )`, `sin( ... )`) is attached
/// to the group's lowest-priority operator chosen *without* that adjustment,
/// on the assumption that it is evaluated last, so after the reordering it
/// is applied to part of the group only: exmex evaluates
/// `-(x2^2 + x3^2 + 0.3*x1*x2)` as `x2^2 - (x3^2 + 0.3*x1*x2)` and
/// `sin(a^2 + b^2 + 0.5*c)` as `a^2 + sin(b^2 + 0.5*c)`. With no commutative
/// operator the evaluation order is exactly priority, then left to right,
/// which is what the attachment assumes; constant folding is left to
/// [`Graph::bin`].
#[derive(Clone, Debug)]
pub(crate) struct TraceOps;

macro_rules! bin_op {
    ($repr:expr, $op:expr, $prio:expr) => {
        Operator::make_bin(
            $repr,
            BinOp {
                apply: |a: H, b: H| H(with_trace(|g| g.bin($op, a.0, b.0))),
                prio: $prio,
                is_commutative: false,
            },
        )
    };
}
macro_rules! un_op {
    ($repr:expr, $op:expr) => {
        Operator::make_unary($repr, |a: H| H(with_trace(|g| g.un($op, a.0))))
    };
}

/// A named constant as a node of the current trace graph (`make` runs
/// inside the trace, when exmex parses).
fn constant(repr: &str, c: f64) -> Operator<'_, H> {
    Operator::make_constant(repr, H(with_trace(|g| g.konst(c))))
}

impl MakeOperators<H> for TraceOps {
    fn make<'a>() -> Vec<Operator<'a, H>> {
        use std::f64::consts::{E, PI, TAU};
        vec![
            bin_op!("^", Bin::Pow, 4),
            bin_op!("*", Bin::Mul, 2),
            bin_op!("/", Bin::Div, 3),
            Operator::make_bin_unary(
                "+",
                BinOp {
                    apply: |a: H, b: H| H(with_trace(|g| g.bin(Bin::Add, a.0, b.0))),
                    prio: 0,
                    is_commutative: false,
                },
                |a| a,
            ),
            Operator::make_bin_unary(
                "-",
                BinOp {
                    apply: |a: H, b: H| H(with_trace(|g| g.bin(Bin::Sub, a.0, b.0))),
                    prio: 1,
                    is_commutative: false,
                },
                |a: H| H(with_trace(|g| g.un(Un::Neg, a.0))),
            ),
            bin_op!("atan2", Bin::Atan2, 0),
            bin_op!("min", Bin::Min, 0),
            bin_op!("max", Bin::Max, 0),
            un_op!("abs", Un::Abs),
            un_op!("signum", Un::Signum),
            un_op!("sin", Un::Sin),
            un_op!("cos", Un::Cos),
            un_op!("tan", Un::Tan),
            un_op!("asin", Un::Asin),
            un_op!("acos", Un::Acos),
            un_op!("atan", Un::Atan),
            un_op!("sinh", Un::Sinh),
            un_op!("cosh", Un::Cosh),
            un_op!("tanh", Un::Tanh),
            un_op!("asinh", Un::Asinh),
            un_op!("acosh", Un::Acosh),
            un_op!("atanh", Un::Atanh),
            un_op!("floor", Un::Floor),
            un_op!("round", Un::Round),
            un_op!("ceil", Un::Ceil),
            un_op!("trunc", Un::Trunc),
            un_op!("fract", Un::Fract),
            un_op!("exp", Un::Exp),
            un_op!("sqrt", Un::Sqrt),
            un_op!("cbrt", Un::Cbrt),
            un_op!("ln", Un::Ln),
            un_op!("log2", Un::Log2),
            un_op!("log10", Un::Log10),
            un_op!("log", Un::Ln),
            constant("PI", PI),
            constant("pi", PI),
            constant("π", PI),
            constant("E", E),
            constant("e", E),
            constant("TAU", TAU),
            constant("tau", TAU),
            constant("τ", TAU),
        ]
    }
}

/// Same operators over `f64`, for comparing against exmex's own evaluation:
/// `FloatOpsFactory` with every binary operator declared non-commutative (see
/// [`TraceOps`]), plus lower-case `pi` and `tau`.
#[cfg(test)]
#[derive(Clone, Debug)]
pub(crate) struct RefOps;

#[cfg(test)]
impl MakeOperators<f64> for RefOps {
    fn make<'a>() -> Vec<Operator<'a, f64>> {
        use std::f64::consts::{PI, TAU};
        let mut ops: Vec<_> = exmex::FloatOpsFactory::<f64>::make()
            .into_iter()
            .map(|op| {
                let Ok(bin) = op.bin() else { return op };
                let bin = BinOp {
                    is_commutative: false,
                    ..bin
                };
                match op.unary() {
                    Ok(un) => Operator::make_bin_unary(op.repr(), bin, un),
                    Err(_) => Operator::make_bin(op.repr(), bin),
                }
            })
            .collect();
        ops.push(Operator::make_constant("pi", PI));
        ops.push(Operator::make_constant("tau", TAU));
        ops
    }
}

exmex::literal_matcher_from_pattern!(NumLiteral, r"^([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?");

/// Names of the unary functions (used by the precedence pre-pass).
pub(crate) const UNARY_NAMES: &[&str] = &[
    "abs", "signum", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "asinh",
    "acosh", "atanh", "floor", "round", "ceil", "trunc", "fract", "exp", "sqrt", "cbrt", "ln",
    "log2", "log10", "log",
];
