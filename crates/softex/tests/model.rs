//! Properties of the field and of per-key texture space.

use glam::DVec3;
use proptest::prelude::*;
use softex::{FhcMap, Field, GridSpec, Kernel, Key, KeyShape, Model, TextureSpaceMode};

fn vec3(r: std::ops::Range<f64>) -> impl Strategy<Value = DVec3> {
    (r.clone(), r.clone(), r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn kernel() -> impl Strategy<Value = Kernel> {
    prop::sample::select(Kernel::ALL.to_vec())
}

/// A random key: any kernel, rotation, axes, sign; sometimes a segment; sometimes a
/// non-affine texture map.
fn key() -> impl Strategy<Value = Key> {
    (
        vec3(-1.0..1.0),
        0.2f64..1.0,
        prop_oneof![3 => 0.3f64..2.0, 1 => -1.0f64..-0.1],
        vec3(-180.0..180.0),
        vec3(0.3..2.0),
        kernel(),
        prop_oneof![3 => Just(0.0), 1 => 0.1f64..1.0],
        any::<bool>(),
    )
        .prop_map(|(p, r, s, rot, axes, k, len, general)| {
            let shape = if len > 0.0 { KeyShape::Segment { length: len } } else { KeyShape::Point };
            let fhc = if general {
                FhcMap::parse(["x + sin(y)", "y*z", "z - R"], &[("R", r)]).unwrap()
            } else {
                FhcMap::parse(["x", "y - R", "2*z + 1"], &[("R", r)]).unwrap()
            };
            Key::new(p, r)
                .with_strength(s)
                .with_rotation(rot)
                .with_axes(axes)
                .with_kernel(k)
                .with_shape(shape)
                .with_fhc(fhc)
        })
}

fn model(n: std::ops::Range<usize>) -> impl Strategy<Value = Model> {
    prop::collection::vec(key(), n).prop_map(Model::new)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn gradient_matches_finite_differences(m in model(1..6), p in vec3(-1.5..1.5)) {
        let f = m.field();
        let (v, g) = f.value_gradient(p);
        prop_assert!((v - f.value(p)).abs() < 1e-12);
        let h = 1e-6;
        for a in 0..3 {
            let mut e = DVec3::ZERO;
            e[a] = h;
            let fd = (f.value(p + e) - f.value(p - e)) / (2.0 * h);
            // Metaball's second derivative jumps at t = 1/3; allow for it with a looser bound.
            prop_assert!((fd - g[a]).abs() < 1e-4 * (1.0 + g.abs().max_element()),
                "axis {a}: fd {fd} analytic {}", g[a]);
        }
    }

    /// `Model::into_field` (which consumes the model, compiling from the last key to the first)
    /// is the field `Model::field` compiles: bitwise the same samples, reaches and bounds.
    #[test]
    fn a_consumed_model_compiles_to_the_same_field(m in model(1..40), pts in prop::collection::vec(vec3(-2.5..2.5), 32)) {
        let a = m.field();
        let b = m.clone().into_field();
        prop_assert_eq!(a.key_count(), b.key_count());
        prop_assert_eq!(a.bounds(), b.bounds());
        for i in 0..a.key_count() {
            prop_assert_eq!(a.key_reach(i), b.key_reach(i));
        }
        for p in pts {
            let (sa, sb) = (a.sample(p), b.sample(p));
            prop_assert_eq!(sa.value.to_bits(), sb.value.to_bits());
            prop_assert_eq!(sa.gradient.to_array().map(f64::to_bits), sb.gradient.to_array().map(f64::to_bits));
            prop_assert_eq!(sa.fhc.map(|v| v.to_array().map(f64::to_bits)), sb.fhc.map(|v| v.to_array().map(f64::to_bits)));
        }
    }

    #[test]
    fn index_agrees_with_brute_force(m in model(1..40), pts in prop::collection::vec(vec3(-2.5..2.5), 64)) {
        let f = m.field();
        for p in pts {
            let a = f.value(p);
            let b = f.value_brute_force(p);
            prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b} at {p}");
        }
    }

    #[test]
    fn translating_every_key_keeps_key_relative_texture(m in model(1..6), shift in vec3(-3.0..3.0), p in vec3(-1.0..1.0)) {
        let moved = Model {
            keys: m.keys.iter().cloned().map(|mut k| { k.position += shift; k }).collect(),
            ..m.clone()
        };
        let (a, b) = (m.field(), moved.field());
        let (sa, sb) = (a.sample(p), b.sample(p + shift));
        prop_assert!((sa.value - sb.value).abs() < 1e-9);
        match (sa.fhc, sb.fhc) {
            (Some(x), Some(y)) => prop_assert!((x - y).length() < 1e-7 * (1.0 + x.length()), "{x} vs {y}"),
            (None, None) => {}
            (x, y) => prop_assert!(false, "defined in one and not the other: {x:?} {y:?}"),
        }
        // In world mode the same surface point gets different coordinates once moved.
        let world = |m: &Model| Model { texture_space: TextureSpaceMode::World, ..m.clone() }.field();
        let (wa, wb) = (world(&m).fhc(p).unwrap(), world(&moved).fhc(p + shift).unwrap());
        prop_assert!(((wb - wa) - shift).length() < 1e-12);
        // In centroid mode, moving everything together keeps the texture (the object is rigid).
        let centroid = |m: &Model| Model { texture_space: TextureSpaceMode::Centroid, ..m.clone() }.field();
        let (ca, cb) = (centroid(&m).fhc(p).unwrap(), centroid(&moved).fhc(p + shift).unwrap());
        prop_assert!((ca - cb).length() < 1e-9);
    }

    #[test]
    fn grid_sampling_agrees_with_point_queries(m in model(1..12), n in 5usize..24) {
        let f = m.field();
        let b = f.bounds().expanded(0.1);
        let grid = GridSpec { origin: b.min, spacing: b.size() / (n - 1) as f64, dims: [n, n + 1, n + 2] };
        let mut out = vec![f64::NAN; grid.len()];
        f.sample_grid(&grid, &mut out);
        for k in 0..grid.dims[2] {
            for j in 0..grid.dims[1] {
                for i in 0..grid.dims[0] {
                    let want = f.value_brute_force(grid.point(i, j, k));
                    let got = out[i + grid.dims[0] * (j + grid.dims[1] * k)];
                    prop_assert!((got - want).abs() < 1e-9, "({i},{j},{k}): {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn fhc_is_a_convex_blend_of_key_maps(m in model(1..6), p in vec3(-1.0..1.0)) {
        let f = m.field();
        if let Some(fhc) = f.fhc(p) {
            // Each component lies between the smallest and largest of the positive keys' values.
            let vals: Vec<DVec3> = m.keys.iter()
                .filter(|k| k.contribution(p) > 0.0)
                .map(|k| k.fhc.eval(k.key_from_world(p)))
                .collect();
            prop_assert!(!vals.is_empty());
            for a in 0..3 {
                let lo = vals.iter().map(|v| v[a]).fold(f64::INFINITY, f64::min);
                let hi = vals.iter().map(|v| v[a]).fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(fhc[a] >= lo - 1e-9 && fhc[a] <= hi + 1e-9);
            }
        } else {
            prop_assert!(m.keys.iter().all(|k| k.contribution(p) <= 0.0));
        }
    }
}

#[test]
fn single_key_identity_map_returns_local_coordinates_exactly() {
    let k = Key::new(DVec3::new(0.25, -0.5, 2.0), 1.5);
    let f = Model::new(vec![k]).field();
    for p in [DVec3::new(0.3, -0.1, 2.2), DVec3::new(-0.5, -0.5, 1.5), DVec3::new(0.25, -0.5, 2.0)] {
        let local = p - DVec3::new(0.25, -0.5, 2.0);
        assert_eq!(f.fhc(p).unwrap(), local, "at {p}");
    }
    // Outside the support <f,h,c> is undefined, not NaN.
    assert_eq!(f.fhc(DVec3::new(5.0, 0.0, 0.0)), None);
}

#[test]
fn rotating_a_key_rotates_its_texture_space() {
    // A key turned 90° about Z: its local x axis points along world y.
    let k = Key::new(DVec3::ZERO, 1.0).with_rotation(DVec3::new(0.0, 0.0, 90.0));
    let f = Model::new(vec![k]).field();
    let fhc = f.fhc(DVec3::new(0.0, 0.4, 0.0)).unwrap();
    assert!((fhc - DVec3::new(0.4, 0.0, 0.0)).length() < 1e-12, "{fhc}");
    // X then Y then Z: R = Rz·Ry·Rx, so local = Rᵀ·world.
    let k = Key::new(DVec3::ZERO, 1.0).with_rotation(DVec3::new(30.0, 45.0, 60.0));
    let r = k.world_from_key();
    let f = Model::new(vec![k]).field();
    let local = DVec3::new(0.1, -0.2, 0.3);
    let fhc = f.fhc(r * local).unwrap();
    assert!((fhc - local).length() < 1e-12, "{fhc}");
    let rx = glam::DMat3::from_rotation_x(30f64.to_radians());
    let ry = glam::DMat3::from_rotation_y(45f64.to_radians());
    let rz = glam::DMat3::from_rotation_z(60f64.to_radians());
    assert!((r - rz * ry * rx).to_cols_array().iter().all(|d| d.abs() < 1e-15));
}

#[test]
fn single_key_surface_is_at_half_radius() {
    // Wyvill: K(0.5) = 0.5 = magic, so the iso-surface of a unit key is the sphere of radius R/2.
    let f = Model::new(vec![Key::new(DVec3::ZERO, 2.0)]).field();
    for d in [DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 1.0).normalize()] {
        assert!((f.value(d * 1.0) - 0.5).abs() < 1e-15);
    }
}

#[test]
fn ellipsoidal_key_stretches_along_its_axes() {
    let k = Key::new(DVec3::ZERO, 1.0).with_axes(DVec3::new(2.0, 1.0, 0.5));
    let f = Model::new(vec![k]).field();
    assert!((f.value(DVec3::new(1.0, 0.0, 0.0)) - 0.5).abs() < 1e-15);
    assert!((f.value(DVec3::new(0.0, 0.5, 0.0)) - 0.5).abs() < 1e-15);
    assert!((f.value(DVec3::new(0.0, 0.0, 0.25)) - 0.5).abs() < 1e-15);
}

#[test]
fn segment_key_is_a_capsule_along_local_x() {
    let k = Key::new(DVec3::ZERO, 1.0).with_shape(KeyShape::Segment { length: 2.0 });
    let f = Model::new(vec![k]).field();
    for x in [-1.0, -0.3, 0.0, 0.7, 1.0] {
        assert!((f.value(DVec3::new(x, 0.5, 0.0)) - 0.5).abs() < 1e-15, "x = {x}");
    }
    assert!((f.value(DVec3::new(1.5, 0.0, 0.0)) - 0.5).abs() < 1e-15);
    assert_eq!(f.value(DVec3::new(2.0, 0.0, 0.0)), 0.0);
    let b =
        Model::new(vec![Key::new(DVec3::ZERO, 1.0).with_shape(KeyShape::Segment { length: 2.0 })]).bounds();
    assert!((b.max - DVec3::new(2.0, 1.0, 1.0)).length() < 1e-12);
}

#[test]
fn negative_key_subtracts_and_carries_no_texture() {
    let pos = Key::new(DVec3::ZERO, 1.0);
    let neg = Key::new(DVec3::new(0.3, 0.0, 0.0), 0.5)
        .with_strength(-1.0)
        .with_fhc(FhcMap::parse(["100", "100", "100"], &[]).unwrap());
    let f = Model::new(vec![pos.clone(), neg]).field();
    let p = DVec3::new(0.3, 0.1, 0.0);
    assert!(f.value(p) < pos.contribution(p));
    // Only the positive key's map is blended.
    assert_eq!(f.fhc(p).unwrap(), p);
}

#[test]
fn index_agrees_with_brute_force_on_large_scenes() {
    // Deterministic pseudo-random scenes of 1..5000 keys (an LCG keeps the test self-contained).
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for n in [1usize, 7, 60, 500, 5000] {
        let r = 0.25 / (n as f64).cbrt();
        let keys: Vec<Key> = (0..n)
            .map(|_| {
                Key::new(DVec3::new(rnd(), rnd(), rnd()), r * (0.5 + rnd()))
                    .with_axes(DVec3::new(0.5 + rnd(), 0.5 + rnd(), 0.5 + rnd()))
                    .with_rotation(DVec3::new(rnd(), rnd(), rnd()) * 360.0)
            })
            .collect();
        let f: Field = Model::new(keys).field();
        for _ in 0..4000 {
            let p = DVec3::new(rnd(), rnd(), rnd()) * 1.2 - DVec3::splat(0.1);
            let (a, b) = (f.value(p), f.value_brute_force(p));
            assert!((a - b).abs() <= 1e-12 * (1.0 + b), "n={n}: {a} vs {b} at {p}");
        }
        // The index keeps the per-query work bounded: the mean candidate count stays small.
        let mut total = 0usize;
        for _ in 0..2000 {
            total += f.index().candidates(DVec3::new(rnd(), rnd(), rnd())).len();
        }
        assert!(total / 2000 < 80, "n={n}: mean candidates {}", total / 2000);
    }
}

#[test]
fn threads_do_not_change_grid_results() {
    let keys: Vec<Key> = (0..50)
        .map(|i| {
            let t = i as f64 * 0.7;
            Key::new(DVec3::new(t.sin(), t.cos(), (t * 0.3).sin()) * 0.6, 0.4).with_kernel(Kernel::ALL[i % 5])
        })
        .collect();
    let f = Model::new(keys).field();
    let grid = GridSpec::spanning(f.bounds(), 40);
    let mut a = vec![0.0; grid.len()];
    let mut b = vec![0.0; grid.len()];
    rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| f.sample_grid(&grid, &mut a));
    rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| f.sample_grid(&grid, &mut b));
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn model_validation_rejects_out_of_range_values() {
    let bad = |k: Key| Model::new(vec![k]).validate().unwrap_err().to_string();
    assert_eq!(bad(Key::new(DVec3::ZERO, 0.0)), "key[0].radius: must be a finite number > 0");
    assert!(bad(Key::new(DVec3::ZERO, 1.0).with_axes(DVec3::new(1.0, 0.0, 1.0))).starts_with("key[0].axes"));
    assert!(bad(Key::new(DVec3::new(f64::NAN, 0.0, 0.0), 1.0)).starts_with("key[0].position"));
    let m = Model { magic: 0.0, ..Model::new(vec![Key::new(DVec3::ZERO, 1.0)]) };
    assert!(m.validate().unwrap_err().to_string().starts_with("magic"));
}

#[test]
fn surface_bounds_hold_the_surface_and_are_tighter_than_the_support() {
    let keys = vec![
        Key::new(DVec3::ZERO, 2.0),
        Key::new(DVec3::new(1.5, 0.0, 0.0), 1.0)
            .with_shape(KeyShape::Segment { length: 1.0 })
            .with_rotation(DVec3::new(0.0, 0.0, 30.0)),
        Key::new(DVec3::new(0.0, 3.0, 0.0), 1.0).with_strength(0.3),
    ];
    let m = Model::new(keys);
    let (s, b) = (m.surface_bounds(), m.bounds());
    assert!(s.size().x < b.size().x);
    let f = m.field();
    // Sample the lattice: every inside point lies in the surface bounds.
    let grid = GridSpec::spanning(b, 60);
    let mut v = vec![0.0; grid.len()];
    f.sample_grid(&grid, &mut v);
    for k in 0..60 {
        for j in 0..60 {
            for i in 0..60 {
                if v[i + 60 * (j + 60 * k)] > m.magic {
                    assert!(s.contains(grid.point(i, j, k)), "{} outside {s:?}", grid.point(i, j, k));
                }
            }
        }
    }
}
