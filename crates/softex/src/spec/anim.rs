//! The scene-file tables of animation: `[[track]]`, `[[group]]`, `[[morph]]`,
//! `[[texture_morph]]`. Read with the rest of the scene (so their errors are located); their
//! cross-checks (targets exist, times increase) happen in [`super::Animation::parse`].

use std::fmt;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

use super::key::Keys;
use crate::de::{magnitude_error, Finite, Positive, Range, Vec3};
use crate::model::{RigidGroup, TextureFrame};
use crate::texture::{Color, TextureRef};

/// How a keyframed track moves between its keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    /// Hold each key's value until the next key.
    Step,
    /// Straight lines between keys (rotations: slerp at constant angular speed).
    #[default]
    Linear,
    /// Ease in and out of every key (`3s² − 2s³` between keys; rotations: eased slerp).
    Smooth,
    /// A Catmull–Rom spline through the keys (tangents from the neighbouring keys, scaled for
    /// uneven spacing). Numbers and vectors only.
    CatmullRom,
}

/// Easing of a morph's progress `s` from 0 at `start` to 1 at `end`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Easing {
    /// `s = (t − start)/(end − start)`: the paper's `((n − i)·v₁ + i·v₂)/n` at frame `i` of `n`.
    Linear,
    /// `s` eased in and out (`3u² − 2u³`).
    Smooth,
}

impl Easing {
    /// Progress at time `t` of a span `[start, end]`, clamped to 0..1.
    #[must_use]
    pub fn progress(self, t: f64, start: f64, end: f64) -> f64 {
        let u = ((t - start) / (end - start)).clamp(0.0, 1.0);
        match self {
            Easing::Linear => u,
            Easing::Smooth => u * u * (3.0 - 2.0 * u),
        }
    }
}

/// A value a track gives: a number, or an array of numbers (a vector, a linear colour). An
/// sRGB colour string `"#rrggbb"` is read as its linear `[r, g, b]`.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackValue {
    /// A single number.
    Number(f64),
    /// An array of numbers.
    Array(Vec<f64>),
}

impl TrackValue {
    /// The components (one for a number).
    #[must_use]
    pub fn components(&self) -> &[f64] {
        match self {
            TrackValue::Number(x) => std::slice::from_ref(x),
            TrackValue::Array(v) => v,
        }
    }

    /// The same kind of value with new components.
    #[must_use]
    pub fn with_components(&self, c: Vec<f64>) -> TrackValue {
        match self {
            TrackValue::Number(_) => TrackValue::Number(c[0]),
            TrackValue::Array(_) => TrackValue::Array(c),
        }
    }

    /// "a number" or "an array of N numbers".
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            TrackValue::Number(_) => "a number".into(),
            TrackValue::Array(v) => format!("an array of {} numbers", v.len()),
        }
    }

    /// As a JSON value, to write into the scene document.
    #[must_use]
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            TrackValue::Number(x) => serde_json::Value::from(*x),
            TrackValue::Array(v) => serde_json::Value::from(v.clone()),
        }
    }

    /// Read a document value: a number, an array of numbers, or a `"#rrggbb"` colour.
    #[must_use]
    pub fn from_json(v: &serde_json::Value) -> Option<TrackValue> {
        match v {
            serde_json::Value::Number(n) => n.as_f64().map(TrackValue::Number),
            serde_json::Value::Array(a) => {
                a.iter().map(serde_json::Value::as_f64).collect::<Option<Vec<f64>>>().map(TrackValue::Array)
            }
            serde_json::Value::String(s) => Color::from_hex(s).map(|c| TrackValue::Array(c.0.to_vec())),
            _ => None,
        }
    }
}

struct TrackValueVisitor;

impl<'de> Visitor<'de> for TrackValueVisitor {
    type Value = TrackValue;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number, an array of numbers, or a colour \"#rrggbb\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<TrackValue, E> {
        if !v.is_finite() {
            Err(E::custom(format!("expected a finite number, found {v}")))
        } else if !Range::Finite.contains(v) {
            Err(E::custom(magnitude_error(Range::Finite, v)))
        } else {
            Ok(TrackValue::Number(v))
        }
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<TrackValue, E> {
        self.visit_f64(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<TrackValue, E> {
        self.visit_f64(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<TrackValue, E> {
        Color::from_hex(v).map(|c| TrackValue::Array(c.0.to_vec())).ok_or_else(|| {
            E::custom(format!("`{v}` is not a colour: write \"#rrggbb\" (sRGB) or [r, g, b] (linear)"))
        })
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<TrackValue, A::Error> {
        let mut v = Vec::new();
        while let Some(x) = seq.next_element::<f64>()? {
            if !x.is_finite() {
                return Err(de::Error::custom(format!("expected finite numbers, found {x}")));
            }
            if !Range::Finite.contains(x) {
                return Err(de::Error::custom(magnitude_error(Range::Finite, x)));
            }
            v.push(x);
        }
        if v.is_empty() {
            return Err(de::Error::custom("expected a number or a non-empty array of numbers, found []"));
        }
        Ok(TrackValue::Array(v))
    }
}

impl<'de> Deserialize<'de> for TrackValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(TrackValueVisitor)
    }
}

impl JsonSchema for TrackValue {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "TrackValue".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "description": "A number, an array of numbers, or an sRGB colour \"#rrggbb\".",
            "anyOf": [
                { "type": "number" },
                { "type": "array", "items": { "type": "number" }, "minItems": 1 },
                { "type": "string", "pattern": "^#[0-9a-fA-F]{6}$" }
            ]
        })
    }
}

/// One keyframe, written `[time, value]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframe {
    /// Seconds.
    pub time: f64,
    /// The value at that time.
    pub value: TrackValue,
}

impl<'de> Deserialize<'de> for Keyframe {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Keyframe;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a keyframe [time, value], e.g. [1.5, [0, 1, 0]]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Keyframe, A::Error> {
                let time: Finite = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let value: TrackValue =
                    seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(3, &self));
                }
                Ok(Keyframe { time: time.0, value })
            }
        }
        d.deserialize_seq(V)
    }
}

impl JsonSchema for Keyframe {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Keyframe".into()
    }
    fn json_schema(g: &mut SchemaGenerator) -> Schema {
        let value = g.subschema_for::<TrackValue>();
        json_schema!({
            "description": "[time in seconds, value]",
            "type": "array",
            "prefixItems": [{ "type": "number" }, value],
            "minItems": 2,
            "maxItems": 2
        })
    }
}

/// `[[track]]`: one animated property. Exactly one of `keys`, `velocity` and `orbit`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// The property: a path into the scene such as `key.upper.position` (a key by name),
    /// `key[0].radius` (by index), `camera.fov`, `light[0].intensity`, `textures.slices.period`,
    /// `params.shift`, `group.body.rotation`, `magic`.
    pub target: String,
    /// Keyframes `[[time, value], ...]`, times increasing. Before the first key the track holds
    /// the first value, after the last the last.
    #[serde(default)]
    pub keys: Option<Vec<Keyframe>>,
    /// How keyframes are joined. Default `"linear"`. Rotations (targets ending in `rotation`)
    /// are slerped along the shortest arc between consecutive keys.
    #[serde(default)]
    pub interpolation: Interpolation,
    /// Constant rate of change per second, added to the scene's value from `start` to `end`
    /// (degrees per second for a rotation: a spin).
    #[serde(default)]
    pub velocity: Option<TrackValue>,
    /// Circular motion of a position about an axis.
    #[serde(default)]
    pub orbit: Option<OrbitSpec>,
    /// When `velocity` or `orbit` starts, seconds. Default 0.
    #[serde(default)]
    pub start: Option<Finite>,
    /// When `velocity` or `orbit` stops (the value then holds). Default: never.
    #[serde(default)]
    pub end: Option<Finite>,
}

/// `orbit = { center = [...], axis = [...], period = ... }`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OrbitSpec {
    /// A point on the axis. Default `[0, 0, 0]`.
    #[serde(default)]
    pub center: Vec3,
    /// Direction of the axis (right-handed turn about it). Default `[0, 1, 0]`.
    #[serde(default = "y_axis")]
    pub axis: Vec3,
    /// Seconds per full turn (> 0).
    pub period: Positive,
}

fn y_axis() -> Vec3 {
    Vec3(glam::DVec3::Y)
}

/// What a group's rotation does to its keys' texture spaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum GroupTexture {
    /// Texture spaces turn with the body: the textured object moves rigidly.
    #[default]
    Follows,
    /// Texture spaces move with their keys' centres but do not turn: the body looks as if it
    /// flowed into its new shape through a texture that keeps its orientation.
    Stays,
}

/// `[[group]]`: keys moved as one rigid body about a pivot.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    /// Optional unique name, for tracks (`group.NAME.rotation`).
    #[serde(default)]
    pub name: Option<String>,
    /// Names of the member keys. Default: every key. A key belongs to at most one group.
    #[serde(default)]
    pub keys: Option<Vec<String>>,
    /// The point the body turns about. Default `[0, 0, 0]`.
    #[serde(default)]
    pub pivot: Vec3,
    /// Degrees about X, then Y, then Z (`Rz·Ry·Rx`), about the pivot. Default `[0, 0, 0]`.
    #[serde(default)]
    pub rotation: Vec3,
    /// Added after the rotation. Default `[0, 0, 0]`.
    #[serde(default)]
    pub translation: Vec3,
    /// `"follows"` (default) or `"stays"`: whether the keys' texture spaces turn with the body.
    #[serde(default)]
    pub texture: GroupTexture,
}

/// `[[morph]]`: shape in-betweening from the keys before it to its own `[[morph.key]]` set.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MorphSpec {
    /// When the morph begins, seconds.
    pub start: Finite,
    /// When it ends (> start); from then on the scene has the morph's keys.
    pub end: Finite,
    /// `"smooth"` (default) or `"linear"`.
    #[serde(default = "smooth")]
    pub easing: Easing,
    /// The key set at the end (`[[morph.key]]`, the same fields as `[[key]]`).
    #[serde(rename = "key")]
    pub keys: Keys,
}

fn smooth() -> Easing {
    Easing::Smooth
}

fn linear() -> Easing {
    Easing::Linear
}

/// `[[texture_morph]]`: texture in-betweening of a named texture into another.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TextureMorphSpec {
    /// The name of the texture in `[textures]` that changes.
    pub texture: String,
    /// What it becomes: a texture name or an inline node.
    pub to: TextureRef,
    /// When the change begins, seconds.
    pub start: Finite,
    /// When it is complete (> start).
    pub end: Finite,
    /// `"linear"` (default, the paper's formula) or `"smooth"`.
    #[serde(default = "linear")]
    pub easing: Easing,
}

impl GroupSpec {
    /// The group as the model applies it.
    #[must_use]
    pub fn to_rigid(&self) -> RigidGroup {
        RigidGroup {
            keys: self.keys.clone(),
            pivot: self.pivot.0,
            rotation: self.rotation.0,
            translation: self.translation.0,
            texture_frame: match self.texture {
                GroupTexture::Follows => TextureFrame::Key,
                GroupTexture::Stays => TextureFrame::Unrotated,
            },
        }
    }
}
