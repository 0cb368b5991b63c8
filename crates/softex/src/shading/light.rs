//! Lights and Blinn–Phong shading.

use glam::{DVec3, Vec3};

/// A light source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// Parallel light travelling along `direction` (from the light towards the scene).
    Directional {
        /// Direction the light travels (need not be unit length).
        direction: DVec3,
        /// Linear RGB colour.
        color: Vec3,
        /// Multiplier on `color`.
        intensity: f32,
    },
    /// Light from a point, without distance fall-off (as POV-Ray's default `light_source`).
    Point {
        /// Position (world space).
        position: DVec3,
        /// Linear RGB colour.
        color: Vec3,
        /// Multiplier on `color`.
        intensity: f32,
    },
}

impl Light {
    /// Unit direction from `p` towards the light, and the distance to it (∞ for directional).
    #[must_use]
    pub fn towards(&self, p: DVec3) -> (DVec3, f64) {
        match *self {
            Light::Directional { direction, .. } => (-direction.normalize(), f64::INFINITY),
            Light::Point { position, .. } => {
                let d = position - p;
                let len = d.length();
                (d / len, len)
            }
        }
    }

    /// `color · intensity`.
    #[must_use]
    pub fn radiance(&self) -> Vec3 {
        match *self {
            Light::Directional { color, intensity, .. } | Light::Point { color, intensity, .. } => {
                color * intensity
            }
        }
    }
}

/// The lights of a scene and its ambient term.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    /// Ambient light (linear RGB), multiplied by the surface colour.
    pub ambient: Vec3,
    /// Light sources.
    pub lights: Vec<Light>,
}

impl Default for Lighting {
    /// A warm key light from the upper left front, a cool dimmer fill from the right, and a
    /// little ambient light.
    fn default() -> Self {
        Lighting {
            ambient: Vec3::splat(0.12),
            lights: vec![
                Light::Directional {
                    direction: DVec3::new(0.6, -0.8, -0.5),
                    color: Vec3::new(1.0, 0.96, 0.9),
                    intensity: 0.9,
                },
                Light::Directional {
                    direction: DVec3::new(-0.7, -0.2, -0.4),
                    color: Vec3::new(0.75, 0.85, 1.0),
                    intensity: 0.3,
                },
            ],
        }
    }
}

/// Specular reflection of the surface (Blinn–Phong).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finish {
    /// Diffuse reflectance multiplier (default 1).
    pub diffuse: f32,
    /// Specular reflectance, white highlights (default 0.35).
    pub specular: f32,
    /// Blinn–Phong exponent (default 40).
    pub shininess: f32,
}

impl Default for Finish {
    fn default() -> Self {
        Finish { diffuse: 1.0, specular: 0.35, shininess: 40.0 }
    }
}

/// Blinn–Phong: `ambient·albedo + Σ_lights radiance·(diffuse·albedo·max(n·l, 0) +
/// specular·max(n·h, 0)^shininess)`, skipping lights for which `shadowed(l, distance)` is true.
/// `n` is the unit shading normal, `to_eye` the unit direction from the point to the eye.
#[must_use]
pub fn blinn_phong(
    albedo: Vec3,
    n: DVec3,
    p: DVec3,
    to_eye: DVec3,
    lighting: &Lighting,
    finish: &Finish,
    mut shadowed: impl FnMut(DVec3, f64) -> bool,
) -> Vec3 {
    let mut c = lighting.ambient * albedo;
    for light in &lighting.lights {
        let (l, dist) = light.towards(p);
        let ndl = n.dot(l);
        if ndl <= 0.0 || shadowed(l, dist) {
            continue;
        }
        let h = (l + to_eye).normalize_or_zero();
        let spec =
            if finish.specular > 0.0 { (n.dot(h).max(0.0) as f32).powf(finish.shininess) } else { 0.0 };
        c +=
            light.radiance() * (albedo * (finish.diffuse * ndl as f32) + Vec3::splat(finish.specular * spec));
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambert_and_highlight() {
        let lighting = Lighting {
            ambient: Vec3::ZERO,
            lights: vec![Light::Directional { direction: -DVec3::Z, color: Vec3::ONE, intensity: 1.0 }],
        };
        let matte = Finish { specular: 0.0, ..Finish::default() };
        let c = blinn_phong(Vec3::ONE, DVec3::Z, DVec3::ZERO, DVec3::Z, &lighting, &matte, |_, _| false);
        assert!((c - Vec3::ONE).length() < 1e-6);
        let tilted = DVec3::new(0.0, 60f64.to_radians().sin(), 60f64.to_radians().cos());
        let c = blinn_phong(Vec3::ONE, tilted, DVec3::ZERO, DVec3::Z, &lighting, &matte, |_, _| false);
        assert!((c.x - 0.5).abs() < 1e-6, "cos 60° = 0.5, got {c}");
        let c = blinn_phong(Vec3::ONE, DVec3::Z, DVec3::ZERO, DVec3::Z, &lighting, &matte, |_, _| true);
        assert_eq!(c, Vec3::ZERO, "a shadowed point gets only ambient light");
        let shiny = Finish { specular: 0.5, ..Finish::default() };
        let c = blinn_phong(Vec3::ZERO, DVec3::Z, DVec3::ZERO, DVec3::Z, &lighting, &shiny, |_, _| false);
        assert!((c.x - 0.5).abs() < 1e-6, "a mirror-direction highlight of strength 0.5");
    }
}
