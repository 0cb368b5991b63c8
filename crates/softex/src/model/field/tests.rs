//! The compact key form against the general one: every query, bit for bit.

use glam::{DMat3, DVec3};

use super::{Field, GridSpec, Sample, SegmentField};
use crate::model::{Kernel, Key, KeyShape, Model};
use crate::texspace::{FhcMap, TextureSpaceMode};

/// A small deterministic generator (xorshift64*), so the keys are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn point(&mut self, r: f64) -> DVec3 {
        DVec3::new(self.range(-r, r), self.range(-r, r), self.range(-r, r))
    }
}

/// Particle-like keys (round, unrotated, offset or rotated affine maps: the compact form)
/// among every other kind (rotated, elliptic, segment, expression-mapped: the general form).
fn mixed_keys(rng: &mut Rng) -> Vec<Key> {
    let kernels = [Kernel::Wyvill, Kernel::Blinn, Kernel::Metaball, Kernel::Soft, Kernel::Povray];
    let general = FhcMap::parse(["x + sin(y)", "y*z", "z - 1"], &[]).unwrap();
    (0..60)
        .map(|i| {
            let mut k = Key::new(rng.point(0.6), rng.range(0.15, 0.45))
                .with_strength(if i % 7 == 3 { -0.4 } else { rng.range(0.5, 1.5) })
                .with_kernel(kernels[i % kernels.len()]);
            match i % 10 {
                // A particle at rest: fhc = (P − x) + r.
                0..=3 => k.fhc = FhcMap::from_affine(DMat3::IDENTITY, rng.point(1.0)),
                // A particle that turned with the flow.
                4 | 5 => {
                    let q = crate::model::euler_xyz_degrees(rng.point(180.0));
                    k.fhc = FhcMap::from_affine(q, rng.point(1.0));
                }
                6 => k = k.with_rotation(rng.point(90.0)),
                7 => k = k.with_axes(DVec3::new(1.3, 0.7, 1.0)),
                8 => k = k.with_shape(KeyShape::Segment { length: 0.3 }),
                _ => k = k.with_fhc(general.clone()),
            }
            k
        })
        .collect()
}

fn bits(v: DVec3) -> [u64; 3] {
    v.to_array().map(f64::to_bits)
}

fn sample_bits(s: &Sample) -> (u64, [u64; 3], Option<[u64; 3]>) {
    (s.value.to_bits(), bits(s.gradient), s.fhc.map(bits))
}

#[test]
fn compact_keys_are_bitwise_the_general_form() {
    let mut rng = Rng(0x005e_ed17);
    let keys = mixed_keys(&mut rng);
    for mode in [TextureSpaceMode::Keys, TextureSpaceMode::World, TextureSpaceMode::Centroid] {
        let mut model = Model::new(keys.clone());
        model.texture_space = mode;
        let compact = Field::new(&model);
        let general = Field::new_general(&model);
        // Not vacuous: the particle-like keys (0..=5 of every 10) are compact, the rest not.
        assert_eq!(compact.keys.general_count(), 24);
        assert_eq!(general.keys.general_count(), 60);
        assert_eq!(bits(compact.bounds().min), bits(general.bounds().min));
        assert_eq!(bits(compact.bounds().max), bits(general.bounds().max));
        for i in 0..keys.len() {
            assert_eq!(compact.key_reach(i), general.key_reach(i));
        }
        for (a, b) in compact.key_frames().zip(general.key_frames()) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        let list: Vec<u32> = (0..keys.len() as u32).collect();
        let points: Vec<DVec3> = (0..400).map(|_| rng.point(0.9)).collect();
        for &p in &points {
            assert_eq!(compact.value(p).to_bits(), general.value(p).to_bits());
            assert_eq!(compact.value_brute_force(p).to_bits(), general.value_brute_force(p).to_bits());
            let (v, g) = compact.value_gradient(p);
            let (w, h) = general.value_gradient(p);
            assert_eq!((v.to_bits(), bits(g)), (w.to_bits(), bits(h)));
            assert_eq!(sample_bits(&compact.sample(p)), sample_bits(&general.sample(p)));
            assert_eq!(
                sample_bits(&compact.sample_with(&list, p)),
                sample_bits(&general.sample_with(&list, p))
            );
            for axis in 0..3 {
                let (a, b) = compact.value_slope_with(&list, p, axis);
                let (c, d) = general.value_slope_with(&list, p, axis);
                assert_eq!((a.to_bits(), b.to_bits()), (c.to_bits(), d.to_bits()));
            }
        }
        let empty = Sample { value: 0.0, gradient: DVec3::ZERO, fhc: None };
        let (mut a, mut b) = (vec![empty; points.len()], vec![empty; points.len()]);
        compact.sample_many_with(&list, &points, &mut a);
        general.sample_many_with(&list, &points, &mut b);
        assert!(a.iter().zip(&b).all(|(a, b)| sample_bits(a) == sample_bits(b)));
        let axes: Vec<u8> = (0..points.len()).map(|i| (i % 3) as u8).collect();
        let (mut a, mut b) = (vec![(0.0, 0.0); points.len()], vec![(0.0, 0.0); points.len()]);
        compact.value_slope_many_with(&list, &points, &axes, &mut a);
        general.value_slope_many_with(&list, &points, &axes, &mut b);
        assert!(a
            .iter()
            .zip(&b)
            .all(|(a, b)| (a.0.to_bits(), a.1.to_bits()) == (b.0.to_bits(), b.1.to_bits())));
        // Segments across the keys.
        let (mut sa, mut sb) = (SegmentField::default(), SegmentField::default());
        for _ in 0..100 {
            let (p0, d) = (rng.point(0.8), rng.point(0.3));
            compact.restrict_to_segment(&list, p0, d, &mut sa);
            general.restrict_to_segment(&list, p0, d, &mut sb);
            assert_eq!(sa.keys(), sb.keys());
            for t in [0.0, 0.3, 0.71, 1.0] {
                let (a, b) = sa.value_slope(t);
                let (c, d) = sb.value_slope(t);
                assert_eq!((a.to_bits(), b.to_bits()), (c.to_bits(), d.to_bits()));
            }
        }
        // A whole lattice, and blocks of it (the separable path: blocks of at most 64 points a
        // side; the row path: longer).
        let grid = GridSpec::spanning(compact.bounds(), 40);
        let (mut a, mut b) = (vec![0.0; grid.len()], vec![0.0; grid.len()]);
        compact.sample_grid(&grid, &mut a);
        general.sample_grid(&grid, &mut b);
        assert!(a.iter().zip(&b).all(|(a, b)| a.to_bits() == b.to_bits()));
        let wide = GridSpec { dims: [80, 80, 80], spacing: grid.spacing * 0.5, ..grid };
        for (grid, start, dims) in [(grid, [3, 5, 7], [20, 17, 25]), (wide, [0, 10, 20], [70, 6, 5])] {
            let n = dims.iter().product();
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            compact.sample_lattice(&grid, start, dims, &list, &mut a);
            general.sample_lattice(&grid, start, dims, &list, &mut b);
            assert!(a.iter().zip(&b).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert!(a.iter().any(|&v| v != 0.0));
        }
    }
}
