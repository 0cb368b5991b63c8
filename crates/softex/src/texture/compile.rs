//! Compiling definitions into a [`TextureLibrary`]: names resolved (an unknown one with the
//! nearest defined name), reference cycles rejected, and every node, inline node and number
//! given its slot in the flat node array, children before parents.
//!
//! Two limits keep compiling and evaluating safe on any input (documented in
//! `docs/scene-format.md`, "Limits"): a texture tree at most [`MAX_TEXTURE_DEPTH`] levels deep
//! (compiling and evaluating recurse through the levels; a deeper tree is refused, not a stack
//! overflow), and at most [`MAX_TEXTURE_COST`] node evaluations per point with shared
//! sub-trees counted once (the memo, `memo.rs`, evaluates those once per point).

use std::collections::{BTreeMap, BTreeSet, HashMap};

use super::check::{finite, invalid, join, TextureError, TextureErrorKind};
use super::color::Color;
use super::def::{node_table, TextureDef, TextureRef};
use super::library::{Node, NodeMeta, TextureId, TextureLibrary};
use super::memo;
use super::nodes::{self, NodeDef};
use crate::math::suggest::nearest;

/// The deepest texture tree allowed: levels of nodes (named or inline) from a texture to its
/// deepest leaf. Compiling and evaluating recurse once per level.
pub const MAX_TEXTURE_DEPTH: u32 = 256;

/// The most node evaluations one evaluation of a texture may cost, a node's repeated
/// references to one child counted once (shared sub-trees are evaluated once per point).
pub const MAX_TEXTURE_COST: u64 = 10_000;

impl TextureLibrary {
    /// Compile the named definitions (a scene's `textures` table). Every definition is checked,
    /// used or not; the first error found (in name order) is returned.
    pub fn compile(defs: &BTreeMap<String, TextureDef>) -> Result<TextureLibrary, TextureError> {
        let mut lib = TextureLibrary { uid: memo::next_uid(), ..TextureLibrary::default() };
        let mut c = Compiler::new(defs, &mut lib);
        for name in defs.keys() {
            c.named(name)?;
        }
        Ok(lib)
    }

    /// Compile a texture slot given outside the `textures` table (e.g. a surface's colour):
    /// names refer to this library's textures; inline nodes and numbers become new nodes.
    /// Errors' paths start with `path` (e.g. `surface.color`).
    pub fn compile_inline(&mut self, r: &TextureRef, path: &str) -> Result<TextureId, TextureError> {
        let empty = BTreeMap::new();
        let before = self.nodes.len();
        let refs: Vec<u32> = self.meta.iter().map(|m| m.refs).collect();
        let mut c = Compiler::new(&empty, self);
        let out = c.reference(r, path);
        if out.is_err() {
            self.nodes.truncate(before);
            self.meta.truncate(before);
            for (m, r) in self.meta.iter_mut().zip(refs) {
                m.refs = r;
            }
        }
        // New nodes (or new sharing): a new identity, so that no memo entry is read across it.
        self.uid = memo::next_uid();
        out
    }
}

/// Compiles definitions into a library's nodes.
pub(crate) struct Compiler<'a> {
    defs: &'a BTreeMap<String, TextureDef>,
    lib: &'a mut TextureLibrary,
    /// Names being compiled, outermost first.
    stack: Vec<String>,
    /// For each node being compiled, outermost first, the ids its slots have referred to so far.
    children: Vec<Vec<TextureId>>,
}

impl<'a> Compiler<'a> {
    fn new(defs: &'a BTreeMap<String, TextureDef>, lib: &'a mut TextureLibrary) -> Compiler<'a> {
        Compiler { defs, lib, stack: Vec::new(), children: Vec::new() }
    }
}

impl Compiler<'_> {
    /// Adds a node whose slots referred to `children`; errors at `path` if it makes a tree
    /// deeper than [`MAX_TEXTURE_DEPTH`] or costlier than [`MAX_TEXTURE_COST`].
    fn push(&mut self, node: Node, children: &[TextureId], path: &str) -> Result<TextureId, TextureError> {
        let mut distinct = children.to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        let meta = &self.lib.meta;
        let depth = 1 + distinct.iter().map(|c| meta[c.index()].depth).max().unwrap_or(0);
        let cost = distinct.iter().fold(1u64, |s, c| s.saturating_add(meta[c.index()].cost));
        if depth > MAX_TEXTURE_DEPTH {
            return Err(self.too_deep(path));
        }
        if cost > MAX_TEXTURE_COST {
            return Err(invalid(
                path,
                format!(
                    "this texture costs {} node evaluations per point, the limit is {MAX_TEXTURE_COST}: \
                     its children are used more often than the shared sub-trees can save (a texture \
                     referred to twice by one node is evaluated once; different copies, e.g. \
                     through `transform`s, are not)",
                    if cost == u64::MAX { "over 10¹⁹".to_string() } else { cost.to_string() }
                ),
            ));
        }
        let id = TextureId(u32::try_from(self.lib.nodes.len()).expect("fewer than 2³² texture nodes"));
        self.lib.nodes.push(node);
        self.lib.meta.push(NodeMeta { refs: 0, depth, cost });
        Ok(id)
    }

    /// The error for a tree deeper than [`MAX_TEXTURE_DEPTH`], at `path`.
    fn too_deep(&self, path: &str) -> TextureError {
        let names: Vec<String> = self.stack.iter().map(|s| format!("`{s}`")).collect();
        let through =
            if names.is_empty() { String::new() } else { format!(" (through {})", abbreviate(&names)) };
        invalid(
            path,
            format!(
                "textures are nested more than {MAX_TEXTURE_DEPTH} levels deep{through}; \
                 at most {MAX_TEXTURE_DEPTH} levels of named or inline textures are allowed"
            ),
        )
    }

    /// Records that a slot of the node being compiled refers to `id`.
    fn referred(&mut self, id: TextureId) -> TextureId {
        let m = &mut self.lib.meta[id.index()];
        m.refs = m.refs.saturating_add(1);
        if let Some(top) = self.children.last_mut() {
            top.push(id);
        }
        id
    }

    fn named(&mut self, name: &str) -> Result<TextureId, TextureError> {
        if let Some(id) = self.lib.id(name) {
            return Ok(id);
        }
        let defs = self.defs;
        let def = &defs[name];
        self.stack.push(name.to_string());
        let id = self.node(def, name)?;
        self.stack.pop();
        self.lib.names.insert(name.to_string(), id);
        Ok(id)
    }

    /// The id of the node a slot refers to: a name (compiled first if need be), a number (a
    /// new `constant` node) or an inline node; errors at `path`.
    pub(crate) fn reference(&mut self, r: &TextureRef, path: &str) -> Result<TextureId, TextureError> {
        let id = self.resolve(r, path)?;
        Ok(self.referred(id))
    }

    fn resolve(&mut self, r: &TextureRef, path: &str) -> Result<TextureId, TextureError> {
        match r {
            TextureRef::Name(n) => {
                if let Some(id) = self.lib.id(n) {
                    return Ok(id);
                }
                if let Some(i) = self.stack.iter().position(|s| s == n) {
                    let mut names = self.stack[i..].to_vec();
                    names.push(n.clone());
                    return Err(cycle_error(path, names));
                }
                if self.defs.contains_key(n) {
                    return self.named(n);
                }
                let known: BTreeSet<&str> = self
                    .defs
                    .keys()
                    .map(String::as_str)
                    .chain(self.lib.names.keys().map(String::as_str))
                    .collect();
                let suggestion = nearest(n, known.iter().copied()).map(str::to_string);
                let mut message = format!("unknown texture `{n}`");
                if let Some(s) = &suggestion {
                    message += &format!("; did you mean `{s}`?");
                } else if Color::from_hex(n).is_some() {
                    message += &format!(
                        "; a string here names a texture: for a colour write `{{ type = \"solid\", color = \"{n}\" }}`"
                    );
                }
                if known.is_empty() {
                    message += " (no textures are defined)";
                } else {
                    let mut list: Vec<String> = known.iter().take(20).map(|k| format!("`{k}`")).collect();
                    if known.len() > 20 {
                        list.push("...".into());
                    }
                    message += &format!(" (defined: {})", list.join(", "));
                }
                Err(TextureError {
                    path: path.to_string(),
                    message,
                    kind: TextureErrorKind::UnknownName { name: n.clone(), suggestion },
                })
            }
            TextureRef::Constant(v) => {
                finite(*v, path)?;
                self.push(Node::Constant(nodes::Constant(*v)), &[], path)
            }
            TextureRef::Inline(def) => self.node(def, path),
        }
    }

    fn node(&mut self, def: &TextureDef, path: &str) -> Result<TextureId, TextureError> {
        // Compiling recurses once per level: stop before the stack could overflow. A long
        // reference cycle reaches the limit first; it is reported as the cycle it is.
        if self.children.len() >= MAX_TEXTURE_DEPTH as usize {
            if let Some(start) = self.stack.last() {
                if let Some(e) = find_cycle(self.defs, start) {
                    return Err(e);
                }
            }
            return Err(self.too_deep(path));
        }
        self.children.push(Vec::new());
        let node = self.compile_def(def, path);
        let children = self.children.pop().expect("pushed above");
        self.push(node?, &children, path)
    }
}

/// The error for the reference cycle `names` (the first repeated at the end), at `path`.
fn cycle_error(path: &str, names: Vec<String>) -> TextureError {
    let chain: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
    TextureError {
        path: path.to_string(),
        message: format!("reference cycle: {}; a texture cannot contain itself", abbreviate(&chain)),
        kind: TextureErrorKind::Cycle { names },
    }
}

/// `a → b → c`, or for a long chain its first and last few links around "… (N more) …".
fn abbreviate(chain: &[String]) -> String {
    if chain.len() <= 12 {
        return chain.join(" → ");
    }
    let n = chain.len();
    format!("{} → … ({} more) … → {}", chain[..5].join(" → "), n - 10, chain[n - 5..].join(" → "))
}

/// Named references with their paths: `(name, path)`.
type Refs = Vec<(String, String)>;

/// The named references in `def` (inline nodes searched too), with their paths relative to
/// `path`. Iterative, so that no nesting overflows the stack.
fn named_refs(def: &TextureDef, path: &str) -> Refs {
    let mut out = Vec::new();
    let mut todo = vec![(def.clone(), path.to_string())];
    while let Some((mut d, p)) = todo.pop() {
        let _ = d.each_child(|child, field| {
            let cp = join(&p, field);
            match child {
                TextureRef::Name(n) => out.push((n.clone(), cp)),
                TextureRef::Inline(inner) => todo.push(((**inner).clone(), cp)),
                TextureRef::Constant(_) => {}
            }
            Ok(())
        });
    }
    out
}

/// A reference cycle through the definitions reachable from `start`, as the compiler reports
/// one (the names around the loop, at the slot that closes it); found by an iterative depth-first
/// search, so that a cycle of any length is reported and never overflows the stack.
fn find_cycle(defs: &BTreeMap<String, TextureDef>, start: &str) -> Option<TextureError> {
    #[derive(PartialEq)]
    enum Mark {
        Open,
        Done,
    }
    let mut mark: HashMap<&str, Mark> = HashMap::new();
    // The path of open names: each with its outgoing references and the next one to follow.
    let (first, _) = defs.get_key_value(start)?;
    let mut path: Vec<(&str, Refs, usize)> = vec![(first, named_refs(&defs[start], start), 0)];
    mark.insert(first, Mark::Open);
    while let Some((name, refs, next)) = path.last_mut() {
        let Some((to, at)) = refs.get(*next).cloned() else {
            mark.insert(name, Mark::Done);
            path.pop();
            continue;
        };
        *next += 1;
        let Some((to, def)) = defs.get_key_value(to.as_str()) else { continue };
        match mark.get(to.as_str()) {
            Some(Mark::Done) => {}
            Some(Mark::Open) => {
                let i =
                    path.iter().position(|(n, _, _)| *n == to.as_str()).expect("an open name is on the path");
                let mut names: Vec<String> = path[i..].iter().map(|(n, _, _)| n.to_string()).collect();
                names.push(to.clone());
                return Some(cycle_error(&at, names));
            }
            None => {
                mark.insert(to, Mark::Open);
                path.push((to, named_refs(def, to), 0));
            }
        }
    }
    None
}

/// Generates `Compiler::compile_def`, the `match` from a definition to its compiled node.
macro_rules! compile_def {
    ($($(#[$doc:meta])* $variant:ident($name:literal, $def:ident) => $node:ident;)*) => {
        impl Compiler<'_> {
            /// The compiled form of `def` (its children compiled first).
            fn compile_def(&mut self, def: &TextureDef, path: &str) -> Result<Node, TextureError> {
                Ok(match def {
                    $(TextureDef::$variant(d) => Node::$variant(d.compile(self, path)?.into()),)*
                })
            }
        }
    };
}
node_table!(compile_def);
