//! Visibility culling for the raster renderer: which world boxes can put a sub-sample into the
//! image. The polygonizer asks it of every brick ([`PolygonizeOptions::visible`]), so bricks
//! outside the view are never sampled.
//!
//! [`PolygonizeOptions::visible`]: crate::mesh::PolygonizeOptions::visible

use glam::DVec3;

use crate::camera::View;
use crate::math::Aabb;

/// Pixels of margin around the image: sub-samples lie inside it, snapping moves a vertex by
/// 1/512 pixel, and the tile bins clamp to it; two pixels is far more than all of that.
const MARGIN_PX: f64 = 2.0;

/// The view frustum (grown by [`MARGIN_PX`]) as half-spaces through the eye, in view space.
///
/// A box is culled when all eight of its corners lie outside one half-space: then so does every
/// triangle inside it, and a triangle's visible part lies inside every half-space (in front of
/// the near plane, inside the image's four side planes), so nothing of it reaches a pixel.
/// Exact, hence conservative: the test never culls what the rasterizer would draw.
#[derive(Debug, Clone, Copy)]
pub(super) struct Frustum {
    view: View,
    /// `x/z` (perspective) or `x` (orthographic) bounds of the image, grown by the margin.
    x_max: f64,
    /// The same for `y`.
    y_max: f64,
}

impl Frustum {
    pub(super) fn new(view: &View) -> Frustum {
        Frustum {
            view: *view,
            x_max: view.half_w * (1.0 + 2.0 * MARGIN_PX / view.width),
            y_max: view.half_h * (1.0 + 2.0 * MARGIN_PX / view.height),
        }
    }

    /// Whether anything inside `b` can be seen.
    pub(super) fn keeps(&self, b: &Aabb) -> bool {
        let mut out = [true; 5];
        for c in 0..8 {
            let p = DVec3::new(
                if c & 1 == 0 { b.min.x } else { b.max.x },
                if c & 2 == 0 { b.min.y } else { b.max.y },
                if c & 4 == 0 { b.min.z } else { b.max.z },
            );
            let v = self.view.view_from_world(p);
            // Orthographic views draw what lies behind the eye too (no near plane).
            let w = if self.view.ortho { 1.0 } else { v.z };
            let inside = [
                v.x <= self.x_max * w,
                v.x >= -self.x_max * w,
                v.y <= self.y_max * w,
                v.y >= -self.y_max * w,
                self.view.ortho || v.z > 0.0,
            ];
            for (o, i) in out.iter_mut().zip(inside) {
                *o &= !i;
            }
        }
        !out.iter().any(|&o| o)
    }
}

/// A scale for the rasterizer's near plane that does not depend on which part of the surface
/// was meshed: the farthest corner of `bounds` (the polygonizer's clip box) from the eye.
pub(super) fn near_scale(view: &View, bounds: &Aabb) -> f64 {
    let mut far = 0.0f64;
    for c in 0..8 {
        let p = DVec3::new(
            if c & 1 == 0 { bounds.min.x } else { bounds.max.x },
            if c & 2 == 0 { bounds.min.y } else { bounds.max.y },
            if c & 4 == 0 { bounds.min.z } else { bounds.max.z },
        );
        far = far.max((p - view.eye).length());
    }
    if far.is_finite() {
        far.max(1e-6)
    } else {
        1e-6
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Projection};

    fn view() -> View {
        Camera {
            position: DVec3::new(0.0, 0.0, 5.0),
            look_at: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_y: 40.0 },
        }
        .view(64, 48)
    }

    #[test]
    fn boxes_in_front_are_kept_and_outside_culled() {
        let f = Frustum::new(&view());
        let unit = |c: DVec3| Aabb::new(c - 0.1, c + 0.1);
        assert!(f.keeps(&unit(DVec3::ZERO)));
        // Behind the eye, far to the side, above.
        assert!(!f.keeps(&unit(DVec3::new(0.0, 0.0, 6.0))));
        assert!(!f.keeps(&unit(DVec3::new(10.0, 0.0, 0.0))));
        assert!(!f.keeps(&unit(DVec3::new(0.0, 10.0, 0.0))));
        // A box around the eye is kept; one straddling the image's edge too.
        assert!(f.keeps(&unit(DVec3::new(0.0, 0.0, 5.0))));
        let edge = view().half_w * 5.0;
        assert!(f.keeps(&unit(DVec3::new(edge + 0.05, 0.0, 0.0))));
    }

    #[test]
    fn every_box_holding_a_visible_point_is_kept() {
        // Points that project into the image, and boxes around them of every size.
        let v = view();
        let f = Frustum::new(&v);
        for i in 0..200 {
            let t = f64::from(i);
            let p = DVec3::new((t * 0.37).sin() * 2.0, (t * 0.53).cos() * 1.5, (t * 0.11).sin() * 3.0);
            let q = v.view_from_world(p);
            let (sx, sy) = v.screen_from_view(q);
            if q.z <= 0.0 || !(0.0..=v.width).contains(&sx) || !(0.0..=v.height).contains(&sy) {
                continue;
            }
            for r in [1e-9, 1e-3, 0.3, 4.0] {
                assert!(f.keeps(&Aabb::new(p - r, p + r)), "{p} r {r}");
            }
        }
    }
}
