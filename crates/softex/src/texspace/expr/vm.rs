//! The bytecode of a compiled expression: [`Op`], [`compile`] from the folded tree, and the
//! stack machine [`run`] that [`Expr::eval`](super::Expr::eval) calls.

use super::fold::Node;
use super::ops::{BinOp, TerOp, UnOp};

/// One instruction of the stack machine. The `*C` / `*V` forms take their
/// second (or first) operand straight from a constant or a variable, which
/// removes most pushes for typical expressions such as `2*x + 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Op {
    Const(f64),
    Var(u8),
    Un(UnOp),
    /// `top = below op top`.
    Bin(BinOp),
    /// `top = top op c`.
    BinC(BinOp, f64),
    /// `top = c op top`.
    CBin(BinOp, f64),
    /// `top = top op p[i]`.
    BinV(BinOp, u8),
    /// `top = p[i] op top`.
    VBin(BinOp, u8),
    /// The three topmost values, in argument order, become one.
    Ter(TerOp),
}

impl Op {
    fn stack_effect(self) -> isize {
        match self {
            Op::Const(_) | Op::Var(_) => 1,
            Op::Un(_) | Op::BinC(..) | Op::CBin(..) | Op::BinV(..) | Op::VBin(..) => 0,
            Op::Bin(_) => -1,
            Op::Ter(_) => -2,
        }
    }
}

/// Emit post-order bytecode for the tree at `root` of the arena `nodes`; returns the code
/// and the stack depth it needs.
pub(super) fn compile(nodes: &[Node], root: usize) -> (Vec<Op>, usize) {
    enum Work {
        Visit(usize),
        Emit(Op),
    }
    let leaf = |id: usize| match nodes[id] {
        Node::Const(c) => Some(Op::Const(c)),
        Node::Var(k) => Some(Op::Var(k)),
        _ => None,
    };
    let mut code = Vec::new();
    let (mut depth, mut max) = (0isize, 0isize);
    let mut work = vec![Work::Visit(root)];
    while let Some(w) = work.pop() {
        let op = match w {
            Work::Emit(op) => op,
            Work::Visit(id) => {
                match nodes[id] {
                    Node::Const(c) => Op::Const(c),
                    Node::Var(k) => Op::Var(k),
                    Node::Un(op, a) => {
                        work.push(Work::Emit(Op::Un(op)));
                        work.push(Work::Visit(a));
                        continue;
                    }
                    Node::Bin(op, a, b) => {
                        // Fold a leaf operand into the instruction,
                        // constants first so they never take a stack
                        // slot. Two constants cannot occur: folded.
                        let (fused, rest) = match (leaf(a), leaf(b)) {
                            (_, Some(Op::Const(c))) => (Op::BinC(op, c), a),
                            (Some(Op::Const(c)), _) => (Op::CBin(op, c), b),
                            (_, Some(Op::Var(k))) => (Op::BinV(op, k), a),
                            (Some(Op::Var(k)), _) => (Op::VBin(op, k), b),
                            _ => {
                                work.push(Work::Emit(Op::Bin(op)));
                                work.push(Work::Visit(b));
                                work.push(Work::Visit(a));
                                continue;
                            }
                        };
                        work.push(Work::Emit(fused));
                        work.push(Work::Visit(rest));
                        continue;
                    }
                    Node::Ter(op, a, b, c) => {
                        work.push(Work::Emit(Op::Ter(op)));
                        work.push(Work::Visit(c));
                        work.push(Work::Visit(b));
                        work.push(Work::Visit(a));
                        continue;
                    }
                }
            }
        };
        depth += op.stack_effect();
        max = max.max(depth);
        code.push(op);
    }
    debug_assert_eq!(depth, 1);
    (code, max.unsigned_abs())
}

/// Run `code` with an `N`-slot stack; `N` must be at least its max depth.
#[inline]
pub(super) fn run<const N: usize>(code: &[Op], p: [f64; 3]) -> f64 {
    let mut st = [0.0f64; N];
    let mut sp = 0usize;
    for &op in code {
        match op {
            Op::Const(c) => {
                st[sp] = c;
                sp += 1;
            }
            Op::Var(i) => {
                st[sp] = p[usize::from(i)];
                sp += 1;
            }
            Op::Un(u) => st[sp - 1] = u.apply(st[sp - 1]),
            Op::Bin(b) => {
                sp -= 1;
                st[sp - 1] = b.apply(st[sp - 1], st[sp]);
            }
            Op::BinC(b, c) => st[sp - 1] = b.apply(st[sp - 1], c),
            Op::CBin(b, c) => st[sp - 1] = b.apply(c, st[sp - 1]),
            Op::BinV(b, i) => st[sp - 1] = b.apply(st[sp - 1], p[usize::from(i)]),
            Op::VBin(b, i) => st[sp - 1] = b.apply(p[usize::from(i)], st[sp - 1]),
            Op::Ter(t) => {
                sp -= 2;
                st[sp - 1] = t.apply(st[sp - 1], st[sp], st[sp + 1]);
            }
        }
    }
    st[0]
}
