//! Compiling definitions into a [`TextureLibrary`]: names resolved (an unknown one with the
//! nearest defined name), reference cycles rejected, and every node, inline node and number
//! given its slot in the flat node array, children before parents.

use std::collections::{BTreeMap, BTreeSet};

use super::check::{finite, TextureError, TextureErrorKind};
use super::color::Color;
use super::def::{node_table, TextureDef, TextureRef};
use super::library::{Node, TextureId, TextureLibrary};
use super::nodes::{self, NodeDef};
use crate::math::suggest::nearest;

impl TextureLibrary {
    /// Compile the named definitions (a scene's `textures` table). Every definition is checked,
    /// used or not; the first error found (in name order) is returned.
    pub fn compile(defs: &BTreeMap<String, TextureDef>) -> Result<TextureLibrary, TextureError> {
        let mut lib = TextureLibrary::default();
        let mut c = Compiler { defs, lib: &mut lib, stack: Vec::new() };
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
        let mut c = Compiler { defs: &empty, lib: self, stack: Vec::new() };
        let out = c.reference(r, path);
        if out.is_err() {
            self.nodes.truncate(before);
        }
        out
    }
}

/// Compiles definitions into a library's nodes.
pub(crate) struct Compiler<'a> {
    defs: &'a BTreeMap<String, TextureDef>,
    lib: &'a mut TextureLibrary,
    /// Names being compiled, outermost first.
    stack: Vec<String>,
}

impl Compiler<'_> {
    fn push(&mut self, node: Node) -> TextureId {
        let id = TextureId(u32::try_from(self.lib.nodes.len()).expect("fewer than 2³² texture nodes"));
        self.lib.nodes.push(node);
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
        match r {
            TextureRef::Name(n) => {
                if let Some(id) = self.lib.id(n) {
                    return Ok(id);
                }
                if let Some(i) = self.stack.iter().position(|s| s == n) {
                    let mut names = self.stack[i..].to_vec();
                    names.push(n.clone());
                    let chain: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
                    return Err(TextureError {
                        path: path.to_string(),
                        message: format!(
                            "reference cycle: {}; a texture cannot contain itself",
                            chain.join(" → ")
                        ),
                        kind: TextureErrorKind::Cycle { names },
                    });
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
                Ok(self.push(Node::Constant(nodes::Constant(*v))))
            }
            TextureRef::Inline(def) => self.node(def, path),
        }
    }

    fn node(&mut self, def: &TextureDef, path: &str) -> Result<TextureId, TextureError> {
        let node = self.compile_def(def, path)?;
        Ok(self.push(node))
    }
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
