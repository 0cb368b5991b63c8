//! The polygonizer: a surface-following marching-cubes mesher for `F = magic`. The algorithm
//! and its guarantees are documented on [`polygonize_into`], the public face of this module.
//!
//! # Where the code lives
//!
//! `lattice.rs` lays the lattice over the clip box and answers which keys matter near a box;
//! `brick.rs` processes one brick (classify, crossed cells, neighbours, owned edges);
//! `vertex.rs` places vertices on crossed edges; `seed.rs` finds seed bricks (key-centre walks,
//! bound search); `follow.rs` runs seeding and surface following within the caps (`budget.rs`);
//! `assemble.rs` numbers vertices and builds triangles from the case table (`tables.rs`).
mod assemble;
mod brick;
mod budget;
mod follow;
mod interior;
mod lattice;
mod seed;
mod tables;
mod vertex;

use std::sync::atomic::AtomicBool;

use glam::DVec3;

use self::lattice::Ctx;
use super::Mesh;
use crate::math::Aabb;
use crate::model::Field;

/// Brick edge, in cells.
pub(super) const B: usize = 16;
/// Octree leaf and vertex key-list bin edge, in cells.
pub(super) const LEAF: usize = 4;
/// Bins per brick edge.
pub(super) const SUB: usize = B / LEAF;

/// A per-vertex colour: `(fhc, position) → sRGB bytes`. The lifetime lets it borrow (a scene,
/// a texture) for the duration of the call.
pub type ColorFn<'a> = dyn Fn(DVec3, DVec3) -> [u8; 3] + Sync + 'a;

/// A visibility filter over world boxes, for [`PolygonizeOptions::visible`]: `false` promises
/// that no triangle lying inside the box can matter to the caller. It must be **monotone**: a
/// box it keeps, every box containing it is kept too (a renderer's frustum test is).
pub type VisibleFn<'a> = dyn Fn(&Aabb) -> bool + Sync + 'a;

/// A renderer's occlusion test, the stateful part of visibility culling (crate-internal: the
/// raster renderer implements it). The polygonizer processes bricks nearest the eye first,
/// reports the solid boxes it finds in them (every lattice corner inside: the surface cannot
/// pass through them), and asks again before each brick; `keeps` may only turn from true to
/// false as solid boxes are added, and must be monotone in the box.
pub(crate) trait Occlusion: Sync {
    /// Whether anything inside `b` can still be seen.
    fn keeps(&self, b: &Aabb) -> bool;
    /// The order bricks are processed in: smaller first (the box's nearest depth).
    fn order(&self, b: &Aabb) -> f64;
    /// Boxes certainly inside the mesh's solid, in a deterministic order.
    fn add_solid(&self, boxes: &[Aabb]);
}

/// Options for [`polygonize()`] and [`polygonize_into()`].
///
/// Start from [`PolygonizeOptions::DEFAULT`] (or [`Default::default()`], the same) and change
/// what you need with the `with_*` methods; each field documents its default. New fields may
/// come (the struct is `#[non_exhaustive]`), always with a default that keeps today's output.
///
/// ```
/// use softex::PolygonizeOptions;
///
/// let opts = PolygonizeOptions::DEFAULT.with_cell(0.05).with_count_components(false);
/// assert_eq!(opts.cell, Some(0.05));
/// assert_eq!(opts.max_triangles, PolygonizeOptions::default().max_triangles);
/// ```
#[derive(Clone, Copy)]
#[non_exhaustive]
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
    /// Stop early when this flag becomes true (another thread sets it: a Ctrl-C handler, a
    /// front end's stop button), with [`PolygonizeError::Cancelled`]; it is read once per brick,
    /// so a large mesh stops within milliseconds. Default `None`: run to the end.
    pub cancel: Option<&'a AtomicBool>,
    /// Mesh only what this filter keeps (a renderer's view): a brick whose box it rejects puts
    /// no triangle into the mesh, and is not sampled at all unless a kept brick needs the
    /// vertices it owns (the next brick along −x, −y or −z is kept); in a kept brick, a 4³-cell
    /// block whose box it rejects puts none of its cells' triangles in. The triangles of the kept
    /// bricks are bitwise, and in the same order, those of the whole mesh (a subsequence of it);
    /// the mesh may hold vertices no triangle uses, and is not closed where the filter cuts it.
    /// Default `None`: everything.
    pub visible: Option<&'a VisibleFn<'a>>,
    /// The renderer's occlusion test (see [`Occlusion`]); `None` outside the crate.
    pub(crate) occlusion: Option<&'a dyn Occlusion>,
}

impl<'a> PolygonizeOptions<'a> {
    /// The defaults: cell and clip box from the field, 50 M cells, 20 M triangles, complete
    /// search, no colours, components counted.
    pub const DEFAULT: Self = PolygonizeOptions {
        cell: None,
        bounds: None,
        max_cells: 50_000_000,
        max_triangles: 20_000_000,
        complete_search: true,
        color: None,
        count_components: true,
        cancel: None,
        visible: None,
        occlusion: None,
    };

    /// Set [`cell`](Self::cell), the lattice spacing.
    #[must_use]
    pub const fn with_cell(mut self, cell: f64) -> Self {
        self.cell = Some(cell);
        self
    }

    /// Set [`bounds`](Self::bounds), the clip box.
    #[must_use]
    pub const fn with_bounds(mut self, bounds: Aabb) -> Self {
        self.bounds = Some(bounds);
        self
    }

    /// Set [`max_cells`](Self::max_cells), the cap on sampled lattice cells.
    #[must_use]
    pub const fn with_max_cells(mut self, max_cells: u64) -> Self {
        self.max_cells = max_cells;
        self
    }

    /// Set [`max_triangles`](Self::max_triangles), the cap on triangles.
    #[must_use]
    pub const fn with_max_triangles(mut self, max_triangles: u64) -> Self {
        self.max_triangles = max_triangles;
        self
    }

    /// Set [`complete_search`](Self::complete_search): seed by the bound search too.
    #[must_use]
    pub const fn with_complete_search(mut self, complete_search: bool) -> Self {
        self.complete_search = complete_search;
        self
    }

    /// Set [`color`](Self::color), the per-vertex colour function.
    #[must_use]
    pub const fn with_color(mut self, color: &'a ColorFn<'a>) -> Self {
        self.color = Some(color);
        self
    }

    /// Set [`cancel`](Self::cancel), the flag that stops the work early.
    #[must_use]
    pub const fn with_cancel(mut self, cancel: &'a AtomicBool) -> Self {
        self.cancel = Some(cancel);
        self
    }

    /// Set [`visible`](Self::visible), the visibility filter over bricks.
    #[must_use]
    pub const fn with_visible(mut self, visible: &'a VisibleFn<'a>) -> Self {
        self.visible = Some(visible);
        self
    }

    /// Set the occlusion test.
    #[must_use]
    pub(crate) const fn with_occlusion(mut self, occlusion: &'a dyn Occlusion) -> Self {
        self.occlusion = Some(occlusion);
        self
    }

    /// Set [`count_components`](Self::count_components).
    #[must_use]
    pub const fn with_count_components(mut self, count_components: bool) -> Self {
        self.count_components = count_components;
        self
    }
}

impl Default for PolygonizeOptions<'_> {
    /// [`PolygonizeOptions::DEFAULT`].
    fn default() -> Self {
        PolygonizeOptions::DEFAULT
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
            .field("cancel", &self.cancel)
            .field("visible", &self.visible.map(|_| "Fn"))
            .field("occlusion", &self.occlusion.map(|_| "dyn Occlusion"))
            .finish()
    }
}

impl PolygonizeError {
    /// The error with a [`NonFiniteFhc`](crate::model::NonFiniteFhc)'s key name and expression
    /// filled in from `model` (the model the field was compiled from); others unchanged.
    #[must_use]
    pub fn named(self, model: &crate::model::Model) -> PolygonizeError {
        match self {
            PolygonizeError::NonFiniteFhc(e) => PolygonizeError::NonFiniteFhc(Box::new((*e).named(model))),
            e => e,
        }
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
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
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
    /// A vertex's `<f,h,c>` is not finite (a key's expression left its domain there).
    #[error(transparent)]
    NonFiniteFhc(Box<crate::model::NonFiniteFhc>),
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
    /// [`PolygonizeOptions::cancel`] was set before the mesh was finished.
    #[error("cancelled")]
    Cancelled,
    /// The cell is too small for `f32` vertex positions across the lattice: even relative to
    /// a local origin at its centre ([`Mesh::origin`](crate::mesh::Mesh::origin)), the lattice
    /// reaches more than about 28 000 cells from it.
    #[error(
        "cell size {cell} is below f32 resolution at {coordinate} from the mesh's centre \
         (vertices would merge: the mesh spans more than about 28 000 cells each way); use a \
         larger cell"
    )]
    BelowPrecision {
        /// The cell size.
        cell: f64,
        /// The largest coordinate magnitude of the lattice relative to the mesh's origin.
        coordinate: f64,
    },
}

/// Polygonize `F = magic` into a new mesh ([`polygonize_into`] with a mesh of its own; the
/// algorithm and the guarantees on the output are documented there).
pub fn polygonize(
    field: &Field,
    opts: &PolygonizeOptions,
) -> Result<(Mesh, PolygonizeStats), PolygonizeError> {
    let mut mesh = Mesh::default();
    let stats = polygonize_into(field, opts, &mut mesh)?;
    Ok((mesh, stats))
}

/// Polygonize `F = magic` into `out` (cleared first; its allocations are reused, so a caller
/// meshing many frames keeps one [`Mesh`]): a surface-following marching-cubes mesher.
///
/// # Algorithm
///
/// The space is a regular lattice of spacing `cell` laid over the clip box
/// ([`PolygonizeOptions::bounds`]). A lattice corner is **inside** when `F > magic` (exactly
/// `F == magic`, and NaN, count as outside) *and* it lies in the clip box; corners outside the
/// box are outside, which caps the surface where the box cuts it, so the mesh stays closed.
/// A cell is **crossed** when its eight corners are not all alike. The mesh is the marching-cubes
/// surface of every crossed cell.
///
/// Work is done in *bricks* of 16³ cells, following the surface as in Wyvill, McPheeters and
/// Wyvill's "Data Structure for Soft Objects" and Bloomenthal's polygonizer, but at brick
/// granularity: a brick is processed only if it holds a crossed cell, and visited bricks are kept
/// in a hash table. Processing a brick fills its 17³ corners with [`Field::sample_lattice`] (a
/// row splat over the keys touching the brick), classifies cells with bit masks, and emits one
/// vertex per crossed lattice edge it owns (the edge's lower corner lies in the brick). A brick
/// whose face shows a sign change hands the brick across that face to the next wave; waves run
/// in parallel (rayon), as do vertex placement (per brick) and output assembly. Cost therefore
/// grows with the surface area (times the brick size), not with the volume of the bounds; the
/// bound search below adds work only where bounds cannot decide, outside processed bricks (on the
/// benchmark scenes, well under 1 % more cells). Corner values are computed from global lattice indices only, so a
/// corner shared by several bricks gets bitwise the same value, hence the same sign, in each of
/// them (corners on brick faces are evaluated once per brick that holds them: 19 % extra work
/// that keeps bricks independent).
///
/// **Dense key sets** (particles: tens of keys overlapping each point) would still cost
/// their volume through the seeding below, so bricks that bounds prove certainly inside
/// (`interior.rs`: over each 4³-cell leaf, halved down to single cells where needed, a lower
/// bound of `F` from the positive keys bucketed around it; never with a negative key near)
/// are never sampled: walks pass through them, and neither the walks nor the bound search start
/// there. With the bound search on, the processed set is every brick holding a crossed cell,
/// whatever the seeds, so walks only need to reach the surface fast: one per start brick,
/// stopping at processed bricks and after two sampled bricks. The mesh is the same either way.
///
/// # Seeding, and which components are found
///
/// Two sources of seed bricks, then surface following from them:
///
/// 1. **Key centres**: from the lattice corner nearest each positive key's centre, if it is
///    inside, walk along +x to the first outside corner; the cell on that edge is crossed. The
///    walks run in rounds of doubling size, each followed before the next, and a key whose
///    corner lies in a brick already processed with a crossed cell is not walked: its inside
///    component (if any) crosses that brick, so it is already being followed (see `follow.rs`).
///    A blob of many overlapping keys costs a few walks, not one per key.
/// 2. **Exhaustive bound search** (when [`PolygonizeOptions::complete_search`], the default): an
///    octree over the lattice, pruned by conservative bounds. For a box, each key's contribution
///    is bounded using only its centre, strength and reach ([`Field::key_reach`]): kernels
///    decrease with distance, so a positive key contributes at most its value at the box's
///    nearest point and at least its value at the farthest point (ellipsoids and segments via
///    their bounding radii), and the reverse for negative keys. A box is discarded when its
///    upper bound is `< magic` (no corner can be inside), when its lower bound is `> magic` and
///    it holds no outside-the-box corner (no corner can be outside), or when it lies in a brick
///    already processed. Surviving boxes are split down to 4³ cells, whose 125 corners are
///    sampled exactly (the same values the bricks see); any sign change seeds its brick. The
///    bounds are widened by 1e-9 of the summed strengths, far above rounding in the samples.
///
/// **Guarantee** (with `complete_search`): every crossed cell of the lattice is polygonized. Every
/// crossed cell is either in a brick reached by surface following, or lies in a 4³ box that no
/// bound can discard (the box has an inside and an outside corner) and is sampled. Hence every
/// component of the inside set, connected along lattice edges, has its entire boundary in the
/// mesh: in particular objects that exist only because several weak keys (each with strength
/// below `magic`) add up, and small droplets far from everything else, as soon as they contain a
/// single lattice corner with `F > magic`. (Features thinner than a cell that contain no lattice
/// corner are below the lattice's resolution and are not meshed.) Without `complete_search`,
/// only components reachable from a key centre are found: those containing the lattice corner
/// nearest some key's centre.
///
/// # Ambiguity, watertightness, manifoldness
///
/// Marching cubes rather than tetrahedra (half the triangles for the same lattice). Its
/// ambiguous faces (two diagonal corners inside, two outside) are always resolved the same way:
/// the inside corners are separated (inside corners connect only along lattice edges, outside
/// corners also across face diagonals: 6- and 18-connectivity). The decision depends on the face's four corner signs only, so both cells sharing a face draw the
/// same segments: the surface is **watertight**. Each cell's loops are triangulated without
/// diagonals between two edges of one face (see `tables.rs`), so every mesh edge is shared by
/// exactly two triangles, traversed in opposite directions, and every vertex has a single fan:
/// the mesh is a closed **2-manifold**, **consistently oriented** (counter-clockwise seen from
/// outside, where `F < magic`). It has no duplicate vertex (one vertex per crossed lattice edge,
/// numbered through per-row rank tables, not hashes), no unreferenced vertex, no degenerate
/// triangle.
///
/// # Vertices
///
/// On a crossed edge the vertex is the root of `F − magic` along the edge, found on the exact
/// field, not by linear interpolation. The initial guess is a Newton step on the cubic through
/// the four lattice values along the edge's line. The parameter is kept in `[δ, 1 − δ]` with
/// `δ·cell` three `f32` ulps of the largest coordinate, so no two vertices coincide even after
/// rounding to `f32` (a root closer than that to a lattice corner, e.g. at a corner where
/// `F == magic` exactly, moves by those three ulps). Positions are rounded to `f32`; the normal
/// `−∇F/|∇F|` (analytic gradient), `<f,h,c>` and the optional colour are computed by
/// [`Field::sample_with`] *at the rounded position*, bitwise what `field.sample(position)`
/// gives. Two ways to the root, the fast one first:
///
/// - **Fast (two evaluations, almost every vertex).** `F` and `∂F/∂x_axis` at the guess
///   ([`Field::value_slope_with`]) give one Newton step, corrected by the cubic's curvature; the
///   result, rounded to `f32`, is sampled as above. That final sample is also a check: a second
///   such step from the sampled point estimates the root with an error of the order of the
///   square of their distance (about an `f32` ulp), and the vertex is accepted only if that
///   estimate rounds to the *same* `f32` position. Otherwise the estimate is sampled in turn (once more at most), and if
///   that fails too, or a step leaves the bracket the first evaluation left, the safe way runs.
///   Each evaluation is made for all the crossed edges of a 4³-cell key bin at once
///   ([`Field::value_slope_many_with`], [`Field::sample_many_with`]: bitwise the one-point
///   queries, several points per SIMD instruction).
/// - **Safe (edges the clip box cuts, and the rare fallbacks).** The field is restricted to the
///   edge ([`Field::restrict_to_segment`]: the few keys whose support meets it, each as
///   `q(t) = q0 + t·dq`, so evaluating `F` and `dF/dt` costs no matrix product), then
///   safeguarded Newton (as Numerical Recipes' `rtsafe`: a Newton step, corrected by that cubic's
///   curvature, when it stays inside the bracket and converges, bisection otherwise) until a
///   Newton step is below 1e-7 cell or the bracket below 1e-11 cell. The root is then exact to
///   about 1e-12 cell (worst measured on the test and benchmark scenes: 2e-13).
///
/// Either way the stored position is the `f32` rounding of a root known to about 1e-12 cell (on
/// the benchmark scenes the fast way gives bitwise the meshes the safe way alone gave), at
/// about two evaluations per vertex (was 3–3.6 with the safe way alone). So `|F(v) − magic| ≤ |∇F|·(1e-12·cell + a few f32 ulps of |v|)`. Cap vertices
/// (where the clip box cuts the inside) lie on the box face and take the face's outward normal.
///
/// # Determinism
///
/// The set of processed bricks is the closure of the seeds under the sign-change relation, and
/// every value depends only on lattice indices; bricks are sorted by lattice coordinates before
/// vertices and triangles are numbered. The output is bit-identical whatever the thread count.
///
pub fn polygonize_into(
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
    let mut ctx = Ctx::new(field, opts, clip, cell)?;
    ctx.interior = ctx.interior_bricks();
    let bricks = ctx.run(&mut stats)?;
    ctx.assemble(&bricks, out, &mut stats)?;
    // One pass over the vertices; the culprit key is looked up only when one is not finite.
    if let Some(i) = out.fhc.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
        return Err(PolygonizeError::NonFiniteFhc(Box::new(field.non_finite_fhc(out.world_position(i)))));
    }
    Ok(stats)
}
