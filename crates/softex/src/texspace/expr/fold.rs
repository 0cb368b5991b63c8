//! The expression tree, built with constant folding and affine analysis as it goes: the
//! parser calls [`Builder`] once per operation, and [`compile`](super::vm::compile) turns
//! the finished tree into bytecode.

use super::ops::{BinOp, TerOp, UnOp};
use super::Affine;

/// Tree node in an arena. Children always have smaller indices than their
/// parent, and the tree is walked with explicit stacks, so even a 5,000-term
/// sum never recurses deeply.
#[derive(Debug, Clone, Copy)]
pub(super) enum Node {
    Const(f64),
    Var(u8),
    Un(UnOp, usize),
    Bin(BinOp, usize, usize),
    Ter(TerOp, usize, usize, usize),
}

/// Builds the arena, folding as it goes: a node whose children are all
/// constants becomes a constant, and exact IEEE identities (`a*1`, `a^1`,
/// `-(-a)`, ...) are dropped. Folded-away nodes stay in the arena unused.
#[derive(Default)]
pub(super) struct Builder {
    nodes: Vec<Node>,
    /// The affine form of each node, if it has one.
    affine: Vec<Option<Affine>>,
}

impl Builder {
    /// The arena; the root is the id the last builder call returned.
    pub(super) fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The affine form of node `id`, if it has one.
    pub(super) fn affine(&self, id: usize) -> Option<Affine> {
        self.affine[id]
    }

    fn push(&mut self, node: Node, affine: Option<Affine>) -> usize {
        self.nodes.push(node);
        self.affine.push(affine.and_then(Affine::finite));
        self.nodes.len() - 1
    }

    pub(super) fn konst(&mut self, c: f64) -> usize {
        self.push(Node::Const(c), Some(Affine::constant(c)))
    }

    pub(super) fn var(&mut self, k: usize) -> usize {
        // k < 3: it indexes x, y, z.
        self.push(Node::Var(k as u8), Some(Affine::var(k)))
    }

    fn literal(&self, id: usize) -> Option<f64> {
        match self.nodes[id] {
            Node::Const(c) => Some(c),
            _ => None,
        }
    }

    /// The value of a node that is constant as an affine map, such as
    /// `x - x`, even though it is not a literal.
    fn value(&self, id: usize) -> Option<f64> {
        self.affine[id].filter(Affine::is_constant).map(|a| a.offset)
    }

    pub(super) fn un(&mut self, op: UnOp, a: usize) -> usize {
        if let Some(c) = self.literal(a) {
            return self.konst(op.apply(c));
        }
        if let (UnOp::Neg, Node::Un(UnOp::Neg, inner)) = (op, self.nodes[a]) {
            return inner;
        }
        let affine = if op == UnOp::Neg {
            self.affine[a].map(|f| f.map(|v| -v))
        } else {
            self.value(a).map(|v| Affine::constant(op.apply(v)))
        };
        self.push(Node::Un(op, a), affine)
    }

    pub(super) fn bin(&mut self, op: BinOp, a: usize, b: usize) -> usize {
        match (self.literal(a), self.literal(b)) {
            (Some(x), Some(y)) => return self.konst(op.apply(x, y)),
            // Identities that hold bit for bit in IEEE arithmetic, NaN and
            // signed zeros included.
            (_, Some(c)) if c == 1.0 && matches!(op, BinOp::Mul | BinOp::Div | BinOp::Pow) => return a,
            (Some(c), _) if c == 1.0 && op == BinOp::Mul => return b,
            (_, Some(c)) if op == BinOp::Sub && c.to_bits() == 0 => return a,
            (_, Some(c)) if op == BinOp::Pow && c == 0.0 => return self.konst(1.0),
            (_, Some(c)) if op == BinOp::Pow && c == 2.0 => return self.un(UnOp::Square, a),
            _ => {}
        }
        let (fa, fb) = (self.affine[a], self.affine[b]);
        let (va, vb) = (self.value(a), self.value(b));
        let affine = match op {
            BinOp::Add => fa.zip(fb).map(|(p, q)| p.zip(q, |u, v| u + v)),
            BinOp::Sub => fa.zip(fb).map(|(p, q)| p.zip(q, |u, v| u - v)),
            BinOp::Mul => match (va, vb) {
                (Some(c), _) => fb.map(|q| q.map(|v| c * v)),
                (_, Some(c)) => fa.map(|p| p.map(|v| v * c)),
                _ => None,
            },
            // Division by zero gives infinities: not affine.
            BinOp::Div => match vb {
                Some(c) if c != 0.0 => fa.map(|p| p.map(|v| v / c)),
                _ => None,
            },
            BinOp::Pow if vb == Some(1.0) => fa,
            BinOp::Pow if vb == Some(0.0) => Some(Affine::constant(1.0)),
            _ => va.zip(vb).map(|(x, y)| Affine::constant(op.apply(x, y))),
        };
        self.push(Node::Bin(op, a, b), affine)
    }

    pub(super) fn ter(&mut self, op: TerOp, a: usize, b: usize, c: usize) -> usize {
        if let (Some(x), Some(y), Some(z)) = (self.literal(a), self.literal(b), self.literal(c)) {
            return self.konst(op.apply(x, y, z));
        }
        let affine = match (op, self.value(a), self.value(b), self.value(c)) {
            (_, Some(x), Some(y), Some(z)) => Some(Affine::constant(op.apply(x, y, z))),
            // mix(a, b, t) with a constant t is a weighted sum.
            (TerOp::Mix, _, _, Some(t)) => {
                self.affine[a].zip(self.affine[b]).map(|(p, q)| p.zip(q, |u, v| u * (1.0 - t) + v * t))
            }
            _ => None,
        };
        self.push(Node::Ter(op, a, b, c), affine)
    }
}

/// The building blocks of the affine analysis.
impl Affine {
    fn constant(c: f64) -> Self {
        Affine { coeffs: [0.0; 3], offset: c }
    }

    fn var(k: usize) -> Self {
        let mut coeffs = [0.0; 3];
        coeffs[k] = 1.0;
        Affine { coeffs, offset: 0.0 }
    }

    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Affine {
            coeffs: [
                f(self.coeffs[0], o.coeffs[0]),
                f(self.coeffs[1], o.coeffs[1]),
                f(self.coeffs[2], o.coeffs[2]),
            ],
            offset: f(self.offset, o.offset),
        }
    }

    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Affine { coeffs: self.coeffs.map(&f), offset: f(self.offset) }
    }

    /// Non-finite parts would make the fast path disagree with `eval`
    /// (e.g. `inf*0` is NaN), so such maps are not reported as affine.
    fn finite(self) -> Option<Self> {
        (self.coeffs.iter().all(|c| c.is_finite()) && self.offset.is_finite()).then_some(self)
    }
}
