//! Rendering: camera, rasterizer (A-buffer), deferred shading, images.
//!
//! The paper's pipeline: the soft object is polygonized into a fine mesh whose vertices carry a
//! normal, `<f,h,c>` and optionally a colour; [`raster::rasterize`] scans it into a [`GBuffer`]
//! of antialiased fragments; [`shade_gbuffer`] then textures and lights every visible fragment
//! once (deferred shading), compositing fragments by coverage over the background.

pub mod aov;
pub mod bvh;
pub mod camera;
pub mod image;
pub mod light;
pub mod pipeline;
pub mod raster;
pub mod raytrace;
pub mod surface;

pub use camera::{Camera, Projection, View};
pub use image::Image;
pub use light::{blinn_phong, Finish, Light, Lighting};
pub use raster::{rasterize, Fragment, GBuffer, RasterOptions, SUPPORTED_SAMPLES};

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

use crate::mesh::Mesh;

/// What deferred shading knows about one fragment.
#[derive(Debug, Clone, Copy)]
pub struct ShadePoint<'a> {
    /// The fragment (interpolated position, normal, `<f,h,c>`, colour).
    pub fragment: &'a Fragment,
    /// Unit direction from the point to the eye.
    pub to_eye: DVec3,
    /// The mesh the fragment's triangle belongs to.
    pub mesh: &'a Mesh,
}

impl ShadePoint<'_> {
    /// `∂<f,h,c>/∂P` along the surface (the tangential part; zero along the normal), from the
    /// fragment's triangle. Bump mapping pulls texture gradients back to world space with it;
    /// computed on request, as only bumps need it.
    #[must_use]
    pub fn jacobian(&self) -> DMat3 {
        mesh_triangle(self.mesh, self.fragment.triangle)
    }
}

/// Turns a fragment into a colour (linear RGB): textures, bumps and lighting.
pub trait Shader: Sync {
    /// Colour of the surface at `p`.
    fn shade(&self, p: &ShadePoint<'_>) -> Vec3;
}

impl<F: Fn(&ShadePoint<'_>) -> Vec3 + Sync> Shader for F {
    fn shade(&self, p: &ShadePoint<'_>) -> Vec3 {
        self(p)
    }
}

/// The tangential Jacobian `∂fhc/∂P` of a linearly interpolated triangle: `J·e₁ = Δfhc₁`,
/// `J·e₂ = Δfhc₂`, `J·n = 0`. Zero for a degenerate triangle.
#[must_use]
pub fn triangle_jacobian(p: [DVec3; 3], t: [DVec3; 3]) -> DMat3 {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let n = e1.cross(e2);
    let m = DMat3::from_cols(e1, e2, n.normalize_or_zero());
    if m.determinant().abs() < 1e-300 {
        return DMat3::ZERO;
    }
    DMat3::from_cols(t[1] - t[0], t[2] - t[0], DVec3::ZERO) * m.inverse()
}

fn mesh_triangle(mesh: &Mesh, tri: u32) -> DMat3 {
    let [a, b, c] = mesh.triangles[tri as usize].map(|i| i as usize);
    let p = |i: usize| DVec3::from_array(mesh.positions[i].map(f64::from));
    let t = |i: usize| DVec3::from_array(mesh.fhc[i].map(f64::from));
    triangle_jacobian([p(a), p(b), p(c)], [t(a), t(b), t(c)])
}

/// Deferred shading: shade every fragment once and composite by coverage over `background`.
#[must_use]
pub fn shade_gbuffer(
    gbuf: &GBuffer,
    mesh: &Mesh,
    view: &View,
    background: Vec3,
    shader: &dyn Shader,
) -> Image {
    let w = gbuf.width as usize;
    // Built in parallel, pixel by pixel (a serial fill of the background touched every page
    // first).
    let (pixels, alpha): (Vec<Vec3>, Vec<f32>) = (0..w * gbuf.height as usize)
        .into_par_iter()
        .map(|i| {
            let frags = gbuf.pixel((i % w) as u32, (i / w) as u32);
            if frags.is_empty() {
                return (background, 0.0);
            }
            let mut c = Vec3::ZERO;
            let mut covered = 0.0f32;
            for f in frags {
                let p = f.position.as_dvec3();
                let to_eye = if view.ortho { -view.forward } else { (view.eye - p).normalize_or_zero() };
                let sp = ShadePoint { fragment: f, to_eye, mesh };
                c += shader.shade(&sp) * f.coverage;
                covered += f.coverage;
            }
            let covered = covered.min(1.0);
            (c + background * (1.0 - covered), covered)
        })
        .unzip();
    Image { width: gbuf.width, height: gbuf.height, pixels, alpha }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_jacobian_maps_edges() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let t = [DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 3.0, 1.0)];
        let j = triangle_jacobian(p, t);
        assert!((j * DVec3::X - t[1]).length() < 1e-12);
        assert!((j * DVec3::Y - t[2]).length() < 1e-12);
        assert!((j * DVec3::Z).length() < 1e-12);
    }
}
