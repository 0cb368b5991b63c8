//! Layer 0: serde newtypes that validate while they are read.
//!
//! Each checks its value inside the visitor, so a deserializer that tracks positions (TOML
//! spans, JSON line and column) attaches the offending value's own position to the error. One
//! set serves every scene-file table: keys, cameras, lights, tracks and texture nodes.

use std::fmt;

use glam::DVec3;
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

/// Marker inside an error message naming the offending element of an array (`@element=N@`),
/// so that the error reporter can point at the element rather than the whole array.
pub(crate) const ELEMENT_MARK: &str = "@element=";

/// The largest magnitude any scene-file number may have (positions, radii, axes, strengths,
/// camera values, track values, texture parameters): 1e30. Squares and sums of such values
/// stay far inside `f64` (1e60 ≪ 1.8e308), so no distance, bound or framing overflows.
pub const MAX_MAGNITUDE: f64 = 1e30;

/// The smallest value a number that must be > 0 may have (radii, axes, lengths, scales): 1e-30,
/// so that reciprocals and squares stay normal `f64` numbers.
pub const MIN_POSITIVE: f64 = 1e-30;

/// How many times its smallest extent `R·axis` a key may lie from the origin: 1e12, so that
/// `f64` positions (about 16 digits) still resolve its surface to about 1e-4 of its size.
pub const MAX_POSITION_RATIO: f64 = 1e12;

/// What a number must be (always also of magnitude ≤ [`MAX_MAGNITUDE`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Range {
    /// Any finite number.
    Finite,
    /// Finite and > 0 (in fact ≥ [`MIN_POSITIVE`]).
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// In `0..=1`.
    Unit,
}

impl Range {
    /// The range in words, as error messages say it ("a number > 0").
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Range::Finite => "a finite number",
            Range::Positive => "a number > 0",
            Range::NonNegative => "a number >= 0",
            Range::Unit => "a number in 0..1",
        }
    }

    /// Whether `v` is in the range, ignoring the magnitude rule (never for NaN or ±∞).
    pub(crate) fn contains_sign(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Range::Finite => true,
                Range::Positive => v > 0.0,
                Range::NonNegative => v >= 0.0,
                Range::Unit => (0.0..=1.0).contains(&v),
            }
    }

    /// Whether `v` is in the range and obeys the magnitude rule (never for NaN or ±∞).
    pub(crate) fn contains(self, v: f64) -> bool {
        self.contains_sign(v) && in_magnitude(self, v)
    }

    /// `v`, or the error saying what was expected.
    pub(crate) fn check<E: de::Error>(self, v: f64) -> Result<f64, E> {
        if self.contains(v) {
            Ok(v)
        } else if !v.is_finite() {
            Err(E::custom(format!("expected a finite number, found {v}")))
        } else if !self.contains_sign(v) {
            Err(E::custom(format!("expected {}, found {v}", self.describe())))
        } else {
            Err(E::custom(magnitude_error(self, v)))
        }
    }
}

/// The magnitude rule: `|v| ≤ MAX_MAGNITUDE`, and `v ≥ MIN_POSITIVE` where it must be > 0.
fn in_magnitude(range: Range, v: f64) -> bool {
    v.abs() <= MAX_MAGNITUDE && (range != Range::Positive || v >= MIN_POSITIVE)
}

/// Why `v` (already of the right sign) breaks the magnitude rule.
pub(crate) fn magnitude_error(range: Range, v: f64) -> String {
    let allowed = match range {
        Range::Positive => "1e-30..1e30",
        Range::NonNegative | Range::Unit => "0..1e30",
        Range::Finite => "-1e30..1e30",
    };
    format!("{v:e} is outside softex's numeric range: allowed {allowed} (see docs/limits.md)")
}

/// Reads a number (TOML integers too) and checks its range inside the visitor.
struct Number(Range);

impl Visitor<'_> for Number {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.0.describe())
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        self.0.check(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }
}

macro_rules! number {
    ($(#[$doc:meta])* $name:ident, $range:expr, $schema:tt) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name(pub f64);

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                d.deserialize_f64(Number($range)).map($name)
            }
        }

        impl JsonSchema for $name {
            fn schema_name() -> std::borrow::Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(_: &mut SchemaGenerator) -> Schema {
                json_schema!($schema)
            }
        }
    };
}

number!(
    /// A finite number, |v| ≤ [`MAX_MAGNITUDE`].
    Finite,
    Range::Finite,
    { "type": "number", "minimum": -1e30, "maximum": 1e30 }
);
number!(
    /// A number in [`MIN_POSITIVE`]`..=`[`MAX_MAGNITUDE`].
    Positive,
    Range::Positive,
    { "type": "number", "minimum": 1e-30, "maximum": 1e30 }
);
number!(
    /// A number in `0..=`[`MAX_MAGNITUDE`].
    NonNegative,
    Range::NonNegative,
    { "type": "number", "minimum": 0.0, "maximum": 1e30 }
);
number!(
    /// A number in `0..=1`.
    Unit,
    Range::Unit,
    { "type": "number", "minimum": 0.0, "maximum": 1.0 }
);

/// Reads `[x, y, z]` and checks each component inside the visitor (so JSON errors carry the
/// array's position, and the message names the element); `positive` also requires each to be
/// > 0.
struct Triple {
    positive: bool,
}

impl<'de> Visitor<'de> for Triple {
    type Value = DVec3;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(if self.positive {
            "an array of three numbers > 0, [x, y, z]"
        } else {
            "an array of three numbers [x, y, z]"
        })
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<DVec3, A::Error> {
        let mut v = [0.0; 3];
        for (i, slot) in v.iter_mut().enumerate() {
            *slot = seq.next_element::<f64>()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            let mut n = 4;
            while seq.next_element::<de::IgnoredAny>()?.is_some() {
                n += 1;
            }
            return Err(de::Error::invalid_length(n, &self));
        }
        for (i, c) in v.into_iter().enumerate() {
            let axis = ["x", "y", "z"][i];
            if self.positive && !(c.is_finite() && c > 0.0) {
                return Err(de::Error::custom(format!(
                    "axis {axis} is {c}; each axis scale must be a finite number > 0{ELEMENT_MARK}{i}@"
                )));
            }
            if !c.is_finite() {
                return Err(de::Error::custom(format!(
                    "{axis} is {c}; expected a finite number{ELEMENT_MARK}{i}@"
                )));
            }
            let range = if self.positive { Range::Positive } else { Range::Finite };
            if !in_magnitude(range, c) {
                return Err(de::Error::custom(format!(
                    "{axis}: {}{ELEMENT_MARK}{i}@",
                    magnitude_error(range, c)
                )));
            }
        }
        Ok(DVec3::from_array(v))
    }
}

/// `[x, y, z]`, each finite.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Vec3(pub DVec3);

/// `[ax, ay, az]`, each finite and > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes(pub DVec3);

impl<'de> Deserialize<'de> for Vec3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(Triple { positive: false }).map(Vec3)
    }
}

impl<'de> Deserialize<'de> for Axes {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(Triple { positive: true }).map(Axes)
    }
}

impl JsonSchema for Vec3 {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Vec3".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": { "type": "number", "minimum": -1e30, "maximum": 1e30 },
            "minItems": 3,
            "maxItems": 3
        })
    }
}

impl JsonSchema for Axes {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Axes".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "array",
            "items": { "type": "number", "minimum": 1e-30, "maximum": 1e30 },
            "minItems": 3,
            "maxItems": 3,
            "default": [1.0, 1.0, 1.0]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_messages() {
        let read = |s: &str| serde_json::from_str::<Positive>(s).map(|p| p.0).map_err(|e| e.to_string());
        assert_eq!(read("2"), Ok(2.0));
        assert!(read("0").unwrap_err().starts_with("expected a number > 0, found 0"));
        assert!(serde_json::from_str::<Unit>("1.5").unwrap_err().to_string().contains("0..1"));
        assert_eq!(serde_json::from_str::<NonNegative>("0").unwrap().0, 0.0);
        let v: Vec3 = serde_json::from_str("[1, 2, 3]").unwrap();
        assert_eq!(v.0, DVec3::new(1.0, 2.0, 3.0));
        let e = serde_json::from_str::<Axes>("[1, 0, 3]").unwrap_err().to_string();
        assert!(e.contains("axis y is 0") && e.contains(&format!("{ELEMENT_MARK}1@")), "{e}");
        assert!(serde_json::from_str::<Vec3>("[1, 2]").is_err());
        assert!(serde_json::from_str::<Vec3>("[1, 2, 3, 4]").is_err());
    }
}
