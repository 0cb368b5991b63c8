//! Cameras: where the eye is, where it looks, and how world points map to pixels.
//!
//! Screen space: x to the right, y down, in pixels, `(0, 0)` the top-left corner of the top-left
//! pixel, pixel centres at half-integers. View space: right-handed, `forward` is the viewing
//! direction, depth is the distance along it.

use glam::DVec3;

use crate::de::MAX_MAGNITUDE;
use crate::math::Aabb;

/// Perspective or orthographic projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Perspective with a vertical field of view in degrees (0 < fov < 180).
    Perspective {
        /// Vertical field of view, degrees.
        fov_y: f64,
    },
    /// Orthographic, `height` world units from the bottom to the top of the image.
    Orthographic {
        /// Height of the view in world units.
        height: f64,
    },
}

/// A camera: eye position, look-at point, up direction and projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position (world space).
    pub position: DVec3,
    /// The point at the centre of the image (world space).
    pub look_at: DVec3,
    /// Up direction (world space; need not be perpendicular to the view direction).
    pub up: DVec3,
    /// Projection.
    pub projection: Projection,
}

/// Default vertical field of view of [`Camera::framing`], degrees.
pub const DEFAULT_FOV_Y: f64 = 35.0;

/// Default viewing direction of [`Camera::framing`]: from the front (+z), a little above and
/// to the right, looking at the centre.
pub const DEFAULT_VIEW_FROM: DVec3 = DVec3::new(0.25, 0.35, 1.0);

impl Camera {
    /// A perspective camera that frames `bounds` whole, seen from [`DEFAULT_VIEW_FROM`], with
    /// [`DEFAULT_FOV_Y`], for an image of aspect `width / height`.
    #[must_use]
    pub fn framing(bounds: &Aabb, aspect: f64) -> Camera {
        let (center, radius) = if bounds.is_empty() {
            (DVec3::ZERO, 1.0)
        } else {
            // No absolute floor: a scene scaled by 1e-12 frames like the same scene at scale 1.
            let r = 0.5 * bounds.size().length();
            (bounds.center(), if r > 0.0 { r } else { 1.0 })
        };
        // The narrower of the two fields of view decides the distance that fits the sphere.
        let half_h = (DEFAULT_FOV_Y.to_radians() * 0.5).tan();
        let half_narrow = (half_h * aspect.min(1.0)).atan();
        let distance = radius / half_narrow.sin() * 1.05;
        Camera {
            position: center + DEFAULT_VIEW_FROM.normalize() * distance,
            look_at: center,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_y: DEFAULT_FOV_Y },
        }
    }

    /// The camera's orthonormal basis `(right, up, forward)`, or `None` when `position` and
    /// `look_at` coincide or `up` is parallel to the view direction.
    #[must_use]
    pub fn basis(&self) -> Option<(DVec3, DVec3, DVec3)> {
        let forward = (self.look_at - self.position).try_normalize()?;
        let right = forward.cross(self.up).try_normalize()?;
        Some((right, right.cross(forward), forward))
    }

    /// Check that the camera can form an image.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.position.is_finite() && self.look_at.is_finite() && self.up.is_finite()) {
            return Err("camera position, look_at and up must be finite".into());
        }
        // Distances must square without overflow (scene files keep to ±1e30, far inside).
        let far = self.position.abs().max(self.look_at.abs()).max_element();
        if far > 1e100 {
            return Err(format!(
                "camera position or look_at {far:e} is outside softex's numeric range (scene files \
                 allow -{MAX_MAGNITUDE:e}..{MAX_MAGNITUDE:e}; see docs/limits.md)"
            ));
        }
        if self.basis().is_none() {
            return Err("camera `look_at` must differ from `position`, and `up` must not be parallel to the view direction".into());
        }
        match self.projection {
            Projection::Perspective { fov_y } if !(fov_y > 0.0 && fov_y < 180.0) => {
                Err(format!("camera `fov` must be between 0 and 180 degrees (exclusive), got {fov_y}"))
            }
            Projection::Orthographic { height } if !(height > 0.0 && height.is_finite()) => {
                Err(format!("camera `height` must be a finite number > 0, got {height}"))
            }
            _ => Ok(()),
        }
    }

    /// [`Camera::view`] for a camera that passes [`Camera::validate`], or what is wrong with it:
    /// the way for a camera that is not known to be valid (a scene's framing camera).
    pub fn try_view(&self, width: u32, height: u32) -> Result<View, String> {
        self.validate()?;
        Ok(self.view(width, height))
    }

    /// The camera prepared for an image of `width × height` pixels.
    ///
    /// # Panics
    /// If the camera is degenerate (see [`Camera::validate`]; [`Camera::try_view`] returns
    /// the error instead).
    #[must_use]
    pub fn view(&self, width: u32, height: u32) -> View {
        let (right, up, forward) = self.basis().expect("a valid camera");
        let aspect = f64::from(width) / f64::from(height);
        let (half_h, ortho) = match self.projection {
            Projection::Perspective { fov_y } => ((fov_y.to_radians() * 0.5).tan(), false),
            Projection::Orthographic { height } => (0.5 * height, true),
        };
        View {
            eye: self.position,
            right,
            up,
            forward,
            half_w: half_h * aspect,
            half_h,
            ortho,
            width: f64::from(width),
            height: f64::from(height),
        }
    }
}

/// A camera bound to an image size: projects points and generates rays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Eye position.
    pub eye: DVec3,
    /// Unit right vector.
    pub right: DVec3,
    /// Unit up vector.
    pub up: DVec3,
    /// Unit viewing direction.
    pub forward: DVec3,
    /// Half the image width: `tan` of the half field of view (perspective) or world units (ortho).
    pub half_w: f64,
    /// Half the image height, as `half_w`.
    pub half_h: f64,
    /// Orthographic projection.
    pub ortho: bool,
    /// Image width in pixels.
    pub width: f64,
    /// Image height in pixels.
    pub height: f64,
}

impl View {
    /// View-space coordinates `(x right, y up, depth)` of world point `p`.
    #[inline]
    #[must_use]
    pub fn view_from_world(&self, p: DVec3) -> DVec3 {
        let v = p - self.eye;
        DVec3::new(v.dot(self.right), v.dot(self.up), v.dot(self.forward))
    }

    /// Screen position `(x, y)` in pixels of a view-space point (depth > 0 for perspective).
    #[inline]
    #[must_use]
    pub fn screen_from_view(&self, v: DVec3) -> (f64, f64) {
        let (x, y) = if self.ortho { (v.x, v.y) } else { (v.x / v.z, v.y / v.z) };
        ((x / self.half_w + 1.0) * 0.5 * self.width, (1.0 - y / self.half_h) * 0.5 * self.height)
    }

    /// The world-space extent of one pixel on the surface at `p` with unit normal `n`: the
    /// displacements across the tangent plane that one pixel step along the screen's x and y
    /// axes makes (ray differentials). Towards grazing angles the stretch is capped at 16 times
    /// the head-on extent.
    #[must_use]
    pub fn pixel_axes(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        let spacing = 2.0 * self.half_h / self.height;
        let (d, step) = if self.ortho {
            (self.forward, spacing)
        } else {
            let v = p - self.eye;
            (v.normalize_or_zero(), spacing * v.dot(self.forward).max(0.0))
        };
        let (dx, dy) = (self.right * step, -self.up * step);
        let dn = d.dot(n);
        if dn.abs() < 1e-12 {
            return (dx, dy);
        }
        // Slide each screen-parallel step along the ray onto the tangent plane.
        let cap = 16.0 * step;
        let onto = |e: DVec3| {
            let t = e - d * (e.dot(n) / dn);
            // Well inside the cap (nearly every fragment): no square root. `length` is the
            // root of `length_squared`, so this gives the same bits as the test below.
            if t.length_squared() <= 0.25 * cap * cap {
                return t;
            }
            let l = t.length();
            if l > cap {
                t * (cap / l)
            } else {
                t
            }
        };
        (onto(dx), onto(dy))
    }

    /// The ray through screen position `(sx, sy)` (pixels): origin and unit direction.
    #[must_use]
    pub fn ray(&self, sx: f64, sy: f64) -> (DVec3, DVec3) {
        let nx = (2.0 * sx / self.width - 1.0) * self.half_w;
        let ny = (1.0 - 2.0 * sy / self.height) * self.half_h;
        if self.ortho {
            (self.eye + self.right * nx + self.up * ny, self.forward)
        } else {
            (self.eye, (self.forward + self.right * nx + self.up * ny).normalize())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_and_rays_agree() {
        for projection in [Projection::Perspective { fov_y: 40.0 }, Projection::Orthographic { height: 3.0 }]
        {
            let cam = Camera {
                position: DVec3::new(1.0, 2.0, 5.0),
                look_at: DVec3::ZERO,
                up: DVec3::Y,
                projection,
            };
            let view = cam.view(320, 200);
            for (sx, sy) in [(0.5, 0.5), (160.0, 100.0), (300.25, 17.75)] {
                let (o, d) = view.ray(sx, sy);
                let p = o + d * 4.0;
                let (x, y) = view.screen_from_view(view.view_from_world(p));
                assert!(
                    (x - sx).abs() < 1e-9 && (y - sy).abs() < 1e-9,
                    "{projection:?}: {x},{y} vs {sx},{sy}"
                );
            }
            let (x, y) = view.screen_from_view(view.view_from_world(DVec3::ZERO));
            assert!((x - 160.0).abs() < 1e-9 && (y - 100.0).abs() < 1e-9);
        }
    }

    #[test]
    fn framing_contains_the_bounds() {
        let b = Aabb::new(DVec3::new(-1.0, -2.0, -0.5), DVec3::new(3.0, 1.0, 0.5));
        for aspect in [0.5, 1.0, 2.0] {
            let cam = Camera::framing(&b, aspect);
            let view = cam.view((200.0 * aspect) as u32, 200);
            for i in 0..8 {
                let c = DVec3::new(
                    if i & 1 == 0 { b.min.x } else { b.max.x },
                    if i & 2 == 0 { b.min.y } else { b.max.y },
                    if i & 4 == 0 { b.min.z } else { b.max.z },
                );
                let (x, y) = view.screen_from_view(view.view_from_world(c));
                assert!(x >= 0.0 && x <= view.width && y >= 0.0 && y <= view.height, "corner {c} at {x},{y}");
            }
        }
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        let mut cam = Camera::framing(&Aabb::new(DVec3::ZERO, DVec3::ONE), 1.0);
        assert!(cam.validate().is_ok());
        cam.up = cam.look_at - cam.position;
        assert!(cam.validate().is_err());
        cam.up = DVec3::Y;
        cam.projection = Projection::Perspective { fov_y: 180.0 };
        assert!(cam.validate().is_err());
    }

    /// Issue 18, finding 4: a framing camera for bounds whose size overflows, or a camera at
    /// 1e308, is an error from `try_view`, never the panic `view` documents.
    #[test]
    fn try_view_returns_errors_instead_of_panicking() {
        let huge = Aabb::new(DVec3::splat(-1e200), DVec3::splat(1e200));
        assert!(Camera::framing(&huge, 1.0).try_view(8, 8).is_err());
        let mut cam = Camera::framing(&Aabb::new(DVec3::ZERO, DVec3::ONE), 1.0);
        cam.position = DVec3::new(1e308, 0.0, 0.0);
        assert!(cam.try_view(8, 8).unwrap_err().contains("numeric range"));
        cam.position = cam.look_at;
        assert!(cam.try_view(8, 8).is_err());
        // Tiny scenes frame like unit ones (no absolute floor on the framing radius).
        let tiny = Camera::framing(&Aabb::new(DVec3::splat(-1e-12), DVec3::splat(1e-12)), 1.0);
        let unit = Camera::framing(&Aabb::new(DVec3::splat(-1.0), DVec3::splat(1.0)), 1.0);
        assert!((tiny.position * 1e12 - unit.position).length() < 1e-9);
    }
}
