//! Paths into a scene document, the targets of tracks: `key.upper.position`, `key[0].radius`,
//! `textures.slices.period`, `light[1].color`, `morph[0].key.torus.radius`.
//!
//! A path is a list of segments separated by `.`; a segment is a field name, optionally
//! followed by `[index]`. After a field holding an array of tables, a plain segment picks the
//! element whose `name` it is. Resolution turns a path into concrete steps (fields and
//! indices) against one document; the last field may be absent (a track may set a property the
//! file leaves at its default).

use std::fmt;

use serde_json::Value;

/// One concrete step into a document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// A field of a table.
    Field(String),
    /// An element of an array.
    Index(usize),
}

/// A resolved path: the concrete steps from the document root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DocPath(pub Vec<Step>);

impl fmt::Display for DocPath {
    /// As serde error paths are written: `key[1].position`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Step::Field(n) if i == 0 => write!(f, "{n}")?,
                Step::Field(n) => write!(f, ".{n}")?,
                Step::Index(k) => write!(f, "[{k}]")?,
            }
        }
        Ok(())
    }
}

impl DocPath {
    /// The name of the last field (`position` for `key[1].position`).
    #[must_use]
    pub fn last_field(&self) -> Option<&str> {
        self.0.iter().rev().find_map(|s| match s {
            Step::Field(n) => Some(n.as_str()),
            Step::Index(_) => None,
        })
    }

    /// The value at this path, if present.
    #[must_use]
    pub fn get<'a>(&self, doc: &'a Value) -> Option<&'a Value> {
        let mut v = doc;
        for s in &self.0 {
            v = match s {
                Step::Field(n) => v.get(n)?,
                Step::Index(k) => v.get(*k)?,
            };
        }
        Some(v)
    }

    /// Set the value at this path, creating the last field if absent. The parents must exist
    /// (they did when the path was resolved, and tracks only write numbers).
    pub fn set(&self, doc: &mut Value, value: Value) -> Result<(), String> {
        let (last, parents) = self.0.split_last().ok_or("empty path")?;
        let mut v = doc;
        for s in parents {
            v = match s {
                Step::Field(n) => v.get_mut(n),
                Step::Index(k) => v.get_mut(*k),
            }
            .ok_or_else(|| format!("`{self}` does not exist"))?;
        }
        match last {
            Step::Field(n) => {
                let table =
                    v.as_object_mut().ok_or_else(|| format!("`{self}`: the parent is not a table"))?;
                table.insert(n.clone(), value);
            }
            Step::Index(k) => {
                let slot = v.get_mut(*k).ok_or_else(|| format!("`{self}` does not exist"))?;
                *slot = value;
            }
        }
        Ok(())
    }
}

/// A path as written, parsed into segments but not yet resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Path {
    segments: Vec<(String, Vec<usize>)>,
}

impl Path {
    /// Parse `key.upper.position`, `light[0].color`, `morph[1].key[2].radius`.
    pub fn parse(src: &str) -> Result<Path, String> {
        if src.trim().is_empty() {
            return Err("the target is empty; write a path such as `key.upper.position`".into());
        }
        let mut segments = Vec::new();
        for part in src.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            let valid = !name.is_empty()
                && name.chars().all(|c| c.is_alphanumeric() || c == '_' || c == '-')
                && !name.starts_with(|c: char| c.is_ascii_digit());
            if !valid {
                return Err(format!(
                    "`{src}`: `{part}` is not a field name; a path is names separated by `.`, each \
                     optionally followed by [index], e.g. `key.upper.position` or `light[0].color`"
                ));
            }
            let mut indices = Vec::new();
            while !rest.is_empty() {
                let close = rest.find(']').ok_or_else(|| format!("`{src}`: `[` without `]` in `{part}`"))?;
                let n: usize = rest[1..close].trim().parse().map_err(|_| {
                    format!("`{src}`: `{}` is not an index (a whole number from 0)", &rest[..=close])
                })?;
                indices.push(n);
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return Err(format!("`{src}`: unexpected `{rest}` after an index"));
                }
            }
            segments.push((name.to_string(), indices));
        }
        Ok(Path { segments })
    }

    /// The concrete steps of this path in `doc`; names pick array elements by their `name`.
    pub fn resolve(&self, doc: &Value) -> Result<DocPath, String> {
        let mut steps = Vec::new();
        let mut v = Some(doc);
        let n = self.segments.len();
        for (i, (name, indices)) in self.segments.iter().enumerate() {
            let last = i + 1 == n && indices.is_empty();
            let here = DocPath(steps.clone());
            let cur = v.ok_or_else(|| format!("`{here}` does not exist"))?;
            match cur {
                Value::Object(map) => {
                    steps.push(Step::Field(name.clone()));
                    v = map.get(name);
                    if v.is_none() && !last {
                        let hint = crate::math::suggest::nearest(name, map.keys().map(String::as_str))
                            .map(|best| format!("; did you mean `{best}`?"))
                            .unwrap_or_default();
                        return Err(format!("`{}` does not exist in the scene{hint}", DocPath(steps)));
                    }
                }
                Value::Array(items) => {
                    // A name picks the element with that `name`.
                    let k = items
                        .iter()
                        .position(|e| e.get("name").and_then(Value::as_str) == Some(name.as_str()))
                        .ok_or_else(|| {
                            let names: Vec<String> = items
                                .iter()
                                .filter_map(|e| e.get("name").and_then(Value::as_str))
                                .map(|s| format!("`{s}`"))
                                .collect();
                            format!(
                                "no element of `{here}` is named `{name}` ({})",
                                if names.is_empty() {
                                    "none has a name; use an index such as [0]".to_string()
                                } else {
                                    format!("the names are {}", names.join(", "))
                                }
                            )
                        })?;
                    steps.push(Step::Index(k));
                    v = items.get(k);
                }
                _ => return Err(format!("`{here}` is a value, not a table: `{name}` cannot be inside it")),
            }
            for &k in indices {
                let here = DocPath(steps.clone());
                let items = v.and_then(Value::as_array).ok_or_else(|| format!("`{here}` is not an array"))?;
                if k >= items.len() {
                    return Err(format!("`{here}` has {} elements; [{k}] is out of range", items.len()));
                }
                steps.push(Step::Index(k));
                v = items.get(k);
            }
        }
        Ok(DocPath(steps))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_pick_elements_and_missing_last_fields_are_allowed() {
        let doc =
            json!({ "key": [{ "name": "a", "radius": 1 }, { "name": "b", "radius": 2 }], "magic": 0.5 });
        let p = Path::parse("key.b.radius").unwrap().resolve(&doc).unwrap();
        assert_eq!(p.to_string(), "key[1].radius");
        assert_eq!(p.get(&doc), Some(&json!(2)));
        let q = Path::parse("key[0].rotation").unwrap().resolve(&doc).unwrap();
        assert_eq!(q.get(&doc), None);
        let mut d = doc.clone();
        q.set(&mut d, json!([0, 90, 0])).unwrap();
        assert_eq!(d["key"][0]["rotation"], json!([0, 90, 0]));
        assert_eq!(Path::parse("magic").unwrap().resolve(&doc).unwrap().to_string(), "magic");
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let doc = json!({ "key": [{ "name": "a" }], "camera": { "fov": 30 } });
        let e = Path::parse("key.c.radius").unwrap().resolve(&doc).unwrap_err();
        assert!(e.contains("no element of `key` is named `c`") && e.contains("`a`"), "{e}");
        let e = Path::parse("key[3].radius").unwrap().resolve(&doc).unwrap_err();
        assert!(e.contains("1 elements; [3] is out of range"), "{e}");
        let e = Path::parse("light.a.color").unwrap().resolve(&doc).unwrap_err();
        assert!(e.contains("`light` does not exist"), "{e}");
        let e = Path::parse("camera.fov.x").unwrap().resolve(&doc).unwrap_err();
        assert!(e.contains("is a value"), "{e}");
        assert!(Path::parse("key..radius").is_err());
        assert!(Path::parse("key[x].radius").is_err());
        assert!(Path::parse("").is_err());
    }
}
