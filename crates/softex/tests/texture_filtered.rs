//! Filtered textures, node by node: the filtered value is the unfiltered one for a point
//! footprint (bit for bit) and tends to it as the footprint shrinks; it tends to the node's
//! mean over space as the footprint grows; composites pass the footprint down.

use std::collections::BTreeMap;

use glam::DVec3;
use proptest::prelude::*;
use softex::texture::{Footprint, TextureDef, TextureLibrary};

/// `(name, node as TOML, tolerance on the mean)`: the exact filters (bands, checks, noise
/// octaves, cells' fade) to within sampling error; those that threshold or map a faded scalar
/// (granite, ramp, marble's palette) to within their approximation.
const NODES: &[(&str, &str, f64)] = &[
    ("solid", "type = \"solid\"\ncolor = \"#3a6ea5\"", 1e-9),
    ("stripes", "type = \"stripes\"\naxis = \"h\"\nperiod = 0.25\ncolors = [\"#d9482b\", \"#f2e3c6\", \"#3a6ea5\"]", 0.01),
    ("stripes_width", "type = \"stripes\"\ndirection = [1, 2, 0.5]\nperiod = 0.3\nwidth = 0.1", 0.01),
    ("checks", "type = \"checks\"\nsize = 0.4\ncolors = [\"#202020\", \"#f0f0f0\"]", 0.01),
    ("rings", "type = \"rings\"\naxis = \"h\"\nperiod = 0.15\ncolors = [\"#8a5a2b\", \"#c89b5e\"]\namount = 0.3\nscale = 3", 0.01),
    ("onion", "type = \"onion\"\nperiod = 0.2\ncolors = [\"#204060\", \"#e0e8f0\"]", 0.01),
    ("marble", "type = \"marble\"\nperiod = 0.8\nscale = 2\namount = 1.5", 0.03),
    ("granite", "type = \"granite\"\nscale = 12", 0.05),
    ("cells", "type = \"cells\"\nscale = 5\nmortar = 0.08", 0.02),
    ("cells_f1", "type = \"cells\"\nscale = 5\noutput = \"f1\"", 0.02),
    ("ramp", "type = \"ramp\"\ninput = { type = \"fbm\", scale = 3 }\nstops = [[-0.5, \"#102040\"], [0.5, \"#f0c060\"]]", 0.03),
    ("ramp_coordinate", "type = \"ramp\"\ninput = { type = \"coordinate\", axis = \"f\", scale = 0.05 }\nstops = [[-0.5, \"#102040\"], [0.5, \"#f0c060\"]]", 0.5),
    ("noise", "type = \"noise\"\nscale = 4", 0.01),
    ("fbm", "type = \"fbm\"\nscale = 4\noctaves = 5", 0.01),
    ("turbulence", "type = \"turbulence\"\nscale = 3", 0.01),
    ("constant", "type = \"constant\"\nvalue = 0.6", 1e-9),
    ("mix", "type = \"mix\"\na = { type = \"solid\", color = \"#d9482b\" }\nb = { type = \"checks\", size = 0.5 }\nby = 0.3", 0.01),
    ("layers", "type = \"layers\"\nstack = [{ texture = { type = \"solid\", color = \"#3a6ea5\" } }, { texture = { type = \"stripes\", axis = \"f\", period = 0.2 }, opacity = 0.5 }]", 0.01),
    ("transform", "type = \"transform\"\ntexture = { type = \"stripes\", axis = \"h\", period = 0.5, colors = [\"#d9482b\", \"#f2e3c6\"] }\nscale = 2\nrotation = [0, 0, 30]", 0.01),
];

fn library(name: &str, toml_def: &str) -> TextureLibrary {
    let defs: BTreeMap<String, TextureDef> = toml::from_str(&format!("[{name}]\n{toml_def}")).unwrap();
    TextureLibrary::compile(&defs).unwrap()
}

/// A fixed sequence of points in `[-r, r]³` (a Weyl sequence: evenly spread, no seed).
fn points(n: usize, r: f64) -> impl Iterator<Item = DVec3> {
    let a = [0.754_877_666_246_692_7, 0.569_840_290_998_053_2, 0.362_190_642_917_736_5];
    (0..n).map(move |i| {
        let k = i as f64 + 0.5;
        DVec3::new((k * a[0]).fract(), (k * a[1]).fract(), (k * a[2]).fract()) * (2.0 * r) - r
    })
}

#[test]
fn a_point_footprint_gives_the_unfiltered_value_bit_for_bit() {
    for (name, def, _) in NODES {
        let lib = library(name, def);
        let id = lib.id(name).unwrap();
        for p in points(500, 3.0) {
            assert_eq!(lib.color_filtered(id, p, &Footprint::ZERO), lib.color_f64(id, p), "{name} at {p}");
            assert_eq!(
                lib.scalar_filtered(id, p, &Footprint::ZERO).to_bits(),
                lib.scalar(id, p).to_bits(),
                "{name}"
            );
        }
    }
}

#[test]
fn a_wide_footprint_gives_the_mean() {
    for (name, def, tol) in NODES {
        let lib = library(name, def);
        let id = lib.id(name).unwrap();
        // The mean over space: the unfiltered colour at 40 000 points across 20 units (a ramp
        // of a coordinate has none; its footprint average is checked below).
        // Scalar nodes whose grey colour clips them (noise, fbm) are compared by scalar.
        let scalar = matches!(*name, "noise" | "fbm" | "cells_f1");
        let value = |p: DVec3, fp: Option<&Footprint>| -> DVec3 {
            match (scalar, fp) {
                (false, None) => lib.color_f64(id, p),
                (false, Some(fp)) => lib.color_filtered(id, p, fp),
                (true, None) => DVec3::splat(lib.scalar(id, p)),
                (true, Some(fp)) => DVec3::splat(lib.scalar_filtered(id, p, fp)),
            }
        };
        let mean = points(40_000, 10.0).map(|p| value(p, None)).sum::<DVec3>() / 40_000.0;
        // A footprint of 50 units on a side, in two skewed directions.
        let fp = Footprint { du: DVec3::new(50.0, 10.0, -5.0), dv: DVec3::new(-3.0, 40.0, 25.0) };
        // Everywhere but where the footprint's plane is tangent to the node's level sets (an
        // onion's shells seen face-on: no variation across it to average).
        let errors: Vec<f64> =
            points(200, 5.0).map(|p| (value(p, Some(&fp)) - mean).abs().max_element()).collect();
        let within = errors.iter().filter(|&&e| e <= *tol).count();
        assert!(within >= 190, "{name}: {within} of 200 points within {tol} of the mean {mean}");
    }
}

#[test]
fn a_ramp_of_a_coordinate_is_averaged_over_the_footprint() {
    let lib = library("r", "type = \"ramp\"\ninput = { type = \"coordinate\", axis = \"f\" }\nstops = [[-0.5, [0, 0, 0]], [0.5, [1, 1, 1]]]");
    let id = lib.id("r").unwrap();
    // A footprint 0.8 wide along f about f = 0.3: the ramp (clamped at 1 from 0.5) averaged
    // over [-0.1, 0.7] is (∫ from -0.1 to 0.5 of (f + 0.5) + 0.2 · 1) / 0.8 = 0.775 (a box, `dv` 0).
    let fp = Footprint { du: DVec3::new(0.8, 0.0, 0.0), dv: DVec3::ZERO };
    let c = lib.color_filtered(id, DVec3::new(0.3, 0.0, 0.0), &fp);
    assert!((c.x - 0.775).abs() < 1e-12, "{c}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// As the footprint shrinks the filtered value tends to the unfiltered one (away from the
    /// measure-zero set of edges, which random points miss).
    #[test]
    fn a_vanishing_footprint_tends_to_the_unfiltered_value(
        p in prop::array::uniform3(-3.0f64..3.0),
        u in prop::array::uniform3(-1.0f64..1.0),
        v in prop::array::uniform3(-1.0f64..1.0),
    ) {
        // Offset so that shrinking does not land on the lattice of edges through the origin.
        let p = DVec3::from_array(p) + DVec3::new(0.123_456_7, 0.234_567_8, 0.345_678_9);
        for (name, def, _) in NODES {
            let lib = library(name, def);
            let id = lib.id(name).unwrap();
            let exact = lib.color_f64(id, p);
            let fp = Footprint { du: DVec3::from_array(u) * 1e-8, dv: DVec3::from_array(v) * 1e-8 };
            let e = (lib.color_filtered(id, p, &fp) - exact).abs().max_element();
            prop_assert!(e < 1e-6, "{} at {}: error {} at footprint 1e-8", name, p, e);
        }
    }

    /// `transform` filters its child with the footprint transformed: a scaled and rotated
    /// stripes equals stripes of the transformed coordinates with the transformed footprint.
    #[test]
    fn transform_passes_the_footprint_down(
        p in prop::array::uniform3(-3.0f64..3.0),
        u in prop::array::uniform3(-0.2f64..0.2),
    ) {
        let lib = library("t", "type = \"transform\"\ntexture = { type = \"stripes\", axis = \"h\", period = 0.5 }\nscale = 2");
        let plain = library("s", "type = \"stripes\"\naxis = \"h\"\nperiod = 0.5");
        let (p, u) = (DVec3::from_array(p), DVec3::from_array(u));
        let fp = Footprint { du: u, dv: u.cross(DVec3::Z) };
        let a = lib.color_filtered(lib.id("t").unwrap(), p, &fp);
        let b = plain.color_filtered(plain.id("s").unwrap(), 2.0 * p, &fp.scaled(2.0));
        prop_assert!((a - b).length() < 1e-12, "{} vs {}", a, b);
    }
}
