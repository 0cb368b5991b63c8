//! Finding the text of a value from its field path (`textures.stone.by`, `key[2].fhc[1]`), for
//! errors found after a scene has been read (texture references, cycles).

use toml::de::{DeArray, DeTable, DeValue};

use super::error::Spot;
use super::SceneSyntax;

/// Path segments: `a.b[2].c` → `[Key(a), Key(b), Index(2), Key(c)]`.
#[derive(Debug, PartialEq)]
enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(path: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
        if !name.is_empty() {
            out.push(Seg::Key(name));
        }
        for idx in rest.split('[') {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                out.push(Seg::Index(i));
            }
        }
    }
    out
}

/// The span of the value at `path`, or of its nearest existing ancestor.
pub(crate) fn locate(src: &str, format: SceneSyntax, path: &str) -> Option<Spot> {
    let segs = segments(path);
    let range = match format {
        SceneSyntax::Toml => locate_toml(src, &segs)?,
        SceneSyntax::Json => locate_json(src, &segs)?,
    };
    let text = src.get(range.clone())?;
    Some(Spot { start: range.start, len_chars: text.lines().next().unwrap_or("").chars().count().max(1) })
}

fn locate_toml(src: &str, segs: &[Seg<'_>]) -> Option<std::ops::Range<usize>> {
    let root = DeTable::parse(src).ok()?;
    let mut span = root.span();
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut array: Option<&DeArray<'_>> = None;
    for seg in segs {
        let value = match (seg, table, array) {
            (Seg::Key(k), Some(t), _) => t.iter().find(|(name, _)| name.get_ref() == k).map(|(_, v)| v),
            (Seg::Index(i), _, Some(a)) => a.get(*i),
            _ => None,
        };
        let Some(value) = value else { break };
        span = value.span();
        (table, array) = match value.get_ref() {
            DeValue::Table(t) => (Some(t), None),
            DeValue::Array(a) => (None, Some(a)),
            _ => (None, None),
        };
    }
    Some(span)
}

/// A minimal JSON walker: byte ranges of values, following object keys and array indices.
fn locate_json(src: &str, segs: &[Seg<'_>]) -> Option<std::ops::Range<usize>> {
    let b = src.as_bytes();
    let mut pos = skip_ws(b, 0);
    let mut best = pos..value_end(b, pos)?;
    for seg in segs {
        let found = match seg {
            Seg::Key(k) => object_member(src, pos, k),
            Seg::Index(i) => array_element(b, pos, *i),
        };
        let Some(start) = found else { break };
        pos = start;
        best = start..value_end(b, start)?;
    }
    Some(best)
}

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// End (exclusive) of the JSON value starting at `i`.
fn value_end(b: &[u8], i: usize) -> Option<usize> {
    match *b.get(i)? {
        b'"' => {
            let mut j = i + 1;
            while j < b.len() {
                match b[j] {
                    b'\\' => j += 2,
                    b'"' => return Some(j + 1),
                    _ => j += 1,
                }
            }
            None
        }
        b'{' | b'[' => {
            let mut depth = 0usize;
            let mut j = i;
            while j < b.len() {
                match b[j] {
                    b'"' => {
                        j = value_end(b, j)?;
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return Some(j + 1);
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
            None
        }
        _ => {
            let mut j = i;
            while j < b.len() && !matches!(b[j], b',' | b'}' | b']') && !b[j].is_ascii_whitespace() {
                j += 1;
            }
            Some(j)
        }
    }
}

fn object_member(src: &str, i: usize, key: &str) -> Option<usize> {
    let b = src.as_bytes();
    if b.get(i) != Some(&b'{') {
        return None;
    }
    let mut j = skip_ws(b, i + 1);
    while j < b.len() && b[j] == b'"' {
        let kend = value_end(b, j)?;
        let name: String = serde_json::from_str(&src[j..kend]).ok()?;
        let colon = skip_ws(b, kend);
        if b.get(colon) != Some(&b':') {
            return None;
        }
        let v = skip_ws(b, colon + 1);
        if name == key {
            return Some(v);
        }
        let vend = value_end(b, v)?;
        j = skip_ws(b, vend);
        if b.get(j) == Some(&b',') {
            j = skip_ws(b, j + 1);
        }
    }
    None
}

fn array_element(b: &[u8], i: usize, n: usize) -> Option<usize> {
    if b.get(i) != Some(&b'[') {
        return None;
    }
    let mut j = skip_ws(b, i + 1);
    for k in 0.. {
        if j >= b.len() || b[j] == b']' {
            return None;
        }
        if k == n {
            return Some(j);
        }
        j = skip_ws(b, value_end(b, j)?);
        if b.get(j) == Some(&b',') {
            j = skip_ws(b, j + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text<'a>(src: &'a str, format: SceneSyntax, path: &str) -> &'a str {
        let s = locate(src, format, path).unwrap();
        let end = src[s.start..].char_indices().nth(s.len_chars).map_or(src.len(), |(i, _)| s.start + i);
        &src[s.start..end]
    }

    #[test]
    fn finds_values_by_path() {
        let toml = "[textures.stone]\ntype = \"mix\"\nby = \"grian\"\n[[key]]\nposition = [0, 1, 2]\n";
        assert_eq!(text(toml, SceneSyntax::Toml, "textures.stone.by"), "\"grian\"");
        assert_eq!(text(toml, SceneSyntax::Toml, "key[0].position[2]"), "2");
        let json =
            r#"{"textures": {"stone": {"type": "mix", "by": "grian"}}, "key": [{"position": [0, 1, 2]}]}"#;
        assert_eq!(text(json, SceneSyntax::Json, "textures.stone.by"), "\"grian\"");
        assert_eq!(text(json, SceneSyntax::Json, "key[0].position[1]"), "1");
        // A missing leaf falls back to its parent.
        assert!(text(json, SceneSyntax::Json, "textures.stone.nope").starts_with("{\"type\""));
    }
}
