//! The lexer: tokens with their columns, number lexing, and the hints for characters that
//! are not part of the language (`=`, `×`, `−`, ...).

use super::ExprError;

/// The kind of a token; a number carries its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Tok {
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

/// One token and where it stands in the source.
#[derive(Debug, Clone)]
pub(super) struct Token {
    pub(super) kind: Tok,
    pub(super) text: String,
    /// 1-based char column.
    pub(super) col: usize,
    /// Length in chars.
    pub(super) len: usize,
}

impl Token {
    /// The token as messages name it, e.g. "number `1.5`".
    pub(super) fn describe(&self) -> String {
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

/// Split `chars` into tokens, ending with [`Tok::End`] one column past the last character.
pub(super) fn lex(chars: &[char]) -> Result<Vec<Token>, ExprError> {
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
