//! Independent references for what the other tests are blind to (issue 23): each test checks
//! the core, through its crate root only, against a direct computation of the documented
//! formula written out again here (rotations, kernel, maps, blend, digital topology, fill rule),
//! never against another code path of softex.
//!
//! - the `<f,h,c>` blend `Σ fhcᵢ Qᵢ⁺ / Σ Qᵢ⁺` on random scenes (negative keys, contributions near
//!   0), by every public evaluation path: `Field::sample`/`fhc`, `sample_with`,
//!   `sample_many_with`, the polygonizer's vertices;
//! - `texture = "stays"` / `"follows"`: `fhc = map(Rᵀ·(P − P'))` / `map((G·R)ᵀ·(P − P'))`;
//! - the marching-cubes ambiguity rule: component counts on the canonical ambiguous face and
//!   cube configurations and on a 400-key scene, against a digital-topology count (inside
//!   6-connected, outside 18-connected) and its opposite (18, 6), which the other rule would give;
//! - the rasterizer's fill rule: no sub-sample covered twice by abutting triangles, counted per
//!   triangle, and on-edge samples owned by the triangle whose top or left edge it is;
//! - the ray tracer's adaptive antialiasing: the pixels it supersamples are exactly those whose
//!   centre sample contrasts with a neighbour's by more than the threshold, and the edge error
//!   against full supersampling rises monotonically with the threshold.

use std::collections::{HashMap, HashSet};

use glam::DVec3;
use softex::{
    linear_to_srgb, polygonize, rasterize, render_trace, Aabb, Camera, FhcMap, Key, KeyShape, Mesh,
    MeshTopology, Model, PolygonizeOptions, Projection, RasterOptions, RenderRequest, RendererKind, Sample,
    Scene, TextureFilter, TraceOutput,
};

// ---------------------------------------------------------------------------------------------
// A deterministic generator (splitmix64): every run sees the same scenes, so a mutant is caught
// or not by the code, never by luck.

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

// ---------------------------------------------------------------------------------------------
// The documented formulas (docs/scene-format.md, docs/animation.md), written out again with
// plain arrays: no glam rotation, no softex kernel or map.

type V = [f64; 3];
/// Row-major 3×3.
type M = [[f64; 3]; 3];

const I3: M = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn mul(a: &M, b: &M) -> M {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

fn apply(a: &M, v: V) -> V {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn transpose(a: &M) -> M {
    [0, 1, 2].map(|i| [a[0][i], a[1][i], a[2][i]])
}

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// "Degrees about X, then Y, then Z, all about world axes": `Rz·Ry·Rx`.
fn euler(deg: V) -> M {
    let [x, y, z] = deg.map(f64::to_radians);
    let rx = [[1.0, 0.0, 0.0], [0.0, x.cos(), -x.sin()], [0.0, x.sin(), x.cos()]];
    let ry = [[y.cos(), 0.0, y.sin()], [0.0, 1.0, 0.0], [-y.sin(), 0.0, y.cos()]];
    let rz = [[z.cos(), -z.sin(), 0.0], [z.sin(), z.cos(), 0.0], [0.0, 0.0, 1.0]];
    mul(&rz, &mul(&ry, &rx))
}

/// The Wyvill kernel as the scene-format table gives it, `1 − 22/9 t² + 17/9 t⁴ − 4/9 t⁶` for
/// `t = d/R < 1`, as a function of `u = t²`.
fn wyvill(u: f64) -> f64 {
    if u >= 1.0 {
        return 0.0;
    }
    1.0 - 22.0 / 9.0 * u + 17.0 / 9.0 * u * u - 4.0 / 9.0 * u * u * u
}

/// The texture maps the random keys use, evaluated here by hand.
#[derive(Clone, Copy, Debug)]
enum Map {
    /// `["x", "y", "z"]`.
    Identity,
    /// `["x", "y - R", "2*z + 1"]` (affine: softex folds it into a matrix).
    Affine,
    /// `["x + sin(y)", "y*z", "z - R"]` (general: softex runs its bytecode).
    General,
}

impl Map {
    fn fhc(self, radius: f64) -> FhcMap {
        let srcs = match self {
            Map::Identity => ["x", "y", "z"],
            Map::Affine => ["x", "y - R", "2*z + 1"],
            Map::General => ["x + sin(y)", "y*z", "z - R"],
        };
        FhcMap::parse(srcs, &[("R", radius)]).unwrap()
    }

    fn eval(self, radius: f64, [x, y, z]: V) -> V {
        match self {
            Map::Identity => [x, y, z],
            Map::Affine => [x, y - radius, 2.0 * z + 1.0],
            Map::General => [x + y.sin(), y * z, z - radius],
        }
    }
}

/// One key as the documentation describes it.
#[derive(Clone, Debug)]
struct RefKey {
    position: V,
    radius: f64,
    strength: f64,
    /// `world_from_key = G·R`.
    shape_frame: M,
    /// The frame the map reads: `G·R` ("follows", no group) or `R` ("stays").
    texture_frame: M,
    axes: V,
    /// Half the segment length (0: a point key).
    half: f64,
    map: Map,
}

impl RefKey {
    /// `Q = strength · K(d/R)`, `d² = Σ (qᵢ/aᵢ)²`, `q` the local point less the nearest point
    /// of the shape (a segment along local x).
    fn q(&self, p: V) -> f64 {
        let local = apply(&transpose(&self.shape_frame), sub(p, self.position));
        let q = [local[0] - local[0].clamp(-self.half, self.half), local[1], local[2]];
        let u: f64 = (0..3).map(|i| (q[i] / (self.radius * self.axes[i])).powi(2)).sum();
        self.strength * wyvill(u)
    }

    fn fhc(&self, p: V) -> V {
        self.map.eval(self.radius, apply(&transpose(&self.texture_frame), sub(p, self.position)))
    }
}

/// `(F, <f,h,c>)` at `p`: `F = Σ Qᵢ`, `<f,h,c> = Σ fhcᵢ Qᵢ⁺ / Σ Qᵢ⁺` over the keys with
/// `Qᵢ > 0`, undefined (`None`) where there is none.
fn reference(keys: &[RefKey], p: V) -> (f64, Option<V>) {
    let (mut f, mut w, mut s) = (0.0, 0.0, [0.0; 3]);
    for k in keys {
        let q = k.q(p);
        f += q;
        if q > 0.0 {
            let v = k.fhc(p);
            w += q;
            s = add(s, v.map(|c| c * q));
        }
    }
    (f, (w > 0.0).then(|| s.map(|c| c / w)))
}

fn d(v: V) -> DVec3 {
    DVec3::from_array(v)
}

/// A random scene of 1 to 6 keys: rotated, stretched, some segments; strengths mostly positive,
/// some negative, some tiny (contributions near 0 everywhere); the three kinds of map.
fn random_scene(r: &mut Rng) -> (Model, Vec<RefKey>) {
    let n = 1 + r.below(6) as usize;
    let mut keys = Vec::new();
    let mut refs = Vec::new();
    for _ in 0..n {
        let position = [0, 1, 2].map(|_| r.range(-0.7, 0.7));
        let radius = r.range(0.4, 1.0);
        let strength = match r.below(8) {
            0 => -r.range(0.2, 1.5),
            1 => r.range(1e-6, 1e-3),
            _ => r.range(0.3, 2.0),
        };
        let rotation = [0, 1, 2].map(|_| r.range(-180.0, 180.0));
        let axes = [0, 1, 2].map(|_| r.range(0.6, 1.5));
        let length = if r.below(3) == 0 { r.range(0.1, 0.8) } else { 0.0 };
        let map = [Map::Identity, Map::Affine, Map::General][r.below(3) as usize];
        let mut key = Key::new(d(position), radius)
            .with_strength(strength)
            .with_rotation(d(rotation))
            .with_axes(d(axes))
            .with_fhc(map.fhc(radius));
        if length > 0.0 {
            key = key.with_shape(KeyShape::Segment { length });
        }
        keys.push(key);
        let frame = euler(rotation);
        refs.push(RefKey {
            position,
            radius,
            strength,
            shape_frame: frame,
            texture_frame: frame,
            axes,
            half: 0.5 * length,
            map,
        });
    }
    (Model::new(keys), refs)
}

/// Points where the blend is delicate: uniform over the keys' reach, and just inside one key's
/// support (`u = 1 − ε`: a contribution near 0 beside larger ones, or alone).
fn probe_points(r: &mut Rng, refs: &[RefKey], n: usize) -> Vec<V> {
    (0..n)
        .map(|i| {
            if i % 2 == 0 {
                return [0, 1, 2].map(|_| r.range(-1.6, 1.6));
            }
            let k = &refs[r.below(refs.len() as u64) as usize];
            let dir = loop {
                let v = [0, 1, 2].map(|_| r.range(-1.0, 1.0));
                let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if len > 0.1 && len <= 1.0 {
                    break v.map(|c| c / len);
                }
            };
            let scale = (1.0 - 10f64.powf(r.range(-4.0, -2.0))).sqrt();
            let mut local = [0, 1, 2].map(|a| dir[a] * scale * k.radius * k.axes[a]);
            local[0] += k.half * dir[0].signum();
            add(k.position, apply(&k.shape_frame, local))
        })
        .collect()
}

/// `got` is the reference `(f, fhc)` to rounding.
fn check(what: &str, p: V, got: &Sample, want: (f64, Option<V>), refs: &[RefKey]) {
    let scale: f64 = 1.0 + refs.iter().map(|k| k.strength.abs()).sum::<f64>();
    assert!((got.value - want.0).abs() <= 1e-12 * scale, "{what} at {p:?}: F = {} vs {}", got.value, want.0);
    match (got.fhc, want.1) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            let err = (g - d(w)).abs().max_element();
            let tol = 1e-7 * (1.0 + d(w).abs().max_element());
            assert!(err <= tol, "{what} at {p:?}: fhc {g} vs {w:?} (error {err:e}); keys {refs:#?}");
        }
        (g, w) => panic!("{what} at {p:?}: fhc {g:?} vs {w:?}; keys {refs:#?}"),
    }
}

/// The blend by the one-point queries, `Field::sample` and `Field::fhc` (what `softex eval`,
/// the ray tracer and the rasterizer's fragments use).
#[test]
fn blend_by_one_point_queries_is_the_field_weighted_mean() {
    let mut r = Rng(23);
    let mut blended = 0;
    for _ in 0..300 {
        let (model, refs) = random_scene(&mut r);
        let field = model.field();
        for p in probe_points(&mut r, &refs, 40) {
            let want = reference(&refs, p);
            check("sample", p, &field.sample(d(p)), want, &refs);
            assert_eq!(field.fhc(d(p)), field.sample(d(p)).fhc);
            blended += usize::from(refs.iter().filter(|k| k.q(p) > 0.0).count() > 1);
        }
    }
    // Most of the points blend two keys or more (else the weights would not be tested).
    assert!(blended > 1500, "{blended} blended points");
}

/// The blend by the key-list queries: `Field::sample_with` and the batched
/// `Field::sample_many_with` (the polygonizer's vertex attributes).
#[test]
fn blend_by_key_list_and_batched_queries_is_the_field_weighted_mean() {
    let mut r = Rng(2323);
    for _ in 0..300 {
        let (model, refs) = random_scene(&mut r);
        let field = model.field();
        let all: Vec<u32> = (0..field.key_count() as u32).collect();
        let points = probe_points(&mut r, &refs, 41);
        let pts: Vec<DVec3> = points.iter().map(|&p| d(p)).collect();
        let mut many = vec![field.sample(DVec3::ZERO); pts.len()];
        field.sample_many_with(&all, &pts, &mut many);
        for (&p, got) in points.iter().zip(&many) {
            let want = reference(&refs, p);
            check("sample_with", p, &field.sample_with(&all, d(p)), want, &refs);
            check("sample_many_with", p, got, want, &refs);
        }
    }
}

/// The blend at the polygonizer's vertices: each vertex's `<f,h,c>` (stored as `f32`) is the
/// weighted mean at its position.
#[test]
fn mesh_vertex_fhc_is_the_field_weighted_mean() {
    let mut r = Rng(23_2323);
    let mut checked = 0;
    for _ in 0..12 {
        let (model, refs) = random_scene(&mut r);
        let field = model.field();
        let (mesh, _) = polygonize(&field, &PolygonizeOptions::DEFAULT.with_cell(0.06)).unwrap();
        for (pos, fhc) in mesh.positions.iter().zip(&mesh.fhc) {
            let p = pos.map(f64::from);
            let want = reference(&refs, p).1.expect("a surface point has a positive key");
            let got = fhc.map(f64::from);
            let err = (0..3).map(|a| (got[a] - want[a]).abs()).fold(0.0, f64::max);
            let tol = 1e-5 * (1.0 + want.iter().fold(0.0f64, |m, c| m.max(c.abs())));
            assert!(err <= tol, "vertex {p:?}: fhc {got:?} vs {want:?}");
            checked += 1;
        }
    }
    assert!(checked > 10_000, "{checked} vertices");
}

/// Two keys by hand: where `Q₁ = 2·Q₂` the blend is `(2·fhc₁ + fhc₂)/3`, whatever the maps;
/// a negative key there changes `F`, not `<f,h,c>`; a tiny key alone gives its own map exactly.
#[test]
fn blend_known_answers() {
    // Key 1 at the origin, key 2 at x = 1, both R = 1; at x = a, u₁ = a², u₂ = (1 − a)².
    // Solve K(a²) = 2·K((1 − a)²) by bisection on the reference kernel.
    let (mut lo, mut hi) = (0.0, 0.5);
    for _ in 0..200 {
        let a: f64 = 0.5 * (lo + hi);
        if wyvill(a * a) > 2.0 * wyvill((1.0 - a) * (1.0 - a)) {
            lo = a;
        } else {
            hi = a;
        }
    }
    let a = 0.5 * (lo + hi);
    let p = DVec3::new(a, 0.0, 0.0);
    let k1 = Key::new(DVec3::ZERO, 1.0).with_fhc(FhcMap::parse(["10", "0", "0"], &[]).unwrap());
    let k2 = Key::new(DVec3::X, 1.0).with_fhc(FhcMap::parse(["1", "3", "0"], &[]).unwrap());
    let fhc = Model::new(vec![k1.clone(), k2.clone()]).field().fhc(p).unwrap();
    let want = DVec3::new((2.0 * 10.0 + 1.0) / 3.0, 3.0 / 3.0, 0.0);
    assert!((fhc - want).abs().max_element() < 1e-9, "{fhc} vs {want}");
    // A negative key covering the point: F drops, the blend stays.
    let neg =
        Key::new(p, 0.5).with_strength(-0.7).with_fhc(FhcMap::parse(["-100", "-100", "-100"], &[]).unwrap());
    let f3 = Model::new(vec![k1.clone(), k2.clone(), neg]).field();
    let s = f3.sample(p);
    assert!((s.fhc.unwrap() - want).abs().max_element() < 1e-9, "{:?}", s.fhc);
    assert!((s.value - (wyvill(a * a) + wyvill((1.0 - a).powi(2)) - 0.7)).abs() < 1e-12);
    // A tiny key (strength 1e-9) alone: its own map, exactly.
    let tiny =
        Key::new(DVec3::ZERO, 1.0).with_strength(1e-9).with_fhc(FhcMap::parse(["x", "7", "z"], &[]).unwrap());
    let q = DVec3::new(0.3, 0.2, 0.1);
    assert_eq!(Model::new(vec![tiny]).field().fhc(q), Some(DVec3::new(0.3, 7.0, 0.1)));
}

// ---------------------------------------------------------------------------------------------
// Rigid groups: `texture = "stays"` and `"follows"` (docs/animation.md).

/// A group turning two rotated, stretched keys; a third key outside it. The scene file's
/// numbers, and the reference keys built from the documented formulas: `P' = pivot +
/// translation + G·(P − pivot)`, shape frame `G·R`, texture frame `R` ("stays") or `G·R`.
fn group_scene(texture: &str) -> (Scene, Vec<RefKey>) {
    let keys: [(&str, V, f64, V, V, Map); 3] = [
        ("a", [0.3, 0.1, -0.2], 1.1, [30.0, -20.0, 65.0], [1.5, 0.7, 0.9], Map::Affine),
        ("b", [-0.4, 0.2, 0.3], 0.9, [-50.0, 40.0, 10.0], [0.8, 1.4, 0.6], Map::General),
        ("c", [0.2, -0.5, 0.1], 0.8, [10.0, 70.0, -35.0], [1.2, 0.9, 1.0], Map::Identity),
    ];
    let (pivot, translation, rotation) = ([0.1, -0.2, 0.3], [0.15, 0.05, -0.1], [25.0, -60.0, 40.0]);
    let mut src = String::from("magic = 0.5\n");
    for (name, p, r, rot, axes, map) in &keys {
        let fhc = match map {
            Map::Identity => r#"["x", "y", "z"]"#,
            Map::Affine => r#"["x", "y - R", "2*z + 1"]"#,
            Map::General => r#"["x + sin(y)", "y*z", "z - R"]"#,
        };
        src += &format!(
            "[[key]]\nname = \"{name}\"\nposition = {p:?}\nradius = {r}\nrotation = {rot:?}\naxes = {axes:?}\nfhc = {fhc}\n"
        );
    }
    src += &format!(
        "[[group]]\nname = \"g\"\nkeys = [\"a\", \"b\"]\npivot = {pivot:?}\ntranslation = {translation:?}\n\
         rotation = {rotation:?}\ntexture = \"{texture}\"\n"
    );
    let scene = Scene::from_toml_str(&src, "group.toml").unwrap_or_else(|e| panic!("{e}\n{src}"));
    let g = euler(rotation);
    let refs = keys
        .iter()
        .map(|&(name, p, radius, rot, axes, map)| {
            let own = euler(rot);
            let grouped = name != "c";
            let (position, body) =
                if grouped { (add(add(pivot, translation), apply(&g, sub(p, pivot))), g) } else { (p, I3) };
            let shape_frame = mul(&body, &own);
            let texture_frame = if grouped && texture == "stays" { own } else { shape_frame };
            RefKey { position, radius, strength: 1.0, shape_frame, texture_frame, axes, half: 0.0, map }
        })
        .collect();
    (scene, refs)
}

/// `fhc = map(Rᵀ·(P − P'))` ("stays") and `map((G·R)ᵀ·(P − P'))` ("follows"), blended, at
/// points around the turned group, through the field.
#[test]
fn group_texture_frames_follow_the_documented_formulas() {
    let mut r = Rng(9);
    for texture in ["stays", "follows"] {
        let (scene, refs) = group_scene(texture);
        let field = scene.model.field();
        let mut blended = 0;
        for p in probe_points(&mut r, &refs, 400) {
            check(texture, p, &field.sample(d(p)), reference(&refs, p), &refs);
            blended += usize::from(refs.iter().filter(|k| k.q(p) > 0.0).count() > 1);
        }
        assert!(blended > 50, "{texture}: {blended} blended points");
    }
    // The two differ (the group turns the keys by 40° and more).
    let (stays, _) = group_scene("stays");
    let (follows, _) = group_scene("follows");
    let p = stays.model.keys[0].position + DVec3::new(0.3, 0.2, -0.1);
    assert!((stays.model.field().fhc(p).unwrap() - follows.model.field().fhc(p).unwrap()).length() > 0.1);
}

/// The same frames key by key: each key's moved position `P'` and `Key::texture_from_world`
/// against the formulas (the key's own rotation kept under "stays", the body's added under
/// "follows").
#[test]
fn group_keys_read_their_maps_in_the_documented_frames() {
    for texture in ["stays", "follows"] {
        let (scene, refs) = group_scene(texture);
        for (key, rk) in scene.model.keys.iter().zip(&refs) {
            assert!(
                (key.position - d(rk.position)).length() < 1e-12,
                "{texture}: P' {} vs {:?}",
                key.position,
                rk.position
            );
            for p in [[0.5, -0.3, 0.8], [-1.0, 0.4, 0.2], [0.0, 0.0, -0.9]] {
                let want = apply(&transpose(&rk.texture_frame), sub(p, rk.position));
                let got = key.texture_from_world(d(p));
                assert!((got - d(want)).abs().max_element() < 1e-12, "{texture}: {got} vs {want:?}");
                let local = apply(&transpose(&rk.shape_frame), sub(p, rk.position));
                assert!((key.key_from_world(d(p)) - d(local)).abs().max_element() < 1e-12);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Marching cubes: the ambiguity rule, by component counts.
//
// Keys of radius 1.2 (Wyvill, strength 1) at chosen integer points, meshed at cell 1 with
// integer bounds, so the lattice corners are the integer points: a corner is inside (F ≥ 1 >
// 0.5) exactly where it holds a key, since a key adds at most 0.064 at distance 1 (six such
// neighbours: 0.38) and nothing at √2. The inside set is then any set we like, and the mesh's
// component count can be predicted by digital topology.

type P3 = [i32; 3];

/// The mesh of keys at `points` (polygonizer defaults but the cell and the bounds).
fn lattice_mesh(points: &[P3]) -> (Mesh, usize) {
    let keys = points.iter().map(|p| Key::new(DVec3::from_array(p.map(f64::from)), 1.2)).collect();
    let field = Model::new(keys).field();
    let lo = points.iter().fold([i32::MAX; 3], |m, p| [0, 1, 2].map(|a| m[a].min(p[a])));
    let hi = points.iter().fold([i32::MIN; 3], |m, p| [0, 1, 2].map(|a| m[a].max(p[a])));
    let bounds = Aabb::new(
        DVec3::from_array(lo.map(|c| f64::from(c - 1))),
        DVec3::from_array(hi.map(|c| f64::from(c + 1))),
    );
    let (mesh, stats) =
        polygonize(&field, &PolygonizeOptions::DEFAULT.with_cell(1.0).with_bounds(bounds)).unwrap();
    let topo = MeshTopology::analyze(&mesh);
    assert!(topo.is_clean_closed_manifold(), "{topo:?}");
    assert_eq!(stats.components, topo.components);
    (mesh, topo.components)
}

/// Offsets of the 6 face neighbours, or of the 18 face and edge neighbours.
fn neighbours(eighteen: bool) -> Vec<P3> {
    let mut v = Vec::new();
    for x in -1..=1i32 {
        for y in -1..=1i32 {
            for z in -1..=1i32 {
                let nz = (x != 0) as i32 + (y != 0) as i32 + (z != 0) as i32;
                if nz == 1 || (eighteen && nz == 2) {
                    v.push([x, y, z]);
                }
            }
        }
    }
    v
}

/// Labels of the components of `cells` (within `cells`) under the given neighbours.
fn components(cells: &HashSet<P3>, nbrs: &[P3]) -> HashMap<P3, usize> {
    let mut label = HashMap::new();
    let mut next = 0;
    let mut sorted: Vec<&P3> = cells.iter().collect();
    sorted.sort();
    for &start in sorted {
        if label.contains_key(&start) {
            continue;
        }
        let mut stack = vec![start];
        label.insert(start, next);
        while let Some(p) = stack.pop() {
            for o in nbrs {
                let q = [p[0] + o[0], p[1] + o[1], p[2] + o[2]];
                if cells.contains(&q) && !label.contains_key(&q) {
                    label.insert(q, next);
                    stack.push(q);
                }
            }
        }
        next += 1;
    }
    label
}

/// The number of surfaces separating `inside` from the rest of space, when inside points
/// connect to face neighbours only and outside points to face and edge neighbours too
/// (`inside_18 = false`: softex's rule, (6, 18)), or the other way round (the opposite rule,
/// (18, 6)). For such a pair of connectivities the boundary between an inside component and
/// an adjacent outside component is one connected surface (Kong and Rosenfeld's digital
/// topology), so the count is the number of adjacent (inside, outside) component pairs.
fn surface_count(inside: &HashSet<P3>, inside_18: bool) -> usize {
    let lo = inside.iter().fold([i32::MAX; 3], |m, p| [0, 1, 2].map(|a| m[a].min(p[a]))).map(|c| c - 2);
    let hi = inside.iter().fold([i32::MIN; 3], |m, p| [0, 1, 2].map(|a| m[a].max(p[a]))).map(|c| c + 2);
    let mut outside = HashSet::new();
    for x in lo[0]..=hi[0] {
        for y in lo[1]..=hi[1] {
            for z in lo[2]..=hi[2] {
                if !inside.contains(&[x, y, z]) {
                    outside.insert([x, y, z]);
                }
            }
        }
    }
    let in_label = components(inside, &neighbours(inside_18));
    let out_label = components(&outside, &neighbours(!inside_18));
    let mut pairs = HashSet::new();
    for (p, &a) in &in_label {
        for o in neighbours(false) {
            if let Some(&b) = out_label.get(&[p[0] + o[0], p[1] + o[1], p[2] + o[2]]) {
                pairs.insert((a, b));
            }
        }
    }
    pairs.len()
}

/// The canonical configurations: one cube's inside corners (the ambiguous face, and the
/// marching-cubes cases with ambiguous faces or a body diagonal), with the counts each rule
/// gives; then each configuration inverted (its complement inside a solid 4³ block: the
/// outside corners become cavities).
#[test]
fn ambiguous_faces_and_cubes_separate_the_inside_corners() {
    #[rustfmt::skip]
    let cases: &[(&str, &[P3], usize, usize)] = &[
        // name, inside corners of the unit cube, components (6, 18), components (18, 6)
        ("one corner", &[[0, 0, 0]], 1, 1),
        ("an edge", &[[0, 0, 0], [1, 0, 0]], 1, 1),
        ("ambiguous face: diagonal corners", &[[0, 0, 0], [1, 1, 0]], 2, 1),
        ("body diagonal", &[[0, 0, 0], [1, 1, 1]], 2, 2),
        ("three corners of a face", &[[0, 0, 0], [1, 0, 0], [0, 1, 0]], 1, 1),
        ("edge and far corner (one ambiguous face)", &[[0, 0, 0], [1, 0, 0], [1, 1, 1]], 2, 1),
        ("three face diagonals", &[[1, 0, 0], [0, 1, 0], [0, 0, 1]], 3, 1),
        ("two opposite edges (two ambiguous faces)", &[[0, 0, 0], [0, 0, 1], [1, 1, 0], [1, 1, 1]], 2, 1),
        ("tetrahedron: every face ambiguous", &[[0, 0, 0], [1, 1, 0], [1, 0, 1], [0, 1, 1]], 4, 1),
        ("a face", &[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], 1, 1),
    ];
    for &(name, corners, six, eighteen) in cases {
        let set: HashSet<P3> = corners.iter().copied().collect();
        assert_eq!(
            (surface_count(&set, false), surface_count(&set, true)),
            (six, eighteen),
            "reference: {name}"
        );
        let (_, got) = lattice_mesh(corners);
        assert_eq!(got, six, "{name}: the rule softex documents gives {six}, the other {eighteen}");
        // Inverted: a 4³ block with the cube's other corners removed (at offset 1).
        let cube: HashSet<P3> = corners.iter().map(|c| c.map(|x| x + 1)).collect();
        let mut block = Vec::new();
        for x in 0..4 {
            for y in 0..4 {
                for z in 0..4 {
                    let interior = (1..=2).contains(&x) && (1..=2).contains(&y) && (1..=2).contains(&z);
                    if !interior || cube.contains(&[x, y, z]) {
                        block.push([x, y, z]);
                    }
                }
            }
        }
        let bset: HashSet<P3> = block.iter().copied().collect();
        let (six_inv, eighteen_inv) = (surface_count(&bset, false), surface_count(&bset, true));
        let (_, got) = lattice_mesh(&block);
        assert_eq!(got, six_inv, "{name}, inverted: (6, 18) gives {six_inv}, (18, 6) {eighteen_inv}");
    }
}

/// 400 keys at random lattice points (12³, a third of them inside): a known component count,
/// 164, which the opposite rule would change to 16. Pinned, and checked against the
/// digital-topology count.
#[test]
fn a_400_key_scene_has_the_component_count_of_its_rule() {
    let mut r = Rng(400);
    let side = 12;
    let mut set = HashSet::new();
    while set.len() < 400 {
        set.insert([0, 1, 2].map(|_| r.below(side) as i32));
    }
    let mut points: Vec<P3> = set.iter().copied().collect();
    points.sort();
    let (six, eighteen) = (surface_count(&set, false), surface_count(&set, true));
    let (_, got) = lattice_mesh(&points);
    eprintln!("400 keys: {got} components; (6, 18) predicts {six}, (18, 6) {eighteen}");
    assert_eq!(got, six);
    assert_eq!((six, eighteen), (164, 16), "the pinned counts of this scene");
}

/// Random inside sets of lattice points, sparse to dense: the mesh has exactly the surfaces
/// the (6, 18) rule predicts (cavities and handles included).
#[test]
fn random_lattice_sets_have_the_predicted_component_counts() {
    let mut r = Rng(618);
    let mut differ = 0;
    for trial in 0..60 {
        let side = 3 + (trial % 4) as u64;
        let density = [0.15, 0.3, 0.5, 0.7][trial % 4];
        let mut points = Vec::new();
        for x in 0..side as i32 {
            for y in 0..side as i32 {
                for z in 0..side as i32 {
                    if r.unit() < density {
                        points.push([x, y, z]);
                    }
                }
            }
        }
        if points.is_empty() {
            continue;
        }
        let set: HashSet<P3> = points.iter().copied().collect();
        let (six, eighteen) = (surface_count(&set, false), surface_count(&set, true));
        differ += usize::from(six != eighteen);
        let (_, got) = lattice_mesh(&points);
        assert_eq!(got, six, "trial {trial}: (6, 18) predicts {six}, (18, 6) {eighteen}: {points:?}");
    }
    assert!(differ > 20, "only {differ} sets tell the rules apart");
}

// ---------------------------------------------------------------------------------------------
// The rasterizer's fill rule.

/// Orthographic, one world unit a pixel on a 48×48 image: world `(x, y)` is screen
/// `(x + 24, 24 − y)`.
fn pixel_camera() -> Camera {
    Camera {
        position: DVec3::new(0.0, 0.0, 5.0),
        look_at: DVec3::ZERO,
        up: DVec3::Y,
        projection: Projection::Orthographic { height: 48.0 },
    }
}

/// A flat mesh facing the camera from screen-space vertices.
fn screen_mesh(verts: &[[f64; 2]], tris: &[[u32; 3]]) -> Mesh {
    let positions: Vec<[f32; 3]> =
        verts.iter().map(|v| [(v[0] - 24.0) as f32, (24.0 - v[1]) as f32, 0.0]).collect();
    Mesh {
        normals: vec![[0.0, 0.0, 1.0]; positions.len()],
        fhc: positions.clone(),
        positions,
        colors: None,
        origin: [0.0; 3],
        triangles: tris.to_vec(),
    }
}

/// How many sub-samples, over the whole image, the mesh covers (each pixel's masks' bits).
fn covered_samples(mesh: &Mesh, samples: u32) -> u64 {
    let g = rasterize(mesh, &pixel_camera().view(48, 48), &RasterOptions { width: 48, height: 48, samples });
    g.fragments().map(|f| u64::from(f.mask.count_ones())).sum()
}

/// A grid of quads, each cut along a diagonal, whose vertices sit on sub-sample positions, so
/// that every horizontal, vertical and diagonal shared edge runs through sub-samples. Drawn
/// one triangle at a time, the counts add up to the count drawn together: a sample on a
/// shared edge is covered by one triangle, not two (and not none: no crack).
#[test]
fn abutting_triangles_cover_each_sub_sample_once() {
    for samples in [1u32, 4, 16, 64] {
        let n = f64::from(samples).sqrt();
        let o = 0.5 / n; // the first sub-sample's offset in a pixel
        let (cols, step) = (6u32, 7.0);
        let mut verts = Vec::new();
        for j in 0..=cols {
            for i in 0..=cols {
                verts.push([2.0 + o + step * f64::from(i), 2.0 + o + step * f64::from(j)]);
            }
        }
        let v = |i: u32, j: u32| i + (cols + 1) * j;
        let mut tris = Vec::new();
        for j in 0..cols {
            for i in 0..cols {
                // Counter-clockwise seen from +z (screen y points down): both diagonals occur.
                if (i + j) % 2 == 0 {
                    tris.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
                    tris.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
                } else {
                    tris.push([v(i, j), v(i, j + 1), v(i + 1, j)]);
                    tris.push([v(i + 1, j), v(i, j + 1), v(i + 1, j + 1)]);
                }
            }
        }
        let together = covered_samples(&screen_mesh(&verts, &tris), samples);
        let one_by_one: u64 =
            tris.iter().map(|t| covered_samples(&screen_mesh(&verts, &[*t]), samples)).sum();
        // The grid spans 42 px from a sub-sample: exactly (42·n + 1)² samples, the far edges
        // included or not by the rule, so between (42n)² and (42n + 1)².
        let side = 42.0 * n;
        assert!(
            together as f64 >= side * side && together as f64 <= (side + 1.0).powi(2),
            "{samples}: {together}"
        );
        assert_eq!(
            one_by_one, together,
            "{samples} samples: a sub-sample on a shared edge counted twice (or never)"
        );
    }
}

/// On a shared vertical edge the samples belong to the triangle on its right (for which it is
/// a left edge); on a shared horizontal edge, to the triangle below it (its top edge). The
/// triangle listed first is the other one, so a depth tie would not pick the right owner.
#[test]
fn samples_on_a_shared_edge_belong_to_its_top_or_left_triangle() {
    let view = pixel_camera().view(48, 48);
    let opts = RasterOptions { width: 48, height: 48, samples: 16 };
    // Shared vertical edge at screen x = 10 + 1/8 (sample column 0 of pixel 10), from y = 4 to 40.
    let x = 10.125;
    let verts = [[x, 4.0], [x, 40.0], [4.0, 22.0], [16.0, 22.0]];
    // Triangle 0 on the left, 1 on the right; both counter-clockwise seen from +z.
    let mesh = screen_mesh(&verts, &[[0, 2, 1], [0, 1, 3]]);
    let g = rasterize(&mesh, &view, &opts);
    let on_edge = g.pixel(10, 22).iter().find(|f| f.mask & 1 != 0).expect("sample (0, 0) covered");
    assert_eq!(on_edge.triangle, 1, "a left edge owns its samples");
    for f in g.pixel(10, 22) {
        let column0 = 0b0001_0001_0001_0001u64;
        assert_eq!(f.mask & column0 != 0, f.triangle == 1, "{f:?}");
    }
    // Shared horizontal edge at screen y = 20 + 1/8 (sample row 0 of pixel row 20).
    let y = 20.125;
    let verts = [[4.0, y], [40.0, y], [22.0, 8.0], [22.0, 32.0]];
    // Triangle 0 above (smaller y), 1 below.
    let mesh = screen_mesh(&verts, &[[0, 1, 2], [1, 0, 3]]);
    let g = rasterize(&mesh, &view, &opts);
    for f in g.pixel(22, 20) {
        let row0 = 0b1111u64;
        assert_eq!(f.mask & row0 != 0, f.triangle == 1, "a top edge owns its samples: {f:?}");
    }
    assert_eq!(g.pixel(22, 20).iter().map(|f| f.mask.count_ones()).sum::<u32>(), 16);
}

// ---------------------------------------------------------------------------------------------
// The ray tracer's adaptive antialiasing threshold.

/// A sphere filling the orthographic view (every centre ray hits: no near misses), flat
/// light, striped with steps of contrast 0.047, 0.094, 0.19, 0.28, 0.47, 0.8 and 1.9 (the sum
/// of |Δ| over sRGB R, G, B: one between each two thresholds tried), unfiltered (a pixel's centre sample is then
/// exactly the one-sample image's pixel).
fn striped_sphere() -> Scene {
    let src = r##"
ambient = [1.0, 1.0, 1.0]
light = []
[camera]
position = [0.0, 0.0, 10.0]
projection = "orthographic"
height = 2.0
[render]
texture_filter = "none"
[textures.t]
type = "transform"
rotation = [0, 0, 23]
texture = { type = "stripes", axis = "f", period = 0.25, colors = ["#000000", "#040404", "#0c0c0c", "#1c1c1c", "#343434", "#5c5c5c", "#a0a0a0"] }
[surface]
color = "t"
[[key]]
position = [0, 0, 0]
radius = 8.0
"##;
    Scene::from_toml_str(src, "stripes.toml").unwrap_or_else(|e| panic!("{e}"))
}

const AA_SIZE: u32 = 64;

fn trace_at(scene: &Scene, samples: u32, threshold: f32) -> TraceOutput {
    let req = RenderRequest::default()
        .with_renderer(RendererKind::Raytrace)
        .with_size(AA_SIZE, AA_SIZE)
        .with_samples(samples)
        .with_shadows(false)
        .with_texture_filter(TextureFilter::None)
        .with_aa_threshold(threshold);
    render_trace(scene, &scene.model.field(), &req, &|_| {}).unwrap()
}

/// sRGB-encoded colour and alpha: the measure the threshold applies to.
fn encoded(img: &softex::Image, i: usize) -> [f32; 4] {
    let c = img.pixels[i].to_array().map(linear_to_srgb);
    [c[0], c[1], c[2], img.alpha[i]]
}

/// The pixels the ray tracer supersamples are exactly those whose centre sample differs from a
/// 4-neighbour's by more than the threshold (the sum of |Δ| over sRGB R, G, B and alpha),
/// counted here from the one-sample image.
#[test]
fn supersampled_pixels_are_those_above_the_threshold() {
    let scene = striped_sphere();
    let centres = trace_at(&scene, 1, 0.1).image;
    assert!(centres.alpha.iter().all(|&a| a == 1.0), "every centre ray hits");
    let w = AA_SIZE as usize;
    let mut counts = Vec::new();
    for threshold in [0.01f32, 0.05, 0.1, 0.2, 0.3, 0.6, 1.2] {
        let mut want = 0u64;
        for y in 0..w {
            for x in 0..w {
                let me = encoded(&centres, x + w * y);
                let differs = |nx: usize, ny: usize| {
                    let o = encoded(&centres, nx + w * ny);
                    (0..4).map(|k| (me[k] - o[k]).abs()).sum::<f32>() > threshold
                };
                let flagged = (x > 0 && differs(x - 1, y))
                    || (x + 1 < w && differs(x + 1, y))
                    || (y > 0 && differs(x, y - 1))
                    || (y + 1 < w && differs(x, y + 1));
                want += u64::from(flagged);
            }
        }
        let got = trace_at(&scene, 16, threshold).stats.supersampled_pixels;
        assert_eq!(got, want, "threshold {threshold}: supersampled pixels");
        counts.push(want);
    }
    // The thresholds tell the stripes' steps apart.
    assert!(counts.windows(2).all(|c| c[0] > c[1]), "{counts:?}");
    assert!(counts[counts.len() - 1] > 0, "{counts:?}");
}

/// The mean error of the adaptive image against full supersampling (threshold 0, the same
/// samples) rises strictly with the threshold, from 0 at 0 (each threshold tried lets one
/// more contrast step go unsupersampled); at the default threshold it stays below a bound that
/// twice the default already exceeds.
#[test]
fn edge_error_rises_with_the_aa_threshold() {
    let scene = striped_sphere();
    let full = trace_at(&scene, 16, 0.0).image;
    let n = full.pixels.len();
    let error = |t: f32| {
        let img = trace_at(&scene, 16, t).image;
        (0..n)
            .map(|i| {
                let (a, b) = (encoded(&img, i), encoded(&full, i));
                (0..3).map(|k| f64::from((a[k] - b[k]).abs())).sum::<f64>()
            })
            .sum::<f64>()
            / n as f64
    };
    let thresholds = [0.0f32, 0.02, 0.05, 0.1, 0.2, 0.3, 0.6, 1.2, 2.4];
    let errors: Vec<f64> = thresholds.iter().map(|&t| error(t)).collect();
    eprintln!(
        "AA threshold → mean |Δ sRGB| vs full supersampling: {:?}",
        thresholds.iter().zip(&errors).collect::<Vec<_>>()
    );
    assert_eq!(errors[0], 0.0);
    assert!(errors.windows(2).all(|e| e[1] > e[0]), "{errors:?}");
    let at = |t: f32| errors[thresholds.iter().position(|&x| x == t).unwrap()];
    assert_eq!(softex::DEFAULT_AA_THRESHOLD, 0.1);
    assert!(at(0.1) < AA_ERROR_AT_DEFAULT && AA_ERROR_AT_DEFAULT < at(0.2), "{errors:?}");
}

/// Between the mean errors measured at the default threshold, 0.1 (7.0e-4), and at 0.2
/// (1.6e-3) on this scene (0.3: 2.9e-3; 2.4: 1.8e-2).
const AA_ERROR_AT_DEFAULT: f64 = 1.2e-3;
