//! The rasterizer: triangles → an antialiased A-buffer of fragments (the G-buffer).
//! The algorithm is documented on [`rasterize`].

use glam::DVec3;
use rayon::prelude::*;

use super::gbuffer::{Fragment, GBuffer, TileFragments, TILE};
use crate::camera::View;
use crate::mesh::Mesh;
use crate::scene::RendererKind;

/// Sub-pixel precision of snapped screen coordinates: 1/256 pixel.
const SUBPIXEL_BITS: u32 = 8;
const ONE: i64 = 1 << SUBPIXEL_BITS;
/// Triangles reaching beyond this many pixels outside the image are clipped to it in 2D first,
/// which keeps the integer edge functions far from overflow.
const GUARD_BAND: f64 = 8192.0;

/// Rasterizer settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RasterOptions {
    /// Image width in pixels (≥ 1).
    pub width: u32,
    /// Image height in pixels (≥ 1).
    pub height: u32,
    /// Sub-samples per pixel: 1, 4, 16 (default, 4×4) or 64 (8×8).
    pub samples: u32,
}

impl Default for RasterOptions {
    fn default() -> Self {
        RasterOptions { width: 640, height: 480, samples: 16 }
    }
}

/// A vertex projected to the screen: all that coverage and depth need (kept small: there is
/// one per mesh vertex).
#[derive(Debug, Clone, Copy)]
struct ScreenVertex {
    /// Screen position, pixels.
    sx: f64,
    sy: f64,
    /// The same snapped to 1/256 pixel (meaningful inside the guard band; triangles reaching
    /// outside it are clipped first).
    fx: i32,
    fy: i32,
    /// Depth key: 1/z (perspective) or −z (orthographic); larger is nearer.
    near: f64,
    /// View depth.
    z: f64,
}

/// The vertices triangles refer to: index `i` below the mesh's vertex count is mesh vertex `i`
/// (attributes read from the mesh when a fragment is interpolated), the rest were made by
/// clipping (attributes in `clipped`).
struct Vertices<'a> {
    screen: Vec<ScreenVertex>,
    mesh: &'a Mesh,
    clipped: Vec<ClipVertex>,
    /// sRGB byte → linear, for vertex colours.
    to_linear: [f64; 256],
}

/// A vertex's attributes: world position, normal, `<f,h,c>`, linear colour.
type Attributes = [DVec3; 4];

impl Vertices<'_> {
    #[inline]
    fn attributes(&self, i: u32) -> Attributes {
        let i = i as usize;
        let m = self.mesh;
        if i < m.positions.len() {
            let v = |a: [f32; 3]| DVec3::from_array(a.map(f64::from));
            let color = m
                .colors
                .as_ref()
                .map_or(DVec3::ZERO, |c| DVec3::from_array(c[i].map(|b| self.to_linear[usize::from(b)])));
            [m.world_position(i), v(m.normals[i]), v(m.fhc[i]), color]
        } else {
            let c = &self.clipped[i - m.positions.len()];
            [c.position, c.normal, c.fhc, c.color]
        }
    }
}

/// A vertex after projection, with its attributes (for near and guard-band clipping).
#[derive(Debug, Clone, Copy)]
struct ClipVertex {
    /// Screen position, pixels.
    sx: f64,
    sy: f64,
    /// Depth key: 1/z (perspective) or −z (orthographic); larger is nearer.
    near: f64,
    /// View depth.
    z: f64,
    position: DVec3,
    normal: DVec3,
    fhc: DVec3,
    color: DVec3,
}

/// A front-facing triangle ready to rasterize: its vertices (indices into the projected vertex
/// array, ordered for positive integer [`edge`] area) and the mesh triangle it came from. Kept
/// to 16 bytes, as there is one per front face: positions and depths are read from the
/// vertices.
#[derive(Debug, Clone, Copy)]
struct ScreenTri {
    v: [u32; 3],
    source: u32,
}

impl ScreenTri {
    /// Snapped screen positions `(x, y)` of the three vertices.
    #[inline]
    fn snapped(&self, verts: &[ScreenVertex]) -> ([i64; 3], [i64; 3]) {
        let [a, b, c] = self.v.map(|i| &verts[i as usize]);
        ([a.fx, b.fx, c.fx].map(i64::from), [a.fy, b.fy, c.fy].map(i64::from))
    }
}

/// Triangles per chunk of the parallel set-up and binning passes: large enough that the
/// per-chunk tile tables stay a small overhead.
const CHUNK: usize = 1 << 15;

/// One chunk's triangles binned into tiles (CSR): tile `t` lists `tris[starts[t]..starts[t + 1]]`
/// (indices into all triangles, increasing).
struct ChunkBins {
    starts: Vec<u32>,
    tris: Vec<u32>,
}

/// Rasterize `mesh` as seen through `view` into a G-buffer.
///
/// Readable in one sitting, in the spirit of tinyrenderer, but exact where it matters:
///
/// 1. **Project.** Vertices go world → view (`view_from_world`) → screen (pixels, y down).
///    Triangles crossing the near plane are clipped in view space; back faces are culled (meshes
///    are closed and outward-oriented).
/// 2. **Bin.** Each triangle is listed in the 16×16-pixel tiles its screen box touches.
/// 3. **Rasterize tiles in parallel.** Each pixel has `n × n` sub-samples on a regular grid
///    (`samples = n²`, default 16 = 4×4). Screen positions are snapped to 1/256 pixel and edge
///    functions are evaluated in exact integer arithmetic with the top-left fill rule, so triangles
///    sharing an edge cover every sample on it exactly once: no cracks, no double coverage.
///    Depth (1/z for perspective, which is affine in screen space) is resolved per sub-sample,
///    ties to the lower triangle index. A tile takes its triangles front to back, and once all
///    its sub-samples are covered it stops at the first triangle wholly behind them (that one
///    and all after it would lose every depth test).
/// 4. **Resolve to fragments.** For each pixel, the sub-samples won by the same triangle form one
///    fragment with a coverage mask, [`Fragment::mask`] (Carpenter's A-buffer, Abram's bit
///    masks), and its fraction. Its attributes —
///    position, normal, `<f,h,c>`, colour — are interpolated perspective-correctly at the centroid
///    of its covered sub-samples (inside the triangle, so no extrapolation at silhouettes).
///
/// The result, a [`GBuffer`], holds per pixel exactly what deferred shading needs; textures and
/// lighting are applied afterwards, once per fragment (Perlin 1985, as the paper does).
///
/// # Panics
/// If `opts.samples` is not one the rasterizer supports ([`RendererKind::supported_samples`])
/// or the size is zero (the caller validates user input first).
#[must_use]
pub fn rasterize(mesh: &Mesh, view: &View, opts: &RasterOptions) -> GBuffer {
    rasterize_at_scale(mesh, view, opts, view_scale(mesh, view))
}

/// [`rasterize`] with the near plane at `1e-5 · scale` in front of the eye (orthographic views
/// have none); [`rasterize`] takes `scale` from the mesh, the raster renderer from the
/// surface's bounds, so that a part of a mesh gets the near plane of the whole.
pub(crate) fn rasterize_at_scale(mesh: &Mesh, view: &View, opts: &RasterOptions, scale: f64) -> GBuffer {
    assert!(RendererKind::Raster.supports_samples(opts.samples), "unsupported sample count {}", opts.samples);
    assert!(opts.width > 0 && opts.height > 0, "empty image");
    let (verts, tris) = setup_triangles(mesh, view, opts, scale);
    let (w, h) = (opts.width as usize, opts.height as usize);
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    // Bin triangles into the tiles their screen boxes touch, chunk by chunk in parallel; a
    // tile's list is its lists from every chunk in chunk order, so tiles see the triangles in
    // triangle order whatever the thread count.
    let screen = &verts.screen;
    let tile_range = |t: &ScreenTri| {
        let (fx, fy) = t.snapped(screen);
        let cx = |v: i64| ((v >> SUBPIXEL_BITS).clamp(0, w as i64 - 1) as usize) / TILE;
        let cy = |v: i64| ((v >> SUBPIXEL_BITS).clamp(0, h as i64 - 1) as usize) / TILE;
        (
            cx(fx[0].min(fx[1]).min(fx[2])),
            cx(fx[0].max(fx[1]).max(fx[2])),
            cy(fy[0].min(fy[1]).min(fy[2])),
            cy(fy[0].max(fy[1]).max(fy[2])),
        )
    };
    let bins: Vec<ChunkBins> = tris
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let ranges: Vec<_> = chunk.iter().map(tile_range).collect();
            let mut starts = vec![0u32; tx * ty + 1];
            for &(x0, x1, y0, y1) in &ranges {
                for j in y0..=y1 {
                    for i in x0..=x1 {
                        starts[i + tx * j + 1] += 1;
                    }
                }
            }
            for k in 0..tx * ty {
                starts[k + 1] += starts[k];
            }
            let mut fill = starts.clone();
            let mut list = vec![0u32; starts[tx * ty] as usize];
            for (n, &(x0, x1, y0, y1)) in ranges.iter().enumerate() {
                for j in y0..=y1 {
                    for i in x0..=x1 {
                        let f = &mut fill[i + tx * j];
                        list[*f as usize] = (c * CHUNK + n) as u32;
                        *f += 1;
                    }
                }
            }
            ChunkBins { starts, tris: list }
        })
        .collect();
    let has_color = mesh.colors.is_some();
    let tiles: Vec<TileFragments> = (0..tx * ty)
        .into_par_iter()
        .map_init(
            || (TileBuffers::default(), Vec::new()),
            |(buffers, list), tile| {
                list.clear();
                for b in &bins {
                    list.extend_from_slice(&b.tris[b.starts[tile] as usize..b.starts[tile + 1] as usize]);
                }
                if list.is_empty() {
                    return TileFragments::default();
                }
                raster_tile(&verts, &tris, list, tile % tx, tile / tx, opts, has_color, view.ortho, buffers)
            },
        )
        .collect();
    GBuffer { width: opts.width, height: opts.height, samples: opts.samples, tiles_x: tx, tiles }
}

/// Project every vertex once; near-clip, cull and snap every triangle. Returns the projected
/// vertices (the mesh's, then any made by clipping) and the triangles to rasterize.
fn setup_triangles<'a>(
    mesh: &'a Mesh,
    view: &View,
    opts: &RasterOptions,
    scale: f64,
) -> (Vertices<'a>, Vec<ScreenTri>) {
    let mut to_linear = [0.0; 256];
    for (b, l) in to_linear.iter_mut().enumerate() {
        *l = srgb_byte_to_linear(b as u8);
    }
    // Near plane: a tiny distance in front of the eye, relative to the mesh's extent.
    let z_near = if view.ortho { f64::NEG_INFINITY } else { 1e-5 * scale };
    let mut screen: Vec<ScreenVertex> = (0..mesh.positions.len())
        .into_par_iter()
        .map(|i| ScreenVertex::project(view, mesh.world_position(i)))
        .collect();
    let simple = |screen: &[ScreenVertex], tri: &[u32; 3]| {
        tri.iter().all(|&i| screen[i as usize].z > z_near && !outside_guard_band(&screen[i as usize], opts))
    };
    // Front faces inside the near plane and the guard band, in mesh order, and the triangles
    // that need clipping: one parallel pass by chunks.
    let parts: Vec<(Vec<ScreenTri>, Vec<usize>)> = mesh
        .triangles
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let (mut tris, mut clip) = (Vec::with_capacity(chunk.len() / 2 + 16), Vec::new());
            for (k, tri) in chunk.iter().enumerate() {
                let n = c * CHUNK + k;
                if !simple(&screen, tri) {
                    clip.push(n);
                } else if let Some(t) = screen_tri(&screen, *tri, n as u32) {
                    tris.push(t);
                }
            }
            (tris, clip)
        })
        .collect();
    // One array, written in parallel (a serial copy was a tenth of the set-up).
    let mut tris = Vec::new();
    crate::par::par_concat(&mut tris, &parts.iter().map(|p| p.0.as_slice()).collect::<Vec<_>>());
    let mut to_clip = Vec::new();
    for (_, c) in &parts {
        to_clip.extend_from_slice(c);
    }
    drop(parts);
    let mut verts = Vertices { screen: Vec::new(), mesh, clipped: Vec::new(), to_linear };
    for n in to_clip {
        let tri = &mesh.triangles[n];
        let v = tri.map(|i| {
            let [position, normal, fhc, color] = verts.attributes(i);
            ClipVertex::project(view, position, normal, fhc, color)
        });
        let polygon: Vec<ClipVertex> =
            if v.iter().all(|v| v.z > z_near) { v.to_vec() } else { clip_near(&v, z_near, view) };
        let polygon = if polygon.iter().any(|v| outside_guard_band(&v.screen(), opts)) {
            clip_guard_band(&polygon, opts, view)
        } else {
            polygon
        };
        let base = screen.len() as u32;
        screen.extend(polygon.iter().map(ClipVertex::screen));
        verts.clipped.extend_from_slice(&polygon);
        for k in 1..polygon.len().saturating_sub(1) {
            if let Some(t) = screen_tri(&screen, [base, base + k as u32, base + k as u32 + 1], n as u32) {
                tris.push(t);
            }
        }
    }
    verts.screen = screen;
    (verts, tris)
}

fn view_scale(mesh: &Mesh, view: &View) -> f64 {
    let mut far = 0.0f64;
    for i in (0..mesh.positions.len()).step_by((mesh.positions.len() / 64).max(1)) {
        far = far.max((mesh.world_position(i) - view.eye).length());
    }
    // No absolute floor: the near plane must scale with the scene (a scene at 1e-12 scale).
    if far > 0.0 {
        far
    } else {
        1.0
    }
}

/// Snap, cull back faces and orient front faces to positive [`edge`] area.
fn screen_tri(verts: &[ScreenVertex], mut v: [u32; 3], source: u32) -> Option<ScreenTri> {
    let t = ScreenTri { v, source };
    let (fx, fy) = t.snapped(verts);
    // Seen from outside a triangle is counter-clockwise; on a y-down screen that gives a
    // negative area in this formula. Back faces (and degenerate ones) are dropped.
    if edge(fx[0], fy[0], fx[1], fy[1], fx[2], fy[2]) >= 0 {
        return None;
    }
    v.swap(1, 2);
    Some(ScreenTri { v, source })
}

impl ScreenVertex {
    /// `position` projected through `view`.
    #[inline]
    fn project(view: &View, position: DVec3) -> ScreenVertex {
        let v = view.view_from_world(position);
        let (sx, sy) = view.screen_from_view(v);
        ScreenVertex::new(sx, sy, if view.ortho { -v.z } else { 1.0 / v.z }, v.z)
    }

    /// A screen vertex, snapped once here for every triangle that uses it.
    #[inline]
    fn new(sx: f64, sy: f64, near: f64, z: f64) -> ScreenVertex {
        // In range for every vertex inside the guard band of the largest image (the cast
        // saturates outside it, where triangles are clipped first).
        let snap = |x: f64| (x * ONE as f64).round() as i32;
        ScreenVertex { sx, sy, fx: snap(sx), fy: snap(sy), near, z }
    }
}

impl ClipVertex {
    /// Its screen part.
    fn screen(&self) -> ScreenVertex {
        ScreenVertex::new(self.sx, self.sy, self.near, self.z)
    }

    /// A vertex with its attributes, projected through `view`.
    fn project(view: &View, position: DVec3, normal: DVec3, fhc: DVec3, color: DVec3) -> ClipVertex {
        let v = view.view_from_world(position);
        let (sx, sy) = view.screen_from_view(v);
        ClipVertex {
            sx,
            sy,
            near: if view.ortho { -v.z } else { 1.0 / v.z },
            z: v.z,
            position,
            normal,
            fhc,
            color,
        }
    }
}

fn lerp_vertex(a: &ClipVertex, b: &ClipVertex, t: f64, view: &View) -> ClipVertex {
    ClipVertex::project(
        view,
        a.position.lerp(b.position, t),
        a.normal.lerp(b.normal, t),
        a.fhc.lerp(b.fhc, t),
        a.color.lerp(b.color, t),
    )
}

/// Sutherland–Hodgman against the plane `z = z_near` (view space), interpolating in world space.
fn clip_near(v: &[ClipVertex], z_near: f64, view: &View) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(4);
    for i in 0..v.len() {
        let (a, b) = (&v[i], &v[(i + 1) % v.len()]);
        let (ina, inb) = (a.z > z_near, b.z > z_near);
        if ina {
            out.push(*a);
        }
        if ina != inb {
            out.push(lerp_vertex(a, b, (z_near - a.z) / (b.z - a.z), view));
        }
    }
    out
}

fn outside_guard_band(v: &ScreenVertex, opts: &RasterOptions) -> bool {
    v.sx < -GUARD_BAND
        || v.sy < -GUARD_BAND
        || v.sx > f64::from(opts.width) + GUARD_BAND
        || v.sy > f64::from(opts.height) + GUARD_BAND
}

/// Reads one screen coordinate of a vertex.
type Coord = fn(&ClipVertex) -> f64;

/// Clip a screen polygon to the guard band (only for triangles reaching far off screen; the
/// clipped edges lie outside the image, so they cannot open visible cracks). New vertices get
/// attributes by perspective-correct interpolation along the screen edge.
fn clip_guard_band(v: &[ClipVertex], opts: &RasterOptions, view: &View) -> Vec<ClipVertex> {
    let lo = -GUARD_BAND;
    let (hx, hy) = (f64::from(opts.width) + GUARD_BAND, f64::from(opts.height) + GUARD_BAND);
    let planes: [(Coord, f64, bool); 4] =
        [(|v| v.sx, lo, false), (|v| v.sx, hx, true), (|v| v.sy, lo, false), (|v| v.sy, hy, true)];
    let mut poly = v.to_vec();
    for (coord, bound, upper) in planes {
        let inside = |v: &ClipVertex| if upper { coord(v) <= bound } else { coord(v) >= bound };
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (a, b) = (&poly[i], &poly[(i + 1) % poly.len()]);
            if inside(a) {
                out.push(*a);
            }
            if inside(a) != inside(b) {
                // Screen-space parameter s; the world-space parameter follows from 1/z.
                let s = (bound - coord(a)) / (coord(b) - coord(a));
                // 1/z is linear in screen space: t = s·(1/z_b) / ((1 − s)/z_a + s/z_b).
                let t = if view.ortho { s } else { s * b.near / ((1.0 - s) * a.near + s * b.near) };
                out.push(lerp_vertex(a, b, t.clamp(0.0, 1.0), view));
            }
        }
        poly = out;
        if poly.is_empty() {
            break;
        }
    }
    poly
}

#[inline]
fn srgb_byte_to_linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Edge function of edge a→b at point p (exact in i64).
#[inline(always)]
fn edge(ax: i64, ay: i64, bx: i64, by: i64, px: i64, py: i64) -> i64 {
    (bx - ax) * (py - ay) - (by - ay) * (px - ax)
}

/// [`edge`] of edge a→b as the affine function `A·px + B·py + C` of the point: `(A, B, C)`.
#[inline(always)]
fn line(ax: i64, ay: i64, bx: i64, by: i64) -> (i64, i64, i64) {
    (ay - by, bx - ax, (by - ay) * ax - (bx - ax) * ay)
}

/// Fill rule for samples exactly on an edge, as a bias subtracted from the edge function: an edge
/// and its reverse always get opposite biases, so of two triangles sharing an edge exactly one
/// owns the samples on it (the top-left rule, for positive-area triangles on a y-down screen).
#[inline]
fn top_left_bias(ax: i64, ay: i64, bx: i64, by: i64) -> i64 {
    let (dx, dy) = (bx - ax, by - ay);
    if dy < 0 || (dy == 0 && dx > 0) {
        0
    } else {
        1
    }
}

/// Per-thread sub-sample buffers, reused from tile to tile.
#[derive(Default)]
struct TileBuffers {
    depth: Vec<f32>,
    owner: Vec<u32>,
    /// The tile's triangles as `(nearest vertex depth key, index)`, front to back.
    order: Vec<(f64, u32)>,
    /// The tile's fragments as they are resolved (copied out, exactly sized, at the end).
    out: Vec<Fragment>,
}

/// Rasterize one tile and resolve its pixels into fragments.
#[allow(clippy::too_many_arguments)]
fn raster_tile(
    verts: &Vertices<'_>,
    tris: &[ScreenTri],
    list: &[u32],
    tile_x: usize,
    tile_y: usize,
    opts: &RasterOptions,
    has_color: bool,
    ortho: bool,
    buffers: &mut TileBuffers,
) -> TileFragments {
    let s = opts.samples as usize;
    let n = (s as f64).sqrt() as i64;
    let (w, h) = (opts.width as usize, opts.height as usize);
    let (x0, y0) = (tile_x * TILE, tile_y * TILE);
    let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
    let tw = x1 - x0;
    let npix = tw * (y1 - y0);
    let TileBuffers { depth, owner, order, out } = buffers;
    depth.clear();
    depth.resize(npix * s, f32::NEG_INFINITY);
    owner.clear();
    owner.resize(npix * s, u32::MAX);
    // Sub-sample offsets inside a pixel, in 1/256 pixel: a regular n×n grid.
    let offs: Vec<i64> = (0..n).map(|i| (2 * i + 1) * ONE / (2 * n)).collect();
    // Front to back by each triangle's nearest vertex: once every sub-sample of the tile is
    // covered, the triangles wholly behind the farthest covered depth would lose every depth
    // test, and so would all after them. Depth ties go to the lower triangle index, so the
    // winners do not depend on this order.
    order.clear();
    order.extend(list.iter().map(|&ti| {
        let m = tris[ti as usize].v.map(|i| verts.screen[i as usize].near);
        (m[0].max(m[1]).max(m[2]), ti)
    }));
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let total = npix * s;
    let mut covered = 0usize;
    // The least depth key over the tile, once it is covered (refreshed every `REFRESH`).
    const REFRESH: usize = 64;
    let mut far: Option<f64> = None;
    for (done, &(nearest, ti)) in order.iter().enumerate() {
        if covered == total {
            if far.is_none() || done % REFRESH == 0 {
                far = Some(f64::from(depth.iter().fold(f32::INFINITY, |m, &d| m.min(d))));
            }
            // The margin covers the rounding of a sample's key (f64, then f32) above `nearest`.
            if far.is_some_and(|f| nearest + 1e-6 * nearest.abs() < f) {
                break;
            }
        }
        let t = &tris[ti as usize];
        let ([ax, bx, cx], [ay, by, cy]) = t.snapped(&verts.screen);
        let near = t.v.map(|i| verts.screen[i as usize].near);
        let area = edge(ax, ay, bx, by, cx, cy) as f64;
        let bias =
            [top_left_bias(bx, by, cx, cy), top_left_bias(cx, cy, ax, ay), top_left_bias(ax, ay, bx, by)];
        let px0 = ((ax.min(bx).min(cx) >> SUBPIXEL_BITS).max(x0 as i64)) as usize;
        let px1 = ((ax.max(bx).max(cx) >> SUBPIXEL_BITS).min(x1 as i64 - 1)).max(-1);
        let py0 = ((ay.min(by).min(cy) >> SUBPIXEL_BITS).max(y0 as i64)) as usize;
        let py1 = ((ay.max(by).max(cy) >> SUBPIXEL_BITS).min(y1 as i64 - 1)).max(-1);
        if px1 < px0 as i64 || py1 < py0 as i64 {
            continue;
        }
        // Depth key at a sample: near₂ + w₀·d₀ + w₁·d₁ (w from the unbiased edge functions).
        let inv_area = 1.0 / area;
        let (d0, d1) = ((near[0] - near[2]) * inv_area, (near[1] - near[2]) * inv_area);
        // The edge functions are affine in the sample position, `A·x + B·y + C` exactly, and the
        // samples of all pixels form one regular grid (spacing `ONE / n`): step them by adds.
        let lines = [line(bx, by, cx, cy), line(cx, cy, ax, ay), line(ax, ay, bx, by)];
        let step = lines.map(|(a, _, _)| a * (ONE / n));
        let sx0 = ((px0 as i64) << SUBPIXEL_BITS) + offs[0];
        let nu = n as usize;
        for py in py0..=py1 as usize {
            let row = tw * (py - y0);
            for (j, oy) in offs.iter().enumerate() {
                let sy = ((py as i64) << SUBPIXEL_BITS) + oy;
                let mut w = [0, 1, 2].map(|e| {
                    let (a, b, c) = lines[e];
                    a * sx0 + b * sy + c - bias[e]
                });
                for px in px0..=px1 as usize {
                    let base = (row + px - x0) * s + j * nu;
                    for i in 0..nu {
                        if (w[0] | w[1] | w[2]) >= 0 {
                            let d = (near[2] + (w[0] + bias[0]) as f64 * d0 + (w[1] + bias[1]) as f64 * d1)
                                as f32;
                            let k = base + i;
                            if d > depth[k] || (d == depth[k] && ti < owner[k]) {
                                covered += usize::from(owner[k] == u32::MAX);
                                depth[k] = d;
                                owner[k] = ti;
                            }
                        }
                        w[0] += step[0];
                        w[1] += step[1];
                        w[2] += step[2];
                    }
                }
            }
        }
    }
    // Resolve: group each pixel's sub-samples by owning triangle.
    out.clear();
    let mut start = Vec::with_capacity(npix + 1);
    // (tri, count, sum x, sum y, mask)
    let mut groups: Vec<(u32, u32, f64, f64, u64)> = Vec::with_capacity(8);
    let all = if s == 64 { u64::MAX } else { (1u64 << s) - 1 };
    // Sub-sample offsets in pixels, and the centroid of a fully covered pixel.
    let offs_px: Vec<f64> = offs.iter().map(|&o| o as f64 / ONE as f64).collect();
    let mean_off = offs_px.iter().sum::<f64>() / n as f64;
    for py in y0..y1 {
        for px in x0..x1 {
            let pix = (px - x0) + tw * (py - y0);
            start.push(out.len() as u32);
            let samples = &owner[pix * s..(pix + 1) * s];
            let o0 = samples[0];
            let first = out.len();
            if samples.iter().all(|&o| o == o0) {
                // The common cases: an empty pixel, or one triangle covering all of it.
                if o0 != u32::MAX {
                    let (cx, cy) = (px as f64 + mean_off, py as f64 + mean_off);
                    let f = interpolate(verts, &tris[o0 as usize], cx, cy, (1.0, all), has_color, ortho);
                    out.push(f);
                }
                continue;
            }
            groups.clear();
            // Sample `i + n·j` lies at offset `(offs_px[i], offs_px[j])`.
            for (j, (row, oy)) in samples.chunks_exact(n as usize).zip(&offs_px).enumerate() {
                let sy = py as f64 + oy;
                for (i, (&o, ox)) in row.iter().zip(&offs_px).enumerate() {
                    if o == u32::MAX {
                        continue;
                    }
                    let sx = px as f64 + ox;
                    let bit = 1u64 << (i + n as usize * j);
                    match groups.iter_mut().rev().find(|g| g.0 == o) {
                        Some(g) => {
                            g.1 += 1;
                            g.2 += sx;
                            g.3 += sy;
                            g.4 |= bit;
                        }
                        None => groups.push((o, 1, sx, sy, bit)),
                    }
                }
            }
            for &(o, count, sum_x, sum_y, mask) in &groups {
                let t = &tris[o as usize];
                let (cx, cy) = (sum_x / f64::from(count), sum_y / f64::from(count));
                out.push(interpolate(verts, t, cx, cy, (count as f32 / s as f32, mask), has_color, ortho));
            }
            // Nearest first; ties broken by triangle index, so the order is deterministic.
            out[first..].sort_by(|a, b| a.depth.total_cmp(&b.depth).then(a.triangle.cmp(&b.triangle)));
        }
    }
    start.push(out.len() as u32);
    TileFragments { start: start.into_boxed_slice(), fragments: out.as_slice().into() }
}

/// Perspective-correct attributes of triangle `t` at screen point `(x, y)`.
fn interpolate(
    verts: &Vertices<'_>,
    t: &ScreenTri,
    x: f64,
    y: f64,
    (coverage, mask): (f32, u64),
    has_color: bool,
    ortho: bool,
) -> Fragment {
    let [a, b, c] = t.v.map(|i| &verts.screen[i as usize]);
    let area = (b.sx - a.sx) * (c.sy - a.sy) - (b.sy - a.sy) * (c.sx - a.sx);
    let mut l0 = ((b.sx - x) * (c.sy - y) - (b.sy - y) * (c.sx - x)) / area;
    let mut l1 = ((c.sx - x) * (a.sy - y) - (c.sy - y) * (a.sx - x)) / area;
    // The centroid of covered samples is inside the triangle up to rounding; clamp the rest.
    l0 = l0.clamp(0.0, 1.0);
    l1 = l1.clamp(0.0, 1.0 - l0);
    let l2 = 1.0 - l0 - l1;
    // Screen-linear weights divided by depth, renormalised (orthographic: already linear).
    let (w0, w1, w2) = if !ortho {
        let (w0, w1, w2) = (l0 * a.near, l1 * b.near, l2 * c.near);
        let s = w0 + w1 + w2;
        (w0 / s, w1 / s, w2 / s)
    } else {
        (l0, l1, l2)
    };
    let [pa, pb, pc] = t.v.map(|i| verts.attributes(i));
    let mix64 = |k: usize| pa[k] * w0 + pb[k] * w1 + pc[k] * w2;
    let mix = |k: usize| mix64(k).as_vec3();
    // Relative to the mesh's origin: f32 world positions far from the world's origin are too
    // coarse for shading (a model at x = 1e9 has them 64 apart).
    let position = if verts.mesh.has_origin() {
        (mix64(0) - DVec3::from_array(verts.mesh.origin)).as_vec3()
    } else {
        mix(0)
    };
    Fragment {
        triangle: t.source,
        coverage,
        mask,
        depth: (a.z * w0 + b.z * w1 + c.z * w2) as f32,
        position,
        normal: mix(1).normalize_or_zero(),
        fhc: mix(2),
        color: has_color.then(|| mix(3)),
    }
}
