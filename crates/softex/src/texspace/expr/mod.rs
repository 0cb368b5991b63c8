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
//! The grammar, names, functions and limits are documented on [`Expr`].

mod fold;
mod lex;
mod ops;
mod parse;
#[cfg(test)]
mod tests;
mod vm;

use std::fmt;

use ops::BinOp;
use vm::Op;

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
///
/// # Grammar
///
/// ```text
/// expression = sum
/// sum        = product { ("+" | "-") product }        left-associative
/// product    = unary { ("*" | "/" | "%") unary }      left-associative
/// unary      = { "+" | "-" } power
/// power      = atom [ "^" unary ]                     right-associative
/// atom       = number
///            | name                                   variable or constant
///            | name "(" expression { "," expression } ")"   function call
///            | "(" expression ")"
/// number     = digits [ "." [ digits ] ] [ exponent ]
///            | "." digits [ exponent ]
/// exponent   = ( "e" | "E" ) [ "+" | "-" ] digits
/// name       = ( letter | "_" ) { letter | digit | "_" }      ASCII only
/// ```
///
/// Whitespace may appear between any two tokens. Precedence, from loosest to
/// tightest: `+ -`, then `* / %`, then unary `+ -`, then `^`. So `-x^2` is
/// `-(x^2)`, `2^3^2` is `2^(3^2) = 512`, `2^-1` is `0.5`, and `x*-y` is
/// allowed. There is no implicit multiplication: write `2*x`, not `2x`.
/// `%` is the *floored* modulo: the result has the sign of the divisor, as in
/// `a - b*floor(a/b)` (`-5 % 3 = 1`, `5 % -3 = -1`).
///
/// ## Names
///
/// * Variables: `x`, `y`, `z`, the key's local coordinates.
/// * Built-in constants: `pi`, `tau` (= 2π) and `e`.
/// * Extra constants supplied by the program, such as `R` for the key's
///   radius. Names are case-sensitive. An extra constant may not reuse the
///   name of a variable, built-in constant or function.
///
/// [`Expr::uses`] tells which variables an expression mentions, and
/// [`Expr::constants_used`] which constants (such as a time `t` that the
/// program supplies).
///
/// ## Functions
///
#[doc = ops::functions_doc!()]
///
/// Arithmetic is IEEE `f64`: `sqrt(-1)` is NaN and `1/0` is infinity; no
/// error is raised while evaluating.
///
/// ## Limits and errors
///
/// An expression may be at most [`MAX_EXPR_CHARS`] characters long and nest
/// parentheses, function calls and powers at most [`MAX_EXPR_DEPTH`] levels
/// deep. Every error is an [`ExprError`] that names the problem, says what
/// is allowed, and points at a 1-based character column of the source.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    source: String,
    code: Vec<Op>,
    max_stack: usize,
    affine: Option<Affine>,
    uses: [bool; 3],
    /// The constants mentioned, each once, in order of first mention.
    constants_used: Vec<String>,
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
    /// (see [`Expr`] for the grammar and limits).
    pub fn parse(src: &str, constants: &[(&str, f64)]) -> Result<Expr, ExprError> {
        parse::check_constants(constants)?;
        let chars: Vec<char> = src.chars().collect();
        if chars.len() > MAX_EXPR_CHARS {
            return Err(ExprError::new(
                MAX_EXPR_CHARS + 1,
                chars.len() - MAX_EXPR_CHARS,
                format!("expression is too long: {} characters, the limit is {MAX_EXPR_CHARS}", chars.len()),
            ));
        }
        let toks = lex::lex(&chars)?;
        let tree = parse::parse(toks, constants)?;
        let (code, max_stack) = vm::compile(tree.builder.nodes(), tree.root);
        if max_stack > STACK_LIMIT {
            return Err(ExprError::new(1, chars.len(), "expression is too complex to evaluate"));
        }
        Ok(Expr {
            source: src.to_owned(),
            code,
            max_stack,
            affine: tree.builder.affine(tree.root),
            uses: tree.uses,
            constants_used: tree.constants_used,
        })
    }

    /// Evaluate at local point p = [x, y, z].
    #[must_use]
    pub fn eval(&self, p: [f64; 3]) -> f64 {
        // A stack buffer sized to the program: no allocation, and short
        // programs only clear a few slots.
        match self.max_stack {
            0..=8 => vm::run::<8>(&self.code, p),
            9..=32 => vm::run::<32>(&self.code, p),
            33..=256 => vm::run::<256>(&self.code, p),
            _ => vm::run::<STACK_LIMIT>(&self.code, p),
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
        let mut constants_used = a.constants_used.clone();
        constants_used.extend(b.constants_used.iter().filter(|n| !a.constants_used.contains(n)).cloned());
        Expr {
            source: format!("mix({}, {}, {s:?})", a.source, b.source),
            code,
            max_stack: a.max_stack.max(b.max_stack + 1),
            affine,
            uses: [a.uses[0] || b.uses[0], a.uses[1] || b.uses[1], a.uses[2] || b.uses[2]],
            constants_used,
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

    /// The constants used (every name other than x, y, z and the functions): built-in ones
    /// such as `pi` and the caller's such as `R`, each once, in the order the source first
    /// mentions them. A blend uses those of both of its expressions.
    ///
    /// Like [`uses`](Expr::uses), this is what the source mentions, before folding:
    /// `0*t` still uses `t`.
    #[must_use]
    pub fn constants_used(&self) -> &[String] {
        &self.constants_used
    }

    /// Whether the source mentions the constant `name` (see [`constants_used`](Expr::constants_used)).
    #[must_use]
    pub fn uses_constant(&self, name: &str) -> bool {
        self.constants_used.iter().any(|n| n == name)
    }
}

impl fmt::Display for Expr {
    /// Prints the source text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)
    }
}
