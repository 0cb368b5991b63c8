//! Marching-cubes case table, generated from first principles on first use.
//!
//! Conventions: cube corner `c` (0..8) sits at offset `(c & 1, (c >> 1) & 1, (c >> 2) & 1)`;
//! bit `c` of a case index is set when corner `c` is inside (`F > magic`). Cube edge `e` (0..12)
//! runs along axis `a = e / 4` from the corner whose two other coordinates are the bits of
//! `e % 4` (low bit: the lower-numbered other axis) — see [`EDGE_ORIGIN`].
//!
//! How each of the 256 cases is built:
//!
//! 1. On each of the six faces the crossed edges (endpoints of opposite sign) are joined by
//!    segments. A face has 0, 2 or 4 crossed edges; with 4 (the ambiguous face: diagonal corners
//!    alike) the two *inside* corners are always cut off separately, i.e. the inside is only ever
//!    connected along lattice edges ("6-connected") and the outside across faces. The rule looks
//!    at the four face corners only, so the two cells sharing a face always draw the same
//!    segments: the surface is watertight.
//! 2. Each segment is directed so that the surface lies to its left seen from the outside region
//!    (Stokes orientation of an outward-normal surface); every crossed edge then has one incoming
//!    and one outgoing segment, and the segments close into vertex-disjoint loops.
//! 3. Each loop is triangulated (dynamic programming over polygon triangulations) using no
//!    diagonal whose two endpoints lie on a common cube face. Such a diagonal would lie in the
//!    face shared with the neighbouring cell, which might use it too; forbidding them makes every
//!    interior triangle edge private to its cell, hence every mesh edge is shared by exactly two
//!    triangles (2-manifold) and no triangle can appear twice. A valid triangulation exists for
//!    every loop of every case (checked by the unit tests); among them the one with the shortest
//!    diagonals (squared length, edge-midpoint embedding) is kept. Triangles follow the loop's
//!    orientation, so they are counter-clockwise seen from outside.
//!
//! The result has at most 5 triangles per case and loops of at most 7 vertices.

use std::sync::OnceLock;

/// Bit offsets `(dx, dy, dz)` of cube corner `c`.
#[must_use]
pub const fn corner_offset(c: usize) -> [usize; 3] {
    [c & 1, (c >> 1) & 1, (c >> 2) & 1]
}

/// For each cube edge: `(corner offset of its lower end, axis)`.
pub const EDGE_ORIGIN: [([usize; 3], usize); 12] = {
    let mut out = [([0usize; 3], 0usize); 12];
    let mut e = 0;
    while e < 12 {
        let a = e / 4;
        let (a1, a2) = match a {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let mut o = [0usize; 3];
        o[a1] = e & 1;
        o[a2] = (e >> 1) & 1;
        out[e] = (o, a);
        e += 1;
    }
    out
};

/// The two corners of cube edge `e`: `(lower, upper)` along its axis.
#[must_use]
pub const fn edge_corners(e: usize) -> (usize, usize) {
    let (o, a) = EDGE_ORIGIN[e];
    let c0 = o[0] | (o[1] << 1) | (o[2] << 2);
    (c0, c0 | (1 << a))
}

/// The triangles of every case, as cube-edge triples.
#[derive(Debug, Clone)]
pub struct CaseTable {
    /// `tris[start[case] as usize .. start[case + 1] as usize]` are the triangles of `case`.
    pub start: [u16; 257],
    /// Cube-edge triples, counter-clockwise seen from outside.
    pub tris: Vec<[u8; 3]>,
}

impl CaseTable {
    /// The triangles of `case`.
    #[inline]
    #[must_use]
    pub fn triangles(&self, case: u8) -> &[[u8; 3]] {
        let c = case as usize;
        &self.tris[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Number of triangles of `case`.
    #[inline]
    #[must_use]
    pub fn count(&self, case: u8) -> u32 {
        let c = case as usize;
        u32::from(self.start[c + 1] - self.start[c])
    }
}

/// The table, built once.
#[must_use]
pub fn case_table() -> &'static CaseTable {
    static TABLE: OnceLock<CaseTable> = OnceLock::new();
    TABLE.get_or_init(build)
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn corner_pos(c: usize) -> V3 {
    corner_offset(c).map(|x| x as f64)
}

fn edge_mid(e: usize) -> V3 {
    let (c0, c1) = edge_corners(e);
    let (p, q) = (corner_pos(c0), corner_pos(c1));
    [(p[0] + q[0]) * 0.5, (p[1] + q[1]) * 0.5, (p[2] + q[2]) * 0.5]
}

/// The two faces `(axis, side)` that edge `e` lies on.
fn edge_faces(e: usize) -> [(usize, usize); 2] {
    let (o, a) = EDGE_ORIGIN[e];
    let others: Vec<usize> = (0..3).filter(|&x| x != a).collect();
    [(others[0], o[others[0]]), (others[1], o[others[1]])]
}

/// True when cube edges `e1` and `e2` lie on a common face.
pub(crate) fn share_face(e1: usize, e2: usize) -> bool {
    let (f1, f2) = (edge_faces(e1), edge_faces(e2));
    f1.iter().any(|f| f2.contains(f))
}

/// The oriented loops of `case` (lists of cube edges).
pub(crate) fn case_loops(case: u8) -> Vec<Vec<usize>> {
    let inside = |c: usize| (case >> c) & 1 == 1;
    let crossed = |e: usize| {
        let (c0, c1) = edge_corners(e);
        inside(c0) != inside(c1)
    };
    let mut next = [usize::MAX; 12];
    for a in 0..3 {
        for side in 0..2 {
            let mut n = [0.0; 3];
            n[a] = if side == 1 { 1.0 } else { -1.0 };
            let corners: Vec<usize> = (0..8).filter(|&c| corner_offset(c)[a] == side).collect();
            let edges: Vec<usize> = (0..12)
                .filter(|&e| {
                    let (c0, c1) = edge_corners(e);
                    corners.contains(&c0) && corners.contains(&c1) && crossed(e)
                })
                .collect();
            // (p, q, direction from inside to outside)
            let mut segs: Vec<(usize, usize, V3)> = Vec::new();
            match edges.len() {
                0 => {}
                2 => {
                    let mean = |want: bool| {
                        let pts: Vec<V3> =
                            corners.iter().filter(|&&c| inside(c) == want).map(|&c| corner_pos(c)).collect();
                        let k = pts.len() as f64;
                        pts.iter().fold([0.0; 3], |s, p| [s[0] + p[0] / k, s[1] + p[1] / k, s[2] + p[2] / k])
                    };
                    segs.push((edges[0], edges[1], sub(mean(false), mean(true))));
                }
                4 => {
                    // Cut off each inside corner on its own.
                    for &c in corners.iter().filter(|&&c| inside(c)) {
                        let es: Vec<usize> = edges
                            .iter()
                            .copied()
                            .filter(|&e| {
                                let (c0, c1) = edge_corners(e);
                                c0 == c || c1 == c
                            })
                            .collect();
                        debug_assert_eq!(es.len(), 2);
                        let (m0, m1) = (edge_mid(es[0]), edge_mid(es[1]));
                        let mid = [(m0[0] + m1[0]) * 0.5, (m0[1] + m1[1]) * 0.5, (m0[2] + m1[2]) * 0.5];
                        segs.push((es[0], es[1], sub(mid, corner_pos(c))));
                    }
                }
                _ => unreachable!("a face has an even number of crossed edges"),
            }
            for (p, q, dir) in segs {
                // Boundary direction T = N × n for outward surface normal N and face normal n.
                let t = cross(dir, n);
                let d = dot(sub(edge_mid(q), edge_mid(p)), t);
                debug_assert!(d.abs() > 1e-9);
                let (p, q) = if d > 0.0 { (p, q) } else { (q, p) };
                debug_assert_eq!(next[p], usize::MAX);
                next[p] = q;
            }
        }
    }
    let mut loops = Vec::new();
    let mut seen = [false; 12];
    for e in 0..12 {
        if next[e] == usize::MAX || seen[e] {
            continue;
        }
        let mut l = vec![e];
        seen[e] = true;
        let mut x = next[e];
        while x != e {
            l.push(x);
            seen[x] = true;
            x = next[x];
        }
        loops.push(l);
    }
    loops
}

/// Best triangulation of a loop without same-face diagonals, as loop-position triples.
pub(crate) fn triangulate(l: &[usize]) -> Option<Vec<[usize; 3]>> {
    let n = l.len();
    // best[i][j]: (cost, split k) for the sub-polygon i..=j.
    let mut best = vec![vec![(f64::INFINITY, usize::MAX); n]; n];
    for i in 0..n - 1 {
        best[i][i + 1] = (0.0, usize::MAX);
    }
    let diag = |x: usize, y: usize| -> f64 {
        if y - x == 1 || (x == 0 && y == n - 1) {
            0.0
        } else if share_face(l[x], l[y]) {
            f64::INFINITY
        } else {
            let d = sub(edge_mid(l[x]), edge_mid(l[y]));
            dot(d, d)
        }
    };
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            for k in i + 1..j {
                let c = best[i][k].0 + best[k][j].0 + diag(i, k) + diag(k, j);
                if c < best[i][j].0 {
                    best[i][j] = (c, k);
                }
            }
        }
    }
    if !best[0][n - 1].0.is_finite() {
        return None;
    }
    let mut out = Vec::new();
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j - i < 2 {
            continue;
        }
        let k = best[i][j].1;
        out.push([i, k, j]);
        stack.push((i, k));
        stack.push((k, j));
    }
    out.sort_unstable();
    Some(out)
}

fn build() -> CaseTable {
    let mut start = [0u16; 257];
    let mut tris = Vec::new();
    for (case, first) in start.iter_mut().take(256).enumerate() {
        *first = tris.len() as u16;
        for l in case_loops(case as u8) {
            let t = triangulate(&l).expect("every marching-cubes loop has a clean triangulation");
            for [a, b, c] in t {
                tris.push([l[a] as u8, l[b] as u8, l[c] as u8]);
            }
        }
    }
    start[256] = tris.len() as u16;
    CaseTable { start, tris }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_are_distinct_and_axis_aligned() {
        let mut seen = std::collections::HashSet::new();
        for (e, &(_, axis)) in EDGE_ORIGIN.iter().enumerate() {
            let (c0, c1) = edge_corners(e);
            assert_eq!(c1 ^ c0, 1 << axis);
            assert!(seen.insert((c0, c1)));
        }
    }

    #[test]
    fn every_case_uses_each_crossed_edge_in_one_loop() {
        for case in 0..=255u8 {
            let loops = case_loops(case);
            let mut used = [0; 12];
            for l in &loops {
                assert!(l.len() >= 3 && l.len() <= 7, "case {case}: loop {l:?}");
                for &e in l {
                    used[e] += 1;
                }
            }
            for (e, &u) in used.iter().enumerate() {
                let (c0, c1) = edge_corners(e);
                let crossed = ((case >> c0) & 1) != ((case >> c1) & 1);
                assert_eq!(u, usize::from(crossed), "case {case} edge {e}");
            }
        }
    }

    #[test]
    fn table_has_no_face_diagonals_and_at_most_five_triangles() {
        let t = case_table();
        assert_eq!(t.count(0), 0);
        assert_eq!(t.count(255), 0);
        for case in 0..=255u8 {
            assert!(t.count(case) <= 5);
            let loops = case_loops(case);
            let total: usize = loops.iter().map(|l| l.len() - 2).sum();
            assert_eq!(t.count(case) as usize, total, "case {case}");
            // Every triangle edge that is not a loop segment joins edges on no common face.
            for tri in t.triangles(case) {
                for s in 0..3 {
                    let (a, b) = (tri[s] as usize, tri[(s + 1) % 3] as usize);
                    let is_segment = loops.iter().any(|l| {
                        (0..l.len()).any(|i| {
                            let (p, q) = (l[i], l[(i + 1) % l.len()]);
                            (p, q) == (a, b) || (p, q) == (b, a)
                        })
                    });
                    assert!(is_segment || !share_face(a, b), "case {case}: diagonal {a}-{b}");
                }
            }
        }
    }

    /// Random inside/outside lattices (arbitrary sign patterns, far nastier than fields make):
    /// meshing every cell with the table and one vertex per crossed lattice edge gives a closed,
    /// oriented 2-manifold.
    #[test]
    fn random_sign_lattices_give_closed_oriented_manifolds() {
        use crate::mesh::{Mesh, MeshTopology};
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let t = case_table();
        for trial in 0..200 {
            let n = 7;
            let density = [2, 4, 6][trial % 3];
            let inside = |c: [usize; 3], bits: &[bool]| bits[c[0] + n * (c[1] + n * c[2])];
            let bits: Vec<bool> = (0..n * n * n)
                .map(|i| {
                    let c = [i % n, (i / n) % n, i / (n * n)];
                    let border = c.iter().any(|&x| x == 0 || x == n - 1);
                    !border && next() % 8 < density
                })
                .collect();
            let mut ids = std::collections::HashMap::new();
            let mut mesh = Mesh::default();
            for k in 0..n - 1 {
                for j in 0..n - 1 {
                    for i in 0..n - 1 {
                        let mut case = 0u8;
                        for c in 0..8 {
                            let o = corner_offset(c);
                            if inside([i + o[0], j + o[1], k + o[2]], &bits) {
                                case |= 1 << c;
                            }
                        }
                        for tri in t.triangles(case) {
                            let v = tri.map(|e| {
                                let (o, a) = EDGE_ORIGIN[e as usize];
                                let g = [i + o[0], j + o[1], k + o[2]];
                                *ids.entry((g, a)).or_insert_with(|| {
                                    let mut p = g.map(|x| x as f32);
                                    p[a] += 0.5;
                                    mesh.positions.push(p);
                                    mesh.normals.push([0.0; 3]);
                                    mesh.fhc.push([0.0; 3]);
                                    (mesh.positions.len() - 1) as u32
                                })
                            });
                            mesh.triangles.push(v);
                        }
                    }
                }
            }
            let topo = MeshTopology::analyze(&mesh);
            assert!(topo.is_clean_closed_manifold(), "trial {trial}: {topo:?}");
            if !mesh.triangles.is_empty() {
                assert!(topo.signed_volume > 0.0, "trial {trial}: {topo:?}");
            }
        }
    }

    #[test]
    fn single_corner_triangles_face_away_from_the_corner() {
        let t = case_table();
        for c in 0..8 {
            for (case, sign) in [(1u8 << c, 1.0), (!(1u8 << c), -1.0)] {
                let tris = t.triangles(case);
                assert_eq!(tris.len(), 1);
                let p = tris[0].map(|e| edge_mid(e as usize));
                let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
                // Inside corner c alone: outward is away from c; the complement flips it.
                let d = dot(n, sub(p[0], corner_pos(c))) * sign;
                assert!(d > 0.0, "case {case}");
            }
        }
    }
}
