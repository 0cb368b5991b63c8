//! Unit tests of the ray tracer: the sample pattern's stratification, hits against dense
//! sampling for every kernel, and segment keys' pieces covering their capsules.

use glam::DVec3;

use super::bvh::Walk;
use super::intersect::{LazyWalk, RayQuery, RayScratch, Tracer};
use super::sampling::{jitter, pixel_permutations, sample_offset};
use crate::math::hash::splitmix64 as splitmix;
use crate::model::{Field, Kernel, Key, KeyShape, Model};

#[test]
fn sample_pattern_is_stratified_on_the_coarse_and_the_fine_grid() {
    for n in 1..=8u32 {
        for (x, y) in [(0, 0), (17, 3), (639, 479)] {
            let (px, py) = pixel_permutations(x, y, n);
            let mut coarse = std::collections::HashSet::new();
            let (mut fine_x, mut fine_y) =
                (std::collections::HashSet::new(), std::collections::HashSet::new());
            for j in 0..n {
                for i in 0..n {
                    let (fx, fy) = sample_offset(x, y, n, i, j, &px, &py);
                    assert!((0.0..1.0).contains(&fx) && (0.0..1.0).contains(&fy));
                    let nf = f64::from(n);
                    coarse.insert(((fx * nf) as u32, (fy * nf) as u32));
                    fine_x.insert((fx * nf * nf) as u32);
                    fine_y.insert((fy * nf * nf) as u32);
                }
            }
            let n2 = (n * n) as usize;
            assert_eq!((coarse.len(), fine_x.len(), fine_y.len()), (n2, n2, n2), "n = {n}");
        }
    }
}

/// The first crossing of `F ≥ magic` by dense sampling and bisection (the reference).
fn reference(field: &Field, o: DVec3, d: DVec3, s1: f64) -> Option<f64> {
    let n = 200_000;
    let mut prev = 0.0;
    for i in 1..=n {
        let s = s1 * f64::from(i) / f64::from(n);
        if field.value(o + d * s) >= field.magic() {
            let (mut lo, mut hi) = (prev, s);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if field.value(o + d * mid) >= field.magic() {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(hi);
        }
        prev = s;
    }
    None
}

fn random_model(seed: u64, kernel: Kernel) -> Model {
    let mut s = seed;
    let mut r = move || {
        s = splitmix(s);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let keys = (0..12)
        .map(|i| {
            let p = DVec3::new(r(), r(), r()) * 3.0 - 1.5;
            let mut k = Key::new(p, 0.5 + r())
                .with_kernel(kernel)
                .with_axes(DVec3::new(0.3 + r(), 0.3 + r(), 0.1 + r()))
                .with_rotation(DVec3::new(r(), r(), r()) * 360.0)
                .with_strength(if i % 5 == 4 { -0.7 } else { 0.6 + r() });
            if i % 3 == 0 {
                k = k.with_shape(KeyShape::Segment { length: 0.2 + r() });
            }
            k
        })
        .collect();
    Model::new(keys)
}

#[test]
fn hits_agree_with_dense_sampling_for_every_kernel() {
    let mut scratch = RayScratch::default();
    for (ki, kernel) in Kernel::ALL.into_iter().enumerate() {
        let model = random_model(17 + ki as u64, kernel);
        let field = model.field();
        let tracer = Tracer::new(&model);
        let mut hits = 0;
        for r in 0..120u32 {
            let (a, b) = jitter(r, ki as u32, 7);
            let o = DVec3::new(
                6.0 * (a * std::f64::consts::TAU).cos(),
                4.0 * b - 2.0,
                6.0 * (a * std::f64::consts::TAU).sin(),
            );
            let target = DVec3::new(b - 0.5, a - 0.5, 0.3 * (a - b)) * 2.0;
            let d = (target - o).normalize();
            let got = tracer.first_hit(&RayQuery { s_max: 14.0, ..RayQuery::new(o, d) }, &mut scratch).at;
            let want = reference(&field, o, d, 14.0);
            match (got, want) {
                (Some(g), Some(w)) => {
                    hits += 1;
                    assert!(g <= w + 1e-9, "{kernel:?} ray {r}: hit at {g}, reference {w}");
                    assert!(
                        (g - w).abs() < 1e-6,
                        "{kernel:?} ray {r}: hit at {g}, reference {w} (a thinner part missed by sampling?)"
                    );
                    let v = field.value(o + d * g);
                    assert!((v - field.magic()).abs() < 1e-9, "{kernel:?} ray {r}: F = {v} at the hit");
                }
                (None, Some(w)) => panic!("{kernel:?} ray {r}: missed, reference hit at {w}"),
                (Some(g), None) => {
                    // Sampling can step over a thin part; the hit must be genuine.
                    let v = field.value(o + d * g);
                    assert!(v >= field.magic() - 1e-9, "{kernel:?} ray {r}: false hit, F = {v}");
                }
                (None, None) => {}
            }
        }
        assert!(hits > 20, "{kernel:?}: only {hits} rays hit");
    }
}

#[test]
fn segment_pieces_cover_the_capsule_exactly() {
    let model = Model::new(vec![Key::new(DVec3::ZERO, 1.0)
        .with_shape(KeyShape::Segment { length: 2.0 })
        .with_rotation(DVec3::new(10.0, 20.0, 30.0))
        .with_axes(DVec3::new(1.0, 0.5, 0.8))]);
    let field = model.field();
    let tracer = Tracer::new(&model);
    for r in 0..200u32 {
        let (a, b) = jitter(r, 1, 2);
        let o = DVec3::new(
            3.0 * (a * std::f64::consts::TAU).cos(),
            2.0 * b - 1.0,
            3.0 * (a * std::f64::consts::TAU).sin(),
        );
        let d = (DVec3::new(b - 0.5, 0.4 * (a - 0.5), 0.0) - o).normalize();
        let pieces = tracer.pieces_of(0, o, d, 0.0, 10.0);
        for p in &pieces {
            for t in 0..=10 {
                let s = p.s0 + (p.s1 - p.s0) * f64::from(t) / 10.0;
                let q = model.keys[0].key_from_world(o + d * s);
                let want = model.keys[0].normalised_distance_sq(q);
                let tt = s - p.sc;
                let got = p.uc + p.c * tt * tt;
                assert!((got - want).abs() < 1e-9, "ray {r}: u {got} vs {want}");
            }
        }
        // Pieces abut and their union is where the field is non-zero.
        for w in pieces.windows(2) {
            assert!((w[0].s1 - w[1].s0).abs() < 1e-12, "ray {r}: gap between pieces");
        }
        for t in 0..400 {
            let s = 10.0 * f64::from(t) / 400.0;
            let inside = field.value(o + d * s) > 0.0;
            let covered = pieces.iter().any(|p| p.s0 <= s && s <= p.s1);
            assert!(!inside || covered, "ray {r}: s = {s} in the support but in no piece");
        }
    }
}

/// A slab of `n` keys, uniform in `1 × depth × 1`, with `R = 2.5 ×` their spacing.
fn dense_slab(n: usize, depth: f64) -> Model {
    let mut s = 99u64;
    let mut r = move || {
        s = splitmix(s);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let radius = 2.5 * (depth / n as f64).cbrt();
    Model::new((0..n).map(|_| Key::new(DVec3::new(r(), depth * r(), r()), radius)).collect())
}

/// The bundle walk recorded as rays need it gives each ray the hit of the whole recorded walk,
/// bit for bit, and records in the end exactly [`Tracer::bundle`]'s events; a ray that hits
/// the top of a dense slab records about as many keys however deep the slab, while the whole
/// walk grows with the depth.
#[test]
fn lazy_bundle_walks_match_whole_walks_and_stop_at_the_front() {
    let mut scratch = RayScratch::default();
    let mut recorded = Vec::new();
    // Keys recorded up to the hits and on the whole walks, summed over the rays, per depth.
    let mut totals = Vec::new();
    for depth in [0.3, 1.2] {
        let tracer = Tracer::new(&dense_slab((4000.0 * depth) as usize, depth));
        let (mut lazy_keys, mut all_keys) = (0usize, 0usize);
        for k in 0..40u32 {
            let t = f64::from(k) * 0.61;
            let o = DVec3::new(0.5 + 0.3 * t.sin(), depth + 2.0, 0.5 + 0.3 * (1.7 * t).cos());
            let d = DVec3::new(0.1 * (0.9 * t).cos(), -1.0, 0.1 * t.sin()).normalize();
            let grow = 0.002 * f64::from(k % 4);
            tracer.bundle(o, d, 0.0, f64::INFINITY, grow, &mut recorded);
            let mut lazy = LazyWalk::default();
            tracer.start_bundle(o, d, grow, &mut lazy);
            for (dx, dz) in [(0.0, 0.0), (grow * 0.5, 0.0), (0.0, -grow * 0.7)] {
                let ray = RayQuery::new(o + DVec3::new(dx, 0.0, dz), d);
                let whole = tracer.first_hit(&RayQuery { walk: Some(&recorded), ..ray }, &mut scratch);
                assert_eq!(tracer.first_hit_lazy(&ray, &mut lazy, &mut scratch), whole, "ray {k}");
                assert!(whole.at.is_some(), "ray {k} hits the slab");
            }
            let items = |w: &[Walk]| w.iter().filter(|e| matches!(e, Walk::Item(_))).count();
            lazy_keys += items(&lazy.events);
            all_keys += items(&recorded);
            while tracer.extend(&mut lazy) {}
            assert_eq!(lazy.events, recorded, "ray {k}: the whole lazy walk");
        }
        totals.push((lazy_keys, all_keys));
    }
    // Four times the depth (and the keys): the whole walks grow with it, the recorded ones not.
    let ((lazy_thin, all_thin), (lazy_deep, all_deep)) = (totals[0], totals[1]);
    assert!(all_deep > 2 * all_thin, "whole walks: {all_thin} keys, then {all_deep}");
    assert!(2 * lazy_deep < 3 * lazy_thin, "recorded: {lazy_thin} keys, then {lazy_deep}");
    assert!(2 * lazy_deep < all_deep, "deep slab: {lazy_deep} keys recorded of {all_deep}");
}

/// Item 10 of the hardening issue (a 64×48 ray-traced frame of 200 000 keys took 41 s): a
/// bundle grown wider than a typical key's support is not shared — every ray of it would
/// replay the keys of the whole tube — so each ray walks the hierarchy itself, with the hit
/// that walk gives; a narrow bundle is still shared.
#[test]
fn bundles_wider_than_a_key_are_walked_ray_by_ray() {
    let mut s = 7u64;
    let mut r = move || {
        s = splitmix(s);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    // 4 000 unit keys in a 30³ box: a sparse cloud, as in the scene.
    let keys = (0..4000).map(|_| Key::new(DVec3::new(30.0 * r(), 30.0 * r(), 30.0 * r()), 1.0)).collect();
    let tracer = Tracer::new(&Model::new(keys));
    let mut scratch = RayScratch::default();
    let mut lazy = LazyWalk::default();
    let mut hits = 0;
    for k in 0..60u32 {
        let t = f64::from(k) * 0.37;
        let o = DVec3::new(15.0 + 12.0 * t.sin(), 15.0 + 12.0 * (1.3 * t).cos(), -10.0);
        let d = DVec3::new(0.05 * t.cos(), 0.05 * (0.7 * t).sin(), 1.0).normalize();
        let ray = RayQuery::new(o, d);
        let own = tracer.first_hit(&ray, &mut scratch);
        // Wide (5 key radii): not shared, the ray's own walk.
        tracer.start_bundle(o, d, 5.0, &mut lazy);
        assert!(
            lazy.events.is_empty() && !tracer.extend(&mut lazy),
            "ray {k}: a wide bundle is not recorded"
        );
        assert_eq!(tracer.first_hit_lazy(&ray, &mut lazy, &mut scratch), own, "ray {k}");
        // Narrow (a tenth of a radius): shared and recorded as before.
        tracer.start_bundle(o, d, 0.1, &mut lazy);
        let shared = tracer.first_hit_lazy(&ray, &mut lazy, &mut scratch);
        assert!(!lazy.events.is_empty(), "ray {k}: a narrow bundle is recorded");
        assert_eq!(shared.at.is_some(), own.at.is_some(), "ray {k}");
        if let (Some(a), Some(b)) = (shared.at, own.at) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "ray {k}: {a} vs {b}");
            hits += 1;
        }
    }
    assert!(hits > 20, "{hits} of 60 rays hit the cloud");
}
