//! Output assembly: vertices numbered brick by brick, triangles from the case table (each
//! edge's vertex looked up in the brick that owns it), and the component count.

use rayon::prelude::*;

use super::brick::BrickData;
use super::lattice::{brick_id, Ctx};
use super::tables::{case_table, EDGE_ORIGIN};
use super::{Mesh, PolygonizeError, PolygonizeStats, B};
use crate::math::hash::FxMap;
use crate::par::{par_concat, par_fill};

impl Ctx<'_> {
    /// The mesh of the processed `bricks` (sorted by lattice coordinates) into `out`.
    pub(super) fn assemble(
        &self,
        bricks: &[BrickData],
        out: &mut Mesh,
        stats: &mut PolygonizeStats,
    ) -> Result<(), PolygonizeError> {
        let voff = self.number(bricks, stats)?;
        copy_vertices(bricks, out);
        out.origin = self.origin.to_array();
        triangles(bricks, &voff, stats.triangles, &mut out.triangles);
        if self.opts.count_components {
            stats.components = count_components(stats.vertices, &out.triangles);
        }
        Ok(())
    }

    /// Each brick's first vertex number (and the total), and the output's counts into `stats`.
    fn number(
        &self,
        bricks: &[BrickData],
        stats: &mut PolygonizeStats,
    ) -> Result<Vec<usize>, PolygonizeError> {
        let mut voff = Vec::with_capacity(bricks.len() + 1);
        let (mut nv, mut nt) = (0usize, 0usize);
        for d in bricks {
            voff.push(nv);
            nv += d.verts.positions.len();
            nt += d.emitted() as usize;
        }
        voff.push(nv);
        stats.bricks = bricks.len();
        self.budget.check_vertices(nv, nt)?;
        stats.vertices = nv;
        stats.triangles = nt;
        stats.surface_cells = bricks
            .iter()
            .filter(|d| d.emit)
            .map(|d| d.cells.iter().filter(|&&c| d.leaf_kept(c)).count() as u64)
            .sum();
        Ok(voff)
    }
}

/// Vertex attributes: parallel copies of each brick's into disjoint chunks of `out`.
fn copy_vertices(bricks: &[BrickData], out: &mut Mesh) {
    fn fill<T: Copy + Send + Sync>(dst: &mut Vec<T>, bricks: &[BrickData], get: impl Fn(&BrickData) -> &[T]) {
        par_concat(dst, &bricks.iter().map(get).collect::<Vec<_>>());
    }
    fill(&mut out.positions, bricks, |d| &d.verts.positions);
    fill(&mut out.normals, bricks, |d| &d.verts.normals);
    fill(&mut out.fhc, bricks, |d| &d.verts.fhc);
    if let Some(colors) = &mut out.colors {
        fill(colors, bricks, |d| &d.verts.colors);
    }
}

/// The `nt` triangles of the crossed cells, brick by brick in parallel, into `out`; `voff`:
/// each brick's first vertex number.
fn triangles(bricks: &[BrickData], voff: &[usize], nt: usize, out: &mut Vec<[u32; 3]>) {
    let index: FxMap<u64, usize> = bricks.iter().enumerate().map(|(i, d)| (brick_id(d.coord), i)).collect();
    let table = case_table();
    par_fill(out, nt, bricks.iter().map(|d| d.emitted() as usize), |bi, dst| {
        let d = &bricks[bi];
        if !d.emit {
            return 0;
        }
        // Owners of the edges a cell can use: self and the +x, +y, +z, +xy, +xz, +yz bricks.
        let mut owners: [Option<(usize, &BrickData)>; 7] = [None; 7];
        for (o, slot) in owners.iter_mut().enumerate() {
            let off = [o & 1, (o >> 1) & 1, (o >> 2) & 1];
            let c = [0, 1, 2].map(|a| d.coord[a] + off[a]);
            if let Some(&i) = index.get(&brick_id(c)) {
                *slot = Some((voff[i], &bricks[i]));
            }
        }
        let mut n = 0;
        let every_leaf = d.leaves == u64::MAX;
        for &packed in &d.cells {
            if !every_leaf && !d.leaf_kept(packed) {
                continue;
            }
            let case = (packed & 0xff) as u8;
            let li = (packed >> 8) as usize;
            let (ci, cj, ck) = (li % B, (li / B) % B, li / (B * B));
            // Each used edge's vertex, looked up once per cell (its triangles share edges).
            let mut index = [u32::MAX; 12];
            for tri in table.triangles(case) {
                let mut t = [0u32; 3];
                for (v, &e) in t.iter_mut().zip(tri) {
                    let slot = &mut index[e as usize];
                    if *slot == u32::MAX {
                        let (o, a) = EDGE_ORIGIN[e as usize];
                        let mut l = [ci + o[0], cj + o[1], ck + o[2]];
                        let mut owner = 0;
                        for (x, lx) in l.iter_mut().enumerate() {
                            if *lx == B {
                                *lx = 0;
                                owner |= 1 << x;
                            }
                        }
                        let (base, od) = owners[owner].expect("the brick owning a crossed edge is processed");
                        *slot = (base + od.vertex(l[0], l[1], l[2], a) as usize) as u32;
                    }
                    *v = *slot;
                }
                dst[n].write(t);
                n += 1;
            }
        }
        n
    });
}

/// Connected components of the triangles' vertex graph, by a concurrent union-find (in
/// parallel over chunks of triangles): a union links the larger root under the smaller by
/// compare-and-swap, retrying if either root moved, and finds halve paths the same way. The
/// count does not depend on the order the unions run in.
fn count_components(nv: usize, tris: &[[u32; 3]]) -> usize {
    use std::sync::atomic::{AtomicU32, Ordering};
    let parent: Vec<AtomicU32> = (0..nv as u32).map(AtomicU32::new).collect();
    let find = |mut x: u32| -> u32 {
        loop {
            let p = parent[x as usize].load(Ordering::Acquire);
            if p == x {
                return x;
            }
            let g = parent[p as usize].load(Ordering::Acquire);
            if g != p {
                // Path halving; losing the race only leaves the longer path.
                let _ = parent[x as usize].compare_exchange(p, g, Ordering::AcqRel, Ordering::Relaxed);
            }
            x = g;
        }
    };
    let union = |a: u32, b: u32| {
        let (mut a, mut b) = (a, b);
        loop {
            a = find(a);
            b = find(b);
            if a == b {
                return;
            }
            let (hi, lo) = (a.max(b), a.min(b));
            if parent[hi as usize].compare_exchange(hi, lo, Ordering::AcqRel, Ordering::Relaxed).is_ok() {
                return;
            }
        }
    };
    tris.par_chunks(1 << 15).for_each(|chunk| {
        for t in chunk {
            union(t[0], t[1]);
            union(t[0], t[2]);
        }
    });
    parent.par_iter().enumerate().filter(|(i, p)| p.load(Ordering::Relaxed) == *i as u32).count()
}
