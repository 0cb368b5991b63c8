//! Polygon meshes of soft objects: the polygonizer and the indexed mesh it produces.
//!
//! [`polygonize()`] (or [`polygonize_into()`], into a mesh the caller reuses; algorithm and
//! guarantees: module `polygonize`) turns a [`Field`](crate::model::Field) into a closed,
//! oriented, 2-manifold [`Mesh`] whose vertices lie on `F = magic` and carry analytic normals and
//! `<f,h,c>`; `topology` checks such meshes ([`MeshTopology`]).

mod polygonize;
mod topology;

pub(crate) use polygonize::Occlusion;
pub use polygonize::{
    polygonize, polygonize_into, ColorFn, PolygonizeError, PolygonizeOptions, PolygonizeStats, VisibleFn,
};
pub use topology::MeshTopology;

/// An indexed triangle mesh whose vertices carry what the paper's renderer needs: position,
/// unit normal (from the analytic field gradient, pointing outward), `<f,h,c>`, and optionally a
/// colour.
///
/// Invariants (stated by whoever builds it; the polygonizer guarantees them): every attribute
/// vector has one entry per vertex; every index is `< positions.len()`; triangles are
/// counter-clockwise seen from outside (the right-hand normal points outward).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, relative to [`Mesh::origin`] (world space when it is zero, as for
    /// every mesh near the world's origin).
    pub positions: Vec<[f32; 3]>,
    /// The world position the vertex positions are relative to (world = `origin + position`,
    /// in `f64`; [`Mesh::world_position`]). The polygonizer leaves it zero unless `f32` world
    /// positions would be too coarse for its cell (a model far from the world's origin); then
    /// it is a lattice corner near the mesh's centre, and the renderer and the exports add it
    /// back (PLY and OBJ in `f64`, glTF as the node's translation).
    pub origin: [f64; 3],
    /// Unit outward normals, `−∇F/|∇F|`.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates `<f,h,c>` per vertex.
    pub fhc: Vec<[f32; 3]>,
    /// Optional per-vertex colour (linear RGB in 0..=255 is *not* implied: sRGB-encoded bytes).
    pub colors: Option<Vec<[u8; 3]>>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The world position of vertex `i`: `origin + positions[i]`, in `f64`.
    #[must_use]
    pub fn world_position(&self, i: usize) -> glam::DVec3 {
        let p = glam::Vec3::from_array(self.positions[i]).as_dvec3();
        if self.origin == [0.0; 3] {
            p
        } else {
            glam::DVec3::from_array(self.origin) + p
        }
    }

    /// Whether the positions are relative to a non-zero [`Mesh::origin`].
    #[must_use]
    pub fn has_origin(&self) -> bool {
        self.origin != [0.0; 3]
    }

    /// Empty the mesh, keeping its allocations for reuse.
    pub fn clear(&mut self) {
        self.origin = [0.0; 3];
        self.positions.clear();
        self.normals.clear();
        self.fhc.clear();
        if let Some(c) = &mut self.colors {
            c.clear();
        }
        self.triangles.clear();
    }
}
