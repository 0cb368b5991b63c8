//! Conservative per-key bounds: [`KeyReach`], for bounding the field over a region without
//! evaluating it.

use glam::DVec3;

use super::{with_key, Field, KeyView};
use crate::math::Aabb;
use crate::model::Kernel;

/// Conservative geometry of one key, for bounding the field over a region without evaluating it
/// (see [`Field::key_reach`]): every point `p` where the key contributes satisfies
/// `|p − center| < outer`, and its normalised distance `u = (d/R)²` satisfies
/// `(max(0, |p − center| − half_length) / max_scale)² <= u <= (|p − center| / min_scale)²`.
/// Since every kernel decreases with `u`, this bounds the contribution over any box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyReach {
    /// Centre of the key (midpoint of a segment key).
    pub center: DVec3,
    /// Peak contribution (negative keys subtract).
    pub strength: f64,
    /// Fall-off function.
    pub kernel: Kernel,
    /// Half the segment length in world units (0 for a point key).
    pub half_length: f64,
    /// `R · max(axes)`.
    pub max_scale: f64,
    /// `R · min(axes)`.
    pub min_scale: f64,
    /// `half_length + max_scale`: radius of a ball holding the whole support.
    pub outer: f64,
    /// The support's bounding box (as in [`Key::support_bounds`](crate::model::Key::support_bounds)).
    pub support: Aabb,
}

impl Field {
    /// Conservative geometry of key `i` (in model order), for bounds and seeding.
    ///
    /// # Panics
    /// If `i >= key_count()`.
    #[must_use]
    // Always: the polygonizer asks for reaches in its hottest loops, and each form of key is
    // a branch of its own here.
    #[inline(always)]
    pub fn key_reach(&self, i: usize) -> KeyReach {
        with_key!(self.keys, i, |k| {
            let scale = k.scale();
            let half_length = k.half() * scale.x;
            let max_scale = scale.max_element();
            KeyReach {
                center: k.center(),
                strength: k.strength(),
                kernel: k.kernel(),
                half_length,
                max_scale,
                min_scale: scale.min_element(),
                outer: half_length + max_scale,
                support: k.bounds(),
            }
        })
    }
}
