//! Where each key's `position` is written in a TOML scene, so that dragging a key's handle can
//! rewrite just that value and leave the rest of the text (comments, layout) as it was.

use serde::{Deserialize, Serialize};

/// One `[[key]]` of the file: its name, its `position` and where that value is written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeySource {
    /// The key's `name`, if it has one.
    pub name: Option<String>,
    /// The `position` as written.
    pub position: [f64; 3],
    /// Start of the `position` value (`[x, y, z]`) in the text, in UTF-16 code units (the
    /// offsets of a JavaScript string and of the editor).
    pub start: usize,
    /// End of the value (exclusive), in UTF-16 code units.
    pub end: usize,
}

#[derive(Deserialize)]
struct Doc {
    #[serde(default)]
    key: Vec<KeyEntry>,
}

#[derive(Deserialize)]
struct KeyEntry {
    #[serde(default)]
    name: Option<String>,
    position: toml::Spanned<[f64; 3]>,
}

/// The keys of a valid TOML scene in file order; empty when the text does not have the
/// shape (the scene reader has the last word on validity, this only finds text to edit).
#[must_use]
pub fn key_sources(src: &str) -> Vec<KeySource> {
    let Ok(doc) = toml::from_str::<Doc>(src) else { return Vec::new() };
    doc.key
        .into_iter()
        .map(|k| {
            let span = k.position.span();
            KeySource {
                name: k.name,
                position: *k.position.get_ref(),
                start: utf16_len(&src[..span.start]),
                end: utf16_len(&src[..span.end]),
            }
        })
        .collect()
}

fn utf16_len(s: &str) -> usize {
    s.chars().map(char::len_utf16).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_each_position_value_in_utf16_offsets() {
        let src = "# ünïcode → ok\nmagic = 0.5\n[[key]]\nname = \"a\"\nposition = [0, 1.5, -2]  # here\nradius = 1\n\n[[key]]\nradius = 2\nposition=[1.0,2.0,3.0]\n";
        let keys = key_sources(src);
        assert_eq!(keys.len(), 2);
        let utf16: Vec<u16> = src.encode_utf16().collect();
        let text = |k: &KeySource| String::from_utf16(&utf16[k.start..k.end]).unwrap();
        assert_eq!(text(&keys[0]), "[0, 1.5, -2]");
        assert_eq!(keys[0].position, [0.0, 1.5, -2.0]);
        assert_eq!(keys[0].name.as_deref(), Some("a"));
        assert_eq!(text(&keys[1]), "[1.0,2.0,3.0]");
        assert_eq!(keys[1].name, None);
    }

    #[test]
    fn broken_text_has_no_sources() {
        assert!(key_sources("[[key]]\nposition = [0, 0").is_empty());
    }
}
