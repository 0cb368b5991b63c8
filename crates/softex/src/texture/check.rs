//! [`TextureError`], and the parameter checks that the node blocks' `compile` share: each
//! returns the checked value or an error at the field's path.

use std::fmt;

use glam::DVec3;

use super::color::Color;
use super::params::{Axis, Scale};
use crate::de::{magnitude_error, Range};

/// A texture that could not be compiled: where, and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureError {
    /// Dotted path of the offending field, relative to the `textures` table, e.g. `stone.by`,
    /// `coat.stack[1].opacity`, `slices.colors[2]` (for
    /// [`TextureLibrary::compile_inline`](super::TextureLibrary::compile_inline), relative to
    /// the path it was given).
    pub path: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The class of error.
    pub kind: TextureErrorKind,
}

/// The classes of [`TextureError`].
#[derive(Debug, Clone, PartialEq)]
pub enum TextureErrorKind {
    /// A reference to a name that is not defined.
    UnknownName {
        /// The name referred to.
        name: String,
        /// The nearest defined name, when one is close enough to be a likely typo.
        suggestion: Option<String>,
    },
    /// Names referring to each other in a loop.
    Cycle {
        /// The names around the loop, the first repeated at the end: `[a, b, a]`.
        names: Vec<String>,
    },
    /// A parameter out of range, or parameters inconsistent with each other.
    Invalid,
}

impl fmt::Display for TextureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            f.write_str(&self.message)
        } else {
            write!(f, "in `{}`: {}", self.path, self.message)
        }
    }
}

impl std::error::Error for TextureError {}

/// An [`TextureErrorKind::Invalid`] error at `path`.
pub(super) fn invalid(path: &str, message: impl Into<String>) -> TextureError {
    TextureError { path: path.to_string(), message: message.into(), kind: TextureErrorKind::Invalid }
}

/// The path of `field` inside the node at `path` (`path.field`, or `field` at the top).
pub(super) fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_string()
    } else {
        format!("{path}.{field}")
    }
}

/// `v` if it is in range `r`, else "must be {r}, found {v}".
fn in_range(r: Range, v: f64, path: &str) -> Result<f64, TextureError> {
    if r.contains(v) {
        Ok(v)
    } else if r.contains_sign(v) {
        Err(invalid(path, magnitude_error(r, v)))
    } else {
        Err(invalid(path, format!("must be {}, found {v}", r.describe())))
    }
}

/// `v` if finite.
pub(super) fn finite(v: f64, path: &str) -> Result<f64, TextureError> {
    in_range(Range::Finite, v, path)
}

/// `v` if finite and > 0.
pub(super) fn positive(v: f64, path: &str) -> Result<f64, TextureError> {
    in_range(Range::Positive, v, path)
}

/// `v` if finite and ≥ 0.
pub(super) fn non_negative(v: f64, path: &str) -> Result<f64, TextureError> {
    in_range(Range::NonNegative, v, path)
}

/// `v` if finite and in `0..=1` (a non-finite `v` is reported as such).
pub(super) fn unit(v: f64, path: &str) -> Result<f64, TextureError> {
    in_range(Range::Unit, finite(v, path)?, path)
}

/// A blend width: ≥ 0 and at most `limit`, the node's `limit_name` (period or size).
pub(super) fn width(v: f64, limit: f64, limit_name: &str, path: &str) -> Result<f64, TextureError> {
    let v = non_negative(v, path)?;
    if v > limit {
        return Err(invalid(path, format!("must be at most `{limit_name}` ({limit}), found {v}")));
    }
    Ok(v)
}

/// An octave count in `1..=16`.
pub(super) fn octaves(v: u32, path: &str) -> Result<u32, TextureError> {
    if (1..=16).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(path, format!("must be an integer in 1..=16, found {v}")))
    }
}

/// Three finite numbers (errors at `path[i]`).
pub(super) fn triple(v: [f64; 3], path: &str) -> Result<DVec3, TextureError> {
    for (i, c) in v.iter().enumerate() {
        finite(*c, &format!("{path}[{i}]"))?;
    }
    Ok(DVec3::from_array(v))
}

/// The factors of a scale, each finite and > 0 (errors at `path` or `path[i]`).
pub(super) fn scale(s: Scale, path: &str) -> Result<DVec3, TextureError> {
    match s {
        Scale::Uniform(v) => positive(v, path).map(DVec3::splat),
        Scale::PerAxis(v) => {
            for (i, c) in v.iter().enumerate() {
                positive(*c, &format!("{path}[{i}]"))?;
            }
            Ok(DVec3::from_array(v))
        }
    }
}

/// The unit vector of `axis` or `direction` (not both; `default` for neither); errors at
/// `path.direction`.
pub(super) fn direction(
    axis: Option<Axis>,
    dir: Option<[f64; 3]>,
    default: Axis,
    path: &str,
) -> Result<DVec3, TextureError> {
    match (axis, dir) {
        (Some(_), Some(_)) => Err(invalid(&join(path, "direction"), "give `axis` or `direction`, not both")),
        (Some(a), None) => Ok(DVec3::from_array(a.unit())),
        (None, None) => Ok(DVec3::from_array(default.unit())),
        (None, Some(d)) => {
            let dp = join(path, "direction");
            let d = triple(d, &dp)?;
            let len = d.length();
            if !(len > 0.0 && len.is_finite()) {
                return Err(invalid(&dp, "a direction must be a non-zero vector [f, h, c]"));
            }
            Ok(d / len)
        }
    }
}

/// A colour with every channel in `0..=1`.
pub(super) fn color(c: &Color, path: &str) -> Result<DVec3, TextureError> {
    for (i, v) in c.0.iter().enumerate() {
        if !(v.is_finite() && (0.0..=1.0).contains(v)) {
            return Err(invalid(
                path,
                format!(
                    "the {} channel is {v}; linear colour channels must be in 0..1",
                    ["red", "green", "blue"][i]
                ),
            ));
        }
    }
    Ok(c.to_dvec3())
}

/// At least `min` colours, each checked (errors at `path[i]`).
pub(super) fn colors(list: &[Color], path: &str, min: usize) -> Result<Box<[DVec3]>, TextureError> {
    if list.len() < min {
        return Err(invalid(
            path,
            format!("needs at least {min} colour{}, found {}", if min == 1 { "" } else { "s" }, list.len()),
        ));
    }
    list.iter().enumerate().map(|(i, c)| color(c, &format!("{path}[{i}]"))).collect()
}
