//! The soft-object model: keys, kernels and the summed field.
//!
//! A [`Model`] is the plain description (what a scene file says); a [`Field`] is its compiled,
//! indexed form that evaluates `F(P) = Σ Q_i(P)`, its gradient and `<f,h,c>`.

mod field;
mod index;
mod kernel;
mod key;
mod particles;
mod rigid;

pub(crate) use field::FieldBuilder;
pub use field::{Field, GridSpec, KeyReach, NonFiniteFhc, Sample, SegmentField};
pub use index::KeyIndex;
pub(crate) use kernel::with_kernel;
pub use kernel::{Kernel, BLINN_EXPONENT};
pub use key::{degrees_from_rotation, euler_xyz_degrees, Key, KeyShape, KeyShapeName, TextureFrame};
pub use particles::particle_rotations;
pub use rigid::{apply_groups, rest_poses, GroupConflict, RestPoses, RigidGroup};

use glam::DVec3;

pub use crate::math::Aabb;
use crate::texspace::TextureSpaceMode;

/// The default iso-value: the surface is `F = 0.5`.
pub const DEFAULT_MAGIC: f64 = 0.5;

/// A soft object: keys, the iso-value `magic` and how `<f,h,c>` is assigned.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The keys; their order is the order of summation.
    pub keys: Vec<Key>,
    /// The iso-value: the surface is `F = magic`, inside is `F > magic`. Must be > 0.
    pub magic: f64,
    /// Where texture coordinates come from.
    pub texture_space: TextureSpaceMode,
}

/// A model value out of range: which key (if any), which field, and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{field}: {message}", .key.map(|k| format!("key[{k}].")).unwrap_or_default())]
pub struct ModelError {
    /// Index of the offending key, if the error is about a key.
    pub key: Option<usize>,
    /// Field name, as in the scene format.
    pub field: &'static str,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ModelError {
    pub(crate) fn new(field: &'static str, message: impl Into<String>) -> ModelError {
        ModelError { key: None, field, message: message.into() }
    }
}

impl Model {
    /// A model with the default `magic` (0.5) and `"keys"` texture space.
    #[must_use]
    pub fn new(keys: Vec<Key>) -> Model {
        Model { keys, magic: DEFAULT_MAGIC, texture_space: TextureSpaceMode::Keys }
    }

    /// Check every key and `magic`.
    pub fn validate(&self) -> Result<(), ModelError> {
        if !(self.magic.is_finite() && self.magic > 0.0) {
            return Err(ModelError::new(
                "magic",
                "must be a finite number > 0 (the field is 0 far from every key)",
            ));
        }
        for (i, k) in self.keys.iter().enumerate() {
            k.validate().map_err(|e| ModelError { key: Some(i), ..e })?;
        }
        Ok(())
    }

    /// The union of every key's support: the field is 0 outside it.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.keys.iter().fold(Aabb::EMPTY, |b, k| b.union(&k.support_bounds()))
    }

    /// A box that holds the surface, tighter than [`Model::bounds`]: each key strong enough to
    /// reach `magic` alone contributes the box of its own iso-surface scaled up by 25% (merging
    /// keys bulge a little beyond their spheres); weaker keys contribute their whole support.
    /// Used to frame the default camera.
    #[must_use]
    pub fn surface_bounds(&self) -> Aabb {
        let mut b = Aabb::EMPTY;
        // The bisection's answer for the last (kernel, target): keys mostly share both, and a
        // scene of 200 000 keys is bounded at every checked time of its animation.
        let mut last: Option<(Kernel, u64, f64)> = None;
        for k in &self.keys {
            if k.strength <= 0.0 {
                continue;
            }
            let support = k.support_bounds();
            let target = self.magic / k.strength;
            if target >= 1.0 {
                b = b.union(&support);
                continue;
            }
            let hi = match last {
                Some((kernel, bits, hi)) if kernel == k.kernel && bits == target.to_bits() => hi,
                _ => {
                    // K is decreasing: bisect K(t) = magic / strength.
                    let (mut lo, mut hi) = (0.0f64, 1.0f64);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if k.kernel.value(mid) > target {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    last = Some((k.kernel, target.to_bits(), hi));
                    hi
                }
            };
            let t = (hi * 1.25).min(1.0);
            let c = support.center();
            let half = support.size() * 0.5;
            // The support box of a key scales with its radius, the segment's reach aside.
            let reach = DVec3::splat(0.0)
                .max(half - (half - k.world_from_key().col(0).abs() * k.half_length()) * (1.0 - t));
            b = b.union(&Aabb::new(c - reach, c + reach));
        }
        if b.is_empty() {
            self.bounds()
        } else {
            b
        }
    }

    /// Strength-weighted centre of the keys with positive strength (the mean position if none).
    #[must_use]
    pub fn centroid(&self) -> DVec3 {
        let mut c = Centroid::default();
        for k in &self.keys {
            c.add(k);
        }
        c.get()
    }

    /// Compile into an evaluator. The model should be [validated](Model::validate) first;
    /// use [`Model::try_field`] to do both.
    #[must_use]
    pub fn field(&self) -> Field {
        Field::new(self)
    }

    /// [`Model::field`], consuming the model: each key's memory is given back as it is
    /// compiled (from the last key to the first, the list shrunk as it goes), so that a model
    /// of a million particle keys is not held beside its compiled form. The same field.
    #[must_use]
    pub fn into_field(self) -> Field {
        Field::from_model(self)
    }

    /// Validate, then compile.
    pub fn try_field(&self) -> Result<Field, ModelError> {
        self.validate()?;
        Ok(Field::new(self))
    }
}

/// [`Model::centroid`], summed one key at a time (in key order: the same sums, so the same
/// bits, whether the keys are held or streamed).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Centroid {
    /// `Σ strength·position` and `Σ strength` over the keys of positive strength.
    weighted: DVec3,
    weight: f64,
    /// `Σ position` and the count over all keys, for the mean when no key is positive.
    sum: DVec3,
    count: usize,
}

impl Centroid {
    /// Add key `k`.
    pub(crate) fn add(&mut self, k: &Key) {
        if k.strength > 0.0 {
            self.weighted += k.position * k.strength;
            self.weight += k.strength;
        }
        self.sum += k.position;
        self.count += 1;
    }

    /// The centroid of the keys added.
    pub(crate) fn get(&self) -> DVec3 {
        if self.weight > 0.0 {
            self.weighted / self.weight
        } else if self.count == 0 {
            DVec3::ZERO
        } else {
            self.sum / self.count as f64
        }
    }
}
