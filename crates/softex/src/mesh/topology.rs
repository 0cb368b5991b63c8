//! Combinatorial and geometric checks of a triangle mesh: manifoldness, orientation,
//! components, Euler characteristic, volume, and mesh hygiene (duplicates, degenerates).
//!
//! Used by the polygonizer's tests and by other crates' tests; the checks are exact (they work
//! on vertex indices and on the `f32` positions as stored, widened to `f64`).

use super::Mesh;

/// What [`MeshTopology::analyze`] finds in a mesh.
///
/// An undirected edge is a pair of vertex indices joined by at least one triangle side.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshTopology {
    /// Number of vertices (`positions.len()`).
    pub vertices: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Number of distinct undirected edges.
    pub edges: usize,
    /// Edges used by exactly one triangle (holes in the surface).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges used by exactly two triangles that traverse it in the same direction
    /// (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Referenced vertices whose surrounding triangles do not form a single fan (their link is
    /// not one cycle, or one path on a boundary).
    pub non_manifold_vertices: usize,
    /// Connected components (union-find over triangles sharing a vertex).
    pub components: usize,
    /// Euler characteristic `V − E + F`, counting referenced vertices only.
    pub euler_characteristic: i64,
    /// Euler characteristic of each component (components ordered by their lowest triangle).
    pub component_euler: Vec<i64>,
    /// Signed volume of each component (same order); positive when outward oriented.
    pub component_volume: Vec<f64>,
    /// Signed volume `Σ det(v0, v1, v2) / 6`: positive for outward-oriented closed surfaces.
    pub signed_volume: f64,
    /// Vertices whose position equals (bitwise, `-0` = `+0`) that of a lower-numbered vertex.
    pub duplicate_vertices: usize,
    /// Vertices no triangle uses.
    pub unreferenced_vertices: usize,
    /// Triangles with a repeated index, an index out of range, or zero area (exactly
    /// collinear positions).
    pub degenerate_triangles: usize,
}

impl MeshTopology {
    /// Analyse `mesh`.
    #[must_use]
    pub fn analyze(mesh: &Mesh) -> MeshTopology {
        let nv = mesh.positions.len();
        let tris = &mesh.triangles;
        let pos = |i: u32| -> [f64; 3] { mesh.positions[i as usize].map(f64::from) };

        // Degenerate triangles, referenced vertices, volume.
        let mut degenerate = 0;
        let mut referenced = vec![false; nv];
        let mut valid = Vec::with_capacity(tris.len());
        for t in tris {
            let in_range = t.iter().all(|&i| (i as usize) < nv);
            if in_range {
                for &i in t {
                    referenced[i as usize] = true;
                }
            }
            let repeated = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
            let bad = !in_range || repeated || {
                let (a, b, c) = (pos(t[0]), pos(t[1]), pos(t[2]));
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
                n == [0.0; 3]
            };
            if bad {
                degenerate += 1;
            }
            valid.push(in_range && !repeated);
        }
        let unreferenced = referenced.iter().filter(|r| !**r).count();

        // Edges: (min, max, +1 if traversed min→max else −1, triangle).
        let mut half: Vec<(u32, u32, i8)> = Vec::with_capacity(tris.len() * 3);
        for (t, ok) in tris.iter().zip(&valid) {
            if !ok {
                continue;
            }
            for s in 0..3 {
                let (a, b) = (t[s], t[(s + 1) % 3]);
                if a < b {
                    half.push((a, b, 1));
                } else {
                    half.push((b, a, -1));
                }
            }
        }
        half.sort_unstable();
        let (mut edges, mut boundary, mut non_manifold, mut misoriented) = (0, 0, 0, 0);
        let mut i = 0;
        while i < half.len() {
            let mut j = i;
            let mut dir = 0i64;
            while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
                dir += i64::from(half[j].2);
                j += 1;
            }
            edges += 1;
            match j - i {
                1 => boundary += 1,
                2 if dir != 0 => misoriented += 1,
                2 => {}
                _ => non_manifold += 1,
            }
            i = j;
        }

        // Vertex links: the opposite sides of the triangles around each vertex must form one
        // cycle (or one path at a boundary).
        let mut starts = vec![0usize; nv + 1];
        for (t, ok) in tris.iter().zip(&valid) {
            if *ok {
                for &v in t {
                    starts[v as usize + 1] += 1;
                }
            }
        }
        for v in 0..nv {
            starts[v + 1] += starts[v];
        }
        let mut fill = starts.clone();
        let mut link: Vec<(u32, u32)> = vec![(0, 0); starts[nv]];
        for (t, ok) in tris.iter().zip(&valid) {
            if *ok {
                for s in 0..3 {
                    let v = t[s] as usize;
                    link[fill[v]] = (t[(s + 1) % 3], t[(s + 2) % 3]);
                    fill[v] += 1;
                }
            }
        }
        let mut non_manifold_vertices = 0;
        let mut nodes: Vec<u32> = Vec::new();
        let mut parent: Vec<usize> = Vec::new();
        let mut degree: Vec<u32> = Vec::new();
        for v in 0..nv {
            let l = &link[starts[v]..starts[v + 1]];
            if l.is_empty() {
                continue;
            }
            nodes.clear();
            for &(a, b) in l {
                nodes.push(a);
                nodes.push(b);
            }
            nodes.sort_unstable();
            nodes.dedup();
            parent.clear();
            parent.extend(0..nodes.len());
            degree.clear();
            degree.resize(nodes.len(), 0);
            let idx = |x: u32| nodes.binary_search(&x).expect("node listed");
            for &(a, b) in l {
                let (ia, ib) = (idx(a), idx(b));
                degree[ia] += 1;
                degree[ib] += 1;
                let (ra, rb) = (find(&mut parent, ia), find(&mut parent, ib));
                parent[ra] = rb;
            }
            let roots = (0..nodes.len()).filter(|&i| find(&mut parent, i) == i).count();
            let ends = degree.iter().filter(|&&d| d == 1).count();
            let ok = roots == 1 && degree.iter().all(|&d| d <= 2) && (ends == 0 || ends == 2);
            if !ok {
                non_manifold_vertices += 1;
            }
        }

        // Components: union-find over vertices joined by triangles.
        let mut parent: Vec<usize> = (0..nv).collect();
        for (t, ok) in tris.iter().zip(&valid) {
            if *ok {
                for s in 1..3 {
                    let (a, b) = (find(&mut parent, t[0] as usize), find(&mut parent, t[s] as usize));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        let mut comp_of_root = vec![usize::MAX; nv];
        let mut comp_v = Vec::new();
        let mut comp_f = Vec::new();
        let mut comp_vol = Vec::new();
        let mut signed_volume = 0.0;
        for (t, ok) in tris.iter().zip(&valid) {
            if !ok {
                continue;
            }
            let r = find(&mut parent, t[0] as usize);
            if comp_of_root[r] == usize::MAX {
                comp_of_root[r] = comp_f.len();
                comp_v.push(0i64);
                comp_f.push(0i64);
                comp_vol.push(0.0);
            }
            let c = comp_of_root[r];
            comp_f[c] += 1;
            let (a, b, d) = (pos(t[0]), pos(t[1]), pos(t[2]));
            let det = a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0])
                + a[2] * (b[0] * d[1] - b[1] * d[0]);
            comp_vol[c] += det / 6.0;
            signed_volume += det / 6.0;
        }
        for (v, _) in referenced.iter().enumerate().filter(|(_, r)| **r) {
            let r = find(&mut parent, v);
            comp_v[comp_of_root[r]] += 1;
        }
        let mut comp_e = vec![0i64; comp_f.len()];
        let mut i = 0;
        while i < half.len() {
            let mut j = i;
            while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
                j += 1;
            }
            let r = find(&mut parent, half[i].0 as usize);
            comp_e[comp_of_root[r]] += 1;
            i = j;
        }
        let component_euler: Vec<i64> =
            (0..comp_f.len()).map(|c| comp_v[c] - comp_e[c] + comp_f[c]).collect();
        let euler_characteristic = component_euler.iter().sum();

        // Duplicate positions.
        let key = |p: &[f32; 3]| p.map(|x| if x == 0.0 { 0u32 } else { x.to_bits() });
        let mut keys: Vec<[u32; 3]> = mesh.positions.iter().map(key).collect();
        keys.sort_unstable();
        let duplicate_vertices = keys.windows(2).filter(|w| w[0] == w[1]).count();

        MeshTopology {
            vertices: nv,
            triangles: tris.len(),
            edges,
            boundary_edges: boundary,
            non_manifold_edges: non_manifold,
            misoriented_edges: misoriented,
            non_manifold_vertices,
            components: comp_f.len(),
            euler_characteristic,
            component_euler,
            component_volume: comp_vol,
            signed_volume,
            duplicate_vertices,
            unreferenced_vertices: unreferenced,
            degenerate_triangles: degenerate,
        }
    }

    /// Closed, 2-manifold and consistently oriented: no boundary, non-manifold or misoriented
    /// edge and no non-manifold vertex.
    #[must_use]
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.misoriented_edges == 0
            && self.non_manifold_vertices == 0
    }

    /// [`MeshTopology::is_closed_manifold`] and no duplicate, unreferenced vertex or
    /// degenerate triangle.
    #[must_use]
    pub fn is_clean_closed_manifold(&self) -> bool {
        self.is_closed_manifold()
            && self.duplicate_vertices == 0
            && self.unreferenced_vertices == 0
            && self.degenerate_triangles == 0
    }
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra(offset: f32) -> Mesh {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Mesh {
            positions: p.iter().map(|q| q.map(|x| x + offset)).collect(),
            normals: vec![[0.0; 3]; 4],
            fhc: vec![[0.0; 3]; 4],
            colors: None,
            origin: [0.0; 3],
            // Outward: counter-clockwise seen from outside.
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn tetrahedron_is_a_clean_sphere() {
        let t = MeshTopology::analyze(&tetra(0.0));
        assert!(t.is_clean_closed_manifold(), "{t:?}");
        assert_eq!(t.euler_characteristic, 2);
        assert_eq!(t.components, 1);
        assert!((t.signed_volume - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn flipped_and_open_meshes_are_detected() {
        let mut m = tetra(0.0);
        m.triangles[0] = [0, 1, 2];
        let t = MeshTopology::analyze(&m);
        assert_eq!(t.misoriented_edges, 3);
        m.triangles.pop();
        let t = MeshTopology::analyze(&m);
        assert_eq!(t.boundary_edges, 3);
        assert!(!t.is_closed_manifold());
    }

    #[test]
    fn two_tetrahedra_make_two_components() {
        let mut m = tetra(0.0);
        let n = tetra(5.0);
        m.positions.extend(n.positions);
        m.normals.extend(n.normals);
        m.fhc.extend(n.fhc);
        m.triangles.extend(n.triangles.iter().map(|t| t.map(|i| i + 4)));
        m.positions.push([9.0; 3]);
        m.normals.push([0.0; 3]);
        m.fhc.push([0.0; 3]);
        let t = MeshTopology::analyze(&m);
        assert_eq!(t.components, 2);
        assert_eq!(t.component_euler, vec![2, 2]);
        assert_eq!(t.euler_characteristic, 4);
        assert_eq!(t.unreferenced_vertices, 1);
        assert!(t.is_closed_manifold());
    }

    #[test]
    fn bow_tie_vertex_is_non_manifold() {
        // Two tetrahedra sharing one vertex.
        let mut m = tetra(0.0);
        let p = [[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        m.positions.extend(p.iter().skip(1).copied());
        m.normals.extend([[0.0; 3]; 3]);
        m.fhc.extend([[0.0; 3]; 3]);
        m.triangles.extend([[0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]]);
        let t = MeshTopology::analyze(&m);
        assert_eq!(t.non_manifold_vertices, 1);
        assert_eq!(t.boundary_edges, 0);
    }
}
