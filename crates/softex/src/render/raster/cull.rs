//! Visibility culling for the raster renderer: which world boxes can put a sub-sample into the
//! image. The polygonizer asks it of every brick ([`PolygonizeOptions::visible`]), so bricks
//! outside the view are never sampled.
//!
//! [`PolygonizeOptions::visible`]: crate::mesh::PolygonizeOptions::visible

use std::sync::Mutex;

use glam::{DVec2, DVec3};

use crate::camera::View;
use crate::math::Aabb;
use crate::mesh::Occlusion;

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

/// Occlusion culling: a per-pixel bound on the depth of what the rasterizer will draw, from
/// boxes certainly inside the mesh's solid (the polygonizer reports them as it goes, nearest
/// bricks first).
///
/// Why it is exact: with the eye outside the solid (outside the clip box, perspective), the ray
/// of a sub-sample that passes through a solid box enters the solid before it, through a
/// front-facing triangle of the mesh, which the rasterizer draws there (the mesh is closed and
/// watertight, snapping moves vertices by 1/512 pixel, far less than the margin below), so the
/// sub-sample's winner lies nearer than the box's farthest corner. A brick all of whose
/// sub-samples have such a winner strictly nearer than the brick's nearest corner cannot win
/// any of them: it is culled. Per pixel the buffer holds which sub-samples are covered and the
/// largest such bound among them.
pub(super) struct Occluder {
    frustum: Frustum,
    view: View,
    width: usize,
    height: usize,
    /// Sub-sample offsets inside a pixel (an `n × n` grid of centres).
    offsets: Vec<f64>,
    full: u64,
    state: Mutex<Buffer>,
}

struct Buffer {
    mask: Vec<u64>,
    far: Vec<f64>,
}

/// Screen distance (pixels) a sub-sample must lie inside an occluder's outline.
const INSET_PX: f64 = 1.0 / 32.0;
/// Relative depth margin between a brick and what hides it (far above `f32` rounding of keys).
const DEPTH_MARGIN: f64 = 1e-5;

impl Occluder {
    /// Occlusion culling through `view` at `samples` sub-samples per pixel, or `None` where it
    /// cannot be exact (orthographic views, or the eye inside or near the clip box `clip`).
    pub(super) fn new(view: &View, samples: u32, clip: &Aabb) -> Option<Occluder> {
        if view.ortho || clip.is_empty() {
            return None;
        }
        let scale = near_scale(view, clip);
        let d = (clip.min - view.eye).max(view.eye - clip.max).max(DVec3::ZERO).length();
        if d < 1e-3 * scale {
            return None;
        }
        let n = (1..=8u32).find(|n| n * n >= samples).unwrap_or(8) as usize;
        let (width, height) = (view.width as usize, view.height as usize);
        Some(Occluder {
            frustum: Frustum::new(view),
            view: *view,
            width,
            height,
            offsets: (0..n).map(|i| (2 * i + 1) as f64 / (2 * n) as f64).collect(),
            full: if n * n == 64 { u64::MAX } else { (1u64 << (n * n)) - 1 },
            state: Mutex::new(Buffer { mask: vec![0; width * height], far: vec![0.0; width * height] }),
        })
    }

    /// The box's corners in view space, or `None` if one is not in front of the eye.
    fn corners(&self, b: &Aabb) -> Option<[DVec3; 8]> {
        let mut out = [DVec3::ZERO; 8];
        for (c, o) in out.iter_mut().enumerate() {
            let p = DVec3::new(
                if c & 1 == 0 { b.min.x } else { b.max.x },
                if c & 2 == 0 { b.min.y } else { b.max.y },
                if c & 4 == 0 { b.min.z } else { b.max.z },
            );
            *o = self.view.view_from_world(p);
            // NaN counts as not in front.
            if o.z.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
        }
        Some(out)
    }

    fn screen(&self, v: DVec3) -> DVec2 {
        let (x, y) = self.view.screen_from_view(v);
        DVec2::new(x, y)
    }

    /// The pixel range `[x0, x1) × [y0, y1)` of screen points `pts`, grown by one pixel.
    fn pixels(&self, pts: &[DVec2]) -> (usize, usize, usize, usize) {
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for p in pts {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let clamp = |v: f64, m: usize| v.clamp(0.0, m as f64) as usize;
        (
            clamp((lo.x - 1.0).floor(), self.width),
            clamp((hi.x + 1.0).ceil(), self.width),
            clamp((lo.y - 1.0).floor(), self.height),
            clamp((hi.y + 1.0).ceil(), self.height),
        )
    }
}

impl Occlusion for Occluder {
    fn keeps(&self, b: &Aabb) -> bool {
        if !self.frustum.keeps(b) {
            return false;
        }
        let Some(c) = self.corners(b) else { return true };
        let near = c.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        let pts = c.map(|v| self.screen(v));
        let (x0, x1, y0, y1) = self.pixels(&pts);
        let limit = near * (1.0 - DEPTH_MARGIN);
        let buf = self.state.lock().expect("occlusion buffer");
        for y in y0..y1 {
            for x in x0..x1 {
                let i = x + self.width * y;
                if buf.mask[i] != self.full
                    || buf.far[i].partial_cmp(&limit) != Some(std::cmp::Ordering::Less)
                {
                    return true;
                }
            }
        }
        false
    }

    fn order(&self, b: &Aabb) -> f64 {
        let mut near = f64::INFINITY;
        for c in 0..8 {
            let p = DVec3::new(
                if c & 1 == 0 { b.min.x } else { b.max.x },
                if c & 2 == 0 { b.min.y } else { b.max.y },
                if c & 4 == 0 { b.min.z } else { b.max.z },
            );
            near = near.min(self.view.view_from_world(p).z);
        }
        near
    }

    fn add_solid(&self, boxes: &[Aabb]) {
        let mut buf = self.state.lock().expect("occlusion buffer");
        let n = self.offsets.len();
        // Nearest boxes first: a pixel keeps the largest bound among the boxes that cover its
        // sub-samples, so the first to cover them should be the nearest.
        let mut order: Vec<(f64, usize, [DVec3; 8])> = boxes
            .iter()
            .enumerate()
            .filter_map(|(k, b)| {
                let c = self.corners(b)?;
                Some((c.iter().map(|v| v.z).fold(0.0, f64::max), k, c))
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (far, _, c) in order {
            let hull = convex_hull(c.map(|v| self.screen(v)));
            if hull.len() < 3 {
                continue;
            }
            let (x0, x1, y0, y1) = self.pixels(&hull);
            // Nothing to add where every pixel is covered already by something no farther.
            let redundant = (y0..y1).all(|y| {
                (x0..x1).all(|x| {
                    let i = x + self.width * y;
                    buf.mask[i] == self.full && buf.far[i] <= far
                })
            });
            if redundant {
                continue;
            }
            // The outline shrunk by the inset, as half-planes `n·p ≥ d` (`n` of unit length).
            let planes: Vec<(DVec2, f64)> = (0..hull.len())
                .filter_map(|k| {
                    let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
                    let e = b - a;
                    let n = DVec2::new(-e.y, e.x).try_normalize()?;
                    Some((n, n.dot(a) + INSET_PX))
                })
                .collect();
            // The inside's x-interval on the line at height `y` (empty: lo > hi). A convex
            // region: a pixel is inside when its four corners are, a sub-sample when its row's
            // interval holds it.
            let span = |y: f64| {
                let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
                for &(nv, d) in &planes {
                    let rest = d - nv.y * y;
                    if nv.x > 0.0 {
                        lo = lo.max(rest / nv.x);
                    } else if nv.x < 0.0 {
                        hi = hi.min(rest / nv.x);
                    } else if rest > 0.0 {
                        return (1.0, 0.0);
                    }
                }
                (lo, hi)
            };
            let mut rows = [(0.0, 0.0); 8];
            for y in y0..y1 {
                let fy = y as f64;
                let (t, bt) = (span(fy), span(fy + 1.0));
                let (full_lo, full_hi) = (t.0.max(bt.0), t.1.min(bt.1));
                let (mut any_lo, mut any_hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for (r, oy) in rows.iter_mut().zip(&self.offsets) {
                    *r = span(fy + oy);
                    if r.0 <= r.1 {
                        any_lo = any_lo.min(r.0);
                        any_hi = any_hi.max(r.1);
                    }
                }
                if any_lo > any_hi {
                    continue;
                }
                let xa = (any_lo.floor().max(x0 as f64)) as usize;
                let xb = ((any_hi.floor() + 1.0).min(x1 as f64)) as usize;
                for x in xa..xb {
                    let fx = x as f64;
                    let m = if fx >= full_lo && fx + 1.0 <= full_hi {
                        self.full
                    } else {
                        let mut m = 0u64;
                        for (j, r) in rows[..n].iter().enumerate() {
                            for (i, ox) in self.offsets.iter().enumerate() {
                                let sx = fx + ox;
                                if r.0 <= sx && sx <= r.1 {
                                    m |= 1 << (i + n * j);
                                }
                            }
                        }
                        m
                    };
                    let i = x + self.width * y;
                    if m == self.full && (buf.mask[i] != self.full || far < buf.far[i]) {
                        // This box alone bounds every sub-sample of the pixel.
                        buf.far[i] = far;
                        buf.mask[i] = m;
                    } else if m & !buf.mask[i] != 0 {
                        buf.far[i] = if buf.mask[i] == 0 { far } else { buf.far[i].max(far) };
                        buf.mask[i] |= m;
                    }
                }
            }
        }
    }
}

/// The convex hull of `pts`, counter-clockwise in a y-up frame (Andrew's monotone chain).
fn convex_hull(mut pts: [DVec2; 8]) -> Vec<DVec2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(16);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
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
    // No absolute floor: the near plane must scale with the scene (a scene at 1e-12 scale).
    if far.is_finite() && far > 0.0 {
        far
    } else {
        1.0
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
