//! Keys: the sources whose summed fields make a soft object.

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Kernel, ModelError};
use crate::de::{magnitude_error, Range, MAX_MAGNITUDE, MAX_POSITION_RATIO, MIN_POSITIVE};
use crate::math::Aabb;
use crate::texspace::FhcMap;

/// The geometric primitive of a key, in the key's local frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum KeyShape {
    /// A point (sphere, or ellipsoid with `axes`): distance is measured from the centre.
    #[default]
    Point,
    /// A segment along the local x axis from `−length/2` to `+length/2` (a capsule, or an
    /// elliptical capsule with `axes`): distance is measured from the nearest point of the segment.
    Segment {
        /// Full length of the segment, > 0.
        length: f64,
    },
}

/// Which [`KeyShape`] a scene file names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum KeyShapeName {
    /// [`KeyShape::Point`].
    #[default]
    Point,
    /// [`KeyShape::Segment`]; needs `length`.
    Segment,
}

/// Which frame a key's `<f,h,c>` map reads its local coordinates in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TextureFrame {
    /// The key's own frame, body rotation included: the texture turns with the key (a
    /// group's `texture = "follows"`, and every key outside a group).
    #[default]
    Key,
    /// The key's frame without its body's rotation (`texture = "stays"`): the texture space
    /// moves with the key's centre but keeps the key's own orientation while the body turns.
    Unrotated,
}

/// One key of a soft object.
///
/// Its local coordinates are `local = key_from_world(P) = Rᵀ·(P − position)` with
/// `R = world_from_key = body·Rz·Ry·Rx` (its own rotation in degrees about X, then Y, then Z,
/// then the rotation of the body it belongs to; see [`TextureFrame`]). Its contribution
/// is `Q = strength · K(d/radius)`, `d² = (qx/ax)² + (qy/ay)² + (qz/az)²`, where `q` is `local`
/// less the nearest point of the shape (the origin for a point key).
#[derive(Debug, Clone, PartialEq)]
pub struct Key {
    /// Optional name (used to match keys when in-betweening).
    pub name: Option<String>,
    /// Centre of the key in world space.
    pub position: DVec3,
    /// Radius of influence `R` (> 0): the contribution vanishes at and beyond it.
    pub radius: f64,
    /// Peak contribution; negative keys subtract from the field.
    pub strength: f64,
    /// Rotation in degrees about X, then Y, then Z.
    pub rotation: DVec3,
    /// Scale of `R` along the local x, y, z axes (each > 0); `[1, 1, 1]` is round.
    pub axes: DVec3,
    /// Point or segment.
    pub shape: KeyShape,
    /// Fall-off function.
    pub kernel: Kernel,
    /// Map from local coordinates to `<f,h,c>`.
    pub fhc: FhcMap,
    /// Rotation of the rigid body (group) the key belongs to, applied after its own rotation.
    /// Identity for a key in no group.
    pub body: DMat3,
    /// Which frame the `<f,h,c>` map reads.
    pub texture_frame: TextureFrame,
}

impl Key {
    /// A round point key with strength 1, no rotation, the default kernel and identity map.
    #[must_use]
    pub fn new(position: DVec3, radius: f64) -> Key {
        Key {
            name: None,
            position,
            radius,
            strength: 1.0,
            rotation: DVec3::ZERO,
            axes: DVec3::ONE,
            shape: KeyShape::Point,
            kernel: Kernel::Wyvill,
            fhc: FhcMap::identity(),
            body: DMat3::IDENTITY,
            texture_frame: TextureFrame::Key,
        }
    }

    /// Builder: set the strength.
    #[must_use]
    pub fn with_strength(mut self, strength: f64) -> Key {
        self.strength = strength;
        self
    }

    /// Builder: set the rotation (degrees about X, then Y, then Z).
    #[must_use]
    pub fn with_rotation(mut self, degrees: DVec3) -> Key {
        self.rotation = degrees;
        self
    }

    /// Builder: set the ellipsoid axes.
    #[must_use]
    pub fn with_axes(mut self, axes: DVec3) -> Key {
        self.axes = axes;
        self
    }

    /// Builder: set the kernel.
    #[must_use]
    pub fn with_kernel(mut self, kernel: Kernel) -> Key {
        self.kernel = kernel;
        self
    }

    /// Builder: set the shape.
    #[must_use]
    pub fn with_shape(mut self, shape: KeyShape) -> Key {
        self.shape = shape;
        self
    }

    /// Builder: set the `<f,h,c>` map.
    #[must_use]
    pub fn with_fhc(mut self, fhc: FhcMap) -> Key {
        self.fhc = fhc;
        self
    }

    /// Check that every number is finite and in range.
    pub fn validate(&self) -> Result<(), ModelError> {
        let finite = |v: DVec3| v.is_finite();
        if !finite(self.position) {
            return Err(ModelError::new("position", "must be finite"));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(ModelError::new("radius", "must be a finite number > 0"));
        }
        if !self.strength.is_finite() {
            return Err(ModelError::new("strength", "must be finite"));
        }
        if !finite(self.rotation) {
            return Err(ModelError::new("rotation", "must be finite"));
        }
        if !self.body.is_finite() {
            return Err(ModelError::new("body", "the body rotation must be finite"));
        }
        if !(finite(self.axes) && self.axes.min_element() > 0.0) {
            return Err(ModelError::new("axes", "each axis must be a finite number > 0"));
        }
        if let KeyShape::Segment { length } = self.shape {
            if !(length.is_finite() && length > 0.0) {
                return Err(ModelError::new("length", "must be a finite number > 0"));
            }
        }
        self.check_range()
    }

    /// The numeric-range rule for one key (docs/limits.md), on a key whose numbers are finite:
    /// position, strength and segment length of magnitude ≤ [`MAX_MAGNITUDE`]; each extent
    /// `R·axis` in [`MIN_POSITIVE`]`..=`[`MAX_MAGNITUDE`]; and the key no farther from the
    /// origin than [`MAX_POSITION_RATIO`] times its smallest extent, so that `f64` (16 digits)
    /// still resolves its surface to about 1e-4 of its size there.
    pub fn check_range(&self) -> Result<(), ModelError> {
        let big = |v: f64| v.abs() > MAX_MAGNITUDE;
        if self.position.to_array().into_iter().any(big) {
            return Err(ModelError::new(
                "position",
                magnitude_error(Range::Finite, self.position.abs().max_element()),
            ));
        }
        if big(self.strength) {
            return Err(ModelError::new("strength", magnitude_error(Range::Finite, self.strength)));
        }
        if let KeyShape::Segment { length } = self.shape {
            if big(length) {
                return Err(ModelError::new("length", magnitude_error(Range::Positive, length)));
            }
        }
        let extents = self.axes * self.radius;
        let (lo, hi) = (extents.min_element(), extents.max_element());
        if !(MIN_POSITIVE..=MAX_MAGNITUDE).contains(&lo) || !(MIN_POSITIVE..=MAX_MAGNITUDE).contains(&hi) {
            let bad = if (MIN_POSITIVE..=MAX_MAGNITUDE).contains(&lo) { hi } else { lo };
            let field = if self.axes == DVec3::ONE { "radius" } else { "axes" };
            return Err(ModelError::new(
                field,
                format!(
                    "the key's extent R·axis = {bad:e} is outside softex's numeric range: allowed \
                     1e-30..1e30 (see docs/limits.md)"
                ),
            ));
        }
        let far = self.position.abs().max_element();
        if far > MAX_POSITION_RATIO * lo {
            return Err(ModelError::new(
                "position",
                format!(
                    "the key lies {far:e} from the origin, {:.1e} times its smallest extent R·axis = {lo:e}; \
                     at most {MAX_POSITION_RATIO:e} times resolves its surface in f64: move the scene \
                     nearer the origin, or scale it up (see docs/limits.md)",
                    far / lo
                ),
            ));
        }
        Ok(())
    }

    /// The key's identity across times and frames: its name, or `#index` for an unnamed key
    /// at `index`.
    #[must_use]
    pub fn id(&self, index: usize) -> String {
        self.name.clone().unwrap_or_else(|| format!("#{index}"))
    }

    /// The key's own rotation `Rz·Ry·Rx`, without its body's.
    #[must_use]
    pub fn own_rotation(&self) -> DMat3 {
        euler_xyz_degrees(self.rotation)
    }

    /// Rotation taking local directions to world directions: `body·Rz·Ry·Rx`.
    #[must_use]
    pub fn world_from_key(&self) -> DMat3 {
        if self.body == DMat3::IDENTITY {
            self.own_rotation()
        } else {
            self.body * self.own_rotation()
        }
    }

    /// Rotation taking the axes of the frame the `<f,h,c>` map reads to world directions.
    #[must_use]
    pub fn world_from_texture(&self) -> DMat3 {
        match self.texture_frame {
            TextureFrame::Key => self.world_from_key(),
            TextureFrame::Unrotated => self.own_rotation(),
        }
    }

    /// The coordinates the `<f,h,c>` map reads at world point `p`.
    #[must_use]
    pub fn texture_from_world(&self, p: DVec3) -> DVec3 {
        self.world_from_texture().transpose() * (p - self.position)
    }

    /// Local coordinates of world point `p`: `Rᵀ·(p − position)`.
    #[must_use]
    pub fn key_from_world(&self, p: DVec3) -> DVec3 {
        self.world_from_key().transpose() * (p - self.position)
    }

    /// Half the segment length (0 for a point key).
    #[must_use]
    pub fn half_length(&self) -> f64 {
        match self.shape {
            KeyShape::Point => 0.0,
            KeyShape::Segment { length } => 0.5 * length,
        }
    }

    /// `u = (d/R)²` at local point `local`.
    #[must_use]
    pub fn normalised_distance_sq(&self, local: DVec3) -> f64 {
        let hl = self.half_length();
        let q = DVec3::new(local.x - local.x.clamp(-hl, hl), local.y, local.z);
        let s = q / (self.axes * self.radius);
        s.length_squared()
    }

    /// The contribution `Q` at world point `p` (reference implementation, not the fast path).
    #[must_use]
    pub fn contribution(&self, p: DVec3) -> f64 {
        self.strength * self.kernel.value_sq(self.normalised_distance_sq(self.key_from_world(p)))
    }

    /// The world-space box outside which the contribution is exactly zero.
    #[must_use]
    pub fn support_bounds(&self) -> Aabb {
        let r = self.world_from_key();
        let s = self.axes * self.radius;
        let hl = self.half_length();
        let mut half = DVec3::ZERO;
        for w in 0..3 {
            let row = r.row(w);
            // Extent of the rotated ellipsoid along world axis w, plus the segment's reach.
            half[w] = (row * s).length() + row.x.abs() * hl;
        }
        Aabb::new(self.position - half, self.position + half)
    }
}

/// `Rz·Ry·Rx` for angles in degrees about X, then Y, then Z.
#[must_use]
pub fn euler_xyz_degrees(degrees: DVec3) -> DMat3 {
    let r = degrees * (std::f64::consts::PI / 180.0);
    DMat3::from_rotation_z(r.z) * DMat3::from_rotation_y(r.y) * DMat3::from_rotation_x(r.x)
}

/// The angles in degrees about X, then Y, then Z of rotation `m` (the inverse of
/// [`euler_xyz_degrees`], up to the usual ambiguity at ±90° about Y).
#[must_use]
pub fn degrees_from_rotation(m: DMat3) -> DVec3 {
    let (z, y, x) = glam::DQuat::from_mat3(&m).to_euler(glam::EulerRot::ZYX);
    DVec3::new(x, y, z) * (180.0 / std::f64::consts::PI)
}
