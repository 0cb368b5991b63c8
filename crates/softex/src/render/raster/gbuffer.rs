//! The A-buffer (G-buffer): per-pixel fragment lists as the rasterizer leaves them, and
//! deferred shading over them — every visible fragment textured and lit once, composited by
//! coverage.

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

use crate::camera::View;
use crate::mesh::Mesh;
use crate::render::image::Image;

/// Tile edge length in pixels: the rasterizer's unit of work and the G-buffer's unit of storage.
pub const TILE: usize = 16;

/// One visible piece of a pixel: the part of one triangle that wins some of its sub-samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fragment {
    /// Index of the mesh triangle.
    pub triangle: u32,
    /// Fraction of the pixel's sub-samples this fragment covers, in (0, 1]: `mask`'s bits over
    /// the sample count.
    pub coverage: f32,
    /// The pixel's sub-samples it covers (its A-buffer coverage mask): bit `i + n·j` for the
    /// sub-sample in column `i`, row `j` (down) of the pixel's `n × n` grid. The masks of one
    /// pixel's fragments are disjoint.
    pub mask: u64,
    /// View depth (distance along the viewing direction).
    pub depth: f32,
    /// Position, interpolated, relative to the mesh's [`Mesh::origin`] (world space when that
    /// is zero, as for every mesh near the world's origin; [`ShadePoint::position`] adds it
    /// back in `f64`).
    pub position: Vec3,
    /// Normal, interpolated and normalised.
    pub normal: Vec3,
    /// `<f,h,c>`, interpolated.
    pub fhc: Vec3,
    /// Vertex colour (linear RGB 0..1), interpolated, when the mesh has colours.
    pub color: Option<Vec3>,
}

/// Per-pixel fragment lists, front to back (the A-buffer / G-buffer).
///
/// Stored as the rasterizer made them, one block per 16×16-pixel tile: each tile's
/// fragments in raster order within the tile, exactly sized, so the buffer is written once and
/// never copied or regrown.
#[derive(Debug, Clone, Default)]
pub struct GBuffer {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Sub-samples per pixel.
    pub samples: u32,
    /// Tiles per image row.
    pub(super) tiles_x: usize,
    /// Row-major over tiles.
    pub(super) tiles: Vec<TileFragments>,
}

/// One tile's fragments: local pixel `l` (row-major within the tile) owns
/// `fragments[start[l]..start[l + 1]]`; an empty tile has no `start`.
#[derive(Debug, Clone, Default)]
pub(super) struct TileFragments {
    pub(super) start: Box<[u32]>,
    pub(super) fragments: Box<[Fragment]>,
}

impl GBuffer {
    /// The fragments of pixel `(x, y)`, nearest first.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    #[must_use]
    #[inline]
    pub fn pixel(&self, x: u32, y: u32) -> &[Fragment] {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside {}×{}", self.width, self.height);
        let (x, y) = (x as usize, y as usize);
        let tile = &self.tiles[x / TILE + self.tiles_x * (y / TILE)];
        if tile.start.is_empty() {
            return &[];
        }
        let x0 = x - x % TILE;
        let tw = TILE.min(self.width as usize - x0);
        let l = (x - x0) + tw * (y % TILE);
        &tile.fragments[tile.start[l] as usize..tile.start[l + 1] as usize]
    }

    /// Every fragment, tile by tile (row-major over 16×16-pixel tiles, raster order within
    /// each).
    pub fn fragments(&self) -> impl Iterator<Item = &Fragment> + '_ {
        self.tiles.iter().flat_map(|t| t.fragments.iter())
    }

    /// How many distinct triangles own a fragment, of a mesh of `triangles` triangles: the
    /// triangles the image shows.
    #[must_use]
    pub fn visible_triangles(&self, triangles: usize) -> usize {
        let mut seen = vec![0u64; triangles.div_ceil(64)];
        for f in self.fragments() {
            let t = f.triangle as usize;
            if let Some(w) = seen.get_mut(t / 64) {
                *w |= 1 << (t % 64);
            }
        }
        seen.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Fraction of pixel `(x, y)` covered by the surface.
    #[must_use]
    pub fn coverage(&self, x: u32, y: u32) -> f32 {
        self.pixel(x, y).iter().map(|f| f.coverage).sum::<f32>().min(1.0)
    }
}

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
    /// The fragment's world position, in `f64`: its [`Fragment::position`] plus the mesh's
    /// origin.
    #[must_use]
    #[inline]
    pub fn position(&self) -> DVec3 {
        world(self.mesh, self.fragment.position.as_dvec3())
    }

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

/// `origin + p` for a position `p` relative to `mesh`'s origin (`p` itself when that is zero,
/// bit for bit).
#[inline]
pub(super) fn world(mesh: &Mesh, p: DVec3) -> DVec3 {
    if mesh.has_origin() {
        DVec3::from_array(mesh.origin) + p
    } else {
        p
    }
}

/// The tangential Jacobian `∂fhc/∂P` of a linearly interpolated triangle: `J·e₁ = Δfhc₁`,
/// `J·e₂ = Δfhc₂`, `J·n = 0`. Zero for a degenerate triangle.
#[must_use]
pub fn triangle_jacobian(p: [DVec3; 3], t: [DVec3; 3]) -> DMat3 {
    edge_frame_inverse(p).map_or(DMat3::ZERO, |inv| jacobian_in_frame(inv, t))
}

/// The inverse of the triangle's edge frame `[p₁ − p₀, p₂ − p₀, n̂]` (`n̂` the unit normal),
/// which maps a point's offset from `p₀` to its barycentric `(λ₁, λ₂)` and its height above
/// the plane; `None` for a degenerate triangle.
#[must_use]
pub(super) fn edge_frame_inverse(p: [DVec3; 3]) -> Option<DMat3> {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let n = e1.cross(e2);
    let m = DMat3::from_cols(e1, e2, n.normalize_or_zero());
    if m.determinant().abs() < 1e-300 {
        return None;
    }
    Some(m.inverse())
}

/// [`triangle_jacobian`] from the triangle's [`edge_frame_inverse`].
#[must_use]
pub(super) fn jacobian_in_frame(inv: DMat3, t: [DVec3; 3]) -> DMat3 {
    DMat3::from_cols(t[1] - t[0], t[2] - t[0], DVec3::ZERO) * inv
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
                let p = world(mesh, f.position.as_dvec3());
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
