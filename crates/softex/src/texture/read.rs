//! Reading texture nodes from any serde format, keeping error positions.
//!
//! serde's derived internally tagged enums buffer the whole table before they look at `type`,
//! and errors found while reading the buffer lose their field path and source position (a bad
//! `period` would be reported at the `[textures.x]` header). So a node is read in one streaming
//! pass into a [`Bag`] of every parameter any node takes — each parameter name has one meaning
//! and one value type across all nodes, so its value can be checked as soon as it is read —
//! and only then is `type` used to pick the node and reject parameters it does not take.

use std::fmt;

use serde::de::value::MapAccessDeserializer;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::color::Color;
use super::def::*;
use crate::de::{Finite, NonNegative, Positive, Range, Unit};

/// Every parameter of every node, read and checked value by value.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Bag {
    #[serde(rename = "type")]
    kind: Option<Kind>,
    color: Option<Color>,
    colors: Option<Vec<Color>>,
    axis: Option<Axis>,
    direction: Option<Direction>,
    period: Option<Positive>,
    size: Option<Positive>,
    width: Option<NonNegative>,
    amount: Option<NonNegative>,
    scale: Option<Scale>,
    octaves: Option<OctaveCount>,
    lacunarity: Option<Positive>,
    gain: Option<Positive>,
    thresholds: Option<Vec<Finite>>,
    jitter: Option<Unit>,
    output: Option<CellsOutput>,
    mortar: Option<NonNegative>,
    mortar_color: Option<Color>,
    seed: Option<Seed>,
    input: Option<TextureRef>,
    stops: Option<Vec<Stop>>,
    value: Option<Finite>,
    a: Option<TextureRef>,
    b: Option<TextureRef>,
    by: Option<TextureRef>,
    stack: Option<Vec<Layer>>,
    texture: Option<TextureRef>,
    rotation: Option<Triple>,
    offset: Option<Triple>,
}

impl Bag {
    /// The names of the parameters present (besides `type`).
    fn present(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        let mut note = |present: bool, name: &'static str| {
            if present {
                out.push(name);
            }
        };
        note(self.color.is_some(), "color");
        note(self.colors.is_some(), "colors");
        note(self.axis.is_some(), "axis");
        note(self.direction.is_some(), "direction");
        note(self.period.is_some(), "period");
        note(self.size.is_some(), "size");
        note(self.width.is_some(), "width");
        note(self.amount.is_some(), "amount");
        note(self.scale.is_some(), "scale");
        note(self.octaves.is_some(), "octaves");
        note(self.lacunarity.is_some(), "lacunarity");
        note(self.gain.is_some(), "gain");
        note(self.thresholds.is_some(), "thresholds");
        note(self.jitter.is_some(), "jitter");
        note(self.output.is_some(), "output");
        note(self.mortar.is_some(), "mortar");
        note(self.mortar_color.is_some(), "mortar_color");
        note(self.seed.is_some(), "seed");
        note(self.input.is_some(), "input");
        note(self.stops.is_some(), "stops");
        note(self.value.is_some(), "value");
        note(self.a.is_some(), "a");
        note(self.b.is_some(), "b");
        note(self.by.is_some(), "by");
        note(self.stack.is_some(), "stack");
        note(self.texture.is_some(), "texture");
        note(self.rotation.is_some(), "rotation");
        note(self.offset.is_some(), "offset");
        out
    }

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
        let num = |v: Option<f64>, default: f64| v.unwrap_or(default);
        let direction = self.direction.map(|d| d.0);
        let required = |r: Option<TextureRef>, name: &'static str| r.ok_or_else(|| E::missing_field(name));
        Ok(match kind {
            Kind::Solid => {
                let d = SolidDef::default();
                TextureDef::Solid(SolidDef { color: self.color.unwrap_or(d.color) })
            }
            Kind::Stripes => {
                let d = StripesDef::default();
                TextureDef::Stripes(StripesDef {
                    axis: self.axis,
                    direction,
                    period: num(self.period.map(|v| v.0), d.period),
                    colors: self.colors.unwrap_or(d.colors),
                    width: num(self.width.map(|v| v.0), d.width),
                })
            }
            Kind::Checks => {
                let d = ChecksDef::default();
                TextureDef::Checks(ChecksDef {
                    size: num(self.size.map(|v| v.0), d.size),
                    colors: self.colors.unwrap_or(d.colors),
                    width: num(self.width.map(|v| v.0), d.width),
                })
            }
            Kind::Rings => {
                let d = RingsDef::default();
                TextureDef::Rings(RingsDef {
                    axis: self.axis,
                    direction,
                    period: num(self.period.map(|v| v.0), d.period),
                    colors: self.colors.unwrap_or(d.colors),
                    width: num(self.width.map(|v| v.0), d.width),
                    amount: num(self.amount.map(|v| v.0), d.amount),
                    scale: self.scale.unwrap_or(d.scale),
                    octaves: self.octaves.map_or(d.octaves, |o| o.0),
                })
            }
            Kind::Onion => {
                let d = OnionDef::default();
                TextureDef::Onion(OnionDef {
                    period: num(self.period.map(|v| v.0), d.period),
                    colors: self.colors.unwrap_or(d.colors),
                    width: num(self.width.map(|v| v.0), d.width),
                })
            }
            Kind::Marble => {
                let d = MarbleDef::default();
                TextureDef::Marble(MarbleDef {
                    axis: self.axis,
                    direction,
                    period: num(self.period.map(|v| v.0), d.period),
                    colors: self.colors.unwrap_or(d.colors),
                    amount: num(self.amount.map(|v| v.0), d.amount),
                    scale: self.scale.unwrap_or(d.scale),
                    octaves: self.octaves.map_or(d.octaves, |o| o.0),
                })
            }
            Kind::Granite => {
                let d = GraniteDef::default();
                TextureDef::Granite(GraniteDef {
                    scale: self.scale.unwrap_or(d.scale),
                    octaves: self.octaves.map_or(d.octaves, |o| o.0),
                    colors: self.colors.unwrap_or(d.colors),
                    thresholds: self.thresholds.map(|t| t.into_iter().map(|v| v.0).collect()),
                    width: num(self.width.map(|v| v.0), d.width),
                })
            }
            Kind::Cells => {
                let d = CellsDef::default();
                TextureDef::Cells(CellsDef {
                    scale: self.scale.unwrap_or(d.scale),
                    jitter: num(self.jitter.map(|v| v.0), d.jitter),
                    output: self.output.unwrap_or(d.output),
                    colors: self.colors.unwrap_or(d.colors),
                    mortar: num(self.mortar.map(|v| v.0), d.mortar),
                    mortar_color: self.mortar_color.unwrap_or(d.mortar_color),
                    width: num(self.width.map(|v| v.0), d.width),
                    seed: self.seed.map_or(d.seed, |s| s.0),
                })
            }
            Kind::Ramp => {
                let d = RampDef::default();
                TextureDef::Ramp(RampDef {
                    input: self.input.unwrap_or(d.input),
                    stops: self.stops.unwrap_or(d.stops),
                })
            }
            Kind::Noise => TextureDef::Noise(NoiseDef { scale: self.scale.unwrap_or_default() }),
            Kind::Fbm | Kind::Turbulence => {
                let d = FractalDef::default();
                let f = FractalDef {
                    scale: self.scale.unwrap_or(d.scale),
                    octaves: self.octaves.map_or(d.octaves, |o| o.0),
                    lacunarity: num(self.lacunarity.map(|v| v.0), d.lacunarity),
                    gain: num(self.gain.map(|v| v.0), d.gain),
                };
                if kind == Kind::Fbm {
                    TextureDef::Fbm(f)
                } else {
                    TextureDef::Turbulence(f)
                }
            }
            Kind::Constant => TextureDef::Constant(ConstantDef { value: num(self.value.map(|v| v.0), 0.0) }),
            Kind::Coordinate => TextureDef::Coordinate(CoordinateDef {
                axis: self.axis,
                direction,
                scale: self.scale.unwrap_or_default(),
            }),
            Kind::Mix => TextureDef::Mix(MixDef {
                a: required(self.a, "a")?,
                b: required(self.b, "b")?,
                by: self.by.unwrap_or(TextureRef::Constant(0.5)),
            }),
            Kind::Layers => {
                TextureDef::Layers(LayersDef { stack: self.stack.ok_or_else(|| E::missing_field("stack"))? })
            }
            Kind::Transform => TextureDef::Transform(TransformDef {
                texture: required(self.texture, "texture")?,
                scale: self.scale.unwrap_or_default(),
                rotation: self.rotation.map_or([0.0; 3], |t| t.0),
                offset: self.offset.map_or([0.0; 3], |t| t.0),
            }),
        })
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

impl<'de> Deserialize<'de> for Stop {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Stop;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a ramp stop [t, colour]")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Stop, A::Error> {
                let t: Finite = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let color: Color = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::custom("a ramp stop is [t, colour]: two elements"));
                }
                Ok(Stop { t: t.0, color })
            }
        }
        d.deserialize_seq(V)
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
struct Triple([f64; 3]);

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
struct Direction([f64; 3]);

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
struct OctaveCount(u32);

/// An integer in 0..=4294967295.
struct Seed(u32);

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
