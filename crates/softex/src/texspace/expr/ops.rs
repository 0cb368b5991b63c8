//! The operations of `fhc` expressions and the table of functions: the one place to add a
//! function. The parser, the folder and the stack machine read [`FUNCTIONS`] and the
//! `apply` methods; beyond a few exact identities of the operators (and `mix` with a constant
//! weight, which stays affine), none of them knows an individual function.
//!
//! To add a function: give it a variant of [`UnOp`], [`BinOp`] or [`TerOp`] (by its arity)
//! with an arm in that type's `apply`, and one line in the `functions!` list below, which also
//! writes its row of the documentation's table. A function that is only another name for an
//! existing operation (like `log` for `ln`) needs the line alone.

/// Operations of one operand: the functions of one argument, plus `Neg` and `Square` from the
/// operators `-a` and `a^2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum UnOp {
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
    pub(super) fn apply(self, a: f64) -> f64 {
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

/// Operations of two operands: the arithmetic operators and the functions of two arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum BinOp {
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
    pub(super) fn apply(self, a: f64, b: f64) -> f64 {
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

/// Operations of three operands: the functions of three arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum TerOp {
    Clamp,
    Mix,
    Smoothstep,
}

impl TerOp {
    #[inline]
    pub(super) fn apply(self, a: f64, b: f64, c: f64) -> f64 {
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

/// How a function's arguments become operations.
#[derive(Debug, Clone, Copy)]
pub(super) enum Func {
    Un(UnOp),
    Bin(BinOp),
    Ter(TerOp),
    /// Two or more arguments, folded left with the binary operation.
    Many(BinOp),
}

/// Declares [`FUNCTIONS`] and `functions_doc!()`, the documentation's table of them, from one
/// list, so that the documented functions are exactly the accepted ones.
macro_rules! functions {
    ($($name:literal => $func:expr, $sig:literal, $meaning:literal;)*) => {
        /// Functions, in the order messages list them: name, what a call computes, and the
        /// signature shown in messages.
        pub(super) const FUNCTIONS: &[(&str, Func, &str)] = &[$(($name, $func, $sig)),*];

        /// The Markdown table of [`FUNCTIONS`], for the module documentation.
        macro_rules! functions_doc {
            () => {
                concat!("| function | meaning |\n|---|---|\n", $("| `", $sig, "` | ", $meaning, " |\n",)*)
            };
        }
        pub(super) use functions_doc;
    };
}

functions! {
    "sin" => Func::Un(UnOp::Sin), "sin(x)", "sine, in radians";
    "cos" => Func::Un(UnOp::Cos), "cos(x)", "cosine, in radians";
    "tan" => Func::Un(UnOp::Tan), "tan(x)", "tangent, in radians";
    "asin" => Func::Un(UnOp::Asin), "asin(x)", "arcsine, in radians";
    "acos" => Func::Un(UnOp::Acos), "acos(x)", "arccosine, in radians";
    "atan" => Func::Un(UnOp::Atan), "atan(x)", "arctangent, in radians";
    "sinh" => Func::Un(UnOp::Sinh), "sinh(x)", "hyperbolic sine";
    "cosh" => Func::Un(UnOp::Cosh), "cosh(x)", "hyperbolic cosine";
    "tanh" => Func::Un(UnOp::Tanh), "tanh(x)", "hyperbolic tangent";
    "exp" => Func::Un(UnOp::Exp), "exp(x)", "exponential, `e^x`";
    "ln" => Func::Un(UnOp::Ln), "ln(x)", "natural logarithm";
    "log" => Func::Un(UnOp::Ln), "log(x)", "same as `ln(x)`";
    "log2" => Func::Un(UnOp::Log2), "log2(x)", "base-2 logarithm";
    "log10" => Func::Un(UnOp::Log10), "log10(x)", "base-10 logarithm";
    "sqrt" => Func::Un(UnOp::Sqrt), "sqrt(x)", "square root";
    "cbrt" => Func::Un(UnOp::Cbrt), "cbrt(x)", "cube root";
    "abs" => Func::Un(UnOp::Abs), "abs(x)", "absolute value";
    "sign" => Func::Un(UnOp::Sign), "sign(x)", "sign: `-1`, `0` or `1` (and `sign(-0) = -0`)";
    "floor" => Func::Un(UnOp::Floor), "floor(x)", "rounding down";
    "ceil" => Func::Un(UnOp::Ceil), "ceil(x)", "rounding up";
    "round" => Func::Un(UnOp::Round), "round(x)", "rounding to nearest, halves away from zero";
    "fract" => Func::Un(UnOp::Fract), "fract(x)", "`x - floor(x)`";
    "atan2" => Func::Bin(BinOp::Atan2), "atan2(y, x)", "angle of the point `(x, y)`";
    "pow" => Func::Bin(BinOp::Pow), "pow(a, b)", "same as `a ^ b`";
    "min" => Func::Many(BinOp::Min), "min(a, b, ...)", "smallest of two or more arguments";
    "max" => Func::Many(BinOp::Max), "max(a, b, ...)", "largest of two or more arguments";
    "mod" => Func::Bin(BinOp::Mod), "mod(a, b)", "same as `a % b`";
    "step" => Func::Bin(BinOp::Step), "step(edge, x)", "`0` if `x < edge`, else `1`";
    "hypot" => Func::Bin(BinOp::Hypot), "hypot(a, b)", "`sqrt(a^2 + b^2)` without overflow";
    "clamp" => Func::Ter(TerOp::Clamp), "clamp(x, lo, hi)", "`min(max(x, lo), hi)`";
    "mix" => Func::Ter(TerOp::Mix), "mix(a, b, t)", "`a*(1 - t) + b*t`";
    "smoothstep" => Func::Ter(TerOp::Smoothstep), "smoothstep(e0, e1, x)",
        "`t*t*(3 - 2*t)` with `t = clamp((x - e0)/(e1 - e0), 0, 1)`";
}

/// The function called `name`, and its signature for messages.
pub(super) fn find_function(name: &str) -> Option<(Func, &'static str)> {
    FUNCTIONS.iter().find(|f| f.0 == name).map(|&(_, func, sig)| (func, sig))
}
