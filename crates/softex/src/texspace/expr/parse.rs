//! The recursive-descent parser (the grammar is in the [module documentation](super)): it
//! resolves names, checks calls against [`FUNCTIONS`], builds the folded tree, and writes the
//! messages for everything it rejects.

use std::f64::consts::{E, PI, TAU};

use super::fold::Builder;
use super::lex::{Tok, Token};
use super::ops::{find_function, BinOp, Func, UnOp, FUNCTIONS};
use super::{ExprError, MAX_EXPR_DEPTH};
use crate::math::suggest::did_you_mean;

/// The variables, in the order of a point's coordinates.
const VARIABLES: [&str; 3] = ["x", "y", "z"];
/// The built-in constants.
const BUILTIN_CONSTANTS: [(&str, f64); 3] = [("pi", PI), ("tau", TAU), ("e", E)];

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A parsed expression: the folded tree, its root, and the names its source mentions.
pub(super) struct Tree {
    /// The folded tree, with the affine form of each node.
    pub(super) builder: Builder,
    /// The id of the root node in `builder`.
    pub(super) root: usize,
    /// Which of x, y, z the source mentions.
    pub(super) uses: [bool; 3],
    /// The constants the source mentions, built-in or the caller's, each once, in the order
    /// of their first mention.
    pub(super) constants_used: Vec<String>,
}

/// Parse `toks` (from [`lex`](super::lex::lex)) with the caller's extra `constants`, which
/// [`check_constants`] has accepted.
pub(super) fn parse(toks: Vec<Token>, constants: &[(&str, f64)]) -> Result<Tree, ExprError> {
    if toks.len() == 1 {
        return Err(ExprError::new(1, 1, "expected an expression, e.g. `x` or `y - 1.5`"));
    }
    let mut p = Parser {
        toks,
        pos: 0,
        constants,
        b: Builder::default(),
        uses: [false; 3],
        constants_used: Vec::new(),
    };
    let root = p.parse_sum(0)?;
    p.expect_end()?;
    Ok(Tree { builder: p.b, root, uses: p.uses, constants_used: p.constants_used })
}

struct Parser<'a> {
    toks: Vec<Token>,
    pos: usize,
    constants: &'a [(&'a str, f64)],
    b: Builder,
    uses: [bool; 3],
    constants_used: Vec<String>,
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

    /// After the whole expression: the end, or an error about what follows it.
    fn expect_end(&self) -> Result<(), ExprError> {
        match self.kind() {
            Tok::End => Ok(()),
            Tok::RParen => Err(self.err_at(self.pos, "unmatched `)`: there is no `(` for it to close")),
            k => {
                let hint = if matches!(k, Tok::Num(_) | Tok::Name | Tok::LParen) {
                    " (there is no implicit multiplication: write `2*x`, not `2 x`)"
                } else {
                    ""
                };
                Err(self.err_at(
                    self.pos,
                    format!(
                        "expected an operator or end of expression, found {}{hint}",
                        self.toks[self.pos].describe()
                    ),
                ))
            }
        }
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
            if !self.constants_used.iter().any(|u| u == name) {
                self.constants_used.push(name.to_owned());
            }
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

/// Check the caller's extra constants: a bad one is a bug in the calling program, reported
/// at column 1.
pub(super) fn check_constants(constants: &[(&str, f64)]) -> Result<(), ExprError> {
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
