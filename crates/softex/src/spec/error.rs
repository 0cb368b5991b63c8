//! Scene errors with file, line, column, the field's path and what is allowed.

use std::fmt;

use super::key::EXPR_COL_MARK;
use crate::de::ELEMENT_MARK;

/// A scene that could not be read: where, which field, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The file name (or `<default scene>`, `<stdin>`) as given by the caller.
    pub origin: String,
    /// 1-based line of the offending text (0 when unknown).
    pub line: usize,
    /// 1-based column, in chars (0 when unknown).
    pub column: usize,
    /// The field, e.g. `key[1].radius` (empty for the whole document).
    pub path: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The offending source line, cut to a window around the column when it is long.
    pub snippet: Option<Box<ErrorSnippet>>,
}

/// The part of the offending source line an error shows, and what to underline in it.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSnippet {
    /// The line, or a window of about 100 chars of it marked with `…` where cut.
    pub text: String,
    /// 0-based char offset in `text` of the first offending char.
    pub caret: usize,
    /// How many chars to underline from `caret` (at least 1).
    pub len: usize,
}

impl std::error::Error for SceneError {}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.origin)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        write!(f, ": error: ")?;
        if !self.path.is_empty() {
            write!(f, "in `{}`: ", self.path)?;
        }
        write!(f, "{}", self.message)?;
        if let Some(s) = &self.snippet {
            let n = self.line.to_string();
            let pad = " ".repeat(n.len());
            write!(
                f,
                "\n{pad} |\n{n} | {}\n{pad} | {}{}",
                s.text,
                " ".repeat(s.caret),
                "^".repeat(s.len.max(1))
            )?;
        }
        Ok(())
    }
}

/// Location of the error inside the source, in bytes, and how many chars to underline.
pub(crate) struct Spot {
    pub start: usize,
    pub len_chars: usize,
}

impl SceneError {
    /// Build from a raw message, the field path and a byte position in `src`.
    pub(crate) fn at(origin: &str, src: &str, path: String, raw: &str, spot: Option<Spot>) -> SceneError {
        let (message, expr) = split_expr_mark(raw);
        let (message, element) = split_element_mark(&message);
        // User text quoted in the message (a value, an expression) is clipped, like the snippet.
        let message = crate::math::text::clip_quoted(&improve_message(&message));
        // The error is about one element of the array at `spot`: from the marker, or from the
        // path's last `[i]` (TOML reports errors inside arrays at the array).
        let element = element.or_else(|| {
            path.strip_suffix(']').and_then(|p| p.rsplit_once('[')).and_then(|(_, i)| i.parse().ok())
        });
        let (mut line, mut column, mut snippet) = (0, 0, None);
        if let Some(mut spot) = spot {
            if let Some(i) = element {
                if let Some((start, len)) = array_element(src, spot.start, i) {
                    spot = Spot { start, len_chars: len };
                }
            }
            // Inside a plain one-line string, point at the expression's own column.
            if let Some((col, len)) = expr {
                if let Some(off) = string_char_offset(src, spot.start, col - 1) {
                    spot.start = off;
                    spot.len_chars = len;
                }
            }
            let mut start = spot.start.min(src.len());
            while !src.is_char_boundary(start) {
                start -= 1;
            }
            let line_start = src[..start].rfind('\n').map_or(0, |i| i + 1);
            let line_end = src[start..].find('\n').map_or(src.len(), |i| start + i);
            line = src[..start].matches('\n').count() + 1;
            column = src[line_start..start].chars().count() + 1;
            let full = src[line_start..line_end].trim_end_matches('\r');
            let (text, caret, len) = crate::math::text::window(full, column - 1, spot.len_chars);
            snippet = Some(Box::new(ErrorSnippet { text, caret, len }));
        }
        SceneError { origin: origin.to_string(), line, column, path: clean_path(&path), message, snippet }
    }
}

fn clean_path(p: &str) -> String {
    // serde_path_to_error writes `?` for a segment it could not name (e.g. inside a syntax error).
    let p = p.trim_end_matches(".?").trim_end_matches('?').trim_end_matches('.');
    if p == "." {
        String::new()
    } else {
        p.to_string()
    }
}

/// Remove the expression-column marker, returning it.
fn split_expr_mark(raw: &str) -> (String, Option<(usize, usize)>) {
    let Some(i) = raw.find(EXPR_COL_MARK) else {
        return (raw.to_string(), None);
    };
    let rest = &raw[i + EXPR_COL_MARK.len()..];
    let Some(end) = rest.find('@') else {
        return (raw.to_string(), None);
    };
    let mut it = rest[..end].split(",len=");
    let col = it.next().and_then(|c| c.parse::<usize>().ok());
    let len = it.next().and_then(|c| c.parse::<usize>().ok());
    let message = format!("{}{}", &raw[..i], &rest[end + 1..]);
    match (col, len) {
        (Some(c), Some(l)) if c >= 1 => (message, Some((c, l))),
        _ => (message, None),
    }
}

/// Remove the element marker, returning the element index it names.
fn split_element_mark(raw: &str) -> (String, Option<usize>) {
    let Some(i) = raw.find(ELEMENT_MARK) else {
        return (raw.to_string(), None);
    };
    let rest = &raw[i + ELEMENT_MARK.len()..];
    let Some(end) = rest.find('@') else {
        return (raw.to_string(), None);
    };
    (format!("{}{}", &raw[..i], &rest[end + 1..]), rest[..end].parse().ok())
}

/// Byte range (start, length in chars) of element `n` of the TOML or JSON array whose `[` is at
/// byte `start`, scanning strings, nested arrays and tables, and comments.
fn array_element(src: &str, start: usize, n: usize) -> Option<(usize, usize)> {
    let rest = src.get(start..)?;
    if !rest.starts_with('[') {
        return None;
    }
    let b = rest.as_bytes();
    let (mut depth, mut index, mut i) = (0usize, 0usize, 0usize);
    let mut elem_start: Option<usize> = None;
    while i < b.len() {
        let c = b[i];
        match c {
            b'"' | b'\'' => {
                if depth == 1 && index == n && elem_start.is_none() {
                    elem_start = Some(i);
                }
                let mut j = i + 1;
                while j < b.len() && b[j] != c {
                    if c == b'"' && b[j] == b'\\' {
                        j += 1;
                    }
                    j += 1;
                }
                i = j;
            }
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'[' | b'{' => {
                if depth == 1 && index == n && elem_start.is_none() {
                    elem_start = Some(i);
                }
                depth += 1;
            }
            b']' | b'}' | b',' => {
                if depth == 1 && index == n {
                    let s = elem_start?;
                    let text = rest[s..i].trim_end();
                    return Some((start + s, text.chars().count().max(1)));
                }
                if c == b',' {
                    if depth == 1 {
                        index += 1;
                    }
                } else {
                    depth -= 1;
                    if depth == 0 {
                        return None;
                    }
                }
            }
            c if c.is_ascii_whitespace() => {}
            _ => {
                if depth == 1 && index == n && elem_start.is_none() {
                    elem_start = Some(i);
                }
            }
        }
        i += 1;
    }
    None
}

/// Byte offset of char `n` of the string literal starting at `start`, when the literal is a
/// plain one-line string without escapes (otherwise the caller keeps the literal's start).
fn string_char_offset(src: &str, start: usize, n: usize) -> Option<usize> {
    let rest = src.get(start..)?;
    let quote = rest.chars().next()?;
    if quote != '"' && quote != '\'' {
        return None;
    }
    let body = &rest[1..];
    let close = body.find(quote)?;
    let body = &body[..close];
    if body.contains('\\') || body.contains('\n') || rest[1..].starts_with(quote) {
        return None;
    }
    let off = body.char_indices().nth(n).map_or(body.len(), |(i, _)| i);
    Some(start + 1 + off)
}

/// Reword serde's generic messages: suggest the nearest name, say what types are allowed.
fn improve_message(m: &str) -> String {
    for (what, noun) in [("unknown field `", "field"), ("unknown variant `", "value")] {
        // At the start, or after a context such as "`key[0].positon`: ".
        let Some(at) = m.find(what) else { continue };
        let (context, rest) = (&m[..at], &m[at + what.len()..]);
        let Some(end) = rest.find('`') else { break };
        let bad = &rest[..end];
        let allowed: Vec<&str> = rest[end..].split('`').skip(2).step_by(2).collect();
        let mut out = format!("{context}unknown {noun} `{bad}`");
        if let Some(best) = crate::math::suggest::nearest(bad, allowed.iter().copied()) {
            out += &format!("; did you mean `{best}`?");
        }
        if allowed.is_empty() {
            out += "; no fields are allowed here";
        } else {
            out += &format!(
                " (allowed: {})",
                allowed.iter().map(|a| format!("`{a}`")).collect::<Vec<_>>().join(", ")
            );
        }
        return out;
    }
    if m == "missing field `key`" {
        return "a scene needs at least one key: add a `[[key]]` table with `position` and `radius`".into();
    }
    if let Some(rest) = m.strip_prefix("missing field `") {
        return format!("missing required field `{rest}");
    }
    m.replace("expected f64", "expected a number").replace("expected a sequence", "expected an array")
}

/// For JSON, whose errors sit just after the offending value: the start of that value.
pub(crate) fn json_value_start(src: &str, end: usize) -> Spot {
    let b = src.as_bytes();
    let mut i = end.min(b.len());
    // serde_json may have read past the separator that follows the value.
    while i > 0 && ((b[i - 1] as char).is_ascii_whitespace() || b[i - 1] == b',') {
        i -= 1;
    }
    let stop = i;
    if i == 0 {
        return Spot { start: 0, len_chars: 1 };
    }
    match b[i - 1] {
        b'"' => {
            // Back to the opening quote, skipping escaped quotes.
            let mut j = i - 1;
            while j > 0 {
                j -= 1;
                if b[j] == b'"' && (j == 0 || b[j - 1] != b'\\') {
                    break;
                }
            }
            i = j;
        }
        b']' | b'}' => {
            let (open, close) = if b[i - 1] == b']' { (b'[', b']') } else { (b'{', b'}') };
            let mut depth = 0usize;
            let mut j = i;
            while j > 0 {
                j -= 1;
                if b[j] == close {
                    depth += 1;
                } else if b[j] == open {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
            }
            i = j;
        }
        _ => {
            while i > 0 && matches!(b[i - 1], b'0'..=b'9' | b'a'..=b'z' | b'A'..=b'Z' | b'.' | b'+' | b'-') {
                i -= 1;
            }
        }
    }
    let len = src.get(i..stop).map_or(1, |s| s.lines().next().unwrap_or("").chars().count());
    Spot { start: i, len_chars: len.max(1) }
}
