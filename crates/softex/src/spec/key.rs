//! The scene file's keys: `[[key]]` tables read into [`KeyDef`]s (validated while read, so
//! every error carries its position), their `fhc` expression sources, and the constants those
//! expressions see while a scene is read.

use std::fmt;

use glam::DVec3;
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

use crate::de::{Axes, Finite, Positive, Vec3};
use crate::model::{Kernel, Key, KeyShape, KeyShapeName, TextureFrame};
use crate::texspace::{Expr, FhcMap};
use crate::texture::TextureRef;

/// Constants an `fhc` expression may use besides the built-ins: the key's own radius.
pub(crate) const KEY_CONSTANTS: [&str; 1] = ["R"];

thread_local! {
    /// Constants besides `R` that `fhc` expressions may use while a scene is being read: the
    /// scene time `t` and the `[params]`. Set by [`with_constants`].
    static CONSTANTS: std::cell::RefCell<Vec<(String, f64)>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Run `read` with `constants` (name, value) visible to `fhc` expressions.
pub(crate) fn with_constants<T>(constants: Vec<(String, f64)>, read: impl FnOnce() -> T) -> T {
    let old = CONSTANTS.with(|c| std::mem::replace(&mut *c.borrow_mut(), constants));
    let out = read();
    CONSTANTS.with(|c| *c.borrow_mut() = old);
    out
}

/// `R = radius` and the constants set by [`with_constants`].
fn expr_constants(radius: f64) -> Vec<(String, f64)> {
    let mut v = vec![(KEY_CONSTANTS[0].to_string(), radius)];
    CONSTANTS.with(|c| v.extend(c.borrow().iter().cloned()));
    if !v.iter().any(|(n, _)| n == "t") {
        v.push(("t".into(), 0.0));
    }
    v
}

/// One `[[key]]` table.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
struct KeySpec {
    /// Optional unique name (used to match keys when in-betweening).
    #[serde(default)]
    name: Option<String>,
    /// `"point"` (default: a sphere or, with `axes`, an ellipsoid) or `"segment"` (a capsule
    /// along the local x axis, `length` long, centred on `position`).
    #[serde(default)]
    shape: KeyShapeName,
    /// Length of a segment key (> 0); only for `shape = "segment"`.
    #[serde(default)]
    length: Option<Positive>,
    /// Centre of the key, `[x, y, z]`.
    position: Vec3,
    /// Radius of influence R (> 0): the key's field vanishes at and beyond it.
    radius: Positive,
    /// Peak contribution; negative keys subtract. Default 1.
    #[serde(default = "one")]
    #[schemars(extend("default" = 1.0))]
    strength: Finite,
    /// Degrees about X, then Y, then Z (`world_from_key = Rz·Ry·Rx`). Default `[0, 0, 0]`.
    #[serde(default)]
    rotation: Vec3,
    /// Scale of R along the local x, y, z axes, each > 0. Default `[1, 1, 1]`.
    #[serde(default = "unit_axes")]
    axes: Axes,
    /// This key's kernel; default: the scene's `kernel`.
    #[serde(default)]
    kernel: Option<Kernel>,
    /// `[F, H, C]`: expressions of the local `x, y, z` (and the key's radius `R`, the time `t`,
    /// the `[params]`) giving the key's abstract texture coordinates, or `"rest"`: the key's
    /// local coordinates placed where the key is at `rest_time`. Default `["x", "y", "z"]`.
    #[serde(default)]
    fhc: FhcSrc,
    /// This key's own colour texture, for `[surface] blend = "colours"`. Default: the surface's.
    #[serde(default)]
    texture: Option<TextureRef>,
}

fn one() -> Finite {
    Finite(1.0)
}

fn unit_axes() -> Axes {
    Axes(DVec3::ONE)
}

/// A key as read, before the scene-level kernel default is applied.
#[derive(Debug, Clone)]
pub struct KeyDef {
    /// The key, with kernel still to resolve.
    pub key: Key,
    /// The key's own kernel, if it named one.
    pub kernel: Option<Kernel>,
    /// The key's own colour texture, if it named one.
    pub texture: Option<TextureRef>,
    /// `fhc = "rest"`: the map is set from the key's pose at the rest time.
    pub rest: bool,
    /// Whether the map mentions the time `t`.
    pub uses_time: bool,
}

#[cfg(test)]
thread_local! {
    /// How many key tables this thread has read: the animation tests count the keys each
    /// time's scene reads again.
    pub(crate) static KEYS_READ: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

impl<'de> Deserialize<'de> for KeyDef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[cfg(test)]
        KEYS_READ.with(|n| n.set(n.get() + 1));
        let s = KeySpec::deserialize(d)?;
        let shape = match (s.shape, s.length) {
            (KeyShapeName::Point, None) => KeyShape::Point,
            (KeyShapeName::Segment, Some(l)) => KeyShape::Segment { length: l.0 },
            (KeyShapeName::Point, Some(_)) => {
                return Err(de::Error::custom("`length` is only allowed with `shape = \"segment\"`"))
            }
            (KeyShapeName::Segment, None) => {
                return Err(de::Error::custom("`shape = \"segment\"` needs `length` (a number > 0)"))
            }
        };
        let (fhc, rest, uses_time) = match &s.fhc.0 {
            None => (FhcMap::identity(), true, false),
            Some([f, h, c]) => {
                let owned = expr_constants(s.radius.0);
                let constants: Vec<(&str, f64)> = owned.iter().map(|(n, v)| (n.as_str(), *v)).collect();
                let map = FhcMap::parse([f.as_str(), h.as_str(), c.as_str()], &constants)
                    .map_err(de::Error::custom)?;
                // `t` is always among the constants (expr_constants), so a map that names it lists it.
                let uses_time = map.exprs().iter().any(|e| e.uses_constant("t"));
                (map, false, uses_time)
            }
        };
        Ok(KeyDef {
            key: Key {
                name: s.name,
                position: s.position.0,
                radius: s.radius.0,
                strength: s.strength.0,
                rotation: s.rotation.0,
                axes: s.axes.0,
                shape,
                kernel: Kernel::default(),
                fhc,
                body: glam::DMat3::IDENTITY,
                texture_frame: TextureFrame::Key,
            },
            kernel: s.kernel,
            texture: s.texture,
            rest,
            uses_time,
        })
    }
}

/// The list of keys: at least one when written, names unique (empty when the scene has none
/// but `[[particles]]`).
#[derive(Debug, Default)]
pub struct Keys(pub Vec<KeyDef>);

impl<'de> Deserialize<'de> for Keys {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Keys;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of key tables")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Keys, A::Error> {
                let mut keys: Vec<KeyDef> = Vec::new();
                while let Some(k) = seq.next_element::<KeyDef>()? {
                    if let Some(name) = &k.key.name {
                        if let Some(j) = keys.iter().position(|o| o.key.name.as_ref() == Some(name)) {
                            return Err(de::Error::custom(format!(
                                "key[{}] is named `{name}`, but key[{j}] already has that name; key names must be unique",
                                keys.len()
                            )));
                        }
                    }
                    keys.push(k);
                }
                if keys.is_empty() {
                    return Err(de::Error::custom(
                        "a scene needs at least one key (`[[key]]` with `position` and `radius`)",
                    ));
                }
                Ok(Keys(keys))
            }
        }
        d.deserialize_seq(V)
    }
}

impl JsonSchema for Keys {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Keys".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        let item = g.subschema_for::<KeySpec>();
        json_schema!({ "type": "array", "minItems": 1, "items": item })
    }
}

/// `[F, H, C]` expression sources, each checked to compile; `None` for `"rest"`.
#[derive(Debug, Clone)]
pub struct FhcSrc(pub Option<[String; 3]>);

impl Default for FhcSrc {
    fn default() -> Self {
        FhcSrc(Some(["x".into(), "y".into(), "z".into()]))
    }
}

impl<'de> Deserialize<'de> for FhcSrc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = FhcSrc;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "an array of three expression strings [F, H, C], e.g. [\"x\", \"y - 1.5\", \"z\"], or \"rest\"",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<FhcSrc, E> {
                if v == "rest" {
                    Ok(FhcSrc(None))
                } else {
                    Err(E::custom(format!(
                        "`{v}` is not a map: write [F, H, C] (three expressions) or \"rest\""
                    )))
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FhcSrc, A::Error> {
                let mut out: Vec<String> = Vec::with_capacity(3);
                while let Some(ExprSrc(s)) = seq.next_element::<ExprSrc>()? {
                    if out.len() == 3 {
                        return Err(de::Error::invalid_length(4, &self));
                    }
                    out.push(s);
                }
                let n = out.len();
                out.try_into().map(|a| FhcSrc(Some(a))).map_err(|_| de::Error::invalid_length(n, &self))
            }
        }
        d.deserialize_any(V)
    }
}

/// One expression string, checked to compile (the value of `R` does not affect validity).
struct ExprSrc(String);

/// Marker inside an error message carrying the expression's column, so that the error
/// reporter can point inside the string (`@expr-col=N,len=M@`).
pub(crate) const EXPR_COL_MARK: &str = "@expr-col=";

impl<'de> Deserialize<'de> for ExprSrc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        let owned = expr_constants(1.0);
        let constants: Vec<(&str, f64)> = owned.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        match Expr::parse(&s, &constants) {
            Ok(_) => Ok(ExprSrc(s)),
            Err(e) => Err(de::Error::custom(format!(
                "in the expression `{s}`, column {}: {}{EXPR_COL_MARK}{},len={}@",
                e.column, e.message, e.column, e.len
            ))),
        }
    }
}

impl JsonSchema for FhcSrc {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "FhcMap".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "default": ["x", "y", "z"],
            "description": "[F, H, C] expressions of the local x, y, z, the key radius R, the time t and the [params]: numbers, + - * / % ^, parentheses, functions (sin, cos, sqrt, abs, floor, min, max, clamp, mix, ...), constants pi, tau, e. Or \"rest\": the key's local coordinates placed where the key is at rest_time.",
            "anyOf": [
                { "type": "array", "items": { "type": "string" }, "minItems": 3, "maxItems": 3 },
                { "const": "rest" }
            ]
        })
    }
}
