//! The polygonizer: a surface-following marching-cubes mesher for `F = magic`.
//!
//! # Algorithm
//!
//! The space is a regular lattice of spacing `cell` laid over the clip box
//! ([`PolygonizeOptions::bounds`]). A lattice corner is **inside** when `F > magic` (exactly
//! `F == magic`, and NaN, count as outside) *and* it lies in the clip box; corners outside the
//! box are outside, which caps the surface where the box cuts it, so the mesh stays closed.
//! A cell is **crossed** when its eight corners are not all alike. The mesh is the marching-cubes
//! surface of every crossed cell.
//!
//! Work is done in *bricks* of 16³ cells, following the surface as in Wyvill, McPheeters and
//! Wyvill's "Data Structure for Soft Objects" and Bloomenthal's polygonizer, but at brick
//! granularity: a brick is processed only if it holds a crossed cell, and visited bricks are kept
//! in a hash table. Processing a brick fills its 17³ corners with [`Field::sample_lattice`] (a
//! row splat over the keys touching the brick), classifies cells with bit masks, and emits one
//! vertex per crossed lattice edge it owns (the edge's lower corner lies in the brick). A brick
//! whose face shows a sign change hands the brick across that face to the next wave; waves run
//! in parallel (rayon), as do vertex placement (per brick) and output assembly. Cost therefore
//! grows with the surface area (times the brick size), not with the volume of the bounds; the
//! bound search below adds work only where bounds cannot decide, outside processed bricks (on the
//! benchmark scenes, well under 1 % more cells). Corner values are computed from global lattice indices only, so a
//! corner shared by several bricks gets bitwise the same value, hence the same sign, in each of
//! them (corners on brick faces are evaluated once per brick that holds them: 19 % extra work
//! that keeps bricks independent).
//!
//! # Seeding, and which components are found
//!
//! Two sources of seed bricks, then surface following from them:
//!
//! 1. **Key centres**: from the lattice corner nearest each positive key's centre, if it is
//!    inside, walk along +x to the first outside corner; the cell on that edge is crossed. The
//!    walks run in rounds of doubling size, each followed before the next, and a key whose
//!    corner lies in a brick already processed with a crossed cell is not walked: its inside
//!    component (if any) crosses that brick, so it is already being followed (see `Ctx::run`).
//!    A blob of many overlapping keys costs a few walks, not one per key.
//! 2. **Exhaustive bound search** (when [`PolygonizeOptions::complete_search`], the default): an
//!    octree over the lattice, pruned by conservative bounds. For a box, each key's contribution
//!    is bounded using only its centre, strength and reach ([`Field::key_reach`]): kernels
//!    decrease with distance, so a positive key contributes at most its value at the box's
//!    nearest point and at least its value at the farthest point (ellipsoids and segments via
//!    their bounding radii), and the reverse for negative keys. A box is discarded when its
//!    upper bound is `< magic` (no corner can be inside), when its lower bound is `> magic` and
//!    it holds no outside-the-box corner (no corner can be outside), or when it lies in a brick
//!    already processed. Surviving boxes are split down to 4³ cells, whose 125 corners are
//!    sampled exactly (the same values the bricks see); any sign change seeds its brick. The
//!    bounds are widened by 1e-9 of the summed strengths, far above rounding in the samples.
//!
//! **Guarantee** (with `complete_search`): every crossed cell of the lattice is polygonized. Every
//! crossed cell is either in a brick reached by surface following, or lies in a 4³ box that no
//! bound can discard (the box has an inside and an outside corner) and is sampled. Hence every
//! component of the inside set, connected along lattice edges, has its entire boundary in the
//! mesh: in particular objects that exist only because several weak keys (each with strength
//! below `magic`) add up, and small droplets far from everything else, as soon as they contain a
//! single lattice corner with `F > magic`. (Features thinner than a cell that contain no lattice
//! corner are below the lattice's resolution and are not meshed.) Without `complete_search`,
//! only components reachable from a key centre are found: those containing the lattice corner
//! nearest some key's centre.
//!
//! # Ambiguity, watertightness, manifoldness
//!
//! Marching cubes rather than tetrahedra (half the triangles for the same lattice). Its
//! ambiguous faces (two diagonal corners inside, two outside) are always resolved the same way:
//! the inside corners are separated (inside corners connect only along lattice edges, outside
//! corners also across face diagonals: 6- and 18-connectivity). The decision depends on the face's four corner signs only, so both cells sharing a face draw the
//! same segments: the surface is **watertight**. Each cell's loops are triangulated without
//! diagonals between two edges of one face (see `tables.rs`), so every mesh edge is shared by
//! exactly two triangles, traversed in opposite directions, and every vertex has a single fan:
//! the mesh is a closed **2-manifold**, **consistently oriented** (counter-clockwise seen from
//! outside, where `F < magic`). It has no duplicate vertex (one vertex per crossed lattice edge,
//! numbered through per-row rank tables, not hashes), no unreferenced vertex, no degenerate
//! triangle.
//!
//! # Vertices
//!
//! On a crossed edge the vertex is the root of `F − magic` along the edge, found on the exact
//! field, not by linear interpolation. The initial guess is a Newton step on the cubic through
//! the four lattice values along the edge's line. The parameter is kept in `[δ, 1 − δ]` with
//! `δ·cell` three `f32` ulps of the largest coordinate, so no two vertices coincide even after
//! rounding to `f32` (a root closer than that to a lattice corner, e.g. at a corner where
//! `F == magic` exactly, moves by those three ulps). Positions are rounded to `f32`; the normal
//! `−∇F/|∇F|` (analytic gradient), `<f,h,c>` and the optional colour are computed by
//! [`Field::sample_with`] *at the rounded position*, bitwise what `field.sample(position)`
//! gives. Two ways to the root, the fast one first:
//!
//! - **Fast (two evaluations, almost every vertex).** `F` and `∂F/∂x_axis` at the guess
//!   ([`Field::value_slope_with`]) give one Newton step, corrected by the cubic's curvature; the
//!   result, rounded to `f32`, is sampled as above. That final sample is also a check: a second
//!   such step from the sampled point estimates the root with an error of the order of the
//!   square of their distance (about an `f32` ulp), and the vertex is accepted only if that
//!   estimate rounds to the *same* `f32` position. Otherwise the estimate is sampled in turn (once more at most), and if
//!   that fails too, or a step leaves the bracket the first evaluation left, the safe way runs.
//!   Each evaluation is made for all the crossed edges of a 4³-cell key bin at once
//!   ([`Field::value_slope_many_with`], [`Field::sample_many_with`]: bitwise the one-point
//!   queries, several points per SIMD instruction).
//! - **Safe (edges the clip box cuts, and the rare fallbacks).** The field is restricted to the
//!   edge ([`Field::restrict_to_segment`]: the few keys whose support meets it, each as
//!   `q(t) = q0 + t·dq`, so evaluating `F` and `dF/dt` costs no matrix product), then
//!   safeguarded Newton (as Numerical Recipes' `rtsafe`: a Newton step, corrected by that cubic's
//!   curvature, when it stays inside the bracket and converges, bisection otherwise) until a
//!   Newton step is below 1e-7 cell or the bracket below 1e-11 cell. The root is then exact to
//!   about 1e-12 cell (worst measured on the test and benchmark scenes: 2e-13).
//!
//! Either way the stored position is the `f32` rounding of a root known to about 1e-12 cell (on
//! the benchmark scenes the fast way gives bitwise the meshes the safe way alone gave), at
//! about two evaluations per vertex (was 3–3.6 with the safe way alone). So `|F(v) − magic| ≤ |∇F|·(1e-12·cell + a few f32 ulps of |v|)`. Cap vertices
//! (where the clip box cuts the inside) lie on the box face and take the face's outward normal.
//!
//! # Determinism
//!
//! The set of processed bricks is the closure of the seeds under the sign-change relation, and
//! every value depends only on lattice indices; bricks are sorted by lattice coordinates before
//! vertices and triangles are numbered. The output is bit-identical whatever the thread count.

use glam::DVec3;
use rayon::prelude::*;

use super::tables::{case_table, EDGE_ORIGIN};
use super::Mesh;
use crate::math::hash::FxMap;
use crate::math::Aabb;
use crate::model::{Field, GridSpec, KeyReach, Sample, SegmentField};
use crate::par::{par_concat, par_fill};

/// Brick edge, in cells.
const B: usize = 16;
/// Octree leaf and vertex key-list bin edge, in cells.
const LEAF: usize = 4;
/// Bins per brick edge.
const SUB: usize = B / LEAF;
/// Stop refining once a Newton step is below this, in cells: quadratic convergence leaves an
/// error of about its square.
const NEWTON_STOP: f64 = 1e-7;
/// Or once the bracket is below this, in cells.
const BRACKET_STOP: f64 = 1e-11;
/// Most field evaluations spent on one vertex (bisection alone reaches `BRACKET_STOP` in 37).
const MAX_NEWTON: usize = 60;
/// Final samples the fast path may spend before it gives up to the safeguarded one.
const FAST_TRIES: usize = 2;
/// Newton steps on the lattice polynomial for the initial guess.
const ROOT_STEPS: usize = 1;

/// A per-vertex colour: `(fhc, position) → sRGB bytes`. The lifetime lets it borrow (a scene,
/// a texture) for the duration of the call.
pub type ColorFn<'a> = dyn Fn(DVec3, DVec3) -> [u8; 3] + Sync + 'a;

/// Options for [`polygonize`].
#[derive(Clone, Copy)]
pub struct PolygonizeOptions<'a> {
    /// Lattice spacing. Default (`None`): `min over keys of R·min(axes) / 8`, so the smallest
    /// key's own sphere (radius `R/2` at strength 1, Wyvill kernel) is about 8 cells across.
    pub cell: Option<f64>,
    /// Clip box. Default (`None`): the field's bounds grown by one cell, so nothing is clipped.
    /// A box that cuts the object caps it with flat faces on the box (the mesh stays closed):
    /// lattice corners outside the box count as outside.
    pub bounds: Option<Aabb>,
    /// Most lattice cells whose corners may be sampled (bricks and search boxes together);
    /// beyond it, [`PolygonizeError::TooManyCells`]. Default 50 M.
    pub max_cells: u64,
    /// Most triangles the mesh may have; beyond it, [`PolygonizeError::TooManyTriangles`].
    /// Default 20 M.
    pub max_triangles: u64,
    /// Seed by the exhaustive bound search as well as from key centres (see the module docs for
    /// what each finds). Default `true`.
    pub complete_search: bool,
    /// Optional per-vertex colour from `<f,h,c>` and position, filling [`Mesh::colors`].
    /// Default `None` (`colors` is then `None`).
    pub color: Option<&'a ColorFn<'a>>,
    /// Count the mesh's connected components into [`PolygonizeStats::components`] (a
    /// union-find over every triangle; a renderer that only draws the mesh can skip it, and
    /// then gets 0). Default `true`.
    pub count_components: bool,
}

impl Default for PolygonizeOptions<'_> {
    fn default() -> Self {
        PolygonizeOptions {
            cell: None,
            bounds: None,
            max_cells: 50_000_000,
            max_triangles: 20_000_000,
            complete_search: true,
            color: None,
            count_components: true,
        }
    }
}

impl std::fmt::Debug for PolygonizeOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolygonizeOptions")
            .field("cell", &self.cell)
            .field("bounds", &self.bounds)
            .field("max_cells", &self.max_cells)
            .field("max_triangles", &self.max_triangles)
            .field("complete_search", &self.complete_search)
            .field("color", &self.color.map(|_| "Fn"))
            .field("count_components", &self.count_components)
            .finish()
    }
}

impl PolygonizeOptions<'_> {
    /// The default cell size for `field`: `min over keys of R·min(axes) / 8` (`None` without keys).
    #[must_use]
    pub fn default_cell(field: &Field) -> Option<f64> {
        (0..field.key_count()).map(|i| field.key_reach(i).min_scale / 8.0).min_by(f64::total_cmp)
    }
}

/// What [`polygonize`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PolygonizeStats {
    /// Lattice spacing used.
    pub cell: f64,
    /// Vertices in the mesh.
    pub vertices: usize,
    /// Triangles in the mesh.
    pub triangles: usize,
    /// Connected components of the mesh (0 when [`PolygonizeOptions::count_components`] is off).
    pub components: usize,
    /// Lattice cells whose corners were sampled (processed bricks and search leaves).
    pub cells_visited: u64,
    /// Crossed cells (cells that produced triangles).
    pub surface_cells: u64,
    /// Bricks processed.
    pub bricks: usize,
    /// Lattice corner values computed (including corners shared by bricks, each time).
    pub corner_evaluations: u64,
    /// Point evaluations of the field spent placing vertices (refinement and final sample).
    pub vertex_evaluations: u64,
    /// Seed bricks from key-centre walks.
    pub seeds: usize,
    /// Further seed bricks found by the bound search.
    pub search_seeds: usize,
}

/// Why [`polygonize`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonizeError {
    /// The cell size is not a finite number > 0.
    #[error("cell size must be a finite number > 0, got {cell}")]
    InvalidCell {
        /// The cell size given.
        cell: f64,
    },
    /// The clip box is empty or not finite.
    #[error("bounds must be a finite, non-empty box, got {min:?}..{max:?}")]
    InvalidBounds {
        /// Lower corner given.
        min: [f64; 3],
        /// Upper corner given.
        max: [f64; 3],
    },
    /// Too many lattice cells would be sampled.
    #[error(
        "cell size {cell} needs more than max_cells = {limit} lattice cells (estimated at least \
         {estimate}); raise PolygonizeOptions::max_cells or use a larger cell"
    )]
    TooManyCells {
        /// The cell size.
        cell: f64,
        /// The cap, [`PolygonizeOptions::max_cells`].
        limit: u64,
        /// Estimated number of cells needed (a lower bound: the work found so far).
        estimate: u64,
    },
    /// The mesh would have too many triangles.
    #[error(
        "cell size {cell} gives more than max_triangles = {limit} triangles (estimated at least \
         {estimate}); raise PolygonizeOptions::max_triangles or use a larger cell"
    )]
    TooManyTriangles {
        /// The cell size.
        cell: f64,
        /// The cap, [`PolygonizeOptions::max_triangles`].
        limit: u64,
        /// Estimated number of triangles (extrapolated from the bricks done so far).
        estimate: u64,
    },
    /// The cell is too small for `f32` vertex positions this far from the origin.
    #[error(
        "cell size {cell} is below f32 resolution at coordinate {coordinate} (vertices would \
         merge); use a larger cell or move the model nearer the origin"
    )]
    BelowPrecision {
        /// The cell size.
        cell: f64,
        /// The largest coordinate magnitude of the lattice.
        coordinate: f64,
    },
}

/// Polygonize `F = magic` into `out` (cleared first; its allocations are reused).
///
/// See the [module docs](self) for the algorithm and the guarantees on the output.
pub fn polygonize(
    field: &Field,
    opts: &PolygonizeOptions,
    out: &mut Mesh,
) -> Result<PolygonizeStats, PolygonizeError> {
    out.clear();
    if opts.color.is_some() {
        out.colors.get_or_insert_with(Vec::new);
    } else {
        out.colors = None;
    }
    let Some(default_cell) = PolygonizeOptions::default_cell(field) else {
        return Ok(PolygonizeStats { cell: opts.cell.unwrap_or(0.0), ..PolygonizeStats::default() });
    };
    let cell = opts.cell.unwrap_or(default_cell);
    if !(cell.is_finite() && cell > 0.0) {
        return Err(PolygonizeError::InvalidCell { cell });
    }
    if let Some(b) = opts.bounds {
        if !(b.min.is_finite() && b.max.is_finite()) || b.is_empty() {
            return Err(PolygonizeError::InvalidBounds { min: b.min.to_array(), max: b.max.to_array() });
        }
    }
    let support = field.bounds().expanded(cell);
    let clip = match opts.bounds {
        Some(b) => Aabb::new(b.min.max(support.min), b.max.min(support.max)),
        None => support,
    };
    let mut stats = PolygonizeStats { cell, ..PolygonizeStats::default() };
    if clip.is_empty() {
        return Ok(stats);
    }
    let ctx = Ctx::new(field, opts, clip, cell)?;
    let bricks = ctx.run(&mut stats)?;
    ctx.assemble(&bricks, out, &mut stats)?;
    Ok(stats)
}

/// [`polygonize`] into a new mesh.
pub fn try_polygonize(
    field: &Field,
    opts: &PolygonizeOptions,
) -> Result<(Mesh, PolygonizeStats), PolygonizeError> {
    let mut mesh = Mesh::default();
    let stats = polygonize(field, opts, &mut mesh)?;
    Ok((mesh, stats))
}

// ---------------------------------------------------------------------------------------------
// Hashing

fn brick_id(b: [usize; 3]) -> u64 {
    (b[0] as u64) | ((b[1] as u64) << 21) | ((b[2] as u64) << 42)
}

// ---------------------------------------------------------------------------------------------
// Context: lattice, key bins, options

struct Ctx<'a> {
    field: &'a Field,
    opts: &'a PolygonizeOptions<'a>,
    magic: f64,
    /// Global lattice: point `g` is `grid.point(g)`; corners with an index 0 or `n − 1` lie
    /// outside the clip box.
    grid: GridSpec,
    n: [usize; 3],
    nb: [usize; 3],
    clip: Aabb,
    h: f64,
    /// Smallest edge parameter (and 1 − largest).
    delta: f64,
    /// Slack for box tests against key supports (covers `f32` rounding of positions).
    margin: f64,
    reaches: Vec<KeyReach>,
    bins: KeyBins,
}

/// Keys listed by coarse bins of `2^shift` bricks per axis.
struct KeyBins {
    shift: u32,
    ranges: FxMap<u64, (u32, u32)>,
    keys: Vec<u32>,
}

/// One `f32` ulp at `|x|` (at least the smallest normal's).
fn ulp32(x: f64) -> f64 {
    let f = (x.abs() as f32).clamp(f32::MIN_POSITIVE, f32::MAX / 2.0);
    f64::from(f32::from_bits(f.to_bits() + 1)) - f64::from(f)
}

impl<'a> Ctx<'a> {
    fn new(
        field: &'a Field,
        opts: &'a PolygonizeOptions<'a>,
        clip: Aabb,
        h: f64,
    ) -> Result<Ctx<'a>, PolygonizeError> {
        let size = clip.size();
        let mut n = [0usize; 3];
        let mut origin = DVec3::ZERO;
        for a in 0..3 {
            let cells = (size[a] / h).floor();
            if cells > (1u64 << 24) as f64 {
                let estimate = (size.x / h) * (size.y / h) * (size.z / h);
                return Err(PolygonizeError::TooManyCells {
                    cell: h,
                    limit: opts.max_cells,
                    estimate: estimate.min(u64::MAX as f64) as u64,
                });
            }
            let n_in = cells as usize + 1;
            let slack = size[a] - (n_in - 1) as f64 * h;
            origin[a] = clip.min[a] + 0.5 * slack - h;
            n[a] = n_in + 2;
        }
        let grid = GridSpec { origin, spacing: DVec3::splat(h), dims: n };
        let far = grid.point(n[0] - 1, n[1] - 1, n[2] - 1).abs().max(origin.abs()).max_element();
        let delta_abs = 3.0 * ulp32(far);
        let delta = (delta_abs / h).max(1e-9);
        if delta > 0.01 {
            return Err(PolygonizeError::BelowPrecision { cell: h, coordinate: far });
        }
        let nb = n.map(|c| (c - 1).div_ceil(B));
        let reaches: Vec<KeyReach> = (0..field.key_count()).map(|i| field.key_reach(i)).collect();
        let margin = 4.0 * ulp32(far) + 1e-9 * h;
        let bins = KeyBins::new(&reaches, &grid, nb, h, margin);
        Ok(Ctx { field, opts, magic: field.magic(), grid, n, nb, clip, h, delta, margin, reaches, bins })
    }

    fn forced(&self, g: [usize; 3]) -> bool {
        (0..3).any(|a| g[a] == 0 || g[a] == self.n[a] - 1)
    }

    fn point(&self, g: [usize; 3]) -> DVec3 {
        self.grid.point(g[0], g[1], g[2])
    }

    /// World box of lattice corners `lo..=hi`.
    fn corner_box(&self, lo: [usize; 3], hi: [usize; 3]) -> Aabb {
        Aabb::new(self.point(lo), self.point(hi))
    }

    /// First corner and corner counts of brick `b`.
    fn brick_block(&self, b: [usize; 3]) -> ([usize; 3], [usize; 3]) {
        let start = b.map(|x| x * B);
        let dims = [0, 1, 2].map(|a| (B + 1).min(self.n[a] - start[a]));
        (start, dims)
    }

    /// Keys whose support box meets the corner box `lo..=hi` (which must lie in one bin).
    fn keys_for(&self, b: [usize; 3], lo: [usize; 3], hi: [usize; 3], out: &mut Vec<u32>) {
        out.clear();
        let bin = b.map(|x| x >> self.bins.shift);
        let Some(&(s, e)) = self.bins.ranges.get(&brick_id(bin)) else { return };
        let bx = self.corner_box(lo, hi).expanded(self.margin);
        for &k in &self.bins.keys[s as usize..e as usize] {
            if boxes_meet(&self.reaches[k as usize].support, &bx) {
                out.push(k);
            }
        }
    }
}

fn boxes_meet(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// Distance from `p` to the nearest and farthest points of `b`.
fn box_distances(b: &Aabb, p: DVec3) -> (f64, f64) {
    let near = (b.min - p).max(p - b.max).max(DVec3::ZERO);
    let far = (p - b.min).abs().max((b.max - p).abs());
    (near.length(), far.length())
}

impl KeyBins {
    fn new(reaches: &[KeyReach], grid: &GridSpec, nb: [usize; 3], h: f64, margin: f64) -> KeyBins {
        let bh = h * B as f64;
        let brick_range = |r: &KeyReach| -> [(usize, usize); 3] {
            [0, 1, 2].map(|a| {
                let lo = ((r.support.min[a] - margin - grid.origin[a]) / bh).floor();
                let hi = ((r.support.max[a] + margin - grid.origin[a]) / bh).floor();
                let top = (nb[a] - 1) as f64;
                (lo.clamp(0.0, top) as usize, hi.clamp(0.0, top) as usize)
            })
        };
        let ranges: Vec<[(usize, usize); 3]> = reaches.iter().map(brick_range).collect();
        // Coarsen until the (bin, key) pairs stay proportional to the key count.
        let budget = (64 * reaches.len()).max(1 << 16) as u64;
        let mut shift = 0u32;
        loop {
            let pairs: u64 = ranges
                .iter()
                .map(|r| {
                    r.iter().map(|&(lo, hi)| ((hi >> shift) - (lo >> shift) + 1) as u64).product::<u64>()
                })
                .sum();
            if pairs <= budget || shift >= 20 {
                break;
            }
            shift += 1;
        }
        let mut pairs: Vec<(u64, u32)> = Vec::new();
        for (k, r) in ranges.iter().enumerate() {
            for z in (r[2].0 >> shift)..=(r[2].1 >> shift) {
                for y in (r[1].0 >> shift)..=(r[1].1 >> shift) {
                    for x in (r[0].0 >> shift)..=(r[0].1 >> shift) {
                        pairs.push((brick_id([x, y, z]), k as u32));
                    }
                }
            }
        }
        pairs.sort_unstable();
        let mut map = FxMap::default();
        let mut i = 0;
        while i < pairs.len() {
            let mut j = i;
            while j < pairs.len() && pairs[j].0 == pairs[i].0 {
                j += 1;
            }
            map.insert(pairs[i].0, (i as u32, j as u32));
            i = j;
        }
        KeyBins { shift, ranges: map, keys: pairs.into_iter().map(|p| p.1).collect() }
    }
}

// ---------------------------------------------------------------------------------------------
// Bricks

/// Crossed owned edges of one lattice row of a brick: bit `i` of `m[a]` is the edge along axis
/// `a` from local corner `(i, j, k)`; `base[a]` counts the brick's vertices before this row's
/// edges along axis `a` (those of earlier rows, then this row's along earlier axes).
#[derive(Debug, Clone, Copy, Default)]
struct RowEdges {
    m: [u32; 3],
    base: [u32; 3],
}

/// Everything kept of a processed brick.
struct BrickData {
    coord: [usize; 3],
    rows: Box<[RowEdges]>,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    fhc: Vec<[f32; 3]>,
    colors: Vec<[u8; 3]>,
    /// `(local cell index << 8) | case` of each crossed cell, in lattice order.
    cells: Vec<u32>,
    triangles: u32,
    /// Neighbours to visit: bit `2a` for −axis `a`, `2a + 1` for +axis `a`.
    neighbours: u8,
    corner_evals: u64,
    vertex_evals: u64,
    cells_visited: u64,
}

impl BrickData {
    /// Store vertex `v` as the brick's vertex `i`.
    #[inline]
    fn store(&mut self, i: u32, v: Vertex) {
        let i = i as usize;
        self.positions[i] = v.position;
        self.normals[i] = v.normal;
        self.fhc[i] = v.fhc;
        if let Some(c) = v.color {
            self.colors[i] = c;
        }
        self.vertex_evals += u64::from(v.evals);
    }

    /// Index of the vertex on the owned edge along `a` from local corner `(i, j, k)`.
    #[inline]
    fn vertex(&self, i: usize, j: usize, k: usize, a: usize) -> u32 {
        let r = &self.rows[j + B * k];
        r.base[a] + (r.m[a] & ((1u32 << i) - 1)).count_ones()
    }
}

/// Per-thread buffers.
#[derive(Default)]
struct Scratch {
    keys: Vec<u32>,
    vals: Vec<f64>,
    bits: Vec<u64>,
    bin_keys: Vec<u32>,
    jobs: Vec<EdgeJob>,
    sorted: Vec<u32>,
    batch: Batch,
    seg: SegmentField,
}

/// One owned crossed edge waiting for its vertex.
#[derive(Debug, Clone, Copy)]
struct EdgeJob {
    /// Global lattice corner the edge starts from.
    g: [usize; 3],
    /// Its axis.
    a: u8,
    /// Its key bin in the brick.
    bin: u8,
    /// Index of its vertex in the brick.
    vertex: u32,
    /// The field at `t = −1, 0, 1, 2` along the edge's line (the two ends always present).
    line: [Option<f64>; 4],
}

/// Buffers of [`Ctx::place_batch`].
#[derive(Default)]
struct Batch {
    /// The edges of the batch's jobs, in batch order.
    edges: Vec<Edge>,
    /// Jobs on the fast way: (place in the batch, bracket low, bracket high, next parameter,
    /// evaluations).
    fast: Vec<(u32, f64, f64, f64, u32)>,
    polys: Vec<EdgePoly>,
    points: Vec<DVec3>,
    axes: Vec<u8>,
    slopes: Vec<(f64, f64)>,
    samples: Vec<Sample>,
    rounded: Vec<glam::Vec3>,
    /// Jobs for the safe way, with the evaluations the fast way spent on them.
    safe: Vec<(u32, u32)>,
}

impl Ctx<'_> {
    /// Process brick `b`: sample, classify, place owned vertices.
    fn process_brick(&self, b: [usize; 3], s: &mut Scratch) -> BrickData {
        let Scratch { keys, vals, bits, bin_keys, jobs, sorted, batch, seg } = s;
        let (start, dims) = self.brick_block(b);
        let [cx, cy, cz] = dims;
        let hi = [0, 1, 2].map(|a| start[a] + dims[a] - 1);
        self.keys_for(b, start, hi, keys);
        vals.resize(cx * cy * cz, 0.0);
        self.field.sample_lattice(&self.grid, start, dims, keys, vals);
        let vals = &*vals;

        // Inside bits per corner row (bit i: local corner (i, j, k) inside).
        let magic = self.magic;
        let mut xforced = 0u64;
        for i in 0..cx {
            let g = start[0] + i;
            if g == 0 || g == self.n[0] - 1 {
                xforced |= 1 << i;
            }
        }
        bits.clear();
        bits.resize(cy * cz, 0);
        for k in 0..cz {
            let fk = start[2] + k == 0 || start[2] + k == self.n[2] - 1;
            for j in 0..cy {
                let fj = start[1] + j == 0 || start[1] + j == self.n[1] - 1;
                if fk || fj {
                    continue;
                }
                let row = &vals[cx * (j + cy * k)..cx * (j + cy * k + 1)];
                let mut row_mask = 0u64;
                for (i, &v) in row.iter().enumerate() {
                    row_mask |= u64::from(v > magic) << i;
                }
                bits[j + cy * k] = row_mask & !xforced;
            }
        }
        let bits = &*bits;
        let row_bits = |j: usize, k: usize| bits[j + cy * k];

        // Crossed cells.
        let table = case_table();
        let (nx, ny, nz) = (cx - 1, cy - 1, cz - 1);
        let cell_mask = (1u64 << nx) - 1;
        let mut cells = Vec::new();
        let mut triangles = 0u32;
        for k in 0..nz {
            for j in 0..ny {
                let (r00, r10, r01, r11) =
                    (row_bits(j, k), row_bits(j + 1, k), row_bits(j, k + 1), row_bits(j + 1, k + 1));
                let any = r00 | r10 | r01 | r11;
                let all = r00 & r10 & r01 & r11;
                let mut crossed = ((any | (any >> 1)) & !(all & (all >> 1))) & cell_mask;
                while crossed != 0 {
                    let i = crossed.trailing_zeros() as usize;
                    crossed &= crossed - 1;
                    let case = ((r00 >> i) & 3)
                        | (((r10 >> i) & 3) << 2)
                        | (((r01 >> i) & 3) << 4)
                        | (((r11 >> i) & 3) << 6);
                    let case = case as u8;
                    triangles += table.count(case);
                    cells.push((((i + B * (j + B * k)) as u32) << 8) | u32::from(case));
                }
            }
        }

        // Neighbours across faces with a sign change.
        let full = (1u64 << cx) - 1;
        let mut neighbours = 0u8;
        let uniform = |it: &mut dyn Iterator<Item = u64>, width_full: u64| -> bool {
            let (mut any, mut all) = (0u64, width_full);
            for r in it {
                any |= r;
                all &= r;
            }
            any == 0 || all == width_full
        };
        for (a, side) in [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)] {
            let exists = if side == 0 { b[a] > 0 } else { b[a] + 1 < self.nb[a] && dims[a] == B + 1 };
            if !exists {
                continue;
            }
            let u = match a {
                0 => {
                    let bit = if side == 0 { 0 } else { cx - 1 };
                    uniform(&mut bits.iter().map(|r| (r >> bit) & 1), 1)
                }
                1 => {
                    let j = if side == 0 { 0 } else { cy - 1 };
                    uniform(&mut (0..cz).map(|k| row_bits(j, k)), full)
                }
                _ => {
                    let k = if side == 0 { 0 } else { cz - 1 };
                    uniform(&mut (0..cy).map(|j| row_bits(j, k)), full)
                }
            };
            if !u {
                neighbours |= 1 << (2 * a + side);
            }
        }

        // Owned crossed edges, row by row.
        let own = [0, 1, 2].map(|a| B.min(dims[a]));
        let xmask = (1u64 << B.min(cx - 1)) - 1;
        let imask = (1u64 << own[0]) - 1;
        let mut rows = vec![RowEdges::default(); B * B].into_boxed_slice();
        let mut count = 0u32;
        for k in 0..own[2] {
            for j in 0..own[1] {
                let r = row_bits(j, k);
                let mx = (r ^ (r >> 1)) & xmask;
                let my = if j + 1 < cy { (r ^ row_bits(j + 1, k)) & imask } else { 0 };
                let mz = if k + 1 < cz { (r ^ row_bits(j, k + 1)) & imask } else { 0 };
                let m = [mx as u32, my as u32, mz as u32];
                let mut base = [0u32; 3];
                for a in 0..3 {
                    base[a] = count;
                    count += m[a].count_ones();
                }
                rows[j + B * k] = RowEdges { m, base };
            }
        }

        // Vertices.
        let nverts = count as usize;
        let with_color = self.opts.color.is_some();
        let mut data = BrickData {
            coord: b,
            rows,
            positions: vec![[0.0; 3]; nverts],
            normals: vec![[0.0; 3]; nverts],
            fhc: vec![[0.0; 3]; nverts],
            colors: if with_color { vec![[0; 3]; nverts] } else { Vec::new() },
            cells,
            triangles,
            neighbours,
            corner_evals: (cx * cy * cz) as u64,
            vertex_evals: 0,
            cells_visited: (nx * ny * nz) as u64,
        };
        // The owned crossed edges, numbered in row order, grouped by key bin (counting sort).
        let strides = [1, cx, cx * cy];
        jobs.clear();
        let mut per_bin = [0u32; SUB * SUB * SUB + 1];
        let mut vertex = 0u32;
        for k in 0..own[2] {
            for j in 0..own[1] {
                let e = data.rows[j + B * k];
                for (a, &m) in e.m.iter().enumerate() {
                    let mut m = m;
                    while m != 0 {
                        let i = m.trailing_zeros() as usize;
                        m &= m - 1;
                        let local = [i, j, k];
                        let l = i + cx * (j + cy * k);
                        let st = strides[a];
                        let la = local[a];
                        let line = [
                            (la >= 1).then(|| vals[l - st]),
                            Some(vals[l]),
                            Some(vals[l + st]),
                            (la + 2 < dims[a]).then(|| vals[l + 2 * st]),
                        ];
                        let bin = bin_of(local);
                        per_bin[bin + 1] += 1;
                        jobs.push(EdgeJob {
                            g: [0, 1, 2].map(|x| start[x] + local[x]),
                            a: a as u8,
                            bin: bin as u8,
                            vertex,
                            line,
                        });
                        vertex += 1;
                    }
                }
            }
        }
        for i in 1..per_bin.len() {
            per_bin[i] += per_bin[i - 1];
        }
        sorted.clear();
        sorted.resize(jobs.len(), 0);
        let mut fill = per_bin;
        for (n, job) in jobs.iter().enumerate() {
            let slot = &mut fill[job.bin as usize];
            sorted[*slot as usize] = n as u32;
            *slot += 1;
        }
        bin_keys.clear();
        for bin in 0..SUB * SUB * SUB {
            let (r0, r1) = (per_bin[bin] as usize, per_bin[bin + 1] as usize);
            if r0 == r1 {
                continue;
            }
            let sb = [bin % SUB, (bin / SUB) % SUB, bin / (SUB * SUB)];
            bin_keys.clear();
            self.bin_keys(start, sb, bin_keys, keys);
            self.place_batch(&sorted[r0..r1], jobs, bin_keys, batch, seg, &mut data);
        }
        data
    }

    /// The keys of the 4³-cell bin `sb` of the brick starting at `start`: those of `brick_keys`
    /// whose support comes within `margin` of the bin, appended to `out`.
    fn bin_keys(&self, start: [usize; 3], sb: [usize; 3], out: &mut Vec<u32>, brick_keys: &[u32]) {
        let lo = [0, 1, 2].map(|a| start[a] + sb[a] * LEAF);
        let hi = [0, 1, 2].map(|a| (lo[a] + LEAF).min(self.n[a] - 1));
        let bx = self.corner_box(lo, hi).expanded(self.margin);
        for &k in brick_keys {
            let r = &self.reaches[k as usize];
            if boxes_meet(&r.support, &bx) && box_distances(&bx, r.center).0 < r.outer + self.margin {
                out.push(k);
            }
        }
    }
}

/// The key bin (of [`SUB`]³ per brick) holding local corner `local`.
#[inline]
fn bin_of(local: [usize; 3]) -> usize {
    let sb = local.map(|x| (x / LEAF).min(SUB - 1));
    sb[0] + SUB * (sb[1] + SUB * sb[2])
}

// ---------------------------------------------------------------------------------------------
// Vertex placement

struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
    fhc: [f32; 3],
    color: Option<[u8; 3]>,
    evals: u32,
}

/// A crossed lattice edge: from `p0` along axis `a`, length `len`; `forced*`: its ends lie
/// outside the clip box; `f*`: the lattice values at its ends.
#[derive(Debug, Clone, Copy)]
struct Edge {
    p0: DVec3,
    a: usize,
    len: f64,
    forced0: bool,
    forced1: bool,
    f0: f64,
    f1: f64,
}

impl Edge {
    /// The point at parameter `t`.
    #[inline]
    fn at(&self, t: f64) -> DVec3 {
        let mut p = self.p0;
        p[self.a] = self.p0[self.a] + t * self.len;
        p
    }
}

/// The interpolating polynomial `g0 + c1·t + c2·t² + c3·t³` through the values along the edge's
/// line at `t = −1, 0, 1, 2` (those available; linear through the ends if neither outer one is).
#[derive(Debug, Clone, Copy)]
struct EdgePoly {
    g0: f64,
    c1: f64,
    c2: f64,
    c3: f64,
}

impl EdgePoly {
    fn new(line: [Option<f64>; 4], g0: f64, g1: f64) -> EdgePoly {
        let (c1, c2, c3) = match (line[0], line[3]) {
            (Some(gm), Some(g2)) => (
                -gm / 3.0 - g0 / 2.0 + g1 - g2 / 6.0,
                gm / 2.0 - g0 + g1 / 2.0,
                -gm / 6.0 + g0 / 2.0 - g1 / 2.0 + g2 / 6.0,
            ),
            (Some(gm), None) => ((g1 - gm) / 2.0, (gm - 2.0 * g0 + g1) / 2.0, 0.0),
            (None, Some(g2)) => {
                let c2 = (g2 - 2.0 * g1 + g0) / 2.0;
                (g1 - g0 - c2, c2, 0.0)
            }
            (None, None) => (g1 - g0, 0.0, 0.0),
        };
        EdgePoly { g0, c1, c2, c3 }
    }

    /// Second derivative at `t`.
    fn second(&self, t: f64) -> f64 {
        2.0 * self.c2 + 6.0 * self.c3 * t
    }

    /// The Newton step from `t` where the field is `g` with slope `slope` (per unit `t`),
    /// corrected by this polynomial's curvature (a Halley-like second-order step) while that
    /// correction is small.
    #[inline]
    fn step(&self, t: f64, g: f64, slope: f64) -> f64 {
        let dt = -g / slope;
        let c = self.second(t) / (2.0 * slope);
        if (c * dt).abs() < 0.5 {
            dt - c * dt * dt
        } else {
            dt
        }
    }

    /// Its root in `(0, 1)` by Newton from the linear guess; the linear guess if that fails.
    fn root(&self, g1: f64) -> f64 {
        let lin = self.g0 / (self.g0 - g1);
        let mut t = lin;
        for _ in 0..ROOT_STEPS {
            let p = self.g0 + t * (self.c1 + t * (self.c2 + t * self.c3));
            let dp = self.c1 + t * (2.0 * self.c2 + t * 3.0 * self.c3);
            let next = t - p / dp;
            if !(next > 0.0 && next < 1.0) {
                return lin;
            }
            t = next;
        }
        t
    }
}

impl Ctx<'_> {
    /// The crossed edge of `job`.
    fn edge(&self, job: &EdgeJob) -> Edge {
        let (g, a) = (job.g, job.a as usize);
        let mut g1 = g;
        g1[a] += 1;
        Edge {
            p0: self.point(g),
            a,
            len: self.point(g1)[a] - self.point(g)[a],
            forced0: self.forced(g),
            forced1: self.forced(g1),
            f0: job.line[1].expect("edge start"),
            f1: job.line[2].expect("edge end"),
        }
    }

    /// The vertices of `jobs[order]`, edges of one key bin whose keys (ascending, every key
    /// whose support comes near the bin) are `keys`, into `data`.
    ///
    /// The common case, in two point evaluations per vertex, each made for the whole bin at once
    /// ([`Field::value_slope_many_with`], [`Field::sample_many_with`]: bitwise the one-point
    /// queries): value and slope at the lattice polynomial's root, one Newton step (corrected
    /// by the polynomial's curvature) from there, then the final sample at the `f32`-rounded
    /// position, which also verifies the root: a Newton step from the sampled point must land
    /// on the same `f32` position (else the step is taken and sampled again, at most
    /// [`FAST_TRIES`] times). An edge where any of this fails, or whose step leaves the bracket
    /// the first evaluation left, goes the safe way ([`Ctx::place_safe`]), as do edges the clip
    /// box cuts.
    fn place_batch(
        &self,
        order: &[u32],
        jobs: &[EdgeJob],
        keys: &[u32],
        bt: &mut Batch,
        seg: &mut SegmentField,
        data: &mut BrickData,
    ) {
        let magic = self.magic;
        let delta = self.delta;
        bt.edges.clear();
        bt.fast.clear();
        bt.polys.clear();
        bt.points.clear();
        bt.axes.clear();
        bt.safe.clear();
        for (n, &j) in order.iter().enumerate() {
            let n = n as u32;
            let job = &jobs[j as usize];
            let e = self.edge(job);
            bt.edges.push(e);
            if e.forced0 || e.forced1 {
                bt.safe.push((n, 0));
                continue;
            }
            let poly = EdgePoly::new(job.line.map(|v| v.map(|v| v - magic)), e.f0 - magic, e.f1 - magic);
            let t0 = poly.root(e.f1 - magic);
            bt.points.push(e.at(t0));
            bt.axes.push(job.a);
            bt.polys.push(poly);
            bt.fast.push((n, 0.0, 0.0, t0, 0));
        }
        bt.slopes.resize(bt.points.len(), (0.0, 0.0));
        self.field.value_slope_many_with(keys, &bt.points, &bt.axes, &mut bt.slopes);
        let mut kept = 0;
        for i in 0..bt.fast.len() {
            let (j, _, _, t0, _) = bt.fast[i];
            let e = &bt.edges[j as usize];
            let poly = bt.polys[i];
            let (v, slope) = bt.slopes[i];
            let (gv, sl) = (v - magic, slope * e.len);
            // The bracket left by the first evaluation.
            let in0 = e.f0 > magic;
            let (lo, hi) = if (gv > 0.0) == in0 { (t0, 1.0) } else { (0.0, t0) };
            let next = t0 + poly.step(t0, gv, sl);
            if next > lo && next < hi {
                bt.fast[kept] = (j, lo, hi, next, 1);
                bt.polys[kept] = poly;
                kept += 1;
            } else {
                bt.safe.push((j, 1));
            }
        }
        bt.fast.truncate(kept);
        bt.polys.truncate(kept);
        for attempt in 0..FAST_TRIES {
            if bt.fast.is_empty() {
                break;
            }
            bt.points.clear();
            bt.rounded.clear();
            for &(j, _, _, next, _) in &bt.fast {
                let e = &bt.edges[j as usize];
                let p32 = e.at(next.clamp(delta, 1.0 - delta)).as_vec3();
                bt.rounded.push(p32);
                bt.points.push(p32.as_dvec3());
            }
            bt.samples.resize(bt.points.len(), Sample { value: 0.0, gradient: DVec3::ZERO, fhc: None });
            self.field.sample_many_with(keys, &bt.points, &mut bt.samples);
            let mut kept = 0;
            for i in 0..bt.fast.len() {
                let (j, lo, hi, _, evals) = bt.fast[i];
                let evals = evals + 1;
                let e = &bt.edges[j as usize];
                let poly = bt.polys[i];
                let (sample, pr, p32) = (&bt.samples[i], bt.points[i], bt.rounded[i]);
                let tr = (pr[e.a] - e.p0[e.a]) / e.len;
                let root = tr + poly.step(tr, sample.value - magic, sample.gradient[e.a] * e.len);
                if e.at(root.clamp(delta, 1.0 - delta)).as_vec3() == p32 {
                    let v = self.vertex(e, p32, sample, e.f0 > magic, false, evals);
                    data.store(jobs[order[j as usize] as usize].vertex, v);
                } else if attempt + 1 < FAST_TRIES && root > lo && root < hi {
                    bt.fast[kept] = (j, lo, hi, root, evals);
                    bt.polys[kept] = poly;
                    kept += 1;
                } else {
                    bt.safe.push((j, evals));
                }
            }
            bt.fast.truncate(kept);
            bt.polys.truncate(kept);
        }
        for &(j, spent) in &bt.safe {
            let job = &jobs[order[j as usize] as usize];
            let mut v = self.place_safe(&bt.edges[j as usize], job.line, keys, seg);
            v.evals += spent;
            data.store(job.vertex, v);
        }
    }

    /// The general case (also edges the clip box cuts): the field restricted to the edge,
    /// safeguarded Newton to convergence, then the final sample.
    fn place_safe(&self, e: &Edge, line: [Option<f64>; 4], keys: &[u32], seg: &mut SegmentField) -> Vertex {
        let magic = self.magic;
        let a = e.a;
        let len = e.len;
        let p0 = e.p0;
        let mut d = DVec3::ZERO;
        d[a] = len;
        self.field.restrict_to_segment(keys, p0, d, seg);
        let (forced0, forced1) = (e.forced0, e.forced1);
        let (f0, f1) = (e.f0, e.f1);
        let mut evals = 0u32;
        // Bracket: (t, g) at an inside end (g > 0) and an outside end (g <= 0).
        let in0 = !forced0 && f0 > magic;
        let (mut ti, mut gi, mut to, mut go) =
            if in0 { (0.0, f0 - magic, 1.0, f1 - magic) } else { (1.0, f1 - magic, 0.0, f0 - magic) };
        let mut cap = false;
        let mut t;
        // The lattice polynomial along the edge (for the guess and a curvature estimate).
        let mut poly = None;
        if forced0 || forced1 {
            // The clip box cuts this edge: the surface is either the field's root before the
            // box face, or the box face itself.
            let face = if forced1 { self.clip.max[a] } else { self.clip.min[a] };
            let tb = ((face - p0[a]) / len).clamp(0.0, 1.0);
            let fb = seg.value_slope(tb).0;
            evals += 1;
            if fb > magic {
                cap = true;
                t = tb;
            } else {
                to = tb;
                go = fb - magic;
                t = ti + gi * (to - ti) / (gi - go);
            }
        } else {
            let p = EdgePoly::new(line.map(|v| v.map(|v| v - magic)), f0 - magic, f1 - magic);
            t = p.root(f1 - magic);
            poly = Some(p);
        }
        if !cap {
            // Safeguarded Newton on the exact field along the edge (as `rtsafe`): a Newton step,
            // corrected by the lattice polynomial's curvature, when it stays inside the bracket
            // and converges; bisection otherwise. Stops on a tiny Newton step (quadratic
            // convergence: the error left is far smaller) or a tiny bracket.
            let mut last_step = f64::INFINITY;
            for _ in 0..MAX_NEWTON {
                let (lo, hi) = (ti.min(to), ti.max(to));
                if !(t > lo && t < hi) {
                    // The guess fell on a bracket end: the root is that close to it.
                    t = if gi.abs() <= go.abs() { ti } else { to };
                    break;
                }
                let (v, slope) = seg.value_slope(t);
                evals += 1;
                let gv = v - magic;
                if gv > 0.0 {
                    ti = t;
                    gi = gv;
                } else {
                    to = t;
                    go = gv;
                }
                if gv == 0.0 {
                    break;
                }
                let (lo, hi) = (ti.min(to), ti.max(to));
                let dt = -gv / slope;
                let mut next = t + dt;
                if let Some(p) = &poly {
                    let c = p.second(t) / (2.0 * slope);
                    if (c * dt).abs() < 0.5 {
                        next -= c * dt * dt;
                    }
                }
                let step = (next - t).abs();
                let newton = next > lo && next < hi && step < 0.5 * last_step;
                if !newton {
                    next = 0.5 * (lo + hi);
                }
                last_step = (next - t).abs();
                t = next;
                if (newton && step < NEWTON_STOP) || hi - lo < BRACKET_STOP {
                    break;
                }
            }
        }
        let t = t.clamp(self.delta, 1.0 - self.delta);
        let p32 = e.at(t).as_vec3();
        let sample = self.field.sample_with(seg.keys(), p32.as_dvec3());
        evals += 1;
        self.vertex(e, p32, &sample, in0, cap, evals)
    }

    /// The vertex at `p32` from the field's sample there.
    fn vertex(&self, e: &Edge, p32: glam::Vec3, sample: &Sample, in0: bool, cap: bool, evals: u32) -> Vertex {
        // Outward along the edge: from its inside end towards its outside end.
        let mut along = DVec3::ZERO;
        along[e.a] = if in0 { 1.0 } else { -1.0 };
        let normal = if cap {
            along
        } else {
            let n = -sample.gradient;
            let l = n.length();
            if l > 0.0 && l.is_finite() {
                n / l
            } else {
                along
            }
        };
        let fhc = sample.fhc.unwrap_or(DVec3::ZERO);
        let color = self.opts.color.map(|c| c(fhc, p32.as_dvec3()));
        Vertex {
            position: p32.to_array(),
            normal: normal.as_vec3().to_array(),
            fhc: fhc.as_vec3().to_array(),
            color,
            evals,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Seeding and surface following

impl Ctx<'_> {
    /// Brick holding cell `c`.
    fn brick_of_cell(&self, c: [usize; 3]) -> [usize; 3] {
        c.map(|x| x / B)
    }

    /// Key-centre walks from the listed keys (positive ones): one seed brick per key whose
    /// nearest corner is inside.
    fn centre_seeds(&self, keys: &[usize], stats: &mut PolygonizeStats) -> Vec<[usize; 3]> {
        let results: Vec<(Option<[usize; 3]>, u64)> = keys
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(list, vals), &k| self.walk(self.reaches[k].center, list, vals),
            )
            .collect();
        let mut seeds: Vec<[usize; 3]> = Vec::new();
        for (s, e) in results {
            stats.corner_evaluations += e;
            if let Some(b) = s {
                seeds.push(b);
            }
        }
        seeds.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
        seeds.dedup();
        seeds
    }

    /// Where the walk from centre `c` starts: the nearest lattice corner inside the clip box,
    /// and the brick whose cells hold it as their lowest corner.
    fn walk_start(&self, c: DVec3) -> ([usize; 3], [usize; 3]) {
        let mut g = [0usize; 3];
        for a in 0..3 {
            let x = ((c[a] - self.grid.origin[a]) / self.h).round();
            g[a] = x.clamp(1.0, (self.n[a] - 2) as f64) as usize;
        }
        (g, [0, 1, 2].map(|a| (g[a] / B).min(self.nb[a] - 1)))
    }

    fn walk(&self, c: DVec3, keys: &mut Vec<u32>, vals: &mut Vec<f64>) -> (Option<[usize; 3]>, u64) {
        let (g, _) = self.walk_start(c);
        let mut evals = 0u64;
        let mut first = true;
        let (j, k) = (g[1], g[2]);
        let mut i = g[0];
        loop {
            let b = [(i / B).min(self.nb[0] - 1), (j / B).min(self.nb[1] - 1), (k / B).min(self.nb[2] - 1)];
            let end = ((b[0] + 1) * B).min(self.n[0] - 1);
            let len = end - i + 1;
            self.keys_for(b, [i, j, k], [end, j, k], keys);
            vals.resize(len, 0.0);
            self.field.sample_lattice(&self.grid, [i, j, k], [len, 1, 1], keys, vals);
            evals += len as u64;
            for (n, &v) in vals.iter().enumerate() {
                let gi = i + n;
                let inside = v > self.magic && !self.forced([gi, j, k]);
                if !inside {
                    if first && n == 0 {
                        return (None, evals);
                    }
                    return (Some(self.brick_of_cell([gi - 1, j, k])), evals);
                }
                first = false;
            }
            i = end;
        }
    }

    /// Conservative `(lower, upper)` bounds of `F` over `bx` from `keys`, and the slack to allow
    /// for rounding in the sampled values.
    fn bounds(&self, keys: &[u32], bx: &Aabb) -> (f64, f64, f64) {
        let (mut lb, mut ub, mut total) = (0.0, 0.0, 0.0);
        for &k in keys {
            let r = &self.reaches[k as usize];
            let (near, far) = box_distances(bx, r.center);
            if near >= r.outer {
                continue;
            }
            let t_lo = (near - r.half_length).max(0.0) / r.max_scale;
            let t_hi = far / r.min_scale;
            let k_hi = r.kernel.value_sq(t_lo * t_lo);
            let k_lo = r.kernel.value_sq(t_hi * t_hi);
            if r.strength > 0.0 {
                ub += r.strength * k_hi;
                lb += r.strength * k_lo;
            } else {
                ub += r.strength * k_lo;
                lb += r.strength * k_hi;
            }
            total += r.strength.abs();
        }
        (lb, ub, 1e-9 * (total + self.magic.abs()))
    }

    /// Can the corner box `lo..=hi` (with these keys) hold no sign change?
    fn decided(&self, keys: &[u32], lo: [usize; 3], hi: [usize; 3]) -> bool {
        let (lb, ub, tol) = self.bounds(keys, &self.corner_box(lo, hi));
        if ub + tol <= self.magic {
            return true;
        }
        let touches_outside = (0..3).any(|a| lo[a] == 0 || hi[a] == self.n[a] - 1);
        !touches_outside && lb - tol > self.magic
    }

    fn filter_keys(&self, parent: &[u32], lo: [usize; 3], hi: [usize; 3], out: &mut Vec<u32>) {
        out.clear();
        let bx = self.corner_box(lo, hi).expanded(self.margin);
        for &k in parent {
            let r = &self.reaches[k as usize];
            if boxes_meet(&r.support, &bx) && box_distances(&bx, r.center).0 < r.outer + self.margin {
                out.push(k);
            }
        }
    }

    /// The bound search: seed bricks (not in `done`) holding a sign change.
    fn search_seeds(&self, done: &FxMap<u64, usize>, stats: &mut PolygonizeStats) -> Vec<[usize; 3]> {
        // Descend over bricks.
        let all: Vec<u32> =
            (0..self.reaches.len() as u32).filter(|&k| self.reaches[k as usize].strength != 0.0).collect();
        let mut candidates: Vec<([usize; 3], Vec<u32>)> = Vec::new();
        let top = self.nb.iter().copied().max().unwrap_or(1).next_power_of_two();
        self.descend_bricks([0; 3], top, &all, done, &mut candidates);
        let results: Vec<(bool, u64, u64)> = candidates
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(bufs, vals): &mut (Vec<Vec<u32>>, Vec<f64>), (b, keys)| {
                    let mut evals = 0;
                    let mut cells = 0;
                    let start = b.map(|x| x * B);
                    let found = self.descend_cells(start, B, keys, 0, bufs, vals, &mut evals, &mut cells);
                    (found, evals, cells)
                },
            )
            .collect();
        let mut seeds = Vec::new();
        for ((b, _), (found, evals, cells)) in candidates.iter().zip(results) {
            stats.corner_evaluations += evals;
            stats.cells_visited += cells;
            if found {
                seeds.push(*b);
            }
        }
        seeds
    }

    fn descend_bricks(
        &self,
        lo: [usize; 3],
        size: usize,
        parent: &[u32],
        done: &FxMap<u64, usize>,
        out: &mut Vec<([usize; 3], Vec<u32>)>,
    ) {
        if (0..3).any(|a| lo[a] >= self.nb[a]) {
            return;
        }
        if size == 1 && done.contains_key(&brick_id(lo)) {
            return;
        }
        let clo = lo.map(|x| x * B);
        let chi = [0, 1, 2].map(|a| ((lo[a] + size) * B).min(self.n[a] - 1));
        let mut keys = Vec::new();
        self.filter_keys(parent, clo, chi, &mut keys);
        if !keys.iter().any(|&k| self.reaches[k as usize].strength > 0.0) || self.decided(&keys, clo, chi) {
            return;
        }
        if size == 1 {
            out.push((lo, keys));
            return;
        }
        let half = size / 2;
        for c in 0..8 {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let child = [0, 1, 2].map(|a| lo[a] + o[a] * half);
            self.descend_bricks(child, half, &keys, done, out);
        }
    }

    /// Search the cells `lo .. lo + size` (clipped to the lattice) for a sign change.
    #[allow(clippy::too_many_arguments)]
    fn descend_cells(
        &self,
        lo: [usize; 3],
        size: usize,
        parent: &[u32],
        depth: usize,
        bufs: &mut Vec<Vec<u32>>,
        vals: &mut Vec<f64>,
        evals: &mut u64,
        cells: &mut u64,
    ) -> bool {
        if (0..3).any(|a| lo[a] >= self.n[a] - 1) {
            return false;
        }
        let hi = [0, 1, 2].map(|a| (lo[a] + size).min(self.n[a] - 1));
        if bufs.len() <= depth {
            bufs.push(Vec::new());
        }
        let mut keys = std::mem::take(&mut bufs[depth]);
        self.filter_keys(parent, lo, hi, &mut keys);
        let mut found = false;
        if keys.iter().any(|&k| self.reaches[k as usize].strength > 0.0) && !self.decided(&keys, lo, hi) {
            if size <= LEAF {
                let dims = [0, 1, 2].map(|a| hi[a] - lo[a] + 1);
                vals.resize(dims.iter().product(), 0.0);
                self.field.sample_lattice(&self.grid, lo, dims, &keys, vals);
                *evals += vals.len() as u64;
                *cells += ((dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)) as u64;
                let mut seen = [false; 2];
                let mut n = 0;
                for k in 0..dims[2] {
                    for j in 0..dims[1] {
                        for i in 0..dims[0] {
                            let g = [lo[0] + i, lo[1] + j, lo[2] + k];
                            let inside = vals[n] > self.magic && !self.forced(g);
                            seen[usize::from(inside)] = true;
                            n += 1;
                        }
                    }
                }
                found = seen[0] && seen[1];
            } else {
                let half = size / 2;
                for c in 0..8 {
                    let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
                    let child = [0, 1, 2].map(|a| lo[a] + o[a] * half);
                    if self.descend_cells(child, half, &keys, depth + 1, bufs, vals, evals, cells) {
                        found = true;
                        break;
                    }
                }
            }
        }
        bufs[depth] = keys;
        found
    }

    /// Seed, follow the surface, and return the processed bricks sorted by lattice coordinates.
    ///
    /// Key-centre walks run in rounds of doubling size (1, 2, 4, … keys, in key order), each
    /// followed before the next; a key whose walk would start in a processed brick with a
    /// crossed cell is dropped unwalked. That loses nothing: if its start corner is outside,
    /// its walk seeds nothing; if inside, a lattice path inside that brick from it to an outside
    /// corner crosses the boundary of its inside component there, so that component is already
    /// being followed, and the walk's brick is in the closure anyway. The processed set, hence
    /// the mesh, is the one every walk would give.
    fn run(&self, stats: &mut PolygonizeStats) -> Result<Vec<BrickData>, PolygonizeError> {
        let mut done: FxMap<u64, usize> = FxMap::default();
        let mut bricks: Vec<BrickData> = Vec::new();
        let mut rest: Vec<usize> =
            (0..self.reaches.len()).filter(|&k| self.reaches[k].strength > 0.0).collect();
        let mut round = 1;
        while !rest.is_empty() {
            let take: Vec<usize> = rest.drain(..round.min(rest.len())).collect();
            let seeds = self.centre_seeds(&take, stats);
            stats.seeds += seeds.len();
            self.follow(seeds, &mut done, &mut bricks, stats)?;
            rest.retain(|&k| {
                let b = self.walk_start(self.reaches[k].center).1;
                done.get(&brick_id(b)).is_none_or(|&i| bricks[i].cells.is_empty())
            });
            round *= 2;
        }
        if self.opts.complete_search {
            let more = self.search_seeds(&done, stats);
            stats.search_seeds = more.len();
            self.check_cells(stats, &bricks, 0)?;
            self.follow(more, &mut done, &mut bricks, stats)?;
        }
        bricks.sort_unstable_by_key(|d| (d.coord[2], d.coord[1], d.coord[0]));
        Ok(bricks)
    }

    fn check_cells(
        &self,
        stats: &PolygonizeStats,
        bricks: &[BrickData],
        pending: usize,
    ) -> Result<(), PolygonizeError> {
        let brick_cells = (B * B * B) as u64;
        if stats.cells_visited + pending as u64 * brick_cells > self.opts.max_cells {
            return Err(PolygonizeError::TooManyCells {
                cell: self.h,
                limit: self.opts.max_cells,
                estimate: stats.cells_visited + pending as u64 * brick_cells,
            });
        }
        let tris: u64 = bricks.iter().map(|b| u64::from(b.triangles)).sum();
        if tris > self.opts.max_triangles {
            let per = tris as f64 / bricks.len().max(1) as f64;
            return Err(PolygonizeError::TooManyTriangles {
                cell: self.h,
                limit: self.opts.max_triangles,
                estimate: (per * (bricks.len() + pending) as f64) as u64,
            });
        }
        Ok(())
    }

    /// Surface following from `frontier` in parallel waves.
    fn follow(
        &self,
        mut frontier: Vec<[usize; 3]>,
        done: &mut FxMap<u64, usize>,
        bricks: &mut Vec<BrickData>,
        stats: &mut PolygonizeStats,
    ) -> Result<(), PolygonizeError> {
        frontier.retain(|b| !done.contains_key(&brick_id(*b)));
        frontier.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
        frontier.dedup();
        let mut queued: FxMap<u64, ()> = frontier.iter().map(|b| (brick_id(*b), ())).collect();
        let mut tris: u64 = bricks.iter().map(|b| u64::from(b.triangles)).sum();
        while !frontier.is_empty() {
            // Bound the work of one batch by what the cap still allows.
            let brick_cells = (B * B * B) as u64;
            let room = self.opts.max_cells.saturating_sub(stats.cells_visited) / brick_cells;
            if room == 0 {
                return Err(PolygonizeError::TooManyCells {
                    cell: self.h,
                    limit: self.opts.max_cells,
                    estimate: stats.cells_visited + frontier.len() as u64 * brick_cells,
                });
            }
            // And by the triangle budget, at the densest brick seen so far (at first, two
            // triangles per cell of a brick face).
            let densest =
                bricks.iter().map(|b| u64::from(b.triangles)).max().unwrap_or(0).max(2 * (B * B) as u64);
            let tri_room = self.opts.max_triangles.saturating_sub(tris) / densest + 1;
            let take = (room.min(tri_room) as usize).min(frontier.len());
            let batch: Vec<[usize; 3]> = frontier.drain(..take).collect();
            let results: Vec<BrickData> =
                batch.par_iter().map_init(Scratch::default, |s, &b| self.process_brick(b, s)).collect();
            let mut next = Vec::new();
            for d in results {
                stats.cells_visited += d.cells_visited;
                stats.corner_evaluations += d.corner_evals;
                stats.vertex_evaluations += d.vertex_evals;
                tris += u64::from(d.triangles);
                for a in 0..3 {
                    for side in 0..2 {
                        if d.neighbours & (1 << (2 * a + side)) != 0 {
                            let mut nb = d.coord;
                            if side == 0 {
                                nb[a] -= 1;
                            } else {
                                nb[a] += 1;
                            }
                            let id = brick_id(nb);
                            if !done.contains_key(&id) && !queued.contains_key(&id) {
                                queued.insert(id, ());
                                next.push(nb);
                            }
                        }
                    }
                }
                done.insert(brick_id(d.coord), bricks.len());
                bricks.push(d);
            }
            if tris > self.opts.max_triangles {
                let per = tris as f64 / bricks.len().max(1) as f64;
                return Err(PolygonizeError::TooManyTriangles {
                    cell: self.h,
                    limit: self.opts.max_triangles,
                    estimate: (per * (bricks.len() + frontier.len() + next.len()) as f64) as u64,
                });
            }
            if stats.cells_visited > self.opts.max_cells {
                return Err(PolygonizeError::TooManyCells {
                    cell: self.h,
                    limit: self.opts.max_cells,
                    estimate: stats.cells_visited + (frontier.len() + next.len()) as u64 * brick_cells,
                });
            }
            next.sort_unstable_by_key(|b| (b[2], b[1], b[0]));
            frontier.extend(next);
        }
        Ok(())
    }

    // -----------------------------------------------------------------------------------------
    // Output

    fn assemble(
        &self,
        bricks: &[BrickData],
        out: &mut Mesh,
        stats: &mut PolygonizeStats,
    ) -> Result<(), PolygonizeError> {
        let index: FxMap<u64, usize> =
            bricks.iter().enumerate().map(|(i, d)| (brick_id(d.coord), i)).collect();
        let mut voff = Vec::with_capacity(bricks.len() + 1);
        let mut toff = Vec::with_capacity(bricks.len() + 1);
        let (mut nv, mut nt) = (0usize, 0usize);
        for d in bricks {
            voff.push(nv);
            toff.push(nt);
            nv += d.positions.len();
            nt += d.triangles as usize;
        }
        voff.push(nv);
        toff.push(nt);
        stats.bricks = bricks.len();
        if nv > u32::MAX as usize {
            return Err(PolygonizeError::TooManyTriangles {
                cell: self.h,
                limit: self.opts.max_triangles,
                estimate: nt as u64,
            });
        }
        stats.vertices = nv;
        stats.triangles = nt;
        stats.surface_cells = bricks.iter().map(|d| d.cells.len() as u64).sum();

        // Vertex attributes: parallel copies into disjoint chunks.
        fn fill<T: Copy + Send + Sync>(
            dst: &mut Vec<T>,
            bricks: &[BrickData],
            get: impl Fn(&BrickData) -> &[T],
        ) {
            par_concat(dst, &bricks.iter().map(get).collect::<Vec<_>>());
        }
        fill(&mut out.positions, bricks, |d| &d.positions);
        fill(&mut out.normals, bricks, |d| &d.normals);
        fill(&mut out.fhc, bricks, |d| &d.fhc);
        if let Some(colors) = &mut out.colors {
            fill(colors, bricks, |d| &d.colors);
        }

        // Triangles.
        let table = case_table();
        par_fill(&mut out.triangles, nt, bricks.iter().map(|d| d.triangles as usize), |bi, dst| {
            let d = &bricks[bi];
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
            for &packed in &d.cells {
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
                            let (base, od) =
                                owners[owner].expect("the brick owning a crossed edge is processed");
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
        if self.opts.count_components {
            stats.components = count_components(nv, &out.triangles);
        }

        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_polynomial_is_exact_for_cubics() {
        let value = |p: &EdgePoly, t: f64| p.g0 + t * (p.c1 + t * (p.c2 + t * p.c3));
        // g(t) = (t − 0.3)(t + 1)(t − 3): root at 0.3.
        let g = |t: f64| (t - 0.3) * (t + 1.0) * (t - 3.0);
        let p = EdgePoly::new([Some(g(-1.0)), Some(g(0.0)), Some(g(1.0)), Some(g(2.0))], g(0.0), g(1.0));
        for t in [-0.5, 0.1, 0.6, 1.7] {
            assert!((value(&p, t) - g(t)).abs() < 1e-12);
        }
        // g = t³ − 2.3t² − 2.4t + 0.9, g'' = 6t − 4.6.
        assert!((p.second(0.5) + 1.6).abs() < 1e-12);
        // One Newton step on it beats the linear guess.
        let lin = g(0.0) / (g(0.0) - g(1.0));
        assert!((p.root(g(1.0)) - 0.3).abs() < 0.1 * (lin - 0.3).abs());
        let q = |t: f64| (t - 0.7) * (t + 1.5);
        for line in [
            [Some(q(-1.0)), Some(q(0.0)), Some(q(1.0)), None],
            [None, Some(q(0.0)), Some(q(1.0)), Some(q(2.0))],
        ] {
            let p = EdgePoly::new(line, q(0.0), q(1.0));
            for t in [-0.5, 0.1, 0.6, 1.7] {
                assert!((value(&p, t) - q(t)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn ulp32_is_an_f32_step() {
        assert_eq!(ulp32(1.0), f64::from(f32::EPSILON));
        assert!(ulp32(0.0) > 0.0);
    }
}
