//! Reading texture nodes from any serde format, keeping error positions.
//!
//! serde's derived internally tagged enums buffer the whole table before they look at `type`,
//! and errors found while reading the buffer lose their field path and source position (a bad
//! `period` would be reported at the `[textures.x]` header). So a node is read in one streaming
//! pass into a [`Bag`] of every parameter any node takes (`params.rs`) — each parameter name
//! has one meaning and one value type across all nodes, so its value can be checked as soon as
//! it is read — and only then is `type` used to pick the node, reject parameters it does not
//! take, and build it with its `from_bag`.

use std::fmt;

use serde::de::value::MapAccessDeserializer;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;

use super::def::{node_table, Kind, TextureDef, TextureRef};
use super::nodes::{self, NodeDef};
use super::params::Bag;

/// Generates [`Bag::build`], the `match` from the kind to its definition's `from_bag`.
macro_rules! build {
    ($($(#[$doc:meta])* $variant:ident($name:literal, $def:ident) => $node:ident;)*) => {
        impl Bag {
            /// The node of kind `kind` from these parameters.
            fn build<E: de::Error>(self, kind: Kind) -> Result<TextureDef, E> {
                Ok(match kind {
                    $(Kind::$variant => TextureDef::$variant(nodes::$def::from_bag(self)?),)*
                })
            }
        }
    };
}
node_table!(build);

impl Bag {
    /// The node these parameters describe: its `type`, only parameters it takes, not both
    /// `axis` and `direction`.
    fn into_def<E: de::Error>(self) -> Result<TextureDef, E> {
        let Some(kind) = self.kind else {
            let kinds: Vec<String> = Kind::ALL.iter().map(|k| format!("`{}`", k.name())).collect();
            return Err(E::custom(format!(
                "missing field `type`: every texture names its type, one of {}",
                kinds.join(", ")
            )));
        };
        let allowed = kind.params();
        for p in self.present() {
            if !allowed.contains(&p) {
                let list: Vec<String> = allowed.iter().map(|a| format!("`{a}`")).collect();
                return Err(E::custom(format!(
                    "`{p}` is not a parameter of a `{}` texture, which takes {}",
                    kind.name(),
                    list.join(", ")
                )));
            }
        }
        if self.axis.is_some() && self.direction.is_some() {
            return Err(E::custom("give `axis` or `direction`, not both"));
        }
        self.build(kind)
    }
}

impl<'de> Deserialize<'de> for TextureDef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Bag::deserialize(d)?.into_def()
    }
}

impl<'de> Deserialize<'de> for TextureRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = TextureRef;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a texture name, a number, or an inline texture table `{ type = \"...\", ... }`")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TextureRef, E> {
                if v.is_empty() {
                    return Err(E::custom("a texture name cannot be empty"));
                }
                Ok(TextureRef::Name(v.to_string()))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<TextureRef, E> {
                if v.is_finite() {
                    Ok(TextureRef::Constant(v))
                } else {
                    Err(E::custom(format!("expected a finite number, found {v}")))
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<TextureRef, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<TextureRef, E> {
                self.visit_f64(v as f64)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<TextureRef, A::Error> {
                TextureDef::deserialize(MapAccessDeserializer::new(map)).map(TextureRef::inline)
            }
        }
        d.deserialize_any(V)
    }
}
