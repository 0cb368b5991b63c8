//! Texture-space expressions: the little language that maps a key's local
//! coordinates `(x, y, z)` to one abstract texture coordinate.
//!
//! Each key of a soft object carries three expressions, one per texture
//! coordinate `<f, h, c>`, for example `x`, `y - 1.5`, `2*x + sin(z)` or
//! `y - R`. An expression is compiled once by [`Expr::parse`] into flat
//! bytecode, with every variable-free subexpression folded to a constant,
//! and then evaluated with [`Expr::eval`]. Affine expressions (most of them)
//! are recognised by [`Expr::as_affine`] so callers can take a fast path.
//!
//! # Grammar
//!
//! ```text
//! expression = sum
//! sum        = product { ("+" | "-") product }        left-associative
//! product    = unary { ("*" | "/" | "%") unary }      left-associative
//! unary      = { "+" | "-" } power
//! power      = atom [ "^" unary ]                     right-associative
//! atom       = number
//!            | name                                   variable or constant
//!            | name "(" expression { "," expression } ")"   function call
//!            | "(" expression ")"
//! number     = digits [ "." [ digits ] ] [ exponent ]
//!            | "." digits [ exponent ]
//! exponent   = ( "e" | "E" ) [ "+" | "-" ] digits
//! name       = ( letter | "_" ) { letter | digit | "_" }      ASCII only
//! ```
//!
//! Whitespace may appear between any two tokens. Precedence, from loosest to
//! tightest: `+ -`, then `* / %`, then unary `+ -`, then `^`. So `-x^2` is
//! `-(x^2)`, `2^3^2` is `2^(3^2) = 512`, `2^-1` is `0.5`, and `x*-y` is
//! allowed. There is no implicit multiplication: write `2*x`, not `2x`.
//! `%` is the *floored* modulo: the result has the sign of the divisor, as in
//! `a - b*floor(a/b)` (`-5 % 3 = 1`, `5 % -3 = -1`).
//!
//! ## Names
//!
//! * Variables: `x`, `y`, `z`, the key's local coordinates.
//! * Built-in constants: `pi`, `tau` (= 2π) and `e`.
//! * Extra constants supplied by the program, such as `R` for the key's
//!   radius. Names are case-sensitive. An extra constant may not reuse the
//!   name of a variable, built-in constant or function.
//!
//! ## Functions
//!
//! | function | meaning |
//! |---|---|
//! | `sin cos tan asin acos atan` | trigonometry, in radians |
//! | `sinh cosh tanh` | hyperbolic functions |
//! | `exp`, `ln` (also `log`), `log2`, `log10` | exponential and logarithms |
//! | `sqrt cbrt` | square and cube root |
//! | `abs`, `sign` | absolute value; sign: `-1`, `0` or `1` (and `sign(-0) = -0`) |
//! | `floor ceil round` | rounding; `round` rounds halves away from zero |
//! | `fract(x)` | `x - floor(x)` |
//! | `atan2(y, x)` | angle of the point `(x, y)` |
//! | `pow(a, b)` | same as `a ^ b` |
//! | `min(a, b, ...)`, `max(a, b, ...)` | two or more arguments |
//! | `mod(a, b)` | same as `a % b` |
//! | `step(edge, x)` | `0` if `x < edge`, else `1` |
//! | `hypot(a, b)` | `sqrt(a^2 + b^2)` without overflow |
//! | `clamp(x, lo, hi)` | `min(max(x, lo), hi)` |
//! | `mix(a, b, t)` | `a*(1 - t) + b*t` |
//! | `smoothstep(e0, e1, x)` | `t*t*(3 - 2*t)` with `t = clamp((x - e0)/(e1 - e0), 0, 1)` |
//!
//! Arithmetic is IEEE `f64`: `sqrt(-1)` is NaN and `1/0` is infinity; no
//! error is raised while evaluating.
//!
//! ## Limits and errors
//!
//! An expression may be at most [`MAX_EXPR_CHARS`] characters long and nest
//! parentheses, function calls and powers at most [`MAX_EXPR_DEPTH`] levels
//! deep. Every error is an [`ExprError`] that names the problem, says what
//! is allowed, and points at a 1-based character column of the source.

use std::f64::consts::{E, PI, TAU};
use std::fmt;

use crate::math::suggest::did_you_mean;

/// The longest accepted expression source, in characters.
pub const MAX_EXPR_CHARS: usize = 10_000;

/// The deepest accepted nesting of parentheses, function calls and powers.
pub const MAX_EXPR_DEPTH: usize = 256;

/// Largest evaluation stack a compiled expression may need. The nesting
/// limit keeps real expressions far below it (each level adds at most four
/// slots); it only guards the fixed-size evaluation buffer.
const STACK_LIMIT: usize = 4096;

/// A compiled expression of the local coordinates x, y, z.
///
/// Built by [`Expr::parse`]; cheap to evaluate with [`Expr::eval`]
/// (no allocation, no name lookups).
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    source: String,
    code: Vec<Op>,
    max_stack: usize,
    affine: Option<Affine>,
    uses: [bool; 3],
}

/// An affine map value = coeffs·(x,y,z) + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// Coefficients of x, y and z.
    pub coeffs: [f64; 3],
    /// The constant term.
    pub offset: f64,
}

/// Why an expression failed to compile. `column` is the 1-based column, counted in chars, of the first offending character inside the expression source; `len` is how many chars the caret should underline (>= 1).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message} (at column {column} of the expression)")]
pub struct ExprError {
    /// 1-based column, in chars, of the first offending character. It is one
    /// past the last character when the problem is the end of the input.
    pub column: usize,
    /// How many chars to underline, at least 1.
    pub len: usize,
    /// What is wrong and what would be allowed instead.
    pub message: String,
}

impl ExprError {
    fn new(column: usize, len: usize, message: impl Into<String>) -> Self {
        ExprError { column: column.max(1), len: len.max(1), message: message.into() }
    }
}

impl Affine {
    /// Evaluate `coeffs·p + offset`.
    #[must_use]
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        self.coeffs[0] * p[0] + self.coeffs[1] * p[1] + self.coeffs[2] * p[2] + self.offset
    }

    /// Whether every coefficient is zero, i.e. the map is the constant `offset`.
    #[must_use]
    pub fn is_constant(&self) -> bool {
        self.coeffs == [0.0; 3]
    }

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

// ---------------------------------------------------------------------------
// Operations

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum UnOp {
    Neg,
    /// `a^2`, evaluated as `a*a` (faster than `powf`, and exactly rounded).
    Square,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Log2,
    Log10,
    Sqrt,
    Cbrt,
    Abs,
    Sign,
    Floor,
    Ceil,
    Round,
    Fract,
}

impl UnOp {
    #[inline]
    fn apply(self, a: f64) -> f64 {
        match self {
            UnOp::Neg => -a,
            UnOp::Square => a * a,
            UnOp::Sin => a.sin(),
            UnOp::Cos => a.cos(),
            UnOp::Tan => a.tan(),
            UnOp::Asin => a.asin(),
            UnOp::Acos => a.acos(),
            UnOp::Atan => a.atan(),
            UnOp::Sinh => a.sinh(),
            UnOp::Cosh => a.cosh(),
            UnOp::Tanh => a.tanh(),
            UnOp::Exp => a.exp(),
            UnOp::Ln => a.ln(),
            UnOp::Log2 => a.log2(),
            UnOp::Log10 => a.log10(),
            UnOp::Sqrt => a.sqrt(),
            UnOp::Cbrt => a.cbrt(),
            UnOp::Abs => a.abs(),
            UnOp::Sign => sign(a),
            UnOp::Floor => a.floor(),
            UnOp::Ceil => a.ceil(),
            UnOp::Round => a.round(),
            UnOp::Fract => a - a.floor(),
        }
    }
}

/// `f64::signum` maps 0 to 1; texture maps want the usual sign(0) = 0.
/// Zeros and NaN are returned unchanged.
fn sign(a: f64) -> f64 {
    if a > 0.0 {
        1.0
    } else if a < 0.0 {
        -1.0
    } else {
        a
    }
}

/// Floored modulo (sign of the divisor). Built on the exact `%` rather than
/// `a - b*floor(a/b)`, which loses precision for large quotients.
fn floored_mod(a: f64, b: f64) -> f64 {
    let r = a % b;
    if r != 0.0 && (r < 0.0) != (b < 0.0) {
        r + b
    } else {
        r
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Mod,
    Pow,
    Atan2,
    Min,
    Max,
    Step,
    Hypot,
}

impl BinOp {
    #[inline]
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
            BinOp::Mod => floored_mod(a, b),
            BinOp::Pow => a.powf(b),
            BinOp::Atan2 => a.atan2(b),
            BinOp::Min => a.min(b),
            BinOp::Max => a.max(b),
            BinOp::Step => {
                if b < a {
                    0.0
                } else {
                    1.0
                }
            }
            BinOp::Hypot => a.hypot(b),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TerOp {
    Clamp,
    Mix,
    Smoothstep,
}

impl TerOp {
    #[inline]
    fn apply(self, a: f64, b: f64, c: f64) -> f64 {
        match self {
            // Not `f64::clamp`: that panics when lo > hi or on NaN bounds.
            TerOp::Clamp => a.max(b).min(c),
            TerOp::Mix => a * (1.0 - c) + b * c,
            TerOp::Smoothstep => {
                // Constant bounds, so `clamp` cannot panic here.
                let t = ((c - a) / (b - a)).clamp(0.0, 1.0);
                t * t * (3.0 - 2.0 * t)
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Func {
    Un(UnOp),
    Bin(BinOp),
    Ter(TerOp),
    /// Two or more arguments, folded left with the binary operation.
    Many(BinOp),
}

/// Functions: name, meaning and the signature shown in messages.
const FUNCTIONS: &[(&str, Func, &str)] = &[
    ("sin", Func::Un(UnOp::Sin), "sin(x)"),
    ("cos", Func::Un(UnOp::Cos), "cos(x)"),
    ("tan", Func::Un(UnOp::Tan), "tan(x)"),
    ("asin", Func::Un(UnOp::Asin), "asin(x)"),
    ("acos", Func::Un(UnOp::Acos), "acos(x)"),
    ("atan", Func::Un(UnOp::Atan), "atan(x)"),
    ("sinh", Func::Un(UnOp::Sinh), "sinh(x)"),
    ("cosh", Func::Un(UnOp::Cosh), "cosh(x)"),
    ("tanh", Func::Un(UnOp::Tanh), "tanh(x)"),
    ("exp", Func::Un(UnOp::Exp), "exp(x)"),
    ("ln", Func::Un(UnOp::Ln), "ln(x)"),
    ("log", Func::Un(UnOp::Ln), "log(x)"),
    ("log2", Func::Un(UnOp::Log2), "log2(x)"),
    ("log10", Func::Un(UnOp::Log10), "log10(x)"),
    ("sqrt", Func::Un(UnOp::Sqrt), "sqrt(x)"),
    ("cbrt", Func::Un(UnOp::Cbrt), "cbrt(x)"),
    ("abs", Func::Un(UnOp::Abs), "abs(x)"),
    ("sign", Func::Un(UnOp::Sign), "sign(x)"),
    ("floor", Func::Un(UnOp::Floor), "floor(x)"),
    ("ceil", Func::Un(UnOp::Ceil), "ceil(x)"),
    ("round", Func::Un(UnOp::Round), "round(x)"),
    ("fract", Func::Un(UnOp::Fract), "fract(x)"),
    ("atan2", Func::Bin(BinOp::Atan2), "atan2(y, x)"),
    ("pow", Func::Bin(BinOp::Pow), "pow(a, b)"),
    ("min", Func::Many(BinOp::Min), "min(a, b, ...)"),
    ("max", Func::Many(BinOp::Max), "max(a, b, ...)"),
    ("mod", Func::Bin(BinOp::Mod), "mod(a, b)"),
    ("step", Func::Bin(BinOp::Step), "step(edge, x)"),
    ("hypot", Func::Bin(BinOp::Hypot), "hypot(a, b)"),
    ("clamp", Func::Ter(TerOp::Clamp), "clamp(x, lo, hi)"),
    ("mix", Func::Ter(TerOp::Mix), "mix(a, b, t)"),
    ("smoothstep", Func::Ter(TerOp::Smoothstep), "smoothstep(e0, e1, x)"),
];

const VARIABLES: [&str; 3] = ["x", "y", "z"];
const BUILTIN_CONSTANTS: [(&str, f64); 3] = [("pi", PI), ("tau", TAU), ("e", E)];

fn find_function(name: &str) -> Option<(Func, &'static str)> {
    FUNCTIONS.iter().find(|f| f.0 == name).map(|&(_, func, sig)| (func, sig))
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

// ---------------------------------------------------------------------------
// Bytecode

/// One instruction of the stack machine. The `*C` / `*V` forms take their
/// second (or first) operand straight from a constant or a variable, which
/// removes most pushes for typical expressions such as `2*x + 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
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

/// Run `code` with an `N`-slot stack; `N` must be at least its max depth.
#[inline]
fn run<const N: usize>(code: &[Op], p: [f64; 3]) -> f64 {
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

// ---------------------------------------------------------------------------
// Tree with folding and affine analysis

/// Tree node in an arena. Children always have smaller indices than their
/// parent, and the tree is walked with explicit stacks, so even a 5,000-term
/// sum never recurses deeply.
#[derive(Debug, Clone, Copy)]
enum Node {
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
struct Builder {
    nodes: Vec<Node>,
    /// The affine form of each node, if it has one.
    affine: Vec<Option<Affine>>,
}

impl Builder {
    fn push(&mut self, node: Node, affine: Option<Affine>) -> usize {
        self.nodes.push(node);
        self.affine.push(affine.and_then(Affine::finite));
        self.nodes.len() - 1
    }

    fn konst(&mut self, c: f64) -> usize {
        self.push(Node::Const(c), Some(Affine::constant(c)))
    }

    fn var(&mut self, k: usize) -> usize {
        // k < 3: it indexes VARIABLES.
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

    fn un(&mut self, op: UnOp, a: usize) -> usize {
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

    fn bin(&mut self, op: BinOp, a: usize, b: usize) -> usize {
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

    fn ter(&mut self, op: TerOp, a: usize, b: usize, c: usize) -> usize {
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

    /// Emit post-order bytecode for the tree at `root`; returns the code and
    /// the stack depth it needs.
    fn compile(&self, root: usize) -> (Vec<Op>, usize) {
        enum Work {
            Visit(usize),
            Emit(Op),
        }
        let leaf = |id: usize| match self.nodes[id] {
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
                    match self.nodes[id] {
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
}

// ---------------------------------------------------------------------------
// Lexer

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Num(f64),
    Name,
    Plus,
    Minus,
    Star,
    Slash,
    Percent,
    Caret,
    LParen,
    RParen,
    Comma,
    End,
}

#[derive(Debug, Clone)]
struct Token {
    kind: Tok,
    text: String,
    /// 1-based char column.
    col: usize,
    /// Length in chars.
    len: usize,
}

impl Token {
    fn describe(&self) -> String {
        match self.kind {
            Tok::End => "the end of the expression".to_owned(),
            Tok::Num(_) => format!("number `{}`", self.text),
            _ => format!("`{}`", self.text),
        }
    }
}

const ALLOWED_CHARS: &str = "expressions are made of numbers, names, the operators + - * / % ^, \
                             parentheses and commas";

fn unexpected_char(c: char, col: usize) -> ExprError {
    let hint = match c {
        '=' | '<' | '>' | '!' => "; comparisons are not supported, `step(edge, x)` gives 0 or 1",
        '[' | ']' | '{' | '}' => "; use `(` and `)` for grouping",
        '×' | '·' | '∙' => "; use `*` to multiply",
        '÷' => "; use `/` to divide",
        '−' | '–' | '—' => "; use the ASCII minus `-`",
        '²' => "; use `^2` for powers",
        _ => "",
    };
    ExprError::new(
        col,
        1,
        format!(
            "unexpected character `{}` (U+{:04X}); {ALLOWED_CHARS}{hint}",
            c.escape_debug(),
            u32::from(c)
        ),
    )
}

fn lex(chars: &[char]) -> Result<Vec<Token>, ExprError> {
    let n = chars.len();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < n {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        let punct = match c {
            '+' => Some(Tok::Plus),
            '-' => Some(Tok::Minus),
            '*' => Some(Tok::Star),
            '/' => Some(Tok::Slash),
            '%' => Some(Tok::Percent),
            '^' => Some(Tok::Caret),
            '(' => Some(Tok::LParen),
            ')' => Some(Tok::RParen),
            ',' => Some(Tok::Comma),
            _ => None,
        };
        let start = i;
        let kind = if let Some(k) = punct {
            i += 1;
            k
        } else if c.is_ascii_digit() || c == '.' {
            let (v, next) = lex_number(chars, i)?;
            i = next;
            Tok::Num(v)
        } else if c.is_ascii_alphabetic() || c == '_' {
            while i < n && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            Tok::Name
        } else {
            return Err(unexpected_char(c, i + 1));
        };
        toks.push(Token { kind, text: chars[start..i].iter().collect(), col: start + 1, len: i - start });
    }
    toks.push(Token { kind: Tok::End, text: String::new(), col: n + 1, len: 1 });
    Ok(toks)
}

/// Lex the number starting at `start`; returns its value and the index after it.
fn lex_number(chars: &[char], start: usize) -> Result<(f64, usize), ExprError> {
    let n = chars.len();
    let is_digit = |i: usize| i < n && chars[i].is_ascii_digit();
    let mut i = start;
    let mut digits = 0;
    while is_digit(i) {
        i += 1;
        digits += 1;
    }
    if i < n && chars[i] == '.' {
        i += 1;
        while is_digit(i) {
            i += 1;
            digits += 1;
        }
    }
    let mut ok = digits > 0;
    if ok && i < n && matches!(chars[i], 'e' | 'E') {
        let mut j = i + 1;
        if j < n && matches!(chars[j], '+' | '-') {
            j += 1;
        }
        if is_digit(j) {
            while is_digit(j) {
                j += 1;
            }
            i = j;
        } else {
            ok = false;
            i += 1;
        }
    }
    // A number glued to letters, digits or dots is malformed as a whole
    // (`1.2.3`, `2x`), which reads better than an error about the tail.
    if i < n && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.') {
        ok = false;
        while i < n && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.') {
            i += 1;
        }
    }
    let text: String = chars[start..i].iter().collect();
    let bad = || {
        let hint = if text.chars().any(|c| c.is_ascii_alphabetic()) {
            " (there is no implicit multiplication: write `2*x`, not `2x`)"
        } else {
            ""
        };
        ExprError::new(
            start + 1,
            i - start,
            format!("invalid number `{text}`; numbers look like `1`, `1.5`, `.5`, `1e-3` or `2.5E+4`{hint}"),
        )
    };
    if !ok {
        return Err(bad());
    }
    let v: f64 = text.parse().map_err(|_| bad())?;
    if !v.is_finite() {
        return Err(ExprError::new(
            start + 1,
            i - start,
            format!("number `{text}` is too large; the largest number is about 1.8e308"),
        ));
    }
    Ok((v, i))
}

// ---------------------------------------------------------------------------
// Parser

struct Parser<'a> {
    toks: Vec<Token>,
    pos: usize,
    constants: &'a [(&'a str, f64)],
    b: Builder,
    uses: [bool; 3],
}

type Parsed = Result<usize, ExprError>;

impl Parser<'_> {
    fn kind(&self) -> Tok {
        self.toks[self.pos].kind
    }

    fn err_at(&self, tok: usize, message: impl Into<String>) -> ExprError {
        let t = &self.toks[tok];
        ExprError::new(t.col, t.len, message)
    }

    /// One level deeper, at token `tok`, or an error past the limit.
    fn enter(&self, depth: usize, tok: usize) -> Result<usize, ExprError> {
        if depth >= MAX_EXPR_DEPTH {
            return Err(self.err_at(
                tok,
                format!(
                    "expression is nested too deeply: at most {MAX_EXPR_DEPTH} levels of \
                     parentheses, function calls and powers are allowed"
                ),
            ));
        }
        Ok(depth + 1)
    }

    fn parse_sum(&mut self, depth: usize) -> Parsed {
        let mut lhs = self.parse_product(depth)?;
        loop {
            let op = match self.kind() {
                Tok::Plus => BinOp::Add,
                Tok::Minus => BinOp::Sub,
                _ => return Ok(lhs),
            };
            self.pos += 1;
            let rhs = self.parse_product(depth)?;
            lhs = self.b.bin(op, lhs, rhs);
        }
    }

    fn parse_product(&mut self, depth: usize) -> Parsed {
        let mut lhs = self.parse_unary(depth)?;
        loop {
            let op = match self.kind() {
                Tok::Star => BinOp::Mul,
                Tok::Slash => BinOp::Div,
                Tok::Percent => BinOp::Mod,
                _ => return Ok(lhs),
            };
            self.pos += 1;
            let rhs = self.parse_unary(depth)?;
            lhs = self.b.bin(op, lhs, rhs);
        }
    }

    fn parse_unary(&mut self, depth: usize) -> Parsed {
        // Signs are counted in a loop, not by recursion, so `------x` cannot
        // exhaust the stack; an even number of minuses cancels exactly.
        let mut negate = false;
        while matches!(self.kind(), Tok::Plus | Tok::Minus) {
            negate ^= self.kind() == Tok::Minus;
            self.pos += 1;
        }
        let v = self.parse_power(depth)?;
        Ok(if negate { self.b.un(UnOp::Neg, v) } else { v })
    }

    fn parse_power(&mut self, depth: usize) -> Parsed {
        let base = self.parse_atom(depth)?;
        if self.kind() != Tok::Caret {
            return Ok(base);
        }
        let d = self.enter(depth, self.pos)?;
        self.pos += 1;
        let exponent = self.parse_unary(d)?;
        Ok(self.b.bin(BinOp::Pow, base, exponent))
    }

    fn parse_atom(&mut self, depth: usize) -> Parsed {
        let i = self.pos;
        match self.toks[i].kind {
            Tok::Num(v) => {
                self.pos += 1;
                Ok(self.b.konst(v))
            }
            Tok::LParen => {
                let d = self.enter(depth, i)?;
                self.pos += 1;
                if self.kind() == Tok::RParen {
                    return Err(self.err_at(
                        self.pos,
                        "empty parentheses: expected an expression between `(` and `)`, \
                         e.g. `(x + 1)`",
                    ));
                }
                let inner = self.parse_sum(d)?;
                match self.kind() {
                    Tok::RParen => {
                        self.pos += 1;
                        Ok(inner)
                    }
                    Tok::End => Err(self.unclosed(i)),
                    _ => Err(self.err_at(
                        self.pos,
                        format!(
                            "expected an operator or `)` to close the `(` at column {}, found {}",
                            self.toks[i].col,
                            self.toks[self.pos].describe()
                        ),
                    )),
                }
            }
            Tok::Name if self.toks[i + 1].kind == Tok::LParen => self.parse_call(i, depth),
            Tok::Name => {
                self.pos += 1;
                self.name(i)
            }
            _ => Err(self.missing_operand(i)),
        }
    }

    /// A name not followed by `(`: a variable or a constant.
    fn name(&mut self, i: usize) -> Parsed {
        let name = self.toks[i].text.as_str();
        if let Some(k) = VARIABLES.iter().position(|v| *v == name) {
            self.uses[k] = true;
            return Ok(self.b.var(k));
        }
        let constant = BUILTIN_CONSTANTS.iter().chain(self.constants).find(|c| c.0 == name).map(|c| c.1);
        if let Some(c) = constant {
            return Ok(self.b.konst(c));
        }
        if let Some((_, sig)) = find_function(name) {
            return Err(
                self.err_at(i, format!("`{name}` is a function; call it with parentheses, e.g. `{sig}`"))
            );
        }
        let candidates = VARIABLES
            .iter()
            .copied()
            .chain(BUILTIN_CONSTANTS.iter().map(|c| c.0))
            .chain(self.constants.iter().map(|c| c.0))
            .chain(FUNCTIONS.iter().map(|f| f.0));
        let did_you_mean = did_you_mean(name, candidates);
        let constants: Vec<&str> =
            BUILTIN_CONSTANTS.iter().map(|c| c.0).chain(self.constants.iter().map(|c| c.0)).collect();
        Err(self.err_at(
            i,
            format!(
                "unknown name `{name}`{did_you_mean} Allowed names are the variables x, y, z, \
                 the constants {}, and functions called with parentheses, e.g. `sin(x)`",
                constants.join(", ")
            ),
        ))
    }

    /// `name ( args )`, with the name at token `i`.
    fn parse_call(&mut self, i: usize, depth: usize) -> Parsed {
        let open = i + 1;
        let name = self.toks[i].text.clone();
        let Some((func, sig)) = find_function(&name) else {
            return Err(self.unknown_function(i));
        };
        let d = self.enter(depth, open)?;
        self.pos = open + 1;
        let mut args = Vec::new();
        if self.kind() != Tok::RParen {
            loop {
                args.push(self.parse_sum(d)?);
                match self.kind() {
                    Tok::Comma => self.pos += 1,
                    Tok::RParen => break,
                    Tok::End => return Err(self.unclosed(open)),
                    _ => {
                        return Err(self.err_at(
                            self.pos,
                            format!(
                                "expected `,`, `)` or an operator in the call `{sig}`, found {}",
                                self.toks[self.pos].describe()
                            ),
                        ))
                    }
                }
            }
        }
        let close = self.pos;
        self.pos += 1;
        let wrong_count = |expected: &str| {
            let given = match args.len() {
                0 => "none were given".to_owned(),
                1 => "1 was given".to_owned(),
                k => format!("{k} were given"),
            };
            let start = self.toks[i].col;
            ExprError::new(
                start,
                self.toks[close].col + 1 - start,
                format!("`{name}` takes {expected}, as in `{sig}`, but {given}"),
            )
        };
        Ok(match (func, args.as_slice()) {
            (Func::Un(op), &[a]) => self.b.un(op, a),
            (Func::Bin(op), &[a, b]) => self.b.bin(op, a, b),
            (Func::Ter(op), &[a, b, c]) => self.b.ter(op, a, b, c),
            (Func::Many(op), &[first, ref rest @ ..]) if !rest.is_empty() => {
                let mut acc = first;
                for &r in rest {
                    acc = self.b.bin(op, acc, r);
                }
                acc
            }
            (Func::Un(_), _) => return Err(wrong_count("1 argument")),
            (Func::Bin(_), _) => return Err(wrong_count("2 arguments")),
            (Func::Ter(_), _) => return Err(wrong_count("3 arguments")),
            (Func::Many(_), _) => return Err(wrong_count("at least 2 arguments")),
        })
    }

    fn unknown_function(&self, i: usize) -> ExprError {
        let name = self.toks[i].text.as_str();
        let is_var = VARIABLES.contains(&name);
        let is_const = BUILTIN_CONSTANTS.iter().chain(self.constants).any(|c| c.0 == name);
        if is_var || is_const {
            let what = if is_var { "a variable" } else { "a constant" };
            return self.err_at(
                i,
                format!(
                    "`{name}` is {what}, not a function; there is no implicit multiplication, \
                     write `{name}*(...)`"
                ),
            );
        }
        let did_you_mean = did_you_mean(name, FUNCTIONS.iter().map(|f| f.0));
        let all: Vec<&str> = FUNCTIONS.iter().map(|f| f.0).collect();
        self.err_at(
            i,
            format!("unknown function `{name}`{did_you_mean} Available functions: {}", all.join(", ")),
        )
    }

    fn unclosed(&self, open: usize) -> ExprError {
        self.err_at(open, "unclosed `(`: expected a matching `)`")
    }

    /// No operand where one must start, at token `i` (never the first token
    /// of an empty input: that is reported before parsing).
    fn missing_operand(&self, i: usize) -> ExprError {
        let found = &self.toks[i];
        let prev = i.checked_sub(1).map(|p| &self.toks[p]);
        let after = prev.map_or(String::new(), |p| format!(" after {}", p.describe()));
        let mut message = format!(
            "missing operand{after}: expected a number, a variable, a constant, a function call \
             or `(`, found {}",
            found.describe()
        );
        if found.kind == Tok::Star && prev.is_some_and(|p| p.kind == Tok::Star) {
            message.push_str("; `**` is not an operator, use `^` for powers");
        }
        match (found.kind, prev) {
            // At the end, point at the operator that lacks its operand.
            (Tok::End, Some(p)) => ExprError::new(p.col, p.len, message),
            _ => ExprError::new(found.col, found.len, message),
        }
    }
}

fn check_constants(constants: &[(&str, f64)]) -> Result<(), ExprError> {
    for (k, &(name, _)) in constants.iter().enumerate() {
        let problem = if !is_identifier(name) {
            Some("is not a valid name (use ASCII letters, digits and `_`, not starting with a digit)")
        } else if VARIABLES.contains(&name) {
            Some("clashes with a variable")
        } else if BUILTIN_CONSTANTS.iter().any(|c| c.0 == name) {
            Some("clashes with a built-in constant")
        } else if find_function(name).is_some() {
            Some("clashes with a function")
        } else if constants[..k].iter().any(|c| c.0 == name) {
            Some("is given twice")
        } else {
            None
        };
        if let Some(problem) = problem {
            return Err(ExprError::new(1, 1, format!("the program's constant `{name}` {problem}")));
        }
    }
    Ok(())
}

impl Expr {
    /// Compile `src`. `constants` are extra named constants (e.g. ("R", 1.5), the key's radius) besides the built-ins.
    ///
    /// A constant whose name is not an identifier, reuses a variable,
    /// built-in constant or function name, or appears twice is a bug in the
    /// calling program; it is reported as an error at column 1.
    ///
    /// # Errors
    /// An [`ExprError`] pointing into `src` if it is not a valid expression
    /// (see the [module documentation](crate::texspace::expr) for the grammar and limits).
    pub fn parse(src: &str, constants: &[(&str, f64)]) -> Result<Expr, ExprError> {
        check_constants(constants)?;
        let chars: Vec<char> = src.chars().collect();
        if chars.len() > MAX_EXPR_CHARS {
            return Err(ExprError::new(
                MAX_EXPR_CHARS + 1,
                chars.len() - MAX_EXPR_CHARS,
                format!("expression is too long: {} characters, the limit is {MAX_EXPR_CHARS}", chars.len()),
            ));
        }
        let toks = lex(&chars)?;
        if toks.len() == 1 {
            return Err(ExprError::new(1, 1, "expected an expression, e.g. `x` or `y - 1.5`"));
        }
        let mut p = Parser { toks, pos: 0, constants, b: Builder::default(), uses: [false; 3] };
        let root = p.parse_sum(0)?;
        match p.kind() {
            Tok::End => {}
            Tok::RParen => return Err(p.err_at(p.pos, "unmatched `)`: there is no `(` for it to close")),
            k => {
                let hint = if matches!(k, Tok::Num(_) | Tok::Name | Tok::LParen) {
                    " (there is no implicit multiplication: write `2*x`, not `2 x`)"
                } else {
                    ""
                };
                return Err(p.err_at(
                    p.pos,
                    format!(
                        "expected an operator or end of expression, found {}{hint}",
                        p.toks[p.pos].describe()
                    ),
                ));
            }
        }
        let (code, max_stack) = p.b.compile(root);
        if max_stack > STACK_LIMIT {
            return Err(ExprError::new(1, chars.len(), "expression is too complex to evaluate"));
        }
        Ok(Expr { source: src.to_owned(), code, max_stack, affine: p.b.affine[root], uses: p.uses })
    }

    /// Evaluate at local point p = [x, y, z].
    #[must_use]
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        // A stack buffer sized to the program: no allocation, and short
        // programs only clear a few slots.
        match self.max_stack {
            0..=8 => run::<8>(&self.code, p),
            9..=32 => run::<32>(&self.code, p),
            33..=256 => run::<256>(&self.code, p),
            _ => run::<STACK_LIMIT>(&self.code, p),
        }
    }

    /// Some(..) iff the expression is affine in x, y, z after constant folding (e.g. "2*(x - 1) + y/4 + pi", "-(z)", "x*2*3", "(x+y)*0.5", "sin(0)*x" are affine; "x*y", "sin(x)", "x^2", "1/x", "abs(x)" are not).
    ///
    /// Details of the analysis, which works on the folded expression tree:
    /// * `a^1` and `pow(a, 1)` are affine when `a` is (they fold to `a`);
    ///   `a^0` is the constant 1.
    /// * Multiplying or dividing by anything constant-valued keeps an
    ///   expression affine, and so does `mix(a, b, t)` with a constant `t`.
    ///   Division by zero does not.
    /// * A map whose coefficients or offset are not finite (e.g. from
    ///   `x*1e308*10` or `sqrt(-1)`) is reported as `None`.
    /// * It is structural, not algebraic: `(x+1)^2 - x^2` is `None` even
    ///   though it equals `2*x + 1`.
    ///
    /// The affine map agrees with [`Expr::eval`] up to rounding for finite
    /// inputs; for example `x - x` has the map `0`, while `eval` gives NaN at
    /// `x = inf`.
    #[must_use]
    pub fn as_affine(&self) -> Option<Affine> {
        self.affine
    }

    /// `(1 − s)·a + s·b`, evaluated as one program (the two expressions may have been
    /// compiled with different constants, e.g. two keys' radii `R`). Affine when both are.
    /// Its [`source`](Expr::source) reads `mix(a, b, s)`, for display.
    #[must_use]
    pub fn blend(a: &Expr, b: &Expr, s: f64) -> Expr {
        let mut code = Vec::with_capacity(a.code.len() + b.code.len() + 3);
        code.extend_from_slice(&a.code);
        code.push(Op::BinC(BinOp::Mul, 1.0 - s));
        // `b` runs one slot higher on the stack; its ops are relative to the stack top.
        code.extend_from_slice(&b.code);
        code.push(Op::BinC(BinOp::Mul, s));
        code.push(Op::Bin(BinOp::Add));
        let affine = match (a.affine, b.affine) {
            (Some(x), Some(y)) => {
                let l = |p: f64, q: f64| (1.0 - s) * p + s * q;
                let m = Affine {
                    coeffs: [
                        l(x.coeffs[0], y.coeffs[0]),
                        l(x.coeffs[1], y.coeffs[1]),
                        l(x.coeffs[2], y.coeffs[2]),
                    ],
                    offset: l(x.offset, y.offset),
                };
                (m.coeffs.iter().all(|c| c.is_finite()) && m.offset.is_finite()).then_some(m)
            }
            _ => None,
        };
        Expr {
            source: format!("mix({}, {}, {s:?})", a.source, b.source),
            code,
            max_stack: a.max_stack.max(b.max_stack + 1),
            affine,
            uses: [a.uses[0] || b.uses[0], a.uses[1] || b.uses[1], a.uses[2] || b.uses[2]],
        }
    }

    /// The source text as given.
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The variables used: [uses_x, uses_y, uses_z].
    ///
    /// This is what the source mentions, before folding: `x^0` still
    /// reports x as used.
    #[must_use]
    pub fn uses(&self) -> [bool; 3] {
        self.uses
    }
}

impl fmt::Display for Expr {
    /// Prints the source text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(src: &str) -> Expr {
        Expr::parse(src, &[]).unwrap_or_else(|e| panic!("{src:?}: {e}"))
    }

    fn ev(src: &str, p: [f64; 3]) -> f64 {
        parse(src).eval(p)
    }

    fn err(src: &str) -> ExprError {
        err_with(src, &[])
    }

    fn err_with(src: &str, constants: &[(&str, f64)]) -> ExprError {
        match Expr::parse(src, constants) {
            Ok(e) => panic!("{src:?} should not parse, got {e:?}"),
            Err(e) => e,
        }
    }

    /// Asserts the error's column, underline length and a message substring.
    fn check_err(src: &str, column: usize, len: usize, needle: &str) {
        let e = err(src);
        assert_eq!((e.column, e.len), (column, len), "{src:?}: {e}");
        assert!(e.message.contains(needle), "{src:?}: {:?} lacks {needle:?}", e.message);
    }

    const P: [f64; 3] = [3.0, -2.0, 0.5];

    #[test]
    fn precedence_and_associativity() {
        let table: &[(&str, f64)] = &[
            ("1 + 2 * 3", 7.0),
            ("(1 + 2) * 3", 9.0),
            ("10 - 4 - 3", 3.0),
            ("64 / 4 / 2", 8.0),
            ("2 ^ 3 ^ 2", 512.0),
            ("(2 ^ 3) ^ 2", 64.0),
            ("-2 ^ 2", -4.0),
            ("(-2) ^ 2", 4.0),
            ("2 ^ -1", 0.5),
            ("-x ^ 2", -9.0),
            ("1 + 2 * 3 ^ 2", 19.0),
            ("7 % 4 * 2", 6.0),
            ("2 * 7 % 4", 2.0),
            ("-5 % 3", 1.0),
            ("5 % -3", -1.0),
            ("-5 % -3", -2.0),
            ("5.5 % 2", 1.5),
            ("--x", 3.0),
            ("-+-x", 3.0),
            ("+x", 3.0),
            ("x - -y", 1.0),
            ("x * -y", 6.0),
            ("-x * y", 6.0),
            ("2 * -3 ^ 2", -18.0),
            ("x - y - z", 4.5),
            ("x / y / z", -3.0),
            ("1e-3 * 1000", 1.0),
            (".5 + .5", 1.0),
            ("2.5E+4", 25000.0),
            ("1.", 1.0),
            ("3e2", 300.0),
            (" \t( x )\n", 3.0),
            ("pi", PI),
            ("tau / 2", PI),
            ("e", E),
            ("ln(e)", 1.0),
            ("x*y*z", -3.0),
            ("((((x))))", 3.0),
            ("-(x + y)", -1.0),
            ("x^2^0.5", 3.0_f64.powf(2.0_f64.powf(0.5))),
        ];
        for &(src, want) in table {
            let got = ev(src, P);
            assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{src}: {got} != {want}");
        }
    }

    type Unary = fn(f64) -> f64;
    type Binary = fn(f64, f64) -> f64;

    #[test]
    fn functions_match_std() {
        let inputs = [-2.5, -1.0, -0.3, 0.0, 0.4, 1.0, 2.5, 7.25];
        let unary: &[(&str, Unary)] = &[
            ("sin", f64::sin),
            ("cos", f64::cos),
            ("tan", f64::tan),
            ("asin", f64::asin),
            ("acos", f64::acos),
            ("atan", f64::atan),
            ("sinh", f64::sinh),
            ("cosh", f64::cosh),
            ("tanh", f64::tanh),
            ("exp", f64::exp),
            ("ln", f64::ln),
            ("log", f64::ln),
            ("log2", f64::log2),
            ("log10", f64::log10),
            ("sqrt", f64::sqrt),
            ("cbrt", f64::cbrt),
            ("abs", f64::abs),
            ("sign", |v| if v == 0.0 { 0.0 } else { v.signum() }),
            ("floor", f64::floor),
            ("ceil", f64::ceil),
            ("round", f64::round),
            ("fract", |v| v - v.floor()),
        ];
        for &(name, f) in unary {
            let e = parse(&format!("{name}(x)"));
            for &v in &inputs {
                let (got, want) = (e.eval([v, 0.0, 0.0]), f(v));
                assert!(got.to_bits() == want.to_bits(), "{name}({v}): {got} != {want}");
                // The folded constant agrees with the evaluated one.
                let folded = ev(&format!("{name}({v})"), [0.0; 3]);
                assert!(folded.to_bits() == want.to_bits(), "folded {name}({v})");
            }
        }
        let binary: &[(&str, Binary)] = &[
            ("atan2", f64::atan2),
            ("pow", f64::powf),
            ("min", f64::min),
            ("max", f64::max),
            ("mod", |a, b| a - b * (a / b).floor()),
            ("step", |e, v| if v < e { 0.0 } else { 1.0 }),
            ("hypot", f64::hypot),
        ];
        for &(name, f) in binary {
            let e = parse(&format!("{name}(x, y)"));
            for &a in &inputs {
                for &b in &inputs {
                    let (got, want) = (e.eval([a, b, 0.0]), f(a, b));
                    let same = got.to_bits() == want.to_bits()
                        || (got.is_nan() && want.is_nan())
                        || (got - want).abs() <= 1e-12;
                    assert!(same, "{name}({a}, {b}): {got} != {want}");
                }
            }
        }
        let clamp = parse("clamp(x, y, z)");
        assert_eq!(clamp.eval([5.0, 0.0, 1.0]), 1.0);
        assert_eq!(clamp.eval([-5.0, 0.0, 1.0]), 0.0);
        assert_eq!(clamp.eval([0.25, 0.0, 1.0]), 0.25);
        // lo > hi must not panic (f64::clamp would).
        assert_eq!(clamp.eval([0.5, 1.0, 0.0]), 0.0);
        let mix = parse("mix(x, y, z)");
        assert_eq!(mix.eval([2.0, 6.0, 0.25]), 3.0);
        assert_eq!(mix.eval([2.0, 6.0, 0.0]), 2.0);
        assert_eq!(mix.eval([2.0, 6.0, 1.0]), 6.0);
        let ss = parse("smoothstep(0, 2, x)");
        assert_eq!(ss.eval([-1.0, 0.0, 0.0]), 0.0);
        assert_eq!(ss.eval([1.0, 0.0, 0.0]), 0.5);
        assert_eq!(ss.eval([3.0, 0.0, 0.0]), 1.0);
        assert_eq!(ss.eval([0.5, 0.0, 0.0]), 0.25 * 0.25 * 2.5);
        assert_eq!(ev("min(3, x, -1, y)", P), -2.0);
        assert_eq!(ev("max(z, x, y)", P), 3.0);
        assert_eq!(ev("x ^ 2", [-1.5, 0.0, 0.0]), 2.25);
        assert!(ev("sqrt(-1)", P).is_nan());
        assert_eq!(ev("1 / 0", P), f64::INFINITY);
        assert_eq!(ev("sign(0)", P), 0.0);
    }

    #[test]
    fn error_classes() {
        // (source, column, len, message substring)
        let table: &[(&str, usize, usize, &str)] = &[
            ("", 1, 1, "expected an expression, e.g. `x` or `y - 1.5`"),
            ("   ", 1, 1, "expected an expression"),
            ("x # y", 3, 1, "unexpected character `#`"),
            ("x + é", 5, 1, "unexpected character `é`"),
            ("x = 1", 3, 1, "step(edge, x)"),
            ("sn", 1, 2, "unknown name `sn`; did you mean `sin`?"),
            ("2 * X", 5, 1, "did you mean `x`?"),
            ("foo + 1", 1, 3, "variables x, y, z, the constants pi, tau, e"),
            ("sine(x)", 1, 4, "unknown function `sine`; did you mean `sin`?"),
            ("wobble(x)", 1, 6, "Available functions: sin, cos"),
            ("x + sin", 5, 3, "`sin` is a function; call it with parentheses"),
            ("x(2)", 1, 1, "`x` is a variable, not a function"),
            ("pi(2)", 1, 2, "`pi` is a constant, not a function"),
            ("atan2(x)", 1, 8, "`atan2` takes 2 arguments"),
            ("sin(x, y)", 1, 9, "`sin` takes 1 argument, as in `sin(x)`, but 2 were given"),
            ("1 + sin()", 5, 5, "but none were given"),
            ("clamp(x, 1)", 1, 11, "takes 3 arguments"),
            ("min(x)", 1, 6, "at least 2 arguments"),
            ("(x + 1", 1, 1, "unclosed `(`"),
            ("2*(x + (y - 1)", 3, 1, "unclosed `(`"),
            ("sin(x", 4, 1, "unclosed `(`"),
            ("x + 1)", 6, 1, "unmatched `)`"),
            ("(x 1)", 4, 1, "expected an operator or `)` to close the `(` at column 1"),
            ("sin(x y)", 7, 1, "expected `,`, `)` or an operator"),
            ("()", 2, 1, "empty parentheses"),
            ("x y", 3, 1, "expected an operator or end of expression, found `y`"),
            ("x, y", 2, 1, "expected an operator or end of expression"),
            ("1.2.3", 1, 5, "invalid number `1.2.3`"),
            ("2x", 1, 2, "write `2*x`"),
            ("x + 1e", 5, 2, "invalid number `1e`"),
            ("1e+", 1, 2, "invalid number"),
            (". + x", 1, 1, "invalid number `.`"),
            ("1e999", 1, 5, "too large"),
            ("x +", 3, 1, "missing operand after `+`"),
            ("* y", 1, 1, "missing operand"),
            ("x * / y", 5, 1, "missing operand after `*`"),
            ("sin(x,)", 7, 1, "missing operand after `,`"),
            ("x ** 2", 4, 1, "use `^` for powers"),
            ("x ^", 3, 1, "missing operand after `^`"),
            ("(", 1, 1, "missing operand after `(`"),
            // Columns count chars, not bytes.
            ("ééé", 1, 1, "unexpected character"),
            ("é + q", 1, 1, "unexpected character"),
            ("\u{2212}x", 1, 1, "ASCII minus"),
            ("x + 1 + qq", 9, 2, "unknown name `qq`"),
        ];
        for &(src, column, len, needle) in table {
            check_err(src, column, len, needle);
        }
        // Non-ASCII before the error shifts the column by chars.
        let e = err_with("R·x", &[("R", 1.0)]);
        assert_eq!(e.column, 2);
        // Display includes the column.
        assert_eq!(err("x +").to_string(), format!("{} (at column 3 of the expression)", err("x +").message));
    }

    #[test]
    fn unknown_names_suggest_caller_constants() {
        let e = err_with("2 * Rr", &[("R", 1.5)]);
        assert!(e.message.contains("did you mean `R`?"), "{e}");
        assert!(e.message.contains("pi, tau, e, R"), "{e}");
        let e = err("q");
        assert!(!e.message.contains("did you mean"), "{e}");
        assert_eq!(Expr::parse("y - R", &[("R", 1.5)]).unwrap().eval(P), -3.5);
    }

    #[test]
    fn caller_constants_must_not_shadow() {
        for bad in ["x", "pi", "e", "sin", "2a", "", "a b"] {
            let e = err_with("1", &[(bad, 1.0)]);
            assert_eq!((e.column, e.len), (1, 1), "{bad:?}");
            assert!(e.message.contains("constant"), "{bad:?}: {e}");
        }
        let e = err_with("1", &[("R", 1.0), ("R", 2.0)]);
        assert!(e.message.contains("twice"), "{e}");
        // Case-sensitive: `PI` and `X` are fine names.
        let e = Expr::parse("PI + X", &[("PI", 1.0), ("X", 2.0)]).unwrap();
        assert_eq!(e.eval(P), 3.0);
    }

    #[test]
    fn limits_are_errors_not_overflows() {
        let ok = format!("{}x{}", "(".repeat(MAX_EXPR_DEPTH), ")".repeat(MAX_EXPR_DEPTH));
        assert_eq!(ev(&ok, P), 3.0);
        let deep = format!("{}x{}", "(".repeat(MAX_EXPR_DEPTH + 1), ")".repeat(MAX_EXPR_DEPTH + 1));
        check_err(&deep, MAX_EXPR_DEPTH + 1, 1, "nested too deeply");
        let calls = format!("{}x{}", "sin(".repeat(300), ")".repeat(300));
        assert!(err(&calls).message.contains("nested too deeply"));
        let powers = format!("{}x", "x^".repeat(2000));
        assert!(err(&powers).message.contains("nested too deeply"));
        let long = format!("{}x", "x+".repeat(5000));
        check_err(&long, MAX_EXPR_CHARS + 1, 1, "too long");
        // Long but flat inputs are fine and evaluate without deep recursion.
        let sum = format!("{}x", "x+".repeat(4999));
        assert_eq!(ev(&sum, P), 15000.0);
        assert_eq!(parse(&sum).as_affine().unwrap().coeffs, [5000.0, 0.0, 0.0]);
        let signs = format!("{}x", "-".repeat(9998));
        assert_eq!(ev(&signs, P), 3.0);
        let prod = format!("{}1", "sin(x)*".repeat(1400));
        assert!(ev(&prod, P).is_finite());
        // Worst-case stack use at the nesting limit still fits.
        let wide = format!("{}x{}", "x*y + x*y*clamp(x*y, x*y, x*y + x*y*".repeat(255), ")".repeat(255));
        let wide = parse(&wide);
        assert!(wide.max_stack > 256 && wide.max_stack <= STACK_LIMIT);
        assert!(wide.eval(P).is_finite());
    }

    #[test]
    fn affine_detection() {
        let affine: &[(&str, [f64; 3], f64)] = &[
            ("2*(x - 1) + y/4", [2.0, 0.25, 0.0], -2.0),
            ("2*(x - 1) + y/4 + pi", [2.0, 0.25, 0.0], -2.0 + PI),
            ("-(z)", [0.0, 0.0, -1.0], 0.0),
            ("x*2*3", [6.0, 0.0, 0.0], 0.0),
            ("(x+y)*0.5", [0.5, 0.5, 0.0], 0.0),
            ("sin(0)*x", [0.0, 0.0, 0.0], 0.0),
            ("sin(pi/2)*x", [1.0, 0.0, 0.0], 0.0),
            ("x", [1.0, 0.0, 0.0], 0.0),
            ("y - 1.5", [0.0, 1.0, 0.0], -1.5),
            ("3", [0.0, 0.0, 0.0], 3.0),
            ("x^1", [1.0, 0.0, 0.0], 0.0),
            ("pow(y, 1)", [0.0, 1.0, 0.0], 0.0),
            ("z^0 + x", [1.0, 0.0, 0.0], 1.0),
            ("(x - x)*y + z", [0.0, 0.0, 1.0], 0.0),
            ("x / (2 + 2)", [0.25, 0.0, 0.0], 0.0),
            ("mix(x, y, 0.25)", [0.75, 0.25, 0.0], 0.0),
            ("-(-(x)) - 2*-y", [1.0, 2.0, 0.0], 0.0),
            ("x*cos(0) + z*2^3", [1.0, 0.0, 8.0], 0.0),
            ("+x - 0", [1.0, 0.0, 0.0], 0.0),
            ("1*z + sqrt(4)", [0.0, 0.0, 1.0], 2.0),
        ];
        for &(src, coeffs, offset) in affine {
            let a = parse(src).as_affine();
            assert_eq!(a, Some(Affine { coeffs, offset }), "{src}");
            let a = a.unwrap();
            for p in [P, [0.0; 3], [-1.25, 4.0, 9.5]] {
                let (want, got) = (ev(src, p), a.eval(p));
                assert!((want - got).abs() < 1e-12, "{src} at {p:?}: {want} vs {got}");
            }
        }
        for src in [
            "x*y",
            "sin(x)",
            "x^2",
            "1/x",
            "abs(x)",
            "x % 2",
            "x^y",
            "exp(x)",
            "min(x, 1)",
            "x/0",
            "x*1e308*10",
            "sqrt(-1)",
            "sqrt(-1)*x",
            "mix(x, y, z)",
            "(x+1)^2 - x^2",
            "clamp(x, 0, 1)",
            "step(0, x)",
            "2^x",
        ] {
            assert_eq!(parse(src).as_affine(), None, "{src}");
        }
    }

    #[test]
    fn uses_reports_mentioned_variables() {
        let table: &[(&str, [bool; 3])] = &[
            ("1 + pi", [false; 3]),
            ("x", [true, false, false]),
            ("y - 1.5", [false, true, false]),
            ("2*x + sin(z)", [true, false, true]),
            ("x*y*z", [true; 3]),
            ("z^0", [false, false, true]),
        ];
        for &(src, uses) in table {
            assert_eq!(parse(src).uses(), uses, "{src}");
        }
    }

    #[test]
    fn folding_shrinks_code() {
        // sin(pi/2) folds to 1 and `1*x` to `x`.
        assert_eq!(parse("sin(pi/2)*x").code, vec![Op::Var(0)]);
        assert_eq!(parse("2*(3+4)*x").code, vec![Op::Var(0), Op::CBin(BinOp::Mul, 14.0)]);
        assert_eq!(parse("sqrt(16) + cos(0)").code, vec![Op::Const(5.0)]);
        assert_eq!(parse("--x").code, vec![Op::Var(0)]);
        assert_eq!(parse("x^2").code, vec![Op::Var(0), Op::Un(UnOp::Square)]);
        let a = parse("2*(x-1)+y/4").as_affine().unwrap();
        assert_eq!(a.coeffs, [2.0, 0.25, 0.0]);
        assert_eq!(a.offset, -2.0);
        assert_eq!(parse("x + y").max_stack, 1);
    }

    #[test]
    fn source_and_display() {
        let e = parse(" 2*x + sin(z) ");
        assert_eq!(e.source(), " 2*x + sin(z) ");
        assert_eq!(e.to_string(), " 2*x + sin(z) ");
        assert_eq!(e, e.clone());
    }

    fn check_no_panic(src: &str) -> Result<(), TestCaseError> {
        let n = src.chars().count();
        match Expr::parse(src, &[("R", 1.5)]) {
            Ok(e) => {
                for p in [[0.0; 3], P, [1e300, -1e-300, f64::NAN], [f64::INFINITY; 3]] {
                    let _ = e.eval(p);
                }
                if let Some(a) = e.as_affine() {
                    prop_assert!(a.coeffs.iter().all(|c| c.is_finite()) && a.offset.is_finite());
                }
            }
            Err(e) => {
                prop_assert!(e.len >= 1);
                prop_assert!(e.column >= 1 && e.column <= n + 1, "{e:?} for {n} chars");
                prop_assert!(!e.message.is_empty());
            }
        }
        Ok(())
    }

    fn token() -> impl Strategy<Value = String> {
        let fixed = prop::sample::select(vec![
            "x",
            "y",
            "z",
            "pi",
            "tau",
            "e",
            "R",
            "sin",
            "atan2",
            "clamp",
            "min",
            "mix",
            "pow",
            "smoothstep",
            "sqrt",
            "q",
            "(",
            "(",
            ")",
            ")",
            ",",
            "+",
            "-",
            "*",
            "/",
            "%",
            "^",
            "0",
            "1",
            "2.5",
            ".5",
            "1e-3",
            "1e308",
            "1e",
            ".",
            "é",
            "**",
            " ",
        ])
        .prop_map(str::to_owned);
        prop_oneof![
            4 => fixed,
            1 => any::<f64>().prop_map(|v| format!("{v}")),
            1 => any::<char>().prop_map(String::from),
        ]
    }

    /// Strings built from affine pieces with small constants.
    fn affine_src() -> impl Strategy<Value = String> {
        let c = prop::sample::select(vec!["0.5", "1", "2", "3", "-2", "pi"]);
        let leaf = prop_oneof![
            prop::sample::select(vec!["x", "y", "z"]).prop_map(str::to_owned),
            c.clone().prop_map(|s| format!("({s})")),
        ];
        leaf.prop_recursive(4, 32, 2, move |inner| {
            prop_oneof![
                (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} + {b})")),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} - {b})")),
                (inner.clone(), c.clone()).prop_map(|(a, k)| format!("({a}) * {k}")),
                (c.clone(), inner.clone()).prop_map(|(k, a)| format!("{k} * ({a})")),
                (inner.clone(), c.clone()).prop_map(|(a, k)| format!("({a}) / ({k})")),
                inner.clone().prop_map(|a| format!("-({a})")),
            ]
        })
    }

    proptest! {
        #[test]
        fn arbitrary_strings_never_panic(src in "\\PC{0,40}") {
            check_no_panic(&src)?;
        }

        #[test]
        fn any_unicode_never_panics(src in any::<String>()) {
            check_no_panic(&src)?;
        }

        #[test]
        fn token_soup_never_panics(toks in prop::collection::vec(token(), 0..40)) {
            check_no_panic(&toks.concat())?;
            check_no_panic(&toks.join(" "))?;
        }

        #[test]
        fn affine_matches_eval(src in affine_src(), p in prop::array::uniform3(-10.0f64..10.0)) {
            let e = Expr::parse(&src, &[]).unwrap();
            let a = e.as_affine();
            prop_assert!(a.is_some(), "{} not affine", src);
            let (want, got) = (e.eval(p), a.unwrap().eval(p));
            prop_assert!((want - got).abs() <= 1e-7 * (1.0 + want.abs()), "{}: {} vs {}", src, want, got);
        }
    }
}
