//! Vertex placement on crossed lattice edges: the lattice polynomial along an edge (`EdgePoly`:
//! the initial guess and one Newton/Halley step), the fast batched way (`Ctx::place_batch`) and
//! the safeguarded one (`Ctx::place_safe`, as `rtsafe`).

use glam::DVec3;

use super::lattice::Ctx;
use crate::model::{Sample, SegmentField};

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

/// One owned crossed edge waiting for its vertex.
#[derive(Debug, Clone, Copy)]
pub(super) struct EdgeJob {
    /// Global lattice corner the edge starts from.
    pub(super) g: [usize; 3],
    /// Its axis.
    pub(super) a: u8,
    /// Its key bin in the brick.
    pub(super) bin: u8,
    /// Index of its vertex in the brick.
    pub(super) vertex: u32,
    /// The field at `t = −1, 0, 1, 2` along the edge's line (the two ends always present).
    pub(super) line: [Option<f64>; 4],
}

/// The vertex attributes of one brick, by vertex index.
pub(super) struct Vertices {
    pub(super) positions: Vec<[f32; 3]>,
    pub(super) normals: Vec<[f32; 3]>,
    pub(super) fhc: Vec<[f32; 3]>,
    /// Empty without a colour function.
    pub(super) colors: Vec<[u8; 3]>,
    /// Point evaluations of the field spent placing them.
    pub(super) evals: u64,
}

impl Vertices {
    /// Room for `n` vertices (colours too when `with_color`).
    pub(super) fn new(n: usize, with_color: bool) -> Vertices {
        Vertices {
            positions: vec![[0.0; 3]; n],
            normals: vec![[0.0; 3]; n],
            fhc: vec![[0.0; 3]; n],
            colors: if with_color { vec![[0; 3]; n] } else { Vec::new() },
            evals: 0,
        }
    }

    /// Store vertex `v` as vertex `i`.
    #[inline]
    fn store(&mut self, i: u32, v: Vertex) {
        let i = i as usize;
        self.positions[i] = v.position;
        self.normals[i] = v.normal;
        self.fhc[i] = v.fhc;
        if let Some(c) = v.color {
            self.colors[i] = c;
        }
        self.evals += u64::from(v.evals);
    }
}

/// Buffers of [`Ctx::place_batch`].
#[derive(Default)]
pub(super) struct Batch {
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

/// A placed vertex, and the point evaluations it took.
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
    /// ([`Field::value_slope_many_with`](crate::model::Field::value_slope_many_with),
    /// [`Field::sample_many_with`](crate::model::Field::sample_many_with): bitwise the one-point
    /// queries): value and slope at the lattice polynomial's root, one Newton step (corrected
    /// by the polynomial's curvature) from there, then the final sample at the `f32`-rounded
    /// position, which also verifies the root: a Newton step from the sampled point must land
    /// on the same `f32` position (else the step is taken and sampled again, at most
    /// [`FAST_TRIES`] times). An edge where any of this fails, or whose step leaves the bracket
    /// the first evaluation left, goes the safe way ([`Ctx::place_safe`]), as do edges the clip
    /// box cuts.
    pub(super) fn place_batch(
        &self,
        order: &[u32],
        jobs: &[EdgeJob],
        keys: &[u32],
        bt: &mut Batch,
        seg: &mut SegmentField,
        data: &mut Vertices,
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
                let p32 = self.local(e.at(next.clamp(delta, 1.0 - delta)));
                bt.rounded.push(p32);
                bt.points.push(self.world(p32));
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
                if self.local(e.at(root.clamp(delta, 1.0 - delta))) == p32 {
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
        let p32 = self.local(e.at(t));
        let sample = self.field.sample_with(seg.keys(), self.world(p32));
        evals += 1;
        self.vertex(e, p32, &sample, in0, cap, evals)
    }

    /// The vertex at `p32` (relative to the mesh's origin) from the field's sample there.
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
        let color = self.opts.color.map(|c| c(fhc, self.world(p32)));
        Vertex {
            position: p32.to_array(),
            normal: normal.as_vec3().to_array(),
            fhc: fhc.as_vec3().to_array(),
            color,
            evals,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::EdgePoly;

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
}
