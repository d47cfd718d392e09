//! Flat register program: the compiled form that [`crate::Expr::eval`] runs.
//!
//! Lowering turns the tree into a list of SSA values with common
//! subexpressions shared (hash-consing) and constant powers rewritten into
//! products. A fusion pass then merges the patterns that dominate objective
//! maps, `(a - b)^2` and `a*b + c`, into single instructions and folds a
//! negation of the whole expression into the result, because the cost of
//! evaluation is mostly one dispatch per instruction. Registers are reused
//! after an operand's last use. Evaluation is one `match` per instruction
//! over a stack-allocated register file sized by the program (8, 32 or 256
//! registers). The rewrites change no rounding: every fused instruction
//! performs the same IEEE operations in the same order.

use std::collections::HashMap;

use crate::ir::{Bin, Tree, Un, N};

/// Register index.
type R = u16;

#[derive(Clone, Copy, Debug)]
enum Ins {
    AddRR(R, R, R),
    SubRR(R, R, R),
    MulRR(R, R, R),
    DivRR(R, R, R),
    AddRC(R, R, f64),
    SubRC(R, R, f64),
    SubCR(R, f64, R),
    MulRC(R, R, f64),
    DivRC(R, R, f64),
    DivCR(R, f64, R),
    Sq(R, R),
    /// `(a - b)^2`
    SqSubRR(R, R, R),
    /// `(a - c)^2`
    SqSubRC(R, R, f64),
    /// `a*b + c`
    MulAddRRR(R, R, R, R),
    /// `a*k + c` with immediate `k`
    MulAddRCR(R, R, f64, R),
    /// `a*b + k` with immediate `k`
    MulAddRRC(R, R, R, f64),
    Neg(R, R),
    Sqrt(R, R),
    Abs(R, R),
    Powi(R, R, i32),
    PowRC(R, R, f64),
    /// Remaining binary operators, both operands in registers.
    Bin(Bin, R, R, R),
    Call(fn(f64) -> f64, R, R),
    Load(R, f64),
}

/// SSA value during lowering.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum V {
    Var(usize),
    /// The time `t`.
    Time,
    /// Bit pattern of the constant.
    Const(u64),
    Un(Un, usize),
    Bin(Bin, usize, usize),
    Sq(usize),
    Powi(i32, usize),
    /// `x^c` with a non-integer constant `c` (bit pattern).
    PowC(usize, u64),
    /// Fused `(a - b)^2`.
    SqSub(usize, usize),
    /// Fused `a*b + c`.
    MulAdd(usize, usize, usize),
}

impl V {
    /// Operand ids (up to three) and their count.
    fn operands(&self) -> ([usize; 3], usize) {
        match *self {
            V::Var(_) | V::Time | V::Const(_) => ([0; 3], 0),
            V::Un(_, a) | V::Sq(a) | V::Powi(_, a) | V::PowC(a, _) => ([a, 0, 0], 1),
            V::Bin(_, a, b) | V::SqSub(a, b) => ([a, b, 0], 2),
            V::MulAdd(a, b, c) => ([a, b, c], 3),
        }
    }
}

/// Merges single-use `a - b` into a following square and single-use
/// products into a following addition.
fn fuse(vals: &mut [V], root: usize) {
    let mut uses = vec![0u32; vals.len()];
    for v in vals.iter() {
        let (ops, n) = v.operands();
        for &o in &ops[..n] {
            uses[o] += 1;
        }
    }
    uses[root] += 1;
    for i in 0..vals.len() {
        let product = |vals: &[V], a: usize| match vals[a] {
            V::Bin(Bin::Mul, p, q) if uses[a] == 1 => Some((p, q)),
            V::Sq(p) if uses[a] == 1 => Some((p, p)),
            _ => None,
        };
        let fused = match vals[i] {
            V::Sq(a) => match vals[a] {
                V::Bin(Bin::Sub, p, q) if uses[a] == 1 => Some(V::SqSub(p, q)),
                _ => None,
            },
            V::Bin(Bin::Add, a, b) => match (product(vals, a), product(vals, b)) {
                (Some((p, q)), _) => Some(V::MulAdd(p, q, b)),
                (None, Some((p, q))) => Some(V::MulAdd(p, q, a)),
                _ => None,
            },
            _ => None,
        };
        if let Some(f) = fused {
            vals[i] = f;
        }
    }
}

#[derive(Default)]
struct Lower {
    vals: Vec<V>,
    ids: HashMap<V, usize>,
}

impl Lower {
    fn push(&mut self, v: V) -> usize {
        if let Some(&id) = self.ids.get(&v) {
            return id;
        }
        self.vals.push(v);
        self.ids.insert(v, self.vals.len() - 1);
        self.vals.len() - 1
    }

    fn konst(&mut self, c: f64) -> usize {
        self.push(V::Const(c.to_bits()))
    }

    /// Lowers every node of `t` in order (operands come first, so this is a
    /// loop, not a recursion) and returns the root's value id.
    fn tree(&mut self, t: &Tree) -> usize {
        let nodes = t.nodes();
        let mut id = Vec::with_capacity(nodes.len());
        for n in nodes {
            let v = match *n {
                N::Const(bits) => self.push(V::Const(bits)),
                N::Var(i) => self.push(V::Var(i as usize)),
                N::Time => self.push(V::Time),
                N::Un(op, a) => self.push(V::Un(op, id[a as usize])),
                N::Bin(Bin::Pow, a, b) if matches!(nodes[b as usize], N::Const(_)) => {
                    let N::Const(bits) = nodes[b as usize] else {
                        unreachable!()
                    };
                    self.pow_const(id[a as usize], f64::from_bits(bits))
                }
                N::Bin(op, a, b) => self.push(V::Bin(op, id[a as usize], id[b as usize])),
            };
            id.push(v);
        }
        *id.last().expect("a tree has a root")
    }

    /// `a^c` for a constant exponent.
    fn pow_const(&mut self, a: usize, c: f64) -> usize {
        let recip = |l: &mut Lower, v: usize| {
            let one = l.konst(1.0);
            l.push(V::Bin(Bin::Div, one, v))
        };
        if c == 0.5 {
            return self.push(V::Un(Un::Sqrt, a));
        }
        if c == -0.5 {
            let s = self.push(V::Un(Un::Sqrt, a));
            return recip(self, s);
        }
        if c.fract() != 0.0 || c.abs() > 64.0 {
            return self.push(V::PowC(a, c.to_bits()));
        }
        let n = c as i32;
        match n {
            // powf(x, 0) is 1 for every x, NaN included
            0 => self.konst(1.0),
            1 => a,
            2 => self.push(V::Sq(a)),
            3 => {
                let s = self.push(V::Sq(a));
                self.push(V::Bin(Bin::Mul, s, a))
            }
            4 => {
                let s = self.push(V::Sq(a));
                self.push(V::Sq(s))
            }
            -1 => recip(self, a),
            -2 => {
                let s = self.push(V::Sq(a));
                recip(self, s)
            }
            _ => self.push(V::Powi(n, a)),
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum Out {
    Const(f64),
    Reg(R),
    NegReg(R),
}

/// Compiled program.
#[derive(Clone, Debug)]
pub(crate) struct Program {
    /// `(register, variable index)` copied in before the code runs.
    loads: Vec<(R, u32)>,
    /// The register the time is copied into before the code runs, if the
    /// expression uses it.
    time: Option<R>,
    code: Vec<Ins>,
    out: Out,
    n_regs: usize,
}

/// Size of the largest stack register file.
pub(crate) const MAX_REGS: usize = 256;

/// Most registers a program may use: indices stay below `R::MAX`, which
/// marks an overflowed allocation.
pub(crate) const MAX_ADDRESSABLE: usize = R::MAX as usize;

/// Size of the heap register file used beyond [`MAX_REGS`]: every register
/// index fits (the compiler rejects programs needing `R::MAX` or more).
pub(crate) const HEAP_REGS: usize = 1 << 16;

impl Program {
    /// Compiles `t`; `Err(registers needed)` if that is more than
    /// [`MAX_ADDRESSABLE`].
    pub(crate) fn compile(t: &Tree) -> Result<Program, usize> {
        let mut l = Lower::default();
        let root = l.tree(t);
        let mut vals = l.vals;
        fuse(&mut vals, root);
        let (root, negate) = match vals[root] {
            V::Un(Un::Neg, a) => (a, true),
            _ => (root, false),
        };
        let vals = vals;
        let cval = |id: usize| match vals[id] {
            V::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        };

        // values still needed after fusion
        let mut live = vec![false; vals.len()];
        live[root] = true;
        for i in (0..vals.len()).rev() {
            if live[i] {
                let (ops, n) = vals[i].operands();
                for &o in &ops[..n] {
                    live[o] = true;
                }
            }
        }

        // Which constants must live in a register: those used where the
        // instruction set has no immediate form for them.
        let mut in_reg = vec![false; vals.len()];
        let mut last_use = vec![0usize; vals.len()];
        for (i, v) in vals.iter().enumerate() {
            if !live[i] {
                continue;
            }
            let (ops, n) = v.operands();
            for &o in &ops[..n] {
                last_use[o] = i;
            }
            let c = |k: usize| cval(ops[k]).is_some();
            match v {
                V::Bin(Bin::Add | Bin::Sub | Bin::Mul | Bin::Div, a, _) | V::SqSub(a, _) => {
                    // one immediate operand at most
                    if c(0) && c(1) {
                        in_reg[*a] = true;
                    }
                }
                V::MulAdd(p, _, r) => {
                    if c(0) && c(1) {
                        in_reg[*p] = true;
                    }
                    if (c(0) || c(1)) && c(2) {
                        in_reg[*r] = true;
                    }
                }
                _ => {
                    for &o in &ops[..n] {
                        in_reg[o] = true;
                    }
                }
            }
            if !matches!(v, V::Const(_)) {
                in_reg[i] = true;
            }
        }
        if cval(root).is_some() {
            in_reg[root] = false;
        }
        last_use[root] = usize::MAX;

        let mut reg = vec![R::MAX; vals.len()];
        let mut free: Vec<R> = Vec::new();
        let mut n_regs = 0usize;
        let mut alloc = |free: &mut Vec<R>| -> R {
            free.pop().unwrap_or_else(|| {
                n_regs += 1;
                R::try_from(n_regs - 1).unwrap_or(R::MAX)
            })
        };
        // a register index of R::MAX means the file overflowed (checked below)

        let mut loads = Vec::new();
        let mut time = None;
        for (i, v) in vals.iter().enumerate() {
            match (v, live[i]) {
                (V::Var(k), true) => {
                    reg[i] = alloc(&mut free);
                    loads.push((reg[i], *k as u32));
                }
                (V::Time, true) => {
                    reg[i] = alloc(&mut free);
                    time = Some(reg[i]);
                }
                _ => {}
            }
        }

        let mut code = Vec::new();
        for (i, v) in vals.iter().enumerate() {
            if matches!(v, V::Var(_) | V::Time) || !in_reg[i] || !live[i] {
                continue;
            }
            // free operands whose last use is here, so the result may reuse one
            let (mut ops, n) = v.operands();
            let ops = &mut ops[..n];
            ops.sort_unstable();
            for (k, &o) in ops.iter().enumerate() {
                if last_use[o] == i && in_reg[o] && (k == 0 || ops[k - 1] != o) {
                    free.push(reg[o]);
                }
            }
            let d = alloc(&mut free);
            reg[i] = d;
            let r = |id: usize| reg[id];
            let imm = |id: usize| cval(id).filter(|_| !in_reg[id]);
            code.push(match *v {
                V::Var(_) | V::Time => unreachable!(),
                V::Const(bits) => Ins::Load(d, f64::from_bits(bits)),
                V::Sq(a) => Ins::Sq(d, r(a)),
                // (c - b)^2 == (b - c)^2 exactly
                V::SqSub(a, b) => match (imm(a), imm(b)) {
                    (None, None) => Ins::SqSubRR(d, r(a), r(b)),
                    (None, Some(c)) => Ins::SqSubRC(d, r(a), c),
                    (Some(c), _) => Ins::SqSubRC(d, r(b), c),
                },
                V::MulAdd(p, q, s) => {
                    let (p, q) = if imm(p).is_some() { (q, p) } else { (p, q) };
                    match (imm(q), imm(s)) {
                        (None, None) => Ins::MulAddRRR(d, r(p), r(q), r(s)),
                        (Some(k), None) => Ins::MulAddRCR(d, r(p), k, r(s)),
                        (None, Some(k)) => Ins::MulAddRRC(d, r(p), r(q), k),
                        (Some(_), Some(_)) => unreachable!("excluded by in_reg"),
                    }
                }
                V::Powi(n, a) => Ins::Powi(d, r(a), n),
                V::PowC(a, bits) => Ins::PowRC(d, r(a), f64::from_bits(bits)),
                V::Un(Un::Neg, a) => Ins::Neg(d, r(a)),
                V::Un(Un::Sqrt, a) => Ins::Sqrt(d, r(a)),
                V::Un(Un::Abs, a) => Ins::Abs(d, r(a)),
                V::Un(op, a) => Ins::Call(op.func(), d, r(a)),
                V::Bin(op, a, b) => match (op, imm(a), imm(b)) {
                    (Bin::Mul, None, None) if a == b => Ins::Sq(d, r(a)),
                    (Bin::Add, None, None) => Ins::AddRR(d, r(a), r(b)),
                    (Bin::Sub, None, None) => Ins::SubRR(d, r(a), r(b)),
                    (Bin::Mul, None, None) => Ins::MulRR(d, r(a), r(b)),
                    (Bin::Div, None, None) => Ins::DivRR(d, r(a), r(b)),
                    (Bin::Add, None, Some(c)) => Ins::AddRC(d, r(a), c),
                    (Bin::Add, Some(c), None) => Ins::AddRC(d, r(b), c),
                    (Bin::Sub, None, Some(c)) => Ins::SubRC(d, r(a), c),
                    (Bin::Sub, Some(c), None) => Ins::SubCR(d, c, r(b)),
                    (Bin::Mul, None, Some(c)) => Ins::MulRC(d, r(a), c),
                    (Bin::Mul, Some(c), None) => Ins::MulRC(d, r(b), c),
                    (Bin::Div, None, Some(c)) => Ins::DivRC(d, r(a), c),
                    (Bin::Div, Some(c), None) => Ins::DivCR(d, c, r(b)),
                    _ => Ins::Bin(op, d, r(a), r(b)),
                },
            });
        }
        let out = match (cval(root), negate) {
            (Some(c), _) if !in_reg[root] => Out::Const(if negate { -c } else { c }),
            (_, false) => Out::Reg(reg[root]),
            (_, true) => Out::NegReg(reg[root]),
        };
        if n_regs > MAX_ADDRESSABLE {
            return Err(n_regs);
        }
        Ok(Program {
            loads,
            time,
            code,
            out,
            n_regs,
        })
    }

    /// Number of registers the program needs.
    pub(crate) fn n_regs(&self) -> usize {
        self.n_regs
    }

    /// Number of instructions (excluding variable loads).
    pub(crate) fn len(&self) -> usize {
        self.code.len()
    }

    /// Whether the program reads the time.
    pub(crate) fn uses_time(&self) -> bool {
        self.time.is_some()
    }

    /// Runs the program at `x` and time `t` with a zeroed stack register
    /// file of `N` (a power of two) slots. Without `T` the time is not
    /// written: its register keeps the zero it starts with, which is `t = 0`.
    #[inline]
    pub(crate) fn run<const N: usize, const T: bool>(&self, x: &[f64], t: f64) -> f64 {
        let mut r = [0.0f64; N];
        self.exec::<{ N }, T>(x, t, &mut r)
    }

    /// Runs the program at `x` and time `t` (written only with `T`) on the
    /// register file `r`. Every register other than the time's is written
    /// before it is read, so `r` may hold anything. Register indices are
    /// masked with `N - 1`, which lets the compiler drop bounds checks;
    /// compilation guarantees they are below `n_regs <= N` already.
    #[inline]
    pub(crate) fn exec<const N: usize, const T: bool>(
        &self,
        x: &[f64],
        t: f64,
        r: &mut [f64; N],
    ) -> f64 {
        debug_assert!(N.is_power_of_two() && self.n_regs <= N);
        let m = N - 1;
        for &(d, k) in &self.loads {
            r[d as usize & m] = x[k as usize];
        }
        if let (true, Some(d)) = (T, self.time) {
            r[d as usize & m] = t;
        }
        for ins in &self.code {
            match *ins {
                Ins::AddRR(d, a, b) => r[d as usize & m] = r[a as usize & m] + r[b as usize & m],
                Ins::SubRR(d, a, b) => r[d as usize & m] = r[a as usize & m] - r[b as usize & m],
                Ins::MulRR(d, a, b) => r[d as usize & m] = r[a as usize & m] * r[b as usize & m],
                Ins::DivRR(d, a, b) => r[d as usize & m] = r[a as usize & m] / r[b as usize & m],
                Ins::AddRC(d, a, c) => r[d as usize & m] = r[a as usize & m] + c,
                Ins::SubRC(d, a, c) => r[d as usize & m] = r[a as usize & m] - c,
                Ins::SubCR(d, c, b) => r[d as usize & m] = c - r[b as usize & m],
                Ins::MulRC(d, a, c) => r[d as usize & m] = r[a as usize & m] * c,
                Ins::DivRC(d, a, c) => r[d as usize & m] = r[a as usize & m] / c,
                Ins::DivCR(d, c, b) => r[d as usize & m] = c / r[b as usize & m],
                Ins::Sq(d, a) => {
                    let v = r[a as usize & m];
                    r[d as usize & m] = v * v;
                }
                Ins::SqSubRR(d, a, b) => {
                    let v = r[a as usize & m] - r[b as usize & m];
                    r[d as usize & m] = v * v;
                }
                Ins::SqSubRC(d, a, c) => {
                    let v = r[a as usize & m] - c;
                    r[d as usize & m] = v * v;
                }
                Ins::MulAddRRR(d, a, b, c) => {
                    r[d as usize & m] = r[a as usize & m] * r[b as usize & m] + r[c as usize & m]
                }
                Ins::MulAddRCR(d, a, k, c) => {
                    r[d as usize & m] = r[a as usize & m] * k + r[c as usize & m]
                }
                Ins::MulAddRRC(d, a, b, k) => {
                    r[d as usize & m] = r[a as usize & m] * r[b as usize & m] + k
                }
                Ins::Neg(d, a) => r[d as usize & m] = -r[a as usize & m],
                Ins::Sqrt(d, a) => r[d as usize & m] = r[a as usize & m].sqrt(),
                Ins::Abs(d, a) => r[d as usize & m] = r[a as usize & m].abs(),
                Ins::Powi(d, a, n) => r[d as usize & m] = r[a as usize & m].powi(n),
                Ins::PowRC(d, a, c) => r[d as usize & m] = r[a as usize & m].powf(c),
                Ins::Bin(op, d, a, b) => {
                    r[d as usize & m] = op.apply(r[a as usize & m], r[b as usize & m])
                }
                Ins::Call(f, d, a) => r[d as usize & m] = f(r[a as usize & m]),
                Ins::Load(d, c) => r[d as usize & m] = c,
            }
        }
        match self.out {
            Out::Const(c) => c,
            Out::Reg(k) => r[k as usize & m],
            Out::NegReg(k) => -r[k as usize & m],
        }
    }
}

/// Points evaluated together by the batched evaluator: one register holds
/// this many values, and every instruction is a loop over them, which the
/// compiler unrolls and turns into vector instructions. The last fewer than
/// `LANES` points of a batch go in groups of [`NARROW_LANES`], so that a
/// short batch does not pay for a full wide group.
pub(crate) const LANES: usize = 16;

/// Width of the groups that finish a batch.
pub(crate) const NARROW_LANES: usize = 8;

/// `out[l] = f(l)` for every lane.
#[inline(always)]
fn lanes<const L: usize>(f: impl Fn(usize) -> f64) -> [f64; L] {
    let mut out = [0.0; L];
    for (l, o) in out.iter_mut().enumerate() {
        *o = f(l);
    }
    out
}

impl Program {
    /// Runs the program for the points `base..base + n` (`n <= LANES`) of
    /// the columns `cols` (`cols[k][p]` is variable `k` at point `p`), all at
    /// time `t` (written only with `T`: without it the program must not read
    /// the time), on the
    /// register file `r`, whose length is a power of two of at least
    /// `n_regs`. Lanes past `n` compute on zeros and are to be ignored.
    ///
    /// Each lane performs exactly the operations of [`Program::exec`], in the
    /// same order, so its value is bit for bit the scalar one.
    #[inline(always)]
    pub(crate) fn exec_lanes<const L: usize, const T: bool>(
        &self,
        cols: &[&[f64]],
        t: f64,
        base: usize,
        n: usize,
        r: &mut [[f64; L]],
    ) -> [f64; L] {
        debug_assert!(r.len().is_power_of_two() && self.n_regs <= r.len() && n <= L);
        let m = r.len() - 1;
        for &(d, k) in &self.loads {
            let col = &cols[k as usize][base..base + n];
            let reg = &mut r[d as usize & m];
            if n == L {
                reg.copy_from_slice(col);
            } else {
                *reg = [0.0; L];
                reg[..n].copy_from_slice(col);
            }
        }
        if let (true, Some(d)) = (T, self.time) {
            r[d as usize & m] = [t; L];
        }
        for ins in &self.code {
            let (d, v) = match *ins {
                Ins::AddRR(d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (d, lanes(|l| a[l] + b[l]))
                }
                Ins::SubRR(d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (d, lanes(|l| a[l] - b[l]))
                }
                Ins::MulRR(d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (d, lanes(|l| a[l] * b[l]))
                }
                Ins::DivRR(d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (d, lanes(|l| a[l] / b[l]))
                }
                Ins::AddRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l] + c))
                }
                Ins::SubRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l] - c))
                }
                Ins::SubCR(d, c, b) => {
                    let b = r[b as usize & m];
                    (d, lanes(|l| c - b[l]))
                }
                Ins::MulRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l] * c))
                }
                Ins::DivRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l] / c))
                }
                Ins::DivCR(d, c, b) => {
                    let b = r[b as usize & m];
                    (d, lanes(|l| c / b[l]))
                }
                Ins::Sq(d, a) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l] * a[l]))
                }
                Ins::SqSubRR(d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (
                        d,
                        lanes(|l| {
                            let v = a[l] - b[l];
                            v * v
                        }),
                    )
                }
                Ins::SqSubRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (
                        d,
                        lanes(|l| {
                            let v = a[l] - c;
                            v * v
                        }),
                    )
                }
                Ins::MulAddRRR(d, a, b, c) => {
                    let (a, b, c) = (r[a as usize & m], r[b as usize & m], r[c as usize & m]);
                    (d, lanes(|l| a[l] * b[l] + c[l]))
                }
                Ins::MulAddRCR(d, a, k, c) => {
                    let (a, c) = (r[a as usize & m], r[c as usize & m]);
                    (d, lanes(|l| a[l] * k + c[l]))
                }
                Ins::MulAddRRC(d, a, b, k) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    (d, lanes(|l| a[l] * b[l] + k))
                }
                Ins::Neg(d, a) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| -a[l]))
                }
                Ins::Sqrt(d, a) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l].sqrt()))
                }
                Ins::Abs(d, a) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l].abs()))
                }
                Ins::Powi(d, a, n) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l].powi(n)))
                }
                Ins::PowRC(d, a, c) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| a[l].powf(c)))
                }
                Ins::Bin(op, d, a, b) => {
                    let (a, b) = (r[a as usize & m], r[b as usize & m]);
                    let v = match op {
                        Bin::Pow => lanes(|l| a[l].powf(b[l])),
                        Bin::Min => lanes(|l| a[l].min(b[l])),
                        Bin::Max => lanes(|l| a[l].max(b[l])),
                        Bin::Atan2 => lanes(|l| a[l].atan2(b[l])),
                        op => lanes(|l| op.apply(a[l], b[l])),
                    };
                    (d, v)
                }
                Ins::Call(f, d, a) => {
                    let a = r[a as usize & m];
                    (d, lanes(|l| f(a[l])))
                }
                Ins::Load(d, c) => (d, [c; L]),
            };
            r[d as usize & m] = v;
        }
        match self.out {
            Out::Const(c) => [c; L],
            Out::Reg(k) => r[k as usize & m],
            Out::NegReg(k) => {
                let v = r[k as usize & m];
                lanes(|l| -v[l])
            }
        }
    }

    /// Evaluates `out.len()` points given as columns, all at time `t`, [`LANES`] at a time
    /// on the register file `wide` and the remaining ones [`NARROW_LANES`] at
    /// a time on `narrow` (see [`Program::exec_lanes`]), except for a last
    /// group of fewer than `scalar_tail` points, which is left alone.
    /// Returns the number of points evaluated.
    #[inline(always)]
    pub(crate) fn run_batch<const T: bool>(
        &self,
        cols: &[&[f64]],
        t: f64,
        out: &mut [f64],
        wide: &mut [[f64; LANES]],
        narrow: &mut [[f64; NARROW_LANES]],
        scalar_tail: usize,
    ) -> usize {
        let mut chunks = out.chunks_exact_mut(LANES);
        let mut base = 0;
        for chunk in &mut chunks {
            chunk.copy_from_slice(&self.exec_lanes::<LANES, T>(cols, t, base, LANES, wide));
            base += LANES;
        }
        for rest in chunks.into_remainder().chunks_mut(NARROW_LANES) {
            let n = rest.len();
            if n < scalar_tail {
                break;
            }
            rest.copy_from_slice(
                &self.exec_lanes::<NARROW_LANES, T>(cols, t, base, n, narrow)[..n],
            );
            base += n;
        }
        base
    }
}
