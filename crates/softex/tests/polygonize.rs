//! The polygonizer: topology, completeness of seeding, vertex accuracy, attributes,
//! determinism, clipping and caps.

use glam::DVec3;
use proptest::prelude::*;
use softex::{
    polygonize, polygonize_into, Aabb, FhcMap, Field, GridSpec, Kernel, Key, KeyShape, Mesh, MeshTopology,
    Model, PolygonizeError, PolygonizeOptions, PolygonizeStats, Sample, SegmentField, TextureSpaceMode,
};

fn opts(cell: f64) -> PolygonizeOptions<'static> {
    PolygonizeOptions::DEFAULT.with_cell(cell)
}

fn mesh(field: &Field, cell: f64) -> (Mesh, PolygonizeStats, MeshTopology) {
    let (m, s) = polygonize(field, &opts(cell)).unwrap();
    let t = MeshTopology::analyze(&m);
    (m, s, t)
}

/// Closed, 2-manifold, oriented, no duplicate/unreferenced vertex, no degenerate triangle, and
/// the stats agree with the mesh.
fn assert_clean(m: &Mesh, s: &PolygonizeStats, t: &MeshTopology) {
    assert!(t.is_clean_closed_manifold(), "{t:?}");
    assert_eq!(s.vertices, m.vertex_count());
    assert_eq!(s.triangles, m.triangle_count());
    assert_eq!(s.components, t.components);
    assert_eq!(m.normals.len(), m.vertex_count());
    assert_eq!(m.fhc.len(), m.vertex_count());
    if m.triangle_count() > 0 {
        assert!(t.signed_volume > 0.0, "{t:?}");
    }
}

fn f32_slack(p: DVec3) -> f64 {
    // A few f32 ulps of the coordinates: rounding plus the vertex's distance from lattice corners.
    4.0 * p.abs().max_element().max(1e-3) * f64::from(f32::EPSILON)
}

fn v64(p: [f32; 3]) -> DVec3 {
    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

#[test]
fn one_key_is_a_sphere() {
    let f = Model::new(vec![Key::new(DVec3::new(0.1, -0.2, 0.3), 1.0)]).field();
    let (m, s, t) = mesh(&f, 0.05);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 2);
    // Wyvill kernel: the sphere has radius R/2.
    let v = 4.0 / 3.0 * std::f64::consts::PI * 0.125;
    assert!((t.signed_volume - v).abs() < 0.01 * v, "{} vs {v}", t.signed_volume);
    assert!(s.seeds >= 1 && s.cells_visited >= s.surface_cells && s.corner_evaluations > 0);
}

#[test]
fn the_default_cell_resolves_the_smallest_key() {
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0), Key::new(DVec3::new(3.0, 0.0, 0.0), 0.4)]).field();
    assert_eq!(PolygonizeOptions::default_cell(&f), Some(0.05));
    let (m, s) = polygonize(&f, &PolygonizeOptions::default()).unwrap();
    assert_eq!(s.cell, 0.05);
    let t = MeshTopology::analyze(&m);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 2);
}

#[test]
fn two_separated_keys_are_two_spheres() {
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0), Key::new(DVec3::new(2.5, 0.0, 0.0), 1.0)]).field();
    let (m, s, t) = mesh(&f, 0.05);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 2);
    assert_eq!(t.component_euler, vec![2, 2]);
    assert_eq!(t.euler_characteristic, 4);
    assert!(t.component_volume.iter().all(|&v| v > 0.0));
}

#[test]
fn two_merging_keys_are_one_sphere() {
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0), Key::new(DVec3::new(0.9, 0.0, 0.0), 1.0)]).field();
    let (m, s, t) = mesh(&f, 0.05);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 2);
}

#[test]
fn a_ring_of_keys_is_a_torus() {
    let keys = (0..12)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 12.0;
            Key::new(DVec3::new(a.cos(), a.sin(), 0.0), 0.6)
        })
        .collect();
    let f = Model::new(keys).field();
    let (m, s, t) = mesh(&f, 0.04);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 0);
}

#[test]
fn a_rotated_ellipsoid_is_a_sphere() {
    let k = Key::new(DVec3::new(0.2, 0.1, -0.3), 1.0)
        .with_axes(DVec3::new(1.5, 0.6, 0.35))
        .with_rotation(DVec3::new(30.0, 45.0, 60.0));
    let f = Model::new(vec![k]).field();
    let (m, s, t) = mesh(&f, 0.03);
    assert_clean(&m, &s, &t);
    assert_eq!(t.euler_characteristic, 2);
    // Ellipsoid with semi-axes R/2 · axes.
    let v = 4.0 / 3.0 * std::f64::consts::PI * 0.75 * 0.3 * 0.175;
    assert!((t.signed_volume - v).abs() < 0.03 * v, "{} vs {v}", t.signed_volume);
}

#[test]
fn a_negative_key_punches_a_hole_through_a_slab() {
    let disk = Key::new(DVec3::ZERO, 1.0).with_axes(DVec3::new(1.0, 1.0, 0.3));
    let f = Model::new(vec![disk.clone()]).field();
    let (m, s, t) = mesh(&f, 0.02);
    assert_clean(&m, &s, &t);
    assert_eq!(t.euler_characteristic, 2);
    let hole = Key::new(DVec3::ZERO, 0.3).with_strength(-1.5);
    let f = Model::new(vec![disk, hole]).field();
    let (m, s, t) = mesh(&f, 0.02);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 0);
}

#[test]
fn a_segment_key_is_a_capsule() {
    let k = Key::new(DVec3::ZERO, 0.5)
        .with_shape(KeyShape::Segment { length: 1.5 })
        .with_rotation(DVec3::new(0.0, 20.0, 35.0));
    let f = Model::new(vec![k]).field();
    let (m, s, t) = mesh(&f, 0.025);
    assert_clean(&m, &s, &t);
    assert_eq!(t.euler_characteristic, 2);
}

/// Six keys, each too weak to make a surface alone (strength 0.3 < magic 0.5), that do together
/// around their common centre; their own centres are outside (F ≈ 0.36 there).
fn weak_cluster(centre: DVec3) -> Vec<Key> {
    (0..6)
        .map(|i| {
            let mut d = DVec3::ZERO;
            d[i / 2] = if i % 2 == 0 { 0.3 } else { -0.3 };
            Key::new(centre + d, 0.5).with_strength(0.3)
        })
        .collect()
}

#[test]
fn weak_keys_make_an_object_together() {
    let f = Model::new(weak_cluster(DVec3::ZERO)).field();
    for k in 0..6 {
        let r = f.key_reach(k);
        assert!(r.strength < f.magic());
        assert!(f.value(r.center) < f.magic());
    }
    assert!(f.value(DVec3::ZERO) > f.magic());
    let (m, s, t) = mesh(&f, 0.02);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 2);
    // No key centre is inside: only the bound search can find it.
    assert_eq!(s.seeds, 0);
    assert!(s.search_seeds >= 1);
    let centres_only = opts(0.02).with_complete_search(false);
    let (m, _) = polygonize(&f, &centres_only).unwrap();
    assert_eq!(m.triangle_count(), 0);
}

#[test]
fn small_droplets_far_away_are_found() {
    let mut keys = vec![Key::new(DVec3::ZERO, 1.0), Key::new(DVec3::new(4.0, 1.0, -2.0), 0.08)];
    keys.extend(weak_cluster(DVec3::new(-3.0, 2.0, 1.0)));
    let f = Model::new(keys).field();
    let (m, s, t) = mesh(&f, 0.02);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 3, "{t:?}");
    assert_eq!(t.euler_characteristic, 6);
    let mut vols = t.component_volume.clone();
    vols.sort_by(f64::total_cmp);
    // The big sphere, the weak cluster, the droplet (radius 0.04: 2 cells).
    assert!(vols[0] > 0.0 && vols[0] < 1e-3, "{vols:?}");
    assert!(vols[2] > 0.4, "{vols:?}");
}

/// Key-centre walks skip a key whose walk would start in a brick already processed with a
/// crossed cell. Six small blobs just off a big sphere, each a separate object starting in a
/// brick the sphere's surface crosses, are still all found (surface following meshes every
/// crossed cell of a processed brick), with or without the bound search, in the same mesh; a
/// droplet far away, whose brick is not processed, is still walked.
#[test]
fn separate_objects_starting_in_processed_bricks_are_found() {
    let mut keys = vec![Key::new(DVec3::ZERO, 1.0)];
    for a in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut c = DVec3::ZERO;
            c[a] = 0.6 * sign;
            keys.push(Key::new(c, 0.1));
        }
    }
    keys.push(Key::new(DVec3::new(2.0, 0.3, -0.2), 0.2));
    let f = Model::new(keys).field();
    let (m, s, t) = mesh(&f, 0.02);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 8, "{t:?}");
    let centres_only = opts(0.02).with_complete_search(false);
    let (mc, sc) = polygonize(&f, &centres_only).unwrap();
    // Some walks were skipped (else this would not test the skip)...
    assert!(sc.seeds < 8, "{sc:?}");
    // ...and nothing was lost.
    assert_eq!(MeshTopology::analyze(&mc).components, 8);
    assert_eq!(mc.positions, m.positions);
    assert_eq!(mc.triangles, m.triangles);
}

/// Random keys: any kernel, rotation, axes; sometimes segments, sometimes negative; some with
/// non-affine texture maps.
fn scene(n: std::ops::Range<usize>, negative: bool) -> impl Strategy<Value = Model> {
    let key = (
        (-0.8f64..0.8, -0.8f64..0.8, -0.8f64..0.8),
        0.35f64..0.8,
        prop_oneof![4 => 0.6f64..2.0, 1 => if negative { -1.0f64..-0.2 } else { 0.6f64..2.0 }],
        (-90.0f64..90.0, -90.0f64..90.0, -90.0f64..90.0),
        (0.6f64..1.4, 0.6f64..1.4, 0.6f64..1.4),
        prop::sample::select(Kernel::ALL.to_vec()),
        prop_oneof![3 => Just(0.0), 1 => 0.1f64..0.6],
        any::<bool>(),
    )
        .prop_map(|(p, r, s, rot, axes, kernel, len, general)| {
            let shape = if len > 0.0 { KeyShape::Segment { length: len } } else { KeyShape::Point };
            let fhc = if general {
                FhcMap::parse(["x + sin(y)", "y*z", "z - R"], &[("R", r)]).unwrap()
            } else {
                FhcMap::parse(["x", "y - R", "2*z + 1"], &[("R", r)]).unwrap()
            };
            Key::new(DVec3::new(p.0, p.1, p.2), r)
                .with_strength(s)
                .with_rotation(DVec3::new(rot.0, rot.1, rot.2))
                .with_axes(DVec3::new(axes.0, axes.1, axes.2))
                .with_kernel(kernel)
                .with_shape(shape)
                .with_fhc(fhc)
        });
    prop::collection::vec(key, n).prop_map(Model::new)
}

proptest! {
    // The mesh invariants: 256 cases (issue 23), about 1.5 s together in the test profile on
    // one core (the scenes span about 60 cells a side).
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Watertight, 2-manifold, consistently oriented, clean; each component a closed
    /// orientable surface (χ = 2 − 2g: even, at most 2), and χ = V − E + F with E = 3F/2.
    #[test]
    fn random_scenes_are_clean_closed_manifolds(m in scene(1..6, true), cell in 0.04f64..0.09) {
        let f = m.field();
        let (mesh, s) = polygonize(&f, &opts(cell)).unwrap();
        let t = MeshTopology::analyze(&mesh);
        prop_assert!(t.is_clean_closed_manifold(), "{t:?}");
        prop_assert_eq!(s.components, t.components);
        prop_assert_eq!(t.component_euler.len(), t.components);
        prop_assert!(t.component_euler.iter().all(|&x| x <= 2 && x % 2 == 0), "{:?}", t.component_euler);
        // χ = V − E + F, and every edge has two triangles: E = 3F/2.
        prop_assert_eq!(2 * t.edges, 3 * t.triangles);
        prop_assert_eq!(t.euler_characteristic, t.vertices as i64 - t.edges as i64 + t.triangles as i64);
        if mesh.triangle_count() > 0 {
            prop_assert!(t.signed_volume > 0.0);
        }
    }

    #[test]
    fn positive_scenes_have_outward_components(m in scene(1..4, false), cell in 0.04f64..0.09) {
        let f = m.field();
        let (mesh, _) = polygonize(&f, &opts(cell)).unwrap();
        let t = MeshTopology::analyze(&mesh);
        prop_assert!(t.is_clean_closed_manifold(), "{t:?}");
        prop_assert!(t.component_volume.iter().all(|&v| v > 0.0), "{:?}", t.component_volume);
    }
}

#[test]
fn noisy_fields_across_many_bricks_are_clean() {
    // Many small keys of both signs at about the cell size: every marching-cubes case, ambiguous
    // faces, thin features and brick boundaries everywhere.
    for seed in 0..3 {
        let mut r = rng(100 + seed);
        let keys = (0..500)
            .map(|_| {
                let p = DVec3::new(r(), r(), r());
                let s = if r() < 0.3 { -0.3 - r() } else { 0.4 + 1.2 * r() };
                Key::new(p, 0.02 + 0.04 * r()).with_strength(s)
            })
            .collect();
        let f = Model::new(keys).field();
        let (m, s, t) = mesh(&f, 1.0 / 80.0);
        assert_clean(&m, &s, &t);
        assert!(s.bricks > 20 && t.components > 10, "{s:?}");
    }
}

// The Field helpers the polygonizer relies on.

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A lattice point gets bitwise the same value from every block holding it, within 1e-12 of
    /// `value`.
    #[test]
    fn lattice_blocks_agree_bitwise(m in scene(1..6, true), s0 in 0usize..9, s1 in 0usize..9, len in 3usize..10) {
        let f = m.field();
        let b = f.bounds();
        let grid = GridSpec { origin: b.min - 0.05, spacing: b.size() / 17.0, dims: [22, 22, 22] };
        let all: Vec<u32> = (0..f.key_count() as u32).collect();
        let block = |start: [usize; 3]| {
            let dims = [len + 4; 3];
            let mut out = vec![0.0; dims.iter().product()];
            f.sample_lattice(&grid, start, dims, &all, &mut out);
            (start, dims, out)
        };
        let (a, b2) = (block([s0, s1, 4]), block([s0 + len / 2 + 1, s1 + 1, 5]));
        let at = |(start, dims, out): &([usize; 3], [usize; 3], Vec<f64>), g: [usize; 3]| -> Option<f64> {
            let l: Vec<usize> = (0..3).map(|x| g[x].checked_sub(start[x]).filter(|&v| v < dims[x])).collect::<Option<_>>()?;
            Some(out[l[0] + dims[0] * (l[1] + dims[1] * l[2])])
        };
        let mut shared = 0;
        for k in 0..22 {
            for j in 0..22 {
                for i in 0..22 {
                    let g = [i, j, k];
                    if let (Some(x), Some(y)) = (at(&a, g), at(&b2, g)) {
                        prop_assert_eq!(x.to_bits(), y.to_bits());
                        shared += 1;
                    }
                    if let Some(x) = at(&a, g) {
                        let want = f.value(grid.point(i, j, k));
                        prop_assert!((x - want).abs() < 1e-12, "{} vs {}", x, want);
                    }
                }
            }
        }
        prop_assert!(shared > 0);
    }

    /// The restricted field matches the field along the segment; its keys make `sample_with`
    /// bitwise `sample` there; `key_reach` bounds each key's contribution.
    #[test]
    fn segment_restriction_and_key_reach(m in scene(1..6, true), p in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), axis in 0usize..3, len in 0.01f64..0.3) {
        let f = m.field();
        let p0 = DVec3::new(p.0, p.1, p.2);
        let mut d = DVec3::ZERO;
        d[axis] = len;
        let all: Vec<u32> = (0..f.key_count() as u32).collect();
        let mut seg = SegmentField::default();
        f.restrict_to_segment(&all, p0, d, &mut seg);
        prop_assert!(seg.keys().windows(2).all(|w| w[0] < w[1]));
        for n in 0..=20 {
            let t = n as f64 / 20.0;
            let q = p0 + t * d;
            let (v, slope) = seg.value_slope(t);
            let (want, grad) = f.value_gradient(q);
            prop_assert!((v - want).abs() < 1e-12, "{} vs {}", v, want);
            prop_assert!((slope - grad.dot(d)).abs() < 1e-9 * (1.0 + grad.length()), "{} vs {}", slope, grad.dot(d));
            let r = q.as_vec3().as_dvec3();
            prop_assert_eq!(f.sample_with(seg.keys(), q), f.sample(q));
            prop_assert_eq!(f.sample_with(seg.keys(), r), f.sample(r));
        }
        for (i, key) in m.keys.iter().enumerate() {
            let r = f.key_reach(i);
            let c = key.contribution(p0);
            let dist = (p0 - r.center).length();
            if c != 0.0 {
                prop_assert!(dist < r.outer);
            }
            let t_lo = (dist - r.half_length).max(0.0) / r.max_scale;
            let t_hi = dist / r.min_scale;
            let (hi, lo) = (r.strength * r.kernel.value(t_lo), r.strength * r.kernel.value(t_hi));
            let (lo, hi) = (lo.min(hi), lo.max(hi));
            prop_assert!(c >= lo - 1e-12 && c <= hi + 1e-12, "{} not in [{}, {}]", c, lo, hi);
        }
    }
}

/// A scene with blending, rotations, ellipsoids, a segment and non-identity texture maps.
fn textured_scene() -> Field {
    let map = |r: f64| FhcMap::parse(["x + sin(y)", "y*z", "z - R"], &[("R", r)]).unwrap();
    Model::new(vec![
        Key::new(DVec3::ZERO, 1.0).with_fhc(map(1.0)),
        Key::new(DVec3::new(0.7, 0.2, 0.0), 0.8)
            .with_axes(DVec3::new(1.3, 0.7, 1.0))
            .with_rotation(DVec3::new(10.0, 20.0, 30.0)),
        Key::new(DVec3::new(-0.5, 0.4, 0.3), 0.6)
            .with_shape(KeyShape::Segment { length: 0.8 })
            .with_fhc(map(0.6)),
        Key::new(DVec3::new(0.1, -0.3, 0.2), 0.4).with_strength(-0.6),
    ])
    .field()
}

#[test]
fn vertices_lie_on_the_surface() {
    for (f, cell) in [(textured_scene(), 0.03), (random_scene(40, 0.15, 7), 1.0 / 128.0)] {
        let (m, s, t) = mesh(&f, cell);
        assert_clean(&m, &s, &t);
        let mut worst: f64 = 0.0;
        for p in &m.positions {
            let p = v64(*p);
            let (v, g) = f.value_gradient(p);
            // Distance to the surface, in cells, beyond what f32 positions can express.
            let off = ((v - f.magic()).abs() / g.length() - f32_slack(p)).max(0.0) / cell;
            worst = worst.max(off);
        }
        assert!(worst < 1e-6, "worst distance {worst} cells");
    }
}

#[test]
fn vertices_lie_on_the_surface_to_1e_6_cell_even_after_f32_rounding() {
    // With cells large against f32 resolution the raw criterion holds as is:
    // |F(v) − magic| < 1e-6 · |∇F| · cell at the stored (f32) positions.
    let keys =
        (0..6).map(|i| Key::new(DVec3::new(i as f64 * 0.9 - 2.2, (i % 2) as f64 * 0.7, 0.3), 2.0)).collect();
    let f = Model::new(keys).field();
    let cell = 0.25;
    let (m, s, t) = mesh(&f, cell);
    assert_clean(&m, &s, &t);
    for p in &m.positions {
        let (v, g) = f.value_gradient(v64(*p));
        assert!((v - f.magic()).abs() < 1e-6 * g.length() * cell, "{p:?}: {v}");
    }
}

#[test]
fn normals_are_the_outward_field_gradient() {
    let f = textured_scene();
    let (m, s, t) = mesh(&f, 0.03);
    assert_clean(&m, &s, &t);
    // Exactly −∇F/|∇F| at the stored position.
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let g = f.value_gradient(v64(*p)).1;
        let want = -g / g.length();
        assert!((v64(*n) - want).length() < 1e-6, "{n:?} vs {want}");
    }
    // And they agree with the faces: mean of (vertex normal · area-weighted face normal).
    let mut acc = vec![DVec3::ZERO; m.vertex_count()];
    for tri in &m.triangles {
        let [a, b, c] = tri.map(|i| v64(m.positions[i as usize]));
        let n = (b - a).cross(c - a);
        for &i in tri {
            acc[i as usize] += n;
        }
    }
    let mean =
        acc.iter().zip(&m.normals).map(|(a, n)| a.normalize().dot(v64(*n))).sum::<f64>() / acc.len() as f64;
    assert!(mean > 0.99, "mean dot {mean}");
}

#[test]
fn texture_coordinates_are_the_exact_blend_at_each_vertex() {
    let f = textured_scene();
    let (m, _, _) = mesh(&f, 0.03);
    let mut blended = 0;
    for (p, fhc) in m.positions.iter().zip(&m.fhc) {
        let s = f.sample(v64(*p));
        let want = s.fhc.expect("defined on the surface");
        assert!((v64(*fhc) - want).length() <= 1e-6 * (1.0 + want.length()), "{fhc:?} vs {want}");
        let contributors = (0..f.key_count()).filter(|&k| {
            let r = f.key_reach(k);
            r.strength > 0.0 && (v64(*p) - r.center).length() < r.outer
        });
        blended += usize::from(contributors.count() > 1);
    }
    assert!(blended > 100, "the scene should exercise blending");
}

#[test]
fn colours_come_from_the_hook() {
    let f = textured_scene();
    let paint = |fhc: DVec3, p: DVec3| -> [u8; 3] {
        let c = |x: f64| ((x.sin() * 0.5 + 0.5) * 255.0) as u8;
        [c(fhc.x * 5.0), c(fhc.y * 5.0), c(p.z * 5.0)]
    };
    let o = opts(0.05).with_color(&paint);
    let (m, _) = polygonize(&f, &o).unwrap();
    let colors = m.colors.as_ref().expect("colours requested");
    assert_eq!(colors.len(), m.vertex_count());
    for ((c, fhc), p) in colors.iter().zip(&m.fhc).zip(&m.positions) {
        let want = paint(f.sample(v64(*p)).fhc.unwrap(), v64(*p));
        assert_eq!(*c, want, "fhc {fhc:?}");
    }
    // Without the hook there are no colours.
    let (m, _) = polygonize(&f, &opts(0.05)).unwrap();
    assert!(m.colors.is_none());
}

#[test]
fn the_output_buffer_is_reused_and_reset() {
    let f = textured_scene();
    let (fresh, _) = polygonize(&f, &opts(0.05)).unwrap();
    let mut out = Mesh {
        positions: vec![[9.0; 3]; 5],
        normals: vec![[9.0; 3]; 5],
        fhc: vec![[9.0; 3]; 5],
        colors: Some(vec![[1; 3]; 5]),
        origin: [0.0; 3],
        triangles: vec![[0, 1, 2]; 7],
    };
    polygonize_into(&f, &opts(0.05), &mut out).unwrap();
    assert_eq!(out, fresh);
}

#[test]
fn the_same_mesh_on_one_and_two_threads() {
    let f = random_scene(150, 0.12, 3);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| polygonize(&f, &opts(1.0 / 96.0)).unwrap())
    };
    let (a, sa) = run(1);
    let (b, sb) = run(2);
    assert!(a.triangle_count() > 10_000);
    assert_eq!(sa, sb);
    assert!(a == b, "meshes differ");
    let bits = |m: &Mesh| m.positions.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn a_clip_box_caps_the_surface() {
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0)]).field();
    let clip = Aabb::new(DVec3::new(-1.0, -1.0, -0.2), DVec3::new(0.3, 1.0, 1.0));
    let o = opts(0.04).with_bounds(clip);
    let (m, s) = polygonize(&f, &o).unwrap();
    let t = MeshTopology::analyze(&m);
    assert_clean(&m, &s, &t);
    assert_eq!(t.components, 1);
    assert_eq!(t.euler_characteristic, 2);
    // Everything within the box (up to a few f32 ulps). A vertex inside the field (F > magic)
    // is a cap vertex: it lies on a box face and has that face's outward normal.
    let mut on_cap = 0;
    for (p, n) in m.positions.iter().zip(&m.normals) {
        let p = v64(*p);
        assert!(clip.expanded(1e-6).contains(p), "{p}");
        if f.value(p) > f.magic() + 1e-6 {
            on_cap += 1;
            let n = v64(*n);
            let on_face = |a: usize| {
                ((p[a] - clip.min[a]).abs() < 1e-6 && n[a] == -1.0)
                    || ((p[a] - clip.max[a]).abs() < 1e-6 && n[a] == 1.0)
            };
            assert!((0..3).any(on_face), "{p} {n}");
        }
    }
    assert!(on_cap > 50);
    // The capped volume is smaller than the sphere's.
    assert!(t.signed_volume < 0.4 && t.signed_volume > 0.1, "{}", t.signed_volume);
}

#[test]
fn lattice_corners_exactly_on_the_surface() {
    // Povray kernel, R = 1: F(0.5, 0, 0) = (1 − 0.25)² = 0.5625 exactly, and the lattice over
    // [−1, 1]³ with cell 1/8 has corners exactly there.
    let mut model = Model::new(vec![Key::new(DVec3::ZERO, 1.0).with_kernel(Kernel::Povray)]);
    model.magic = 0.5625;
    let f = model.field();
    assert_eq!(f.value(DVec3::new(0.5, 0.0, 0.0)), 0.5625);
    let o = opts(0.125).with_bounds(Aabb::new(DVec3::splat(-1.0), DVec3::splat(1.0)));
    let (m, s) = polygonize(&f, &o).unwrap();
    let t = MeshTopology::analyze(&m);
    assert_clean(&m, &s, &t);
    assert_eq!(t.euler_characteristic, 2);
    // Vertices next to such a corner stay apart from it and from each other.
    let near: Vec<_> =
        m.positions.iter().filter(|p| (v64(**p) - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-4).collect();
    assert!(!near.is_empty());
}

#[test]
fn caps_on_work_are_errors_naming_the_option() {
    let f = random_scene(50, 0.15, 2);
    let o = opts(1.0 / 256.0).with_max_cells(100_000);
    let e = polygonize(&f, &o).unwrap_err();
    assert!(matches!(e, PolygonizeError::TooManyCells { limit: 100_000, .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("max_cells"), "{msg}");
    let o = opts(1.0 / 128.0).with_max_triangles(10_000);
    let e = polygonize(&f, &o).unwrap_err();
    assert!(e.to_string().contains("max_triangles"), "{e}");
    if let PolygonizeError::TooManyTriangles { estimate, .. } = e {
        assert!(estimate > 10_000);
    } else {
        panic!("{e:?}");
    }
}

#[test]
fn invalid_options_are_errors() {
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0)]).field();
    for cell in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(polygonize(&f, &opts(cell)), Err(PolygonizeError::InvalidCell { .. })));
    }
    let o = opts(0.1).with_bounds(Aabb::EMPTY);
    assert!(matches!(polygonize(&f, &o), Err(PolygonizeError::InvalidBounds { .. })));
    // Beyond f32 resolution even relative to the mesh's centre: a lattice more than ~28 000
    // cells from its centre (two keys 200 apart at cell 1e-3; far under the cell cap's reach).
    let wide =
        Model::new(vec![Key::new(DVec3::ZERO, 1.0), Key::new(DVec3::new(200.0, 0.0, 0.0), 1.0)]).field();
    let o = opts(1e-3).with_max_cells(u64::MAX);
    assert!(matches!(polygonize(&wide, &o), Err(PolygonizeError::BelowPrecision { .. })));
}

/// Issue 18, finding 5: a key far from the origin (f32 world positions far coarser than the
/// cell) is meshed relative to a local origin: the same mesh as at the origin, up to the
/// lattice's alignment, its vertices on the surface in world coordinates; near the origin the
/// origin stays zero.
#[test]
fn far_from_the_origin_meshes_in_a_local_frame() {
    let near = Model::new(vec![Key::new(DVec3::ZERO, 1.0)]).field();
    let (m0, s0) = polygonize(&near, &opts(0.01)).unwrap();
    assert_eq!(m0.origin, [0.0; 3]);
    for x in [2049.0, 1e6, 1e9] {
        let c = DVec3::new(x, -3.0, 7.0);
        let far = Model::new(vec![Key::new(c, 1.0)]).field();
        let (m, s) = polygonize(&far, &opts(0.01)).unwrap();
        assert!(m.has_origin() && (DVec3::from_array(m.origin) - c).length() < 0.1, "{:?}", m.origin);
        let ratio = s.triangles as f64 / s0.triangles as f64;
        assert!((0.98..1.02).contains(&ratio), "x = {x}: {} vs {} triangles", s.triangles, s0.triangles);
        assert!(MeshTopology::analyze(&m).is_clean_closed_manifold(), "x = {x}");
        for i in 0..m.vertex_count() {
            let d = (m.world_position(i) - c).length();
            assert!((d - 0.5).abs() < 1e-5, "x = {x}: vertex {i} at {d}");
        }
    }
}

#[test]
fn empty_models_and_boxes_give_empty_meshes() {
    let f = Model::new(vec![]).field();
    let (m, s) = polygonize(&f, &PolygonizeOptions::default()).unwrap();
    assert_eq!(m.triangle_count(), 0);
    assert_eq!(s.vertices, 0);
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0)]).field();
    let o = opts(0.1).with_bounds(Aabb::new(DVec3::splat(5.0), DVec3::splat(6.0)));
    let (m, _) = polygonize(&f, &o).unwrap();
    assert_eq!(m.triangle_count(), 0);
    // A key too weak to reach magic anywhere.
    let f = Model::new(vec![Key::new(DVec3::ZERO, 1.0).with_strength(0.4)]).field();
    let (m, s) = polygonize(&f, &opts(0.05)).unwrap();
    assert_eq!(m.triangle_count(), 0);
    assert_eq!(s.search_seeds, 0);
}

/// Deterministic uniform numbers in [0, 1) (splitmix64).
fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_scene(n: usize, radius: f64, seed: u64) -> Field {
    let mut r = rng(seed);
    let keys = (0..n)
        .map(|_| Key::new(DVec3::new(0.2 + 0.6 * r(), 0.2 + 0.6 * r(), 0.2 + 0.6 * r()), radius))
        .collect();
    Model::new(keys).field()
}

/// Timing of the benchmark scenes: `cargo test --release -p softex --test polygonize -- --ignored
/// --nocapture` (`THREADS=2` for a two-thread pool). Best of 8 runs, wall and process CPU time.
#[test]
#[ignore]
fn timing_random_scenes() {
    let threads: usize = std::env::var("THREADS").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    for (n, radius) in [(20, 0.2), (200, 0.1), (2000, 0.05)] {
        let field = random_scene(n, radius, 1);
        for cell in [1.0 / 128.0, 1.0 / 256.0] {
            for complete in [true, false] {
                let opts = PolygonizeOptions::DEFAULT.with_cell(cell).with_complete_search(complete);
                let mut m = Mesh::default();
                pool.install(|| polygonize_into(&field, &opts, &mut m).unwrap());
                let reps = 8;
                let mut best = f64::INFINITY;
                let mut cpu = f64::INFINITY;
                let mut stats = None;
                for _ in 0..reps {
                    let (t0, c0) = (std::time::Instant::now(), cpu_seconds());
                    let s = pool.install(|| polygonize_into(&field, &opts, &mut m).unwrap());
                    best = best.min(t0.elapsed().as_secs_f64());
                    cpu = cpu.min(cpu_seconds() - c0);
                    stats = Some(s);
                }
                let s = stats.unwrap();
                println!(
                    "{n:5} keys R={radius:<4} cell=1/{:<3} search={complete:<5} {threads} thr: wall {:7.1} ms cpu {:7.1} ms {:8} tris {:5.2} M tri/s (cpu {:5.2}) {s:?}",
                    (1.0 / cell).round(),
                    best * 1e3,
                    cpu * 1e3,
                    s.triangles,
                    s.triangles as f64 / best / 1e6,
                    s.triangles as f64 / cpu / 1e6,
                );
            }
        }
    }
}

/// CPU time of the whole process so far (user + system, from /proc; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The batched queries give bit for bit the one-point ones (and, over every key, `sample`),
    /// for any number of points (full and partial batches), any key subset, every kernel, key
    /// shape, rotation, texture map and texture-space mode.
    #[test]
    fn batched_queries_are_bitwise_the_one_point_ones(
        m in scene(1..7, true),
        pts in prop::collection::vec((-1.2f64..1.2, -1.2f64..1.2, -1.2f64..1.2, 0u8..3), 1..21),
        subset in prop::collection::vec(any::<bool>(), 7),
        mode in prop::sample::select(vec![TextureSpaceMode::Keys, TextureSpaceMode::World, TextureSpaceMode::Centroid]),
    ) {
        let mut m = m;
        m.texture_space = mode;
        let f = m.field();
        let all: Vec<u32> = (0..f.key_count() as u32).collect();
        let some: Vec<u32> = all.iter().copied().filter(|&i| subset[i as usize]).collect();
        let points: Vec<DVec3> = pts.iter().map(|p| DVec3::new(p.0, p.1, p.2)).collect();
        let axes: Vec<u8> = pts.iter().map(|p| p.3).collect();
        let bits = |s: &Sample| {
            let mut b = vec![s.value.to_bits()];
            b.extend(s.gradient.to_array().map(f64::to_bits));
            b.extend(s.fhc.map_or([u64::MAX; 3], |v| v.to_array().map(f64::to_bits)));
            b
        };
        for keys in [&all, &some] {
            let mut samples = vec![Sample { value: f64::NAN, gradient: DVec3::NAN, fhc: None }; points.len()];
            f.sample_many_with(keys, &points, &mut samples);
            let mut slopes = vec![(f64::NAN, f64::NAN); points.len()];
            f.value_slope_many_with(keys, &points, &axes, &mut slopes);
            for (i, &p) in points.iter().enumerate() {
                prop_assert_eq!(bits(&samples[i]), bits(&f.sample_with(keys, p)), "point {} of {}", i, points.len());
                let (v, s) = f.value_slope_with(keys, p, usize::from(axes[i]));
                prop_assert_eq!((slopes[i].0.to_bits(), slopes[i].1.to_bits()), (v.to_bits(), s.to_bits()));
                if keys.len() == all.len() {
                    prop_assert_eq!(bits(&samples[i]), bits(&f.sample(p)));
                }
            }
        }
    }
}

/// A dense key set (a particle slab): keys uniform in a box, R = 2.5 mean spacings, so that
/// some 65 keys overlap each inside point and most bricks are certainly inside.
fn dense_slab(n: usize, seed: u64, negative: bool) -> Field {
    let mut r = rng(seed);
    let size = DVec3::new(1.0, 0.3, 1.0);
    let spacing = (size.x * size.y * size.z / n as f64).cbrt();
    let keys = (0..n)
        .map(|i| {
            let mut k = Key::new(DVec3::new(r(), r(), r()) * size, 2.5 * spacing);
            if negative && i % 97 == 0 {
                k.strength = -0.5;
            }
            k
        })
        .collect();
    Model::new(keys).field()
}

#[test]
fn dense_key_sets_are_clean_complete_and_deterministic() {
    // The interior bricks are skipped by bounds, the walks deduplicated, the search does the
    // rest: the mesh must be the one the exhaustive walks (complete search off, every key
    // walking) give, on one and two threads, closed and manifold; and with negative keys too.
    for (n, seed, negative) in [(3000, 5, false), (6000, 6, false), (3000, 7, true)] {
        let f = dense_slab(n, seed, negative);
        let cell = PolygonizeOptions::default_cell(&f).unwrap();
        let run = |threads: usize, complete: bool| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| polygonize(&f, &opts(cell).with_complete_search(complete)).unwrap())
        };
        let (a, sa) = run(1, true);
        let (b, sb) = run(2, true);
        let (c, _) = run(2, false);
        let t = MeshTopology::analyze(&a);
        assert_clean(&a, &sa, &t);
        assert!(a.triangle_count() > 20_000, "{}", a.triangle_count());
        assert_eq!(sa, sb);
        assert!(a == b, "1 vs 2 threads differ (n = {n})");
        assert!(a == c, "complete search and exhaustive walks differ (n = {n})");
    }
}
