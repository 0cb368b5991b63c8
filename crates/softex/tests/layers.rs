//! The core's layers, enforced: every module imports only from strictly lower layers or from
//! inside its own subtree, no file reaches its parent's parent (`super::super`), and no two
//! files import each other, directly or through others (no cycles). ARCHITECTURE.md draws the
//! same diagram; this test is what keeps it true.
//!
//! The check reads the source: every path that starts with `crate::`, `super::` or `self::`
//! (in `use` items and in code), and the children a `mod.rs` names, resolved to the file that
//! defines the module they reach. Test modules (`#[cfg(test)] mod … { … }`) are left out: tests
//! may look at anything.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The layer of each top-level module, lowest first. A module may use only modules of a
/// strictly lower layer (and itself).
const LAYERS: &[(&str, u32)] = &[
    ("math", 0),
    ("de", 0),
    ("par", 0),
    ("texspace", 1),
    ("model", 2),
    ("texture", 2),
    ("mesh", 3),
    ("camera", 4),
    ("shading", 4),
    ("export", 4),
    ("scene", 5),
    ("render", 6),
    ("spec", 7),
    ("anim", 8),
];

/// Folders whose files may use each other in a cycle, and why. Nothing else may.
const CYCLES_ALLOWED: &[(&str, &str)] = &[(
    "texture",
    "a texture tree is recursive: a node's definition names `TextureRef`, which holds a \
     `TextureDef`, the table of every node; the cycle stays inside texture/",
)];

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`, as module paths (`["render", "raster", "gbuffer"]`; `mod.rs`
/// and `lib.rs` name their folder's module) with their text.
fn modules(dir: &Path, prefix: &[String], out: &mut BTreeMap<Vec<String>, String>) {
    let mut entries: Vec<_> = fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            let mut next = prefix.to_vec();
            next.push(name);
            modules(&p, &next, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let mut module = prefix.to_vec();
            if name != "mod" && name != "lib" {
                module.push(name);
            }
            out.insert(module, fs::read_to_string(&p).unwrap());
        }
    }
}

/// `text` without comments, string literals and `#[cfg(test)]` inline modules.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            let end = text[i + 2..].find("*/").map_or(b.len(), |e| i + 2 + e + 2);
            i = end;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i..].starts_with(b"r#\"") {
            let end = text[i + 3..].find("\"#").map_or(b.len(), |e| i + 3 + e + 2);
            i = end;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && i + 2 < b.len() && (b[i + 2] == b'\'' || b[i + 1] == b'\\') {
            // A char literal ('x' or '\n'); lifetimes ('a) pass through.
            let end = text[i + 1..].find('\'').map_or(b.len(), |e| i + 1 + e + 1);
            i = end;
        } else {
            let c = text[i..].chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    strip_test_modules(&out)
}

fn strip_test_modules(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at + "#[cfg(test)]".len()..];
        let trimmed = after.trim_start();
        let brace = trimmed.find(['{', ';']).unwrap_or(trimmed.len());
        let item = trimmed
            .trim_start_matches("pub(crate) ")
            .trim_start_matches("pub(super) ")
            .trim_start_matches("pub ");
        if item.starts_with("mod ") && trimmed[brace..].starts_with('{') {
            let start = after.len() - trimmed.len() + brace;
            let mut depth = 0;
            let mut end = after.len();
            for (j, c) in after[start..].char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = start + j + 1;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            rest = &after[end..];
        } else {
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

/// Every path a file names: `use` trees expanded (`use crate::{a::b, c}` → `crate::a::b`,
/// `crate::c`), plus `crate::…`/`super::…`/`self::…` paths in code.
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = find_word(rest, "use") {
        let after = &rest[at + 3..];
        let end = after.find(';').unwrap_or(after.len());
        let tree = after[..end].split_whitespace().collect::<Vec<_>>().join(" ");
        expand(&tree, &mut Vec::new(), &mut out);
        rest = &after[end..];
    }
    let bytes = code.as_bytes();
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let i = from + i;
            from = i + start.len();
            if i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_' || bytes[i - 1] == b':')
            {
                continue;
            }
            let seg: String = code[i..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            out.push(seg.split("::").filter(|s| !s.is_empty()).map(str::to_string).collect());
        }
    }
    out
}

fn find_word(s: &str, word: &str) -> Option<usize> {
    let b = s.as_bytes();
    let mut from = 0;
    while let Some(i) = s[from..].find(word) {
        let i = from + i;
        let before_ok = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        let after_ok = b.get(i + word.len()).is_some_and(|c| c.is_ascii_whitespace());
        if before_ok && after_ok {
            return Some(i);
        }
        from = i + word.len();
    }
    None
}

/// Expand one `use` tree (whitespace removed) under `prefix`.
fn expand(tree: &str, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    let tree = tree.trim().trim_start_matches("::");
    if let Some(open) = tree.find('{') {
        let head: Vec<String> =
            tree[..open].split("::").map(str::trim).filter(|s| !s.is_empty()).map(str::to_string).collect();
        let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
        let n = prefix.len();
        prefix.extend(head);
        let mut depth = 0;
        let mut last = 0;
        for (j, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand(&inner[last..j], prefix, out);
                    last = j + 1;
                }
                _ => {}
            }
        }
        expand(&inner[last..], prefix, out);
        prefix.truncate(n);
    } else if !tree.is_empty() {
        let mut p = prefix.clone();
        let body = tree.split(" as ").next().unwrap_or(tree);
        p.extend(body.split("::").map(str::trim).filter(|s| !s.is_empty() && *s != "*").map(str::to_string));
        out.push(p);
    }
}

/// The module file a path reaches, from module `here` (a file's module; `is_dir_module` for
/// `mod.rs`/`lib.rs`, whose `self` is their folder). `None`: outside the crate (`std::…`).
fn resolve(
    path: &[String],
    here: &[String],
    files: &BTreeMap<Vec<String>, String>,
    children: &BTreeSet<String>,
) -> Option<Vec<String>> {
    let (first, tail) = path.split_first()?;
    let mut base: Vec<String> = match first.as_str() {
        "crate" => Vec::new(),
        "self" => here.to_vec(),
        "super" => {
            let mut b = here.to_vec();
            b.pop();
            b
        }
        name if children.contains(name) => {
            let mut b = here.to_vec();
            b.push(name.to_string());
            return Some(deepest(&b, tail, files));
        }
        _ => return None,
    };
    let mut tail = tail;
    while tail.first().is_some_and(|s| s == "super") {
        base.pop();
        tail = &tail[1..];
    }
    Some(deepest(&base, tail, files))
}

/// The longest module path `base ++ tail[..k]` that is a file.
fn deepest(base: &[String], tail: &[String], files: &BTreeMap<Vec<String>, String>) -> Vec<String> {
    let mut best = base.to_vec();
    let mut cur = base.to_vec();
    for seg in tail {
        cur.push(seg.clone());
        if files.contains_key(&cur) {
            best = cur.clone();
        } else {
            break;
        }
    }
    best
}

fn layer(module: &[String]) -> Option<u32> {
    let top = module.first()?;
    Some(LAYERS.iter().find(|(n, _)| n == top).unwrap_or_else(|| panic!("module `{top}` has no layer")).1)
}

/// `mod x;` declarations of a file.
fn declared_children(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let l = line.trim();
        let l = l.strip_prefix("pub(crate) ").or_else(|| l.strip_prefix("pub ")).unwrap_or(l);
        if let Some(name) = l.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
            out.insert(name.trim().to_string());
        }
    }
    out
}

/// What each file re-exports: `pub use a::b::Name` (or `… as Alias`) maps the name it exports
/// to the path it names.
fn reexports(code: &str) -> BTreeMap<String, Vec<String>> {
    let mut out = BTreeMap::new();
    let mut rest = code;
    while let Some(at) = find_word(rest, "use") {
        let before = rest[..at].trim_end();
        let after = &rest[at + 3..];
        let end = after.find(';').unwrap_or(after.len());
        if before.ends_with("pub") || before.ends_with("pub(crate)") {
            let tree = after[..end].split_whitespace().collect::<Vec<_>>().join(" ");
            let mut leaves = Vec::new();
            expand_named(&tree, &mut Vec::new(), &mut leaves);
            for (name, path) in leaves {
                out.insert(name, path);
            }
        }
        rest = &after[end..];
    }
    out
}

/// As [`expand`], keeping the name each leaf is exported as.
fn expand_named(tree: &str, prefix: &mut Vec<String>, out: &mut Vec<(String, Vec<String>)>) {
    let mut paths = Vec::new();
    expand(tree, prefix, &mut paths);
    // `expand` drops aliases; recover them from the leaves' text.
    let aliases: BTreeMap<String, String> = tree
        .split([',', '{', '}'])
        .filter_map(|leaf| leaf.split_once(" as "))
        .map(|(p, a)| (p.trim().rsplit("::").next().unwrap_or("").to_string(), a.trim().to_string()))
        .collect();
    for p in paths {
        if let Some(last) = p.last() {
            let name = aliases.get(last).cloned().unwrap_or_else(|| last.clone());
            out.push((name, p));
        }
    }
}

/// The file that defines what `path` reaches from module `here`: through `resolve`, then
/// through the re-exports of the module it lands in, to the module that defines the item.
fn defining(
    path: &[String],
    here: &[String],
    files: &BTreeMap<Vec<String>, String>,
    children_of: &BTreeMap<Vec<String>, BTreeSet<String>>,
    exports_of: &BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>>,
) -> Option<Vec<String>> {
    let empty = BTreeSet::new();
    let mut target = resolve(path, here, files, children_of.get(here).unwrap_or(&empty))?;
    // The item named after the module the path reached, if any.
    let mut item = item_after(path, here, &target);
    for _ in 0..8 {
        let Some(name) = item.clone() else { break };
        let Some(p) = exports_of.get(&target).and_then(|e| e.get(&name)) else { break };
        let next = resolve(p, &target, files, children_of.get(&target).unwrap_or(&empty))?;
        if next == target {
            break;
        }
        item = item_after(p, &target, &next);
        target = next;
    }
    Some(target)
}

/// In `path` (as written in module `here`), the segment right after the module `target` it
/// resolved to: the item it names there.
fn item_after(path: &[String], here: &[String], target: &[String]) -> Option<String> {
    // Rebuild the absolute form of the path to count how many of its segments `target` took.
    let mut abs: Vec<String> = match path.first()?.as_str() {
        "crate" => Vec::new(),
        "self" => here.to_vec(),
        "super" => here[..here.len().saturating_sub(1)].to_vec(),
        _ => here.to_vec(),
    };
    let skip = usize::from(matches!(path[0].as_str(), "crate" | "self" | "super"));
    for seg in &path[skip..] {
        if seg == "super" {
            abs.pop();
        } else {
            abs.push(seg.clone());
        }
    }
    abs.get(target.len()).cloned()
}

#[test]
fn every_import_goes_down_and_nothing_is_a_cycle() {
    let mut files = BTreeMap::new();
    modules(&src_dir(), &[], &mut files);
    let code: BTreeMap<Vec<String>, String> = files.iter().map(|(m, t)| (m.clone(), code_only(t))).collect();
    let children_of: BTreeMap<Vec<String>, BTreeSet<String>> =
        code.iter().map(|(m, c)| (m.clone(), declared_children(c))).collect();
    let exports_of: BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>> =
        code.iter().map(|(m, c)| (m.clone(), reexports(c))).collect();
    let mut problems = BTreeSet::new();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (module, code) in &code {
        let name = if module.is_empty() { "lib.rs".to_string() } else { module.join("::") };
        if code.contains("super::super") {
            problems.insert(format!("{name}: uses `super::super`; move the shared item down instead"));
        }
        edges.entry(module.clone()).or_default();
        for p in paths(code) {
            let Some(target) = defining(&p, module, &files, &children_of, &exports_of) else { continue };
            if target == *module {
                continue;
            }
            if target.is_empty() {
                if !module.is_empty() {
                    problems.insert(format!(
                        "{name} uses `{}` through the crate root's re-exports; name the defining module",
                        p.join("::")
                    ));
                }
                continue;
            }
            if let (Some(from), Some(to)) = (layer(module), layer(&target)) {
                if module.first() != target.first() && to >= from {
                    problems.insert(format!(
                        "{name} (layer {from}) uses `{}` (layer {to}): a module may use only lower layers",
                        p.join("::")
                    ));
                }
            }
            // A folder's `mod.rs` and the files below it may use each other (the folder's
            // shared items live there); every other pair is a dependency that must not loop.
            let related = target.starts_with(module) || module.starts_with(&target);
            if !related {
                edges.entry(module.clone()).or_default().insert(target);
            }
        }
    }
    for scc in strongly_connected(&edges) {
        let allowed = CYCLES_ALLOWED
            .iter()
            .any(|(folder, _)| scc.iter().all(|m| m.first().is_some_and(|f| f == folder)));
        if scc.len() > 1 && !allowed {
            let mut names: Vec<String> = scc.iter().map(|m| m.join("::")).collect();
            names.sort();
            problems.insert(format!("import cycle between {}", names.join(", ")));
        }
    }
    let problems: Vec<String> = problems.into_iter().collect();
    assert!(problems.is_empty(), "layer rules broken:\n  {}", problems.join("\n  "));
}

/// Tarjan's strongly connected components.
fn strongly_connected(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct State<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on_stack: BTreeSet<Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit(s: &mut State, v: &Vec<String>) {
        let i = s.index.len();
        s.index.insert(v.clone(), i);
        s.low.insert(v.clone(), i);
        s.stack.push(v.clone());
        s.on_stack.insert(v.clone());
        let next: Vec<Vec<String>> = s.edges.get(v).map(|e| e.iter().cloned().collect()).unwrap_or_default();
        for w in &next {
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(&w);
                let done = &w == v;
                comp.push(w);
                if done {
                    break;
                }
            }
            s.out.push(comp);
        }
    }
    let mut s = State {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    let nodes: Vec<Vec<String>> = edges.keys().cloned().collect();
    for v in &nodes {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn the_crate_root_is_the_front_door() {
    // Internal modules are private; the root re-exports what front ends use. `texture` stays a
    // public module: the catalogue of texture nodes and their primitives (noise, bumps, colour).
    let lib = code_only(&fs::read_to_string(src_dir().join("lib.rs")).unwrap());
    let public: Vec<&str> = lib.lines().filter_map(|l| l.trim().strip_prefix("pub mod ")).collect();
    assert_eq!(public, ["texture;"], "public modules at the crate root");
}

#[test]
fn front_ends_use_only_the_crate_root() {
    // The CLI, the benchmark drivers and the fuzz targets name items as `softex::Item` (or
    // `softex::texture::…`), never an internal path; the compiler enforces privacy, this keeps
    // the rule visible.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut offenders = Vec::new();
    for dir in
        ["crates/softex-cli/src", "crates/softex-py/src", "crates/softex-wasm/src", "bench/src", "fuzz/src"]
    {
        let mut files = BTreeMap::new();
        if root.join(dir).is_dir() {
            modules(&root.join(dir), &[], &mut files);
        }
        for (m, text) in files {
            for (i, line) in code_only(&text).lines().enumerate() {
                let mut rest = line;
                while let Some(at) = rest.find("softex::") {
                    let tail = &rest[at + "softex::".len()..];
                    let seg: String =
                        tail.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    let is_module = seg.chars().next().is_some_and(|c| c.is_ascii_lowercase())
                        && tail[seg.len()..].starts_with("::");
                    if is_module && seg != "texture" {
                        offenders.push(format!("{dir}/{}: line {}: softex::{seg}::…", m.join("/"), i + 1));
                    }
                    rest = &tail[seg.len()..];
                }
            }
        }
    }
    assert!(offenders.is_empty(), "internal paths used:\n  {}", offenders.join("\n  "));
}
