//! The parameters of texture nodes: the `params!` table of every parameter name and its value
//! type, read into a [`Bag`], and the value types shared by several nodes ([`Axis`], [`Scale`]).
//!
//! Each parameter name has one meaning and one value type across all nodes, so its value can
//! be checked as soon as it is read (see `read.rs`).

use std::borrow::Cow;
use std::fmt;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use super::color::Color;
use super::def::{Kind, TextureRef};
use super::nodes::{CellsOutput, Layer, Stop};
use crate::de::{Finite, NonNegative, Positive, Range, Unit};

/// Declares [`Bag`]: `type`, then one optional field per parameter (in this order, the order
/// serde's "expected one of" lists them), and [`Bag::present`].
macro_rules! params {
    ($($name:ident: $ty:ty,)*) => {
        /// Every parameter of every node, read and checked value by value.
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        pub(super) struct Bag {
            /// `type`: the node's kind.
            #[serde(rename = "type")]
            pub(super) kind: Option<Kind>,
            $(
                #[doc = concat!("`", stringify!($name), "`")]
                pub(super) $name: Option<$ty>,
            )*
        }

        impl Bag {
            /// The names of the parameters present (besides `type`).
            pub(super) fn present(&self) -> Vec<&'static str> {
                let mut out = Vec::new();
                $(
                    if self.$name.is_some() {
                        out.push(stringify!($name));
                    }
                )*
                out
            }
        }
    };
}

// One line per parameter name: its value type, checked while it is read.
params! {
    color: Color,
    colors: Vec<Color>,
    axis: Axis,
    direction: Direction,
    period: Positive,
    size: Positive,
    width: NonNegative,
    amount: NonNegative,
    scale: Scale,
    octaves: OctaveCount,
    lacunarity: Positive,
    gain: Positive,
    thresholds: Vec<Finite>,
    jitter: Unit,
    output: CellsOutput,
    mortar: NonNegative,
    mortar_color: Color,
    seed: Seed,
    input: TextureRef,
    stops: Vec<Stop>,
    value: Finite,
    a: TextureRef,
    b: TextureRef,
    by: TextureRef,
    stack: Vec<Layer>,
    texture: TextureRef,
    rotation: Triple,
    offset: Triple,
}

/// One of the texture coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// `f` (the first coordinate; x for the identity map).
    F,
    /// `h` (the second; y).
    H,
    /// `c` (the third; z).
    C,
}

impl Axis {
    /// The unit vector of the axis in `<f,h,c>` space.
    #[must_use]
    pub fn unit(self) -> [f64; 3] {
        match self {
            Axis::F => [1.0, 0.0, 0.0],
            Axis::H => [0.0, 1.0, 0.0],
            Axis::C => [0.0, 0.0, 1.0],
        }
    }
}

/// A scale: one number for all three coordinates, or `[sf, sh, sc]`; each finite and > 0.
/// Coordinates are *multiplied* by it before lookup, so a larger scale makes features smaller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// The same factor on every coordinate.
    Uniform(f64),
    /// A factor per coordinate.
    PerAxis([f64; 3]),
}

impl Default for Scale {
    fn default() -> Self {
        Scale::Uniform(1.0)
    }
}

impl Scale {
    /// The three factors.
    #[must_use]
    pub fn factors(self) -> [f64; 3] {
        match self {
            Scale::Uniform(s) => [s; 3],
            Scale::PerAxis(s) => s,
        }
    }
}

impl Serialize for Scale {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Scale::Uniform(v) => s.serialize_f64(*v),
            Scale::PerAxis(v) => v.serialize(s),
        }
    }
}

impl JsonSchema for Scale {
    fn schema_name() -> Cow<'static, str> {
        "Scale".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "description": "A factor > 0, or [sf, sh, sc]: coordinates are multiplied by it (larger = smaller features).",
            "anyOf": [
                { "type": "number", "exclusiveMinimum": 0.0 },
                {
                    "type": "array",
                    "items": { "type": "number", "exclusiveMinimum": 0.0 },
                    "minItems": 3,
                    "maxItems": 3
                }
            ],
            "default": 1.0
        })
    }
}

impl<'de> Deserialize<'de> for Scale {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Scale;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a scale: a number > 0 or [sf, sh, sc], each > 0")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scale, E> {
                Range::Positive.check(v).map(Scale::Uniform)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scale, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scale, E> {
                self.visit_f64(v as f64)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Scale, A::Error> {
                triple(seq, Range::Positive).map(Scale::PerAxis)
            }
        }
        d.deserialize_any(V)
    }
}

/// Reads exactly three numbers of range `r`.
fn triple<'de, A: SeqAccess<'de>>(mut seq: A, r: Range) -> Result<[f64; 3], A::Error> {
    struct Expect;
    impl de::Expected for Expect {
        fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array of three numbers")
        }
    }
    let mut v = [0.0; 3];
    for (i, slot) in v.iter_mut().enumerate() {
        let x: f64 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &Expect))?;
        *slot = r.check::<A::Error>(x).map_err(|_| {
            de::Error::custom(format!(
                "element {i} is {x}; each element must be {} (an array of three numbers)",
                r.describe()
            ))
        })?;
    }
    if seq.next_element::<de::IgnoredAny>()?.is_some() {
        let mut n = 4;
        while seq.next_element::<de::IgnoredAny>()?.is_some() {
            n += 1;
        }
        return Err(de::Error::invalid_length(n, &Expect));
    }
    Ok(v)
}

/// `[x, y, z]`, each finite.
pub(super) struct Triple(pub(super) [f64; 3]);

impl<'de> Deserialize<'de> for Triple {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Triple;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of three numbers [f, h, c]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Triple, A::Error> {
                triple(seq, Range::Finite).map(Triple)
            }
        }
        d.deserialize_seq(V)
    }
}

/// `[f, h, c]`, finite and not all zero.
pub(super) struct Direction(pub(super) [f64; 3]);

impl<'de> Deserialize<'de> for Direction {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let t = Triple::deserialize(d)?;
        if t.0 == [0.0; 3] {
            return Err(de::Error::custom("a direction cannot be [0, 0, 0]"));
        }
        Ok(Direction(t.0))
    }
}

/// An integer in 1..=16.
pub(super) struct OctaveCount(pub(super) u32);

/// An integer in 0..=4294967295.
pub(super) struct Seed(pub(super) u32);

struct Integer {
    min: u64,
    max: u64,
}

impl Visitor<'_> for Integer {
    type Value = u32;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an integer in {}..={}", self.min, self.max)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<u32, E> {
        if (self.min..=self.max).contains(&v) {
            Ok(v as u32)
        } else {
            Err(E::custom(format!("expected an integer in {}..={}, found {v}", self.min, self.max)))
        }
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<u32, E> {
        match u64::try_from(v) {
            Ok(u) => self.visit_u64(u),
            Err(_) => {
                Err(E::custom(format!("expected an integer in {}..={}, found {v}", self.min, self.max)))
            }
        }
    }
}

impl<'de> Deserialize<'de> for OctaveCount {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_u64(Integer { min: 1, max: 16 }).map(OctaveCount)
    }
}

impl<'de> Deserialize<'de> for Seed {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_u64(Integer { min: 0, max: u64::from(u32::MAX) }).map(Seed)
    }
}
