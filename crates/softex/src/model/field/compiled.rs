//! A key compiled for evaluation: its normalised frame, support, and `<f,h,c>` map.

use glam::{DMat3, DVec3};

use crate::math::Aabb;
use crate::model::{Kernel, Key, KeyShape};
use crate::texspace::FhcMap;

/// How a key's `<f,h,c>` is computed from a world point.
#[derive(Debug, Clone)]
pub(super) enum KeyFhc {
    /// Affine map folded with the key's rotation: `fhc = m·(P − center) + b`.
    World(DMat3, DVec3),
    /// The same with `m` exactly the identity (an unrotated key with the default texture
    /// space, the common case): `fhc = (P − center) + b`, without the product.
    Offset(DVec3),
    /// General map of the texture frame's coordinates `t = m·(P − center)`.
    Local(Box<FhcMap>, DMat3),
}

/// A key prepared for evaluation: its support is the unit ball of `q = m·(P − center)`
/// (less the clamped segment part along x).
///
/// Laid out for point queries, which visit keys in no particular order: what locating and
/// weighting an unrotated key needs fills its first 64-byte line.
#[derive(Debug, Clone)]
#[repr(C, align(64))]
pub(super) struct CompiledKey {
    pub(super) kernel: Kernel,
    /// `m` is diagonal (an unrotated key): `q = diag ⊙ (P − centre)`.
    pub(super) aligned: bool,
    pub(super) strength: f64,
    pub(super) center: DVec3,
    /// The diagonal of `m`.
    pub(super) diag: DVec3,
    /// Half segment length in `q` units (0 for a point key).
    pub(super) half: f64,
    /// `diag(1/(R·axes)) · key_from_world`.
    pub(super) m: DMat3,
    pub(super) fhc: KeyFhc,
    /// `R·axes`: recovers local coordinates as `scale ⊙ q`.
    pub(super) scale: DVec3,
    pub(super) bounds: Aabb,
}

impl CompiledKey {
    /// Compile `k` (assumed valid).
    pub(super) fn new(k: &Key) -> CompiledKey {
        let world_from_key = k.world_from_key();
        let key_from_world = world_from_key.transpose();
        let scale = k.axes * k.radius;
        let m = DMat3::from_diagonal(scale.recip()) * key_from_world;
        let texture_from_world = k.world_from_texture().transpose();
        let fhc = match k.fhc.affine() {
            // fhc = (A·Tᵀ)·(P − c) + b; an identity A keeps Tᵀ exactly.
            Some((a, b)) => match a * texture_from_world {
                m if m == DMat3::IDENTITY => KeyFhc::Offset(b),
                m => KeyFhc::World(m, b),
            },
            None => KeyFhc::Local(Box::new(k.fhc.clone()), texture_from_world),
        };
        let half = match k.shape {
            KeyShape::Point => 0.0,
            KeyShape::Segment { length } => 0.5 * length / scale.x,
        };
        let aligned = m.x_axis.y == 0.0
            && m.x_axis.z == 0.0
            && m.y_axis.x == 0.0
            && m.y_axis.z == 0.0
            && m.z_axis.x == 0.0
            && m.z_axis.y == 0.0;
        CompiledKey {
            aligned,
            diag: DVec3::new(m.x_axis.x, m.y_axis.y, m.z_axis.z),
            center: k.position,
            m,
            scale,
            half,
            strength: k.strength,
            kernel: k.kernel,
            fhc,
            bounds: k.support_bounds(),
        }
    }

    /// `(u, q_clamped)` at `p`: `u = |q_clamped|²` is `(d/R)²`.
    #[inline(always)]
    pub(super) fn locate(&self, p: DVec3) -> (f64, DVec3) {
        let d = p - self.center;
        // The diagonal product is the full one less its exact zero terms.
        let q = if self.aligned { self.diagonal() * d } else { self.m * d };
        let qc = DVec3::new(q.x - q.x.clamp(-self.half, self.half), q.y, q.z);
        (qc.length_squared(), qc)
    }

    #[inline(always)]
    pub(super) fn diagonal(&self) -> DVec3 {
        self.diag
    }

    /// `∂u/∂P / 2 = mᵀ·q_clamped`.
    #[inline(always)]
    pub(super) fn half_du(&self, qc: DVec3) -> DVec3 {
        if self.aligned {
            self.diagonal() * qc
        } else {
            self.m.transpose() * qc
        }
    }

    #[inline(always)]
    pub(super) fn fhc(&self, p: DVec3) -> DVec3 {
        match &self.fhc {
            KeyFhc::World(m, b) => *m * (p - self.center) + *b,
            KeyFhc::Offset(b) => (p - self.center) + *b,
            KeyFhc::Local(map, m) => map.eval(*m * (p - self.center)),
        }
    }
}
