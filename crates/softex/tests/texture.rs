//! Solid textures: node values, noise test vectors, scene-file reading and errors, the
//! library's reference checks, gradients, bumps and in-betweening.

use std::collections::BTreeMap;

use glam::{DMat3, DVec3};
use serde::Deserialize;
use softex::texture::bump;
use softex::texture::color::{grey, luminance};
use softex::texture::noise::{self, fbm, hash32, hash_cell, noise3, turbulence, unit, Octaves};
use softex::texture::*;

/// The example of `docs/textures.md` (and of the brief).
const EXAMPLE: &str = r##"
[textures.slices]
type = "stripes"
axis = "h"              # "f", "h", "c", or direction = [x, y, z]
period = 0.4
colors = ["#d9482b", "#f2e3c6", "#3a6ea5"]

[textures.grain]
type = "turbulence"
scale = 6.0
octaves = 4

[textures.stone]
type = "mix"
a = "slices"            # a reference to another named texture ...
b = { type = "solid", color = [0.2, 0.2, 0.2] }   # ... or an inline node
by = "grain"
"##;

#[derive(Debug, Deserialize, serde::Serialize, PartialEq)]
struct File {
    textures: BTreeMap<String, TextureDef>,
}

fn parse(src: &str) -> BTreeMap<String, TextureDef> {
    toml::from_str::<File>(src).unwrap().textures
}

/// Parse with field paths, as the scene loader does: `(path, message)` of the error.
fn parse_err(src: &str) -> (String, String) {
    let de = toml::de::Deserializer::parse(src).unwrap();
    let e = serde_path_to_error::deserialize::<_, File>(de).unwrap_err();
    (e.path().to_string(), e.inner().message().to_string())
}

fn lib_of(defs: &[(&str, TextureDef)]) -> Result<TextureLibrary, TextureError> {
    TextureLibrary::compile(&defs.iter().map(|(n, d)| (n.to_string(), d.clone())).collect())
}

fn one(def: TextureDef) -> (TextureLibrary, TextureId) {
    let lib = lib_of(&[("t", def)]).unwrap();
    let id = lib.id("t").unwrap();
    (lib, id)
}

fn hex(s: &str) -> Color {
    Color::from_hex(s).unwrap()
}

fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
    (a - b).abs().max_element() <= tol
}

fn rgb(lib: &TextureLibrary, id: TextureId, p: DVec3) -> DVec3 {
    lib.color_f64(id, p)
}

fn three() -> Vec<Color> {
    vec![Color::linear(1.0, 0.0, 0.0), Color::linear(0.0, 1.0, 0.0), Color::linear(0.0, 0.0, 1.0)]
}

// ---------------------------------------------------------------------------------------------
// Noise

/// `noise(x, y, z)` from a Python transcription of Perlin's 2002 Java reference (the script is
/// in docs/textures.md), printed with `repr` (shortest round-trip decimal), compared bit for bit.
/// The first is the value Perlin's own page quotes for his test point.
#[rustfmt::skip]
#[allow(clippy::approx_constant)] // 3.14 is the reference's test point, not π
const NOISE_VECTORS: [([f64; 3], f64); 12] = [
    ([3.14, 42.0, 7.0], 0.13691995878400012),
    ([0.5, 0.5, 0.5], -0.25),
    ([0.25, 0.75, 0.125], -0.07060389698017389),
    ([-0.3, 1.7, 2.9], 0.04220895843916844),
    ([1.5, -2.25, 3.75], 0.018297195434570312),
    ([10.1, 20.2, 30.3], -0.4249812496),
    ([-7.77, -8.88, -9.99], -0.3364520063884736),
    ([123.456, 78.9, 0.001], -0.21285778457971205),
    ([255.5, 256.5, -0.5], -0.125),
    ([0.1, 0.2, 0.3], 0.35122924878110723),
    ([1e-09, 2.5, -3.5], 0.24999999999999997),
    ([1000.375, -1000.625, 12345.678], -0.0253707963486709),
];

#[test]
fn noise_matches_the_reference_bit_for_bit() {
    for ([x, y, z], want) in NOISE_VECTORS {
        let got = noise3(x, y, z);
        assert_eq!(got.to_bits(), want.to_bits(), "noise({x}, {y}, {z}) = {got:e}, reference {want:e}");
        let (g, _) = noise::noise_gradient(DVec3::new(x, y, z));
        assert_eq!(g.to_bits(), want.to_bits());
    }
}

#[test]
fn noise_vanishes_on_the_lattice_and_repeats_every_256() {
    for x in -3..=3 {
        for y in [-300, -1, 0, 2, 255, 256] {
            for z in [-2, 0, 7] {
                assert_eq!(noise3(f64::from(x), f64::from(y), f64::from(z)), 0.0);
            }
        }
    }
    let p = DVec3::new(1.23, 4.56, 7.89);
    // Equal up to the rounding of the fractional part.
    assert!((noise::noise(p) - noise::noise(p + DVec3::new(256.0, -512.0, 256.0))).abs() < 1e-12);
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn point(&mut self, r: f64) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * (2.0 * r) - r
    }
}

/// The reference is not normalised: its extremes are about ±1.036 (a hill climb from random
/// starts reaches 1.029), so the documented bound is 1.04.
#[test]
fn noise_fbm_and_turbulence_ranges() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let o = Octaves { octaves: 6, lacunarity: 2.0, gain: 0.5 };
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for _ in 0..100_000 {
        let p = rng.point(300.0);
        let n = noise::noise(p);
        lo = lo.min(n);
        hi = hi.max(n);
        assert!(n.abs() <= 1.04, "noise {n} at {p}");
        let f = fbm(p, o);
        assert!(f.abs() <= 1.04, "fbm {f}");
        let t = turbulence(p, o);
        assert!((0.0..=1.04).contains(&t), "turbulence {t}");
    }
    // The range is actually used.
    assert!(lo < -0.8 && hi > 0.8, "{lo}..{hi}");
    // A point found by hill climbing, just past 1.
    assert!(noise::noise(DVec3::new(167.361691435032, 55.48758096654547, 5.476271405172747)) > 1.028);
    // One octave of fbm is the noise itself.
    let p = DVec3::new(0.3, 0.7, -2.1);
    let single = Octaves { octaves: 1, ..Octaves::default() };
    assert_eq!(fbm(p, single), noise::noise(p));
    assert_eq!(turbulence(p, single), noise::noise(p).abs());
}

#[test]
fn worley_feature_points_follow_the_documented_hash() {
    // The feature point of cell (3, -2, 5), seed 9, jitter 1: c + (unit(h1), unit(h2), unit(h3)).
    let h = hash_cell(3, -2, 5, 9);
    let (h1, h2, h3) = (hash32(h), hash32(hash32(h)), hash32(hash32(hash32(h))));
    let fp = DVec3::new(3.0 + unit(h1), -2.0 + unit(h2), 5.0 + unit(h3));
    let w = noise::worley(fp + DVec3::splat(1e-4), 1.0, 9);
    assert!(w.f1 < 2e-4 && w.f2 > w.f1, "{w:?}");
    assert_eq!(w.id, h);
}

// ---------------------------------------------------------------------------------------------
// Nodes

#[test]
fn stripes_of_period_p_give_colour_k_at_k_p() {
    let colors = three();
    let p = 0.4;
    let (lib, id) =
        one(TextureDef::Stripes(StripesDef { period: p, colors: colors.clone(), ..Default::default() }));
    for k in -7i64..9 {
        let f = k as f64 * p + 1e-6;
        let want = colors[k.rem_euclid(3) as usize].to_dvec3();
        assert_eq!(rgb(&lib, id, DVec3::new(f, 12.3, -4.0)), want, "k = {k}");
        assert_eq!(rgb(&lib, id, DVec3::new(f + p - 2e-6, 0.0, 0.0)), want, "end of k = {k}");
    }
}

#[test]
fn stripes_axis_direction_and_soft_edges() {
    let colors = three();
    let def = |axis, direction, width| {
        TextureDef::Stripes(StripesDef { axis, direction, period: 1.0, colors: three(), width })
    };
    let (lib, id) = one(def(Some(Axis::H), None, 0.0));
    assert_eq!(rgb(&lib, id, DVec3::new(5.0, 1.5, 5.0)), colors[1].to_dvec3());
    // A direction is normalised: [0, 0, 2] is along c, in units of c.
    let (lib, id) = one(def(None, Some([0.0, 0.0, 2.0]), 0.0));
    assert_eq!(rgb(&lib, id, DVec3::new(0.0, 0.0, 2.5)), colors[2].to_dvec3());
    // Soft edges: half and half on a boundary, linear across `width`, exact outside it.
    let (lib, id) = one(def(None, None, 0.2));
    let (c0, c1) = (colors[0].to_dvec3(), colors[1].to_dvec3());
    assert!(close(rgb(&lib, id, DVec3::X), 0.5 * (c0 + c1), 1e-12));
    assert!(close(rgb(&lib, id, DVec3::new(1.05, 0.0, 0.0)), 0.25 * c0 + 0.75 * c1, 1e-12));
    assert!(close(rgb(&lib, id, DVec3::new(0.95, 0.0, 0.0)), 0.75 * c0 + 0.25 * c1, 1e-12));
    assert_eq!(rgb(&lib, id, DVec3::new(1.5, 0.0, 0.0)), c1);
}

#[test]
fn checks_alternate_in_3d() {
    let (lib, id) = one(TextureDef::Checks(ChecksDef { size: 0.5, ..Default::default() }));
    let at = |x, y, z| rgb(&lib, id, DVec3::new(x, y, z)).x;
    assert_eq!(at(0.25, 0.25, 0.25), 0.0);
    assert_eq!(at(0.75, 0.25, 0.25), 1.0);
    assert_eq!(at(0.75, 0.75, 0.25), 0.0);
    assert_eq!(at(0.75, 0.75, 0.75), 1.0);
    assert_eq!(at(-0.25, 0.25, 0.25), 1.0);
    assert_eq!(at(-0.25, -0.25, 0.25), 0.0);
    // Soft faces: grey on a face, the plain colour away from faces.
    let (lib, id) = one(TextureDef::Checks(ChecksDef { size: 1.0, width: 0.2, ..Default::default() }));
    assert!((rgb(&lib, id, DVec3::new(1.0, 0.5, 0.5)).x - 0.5).abs() < 1e-12);
    assert_eq!(rgb(&lib, id, DVec3::new(1.5, 0.5, 0.5)).x, 1.0);
}

#[test]
fn onion_shells_by_radius() {
    let colors = three();
    let (lib, id) = one(TextureDef::Onion(OnionDef { period: 0.25, colors: colors.clone(), width: 0.0 }));
    let dir = DVec3::new(0.3, -0.5, 0.8).normalize();
    for k in 0..10 {
        let r = k as f64 * 0.25 + 1e-6;
        assert_eq!(rgb(&lib, id, dir * r), colors[k % 3].to_dvec3(), "shell {k}");
    }
}

#[test]
fn rings_by_distance_from_the_axis() {
    let colors = three();
    let (lib, id) =
        one(TextureDef::Rings(RingsDef { period: 0.5, colors: colors.clone(), ..Default::default() }));
    for k in 0..6 {
        let r = k as f64 * 0.5 + 0.01;
        let a = 0.7 * k as f64;
        // Any height along the (default) c axis.
        let p = DVec3::new(r * a.cos(), r * a.sin(), 3.0 * k as f64 - 5.0);
        assert_eq!(rgb(&lib, id, p), colors[k % 3].to_dvec3(), "ring {k}");
    }
}

#[test]
fn marble_spans_its_colours() {
    let (lib, id) = one(TextureDef::Marble(MarbleDef { amount: 0.0, ..Default::default() }));
    let colors = MarbleDef::default().colors;
    // Without turbulence: colors[0] at t = 0, the last colour at t = period / 2, and the
    // middle ones evenly spaced in v = (1 − cos 2πt) / 2 between (v = 1/3 at t = acos(1/3)/2π).
    assert_eq!(colors.len(), 4);
    assert!(close(rgb(&lib, id, DVec3::ZERO), colors[0].to_dvec3(), 1e-12));
    assert!(close(rgb(&lib, id, DVec3::new(0.5, 0.0, 0.0)), colors[3].to_dvec3(), 1e-12));
    let t = (1.0f64 / 3.0).acos() / std::f64::consts::TAU;
    assert!(close(rgb(&lib, id, DVec3::new(t, 0.0, 0.0)), colors[1].to_dvec3(), 1e-9));
    // With turbulence the veins move.
    let (lib, id) = one(TextureDef::Marble(MarbleDef::default()));
    assert!(!close(
        rgb(&lib, id, DVec3::new(0.3, 0.37, 0.1)),
        rgb(&lib, id, DVec3::new(0.3, 0.0, 0.0)),
        1e-3
    ));
}

#[test]
fn granite_uses_thresholds() {
    let colors = three();
    let def = GraniteDef { colors: colors.clone(), thresholds: Some(vec![-0.1, 0.1]), ..Default::default() };
    let (lib, id) = one(TextureDef::Granite(def));
    let mut rng = Rng(7);
    let mut seen = [0usize; 3];
    for _ in 0..2000 {
        let p = rng.point(5.0);
        let v = fbm(p, Octaves::default());
        let want = if v < -0.1 {
            0
        } else if v < 0.1 {
            1
        } else {
            2
        };
        assert_eq!(rgb(&lib, id, p), colors[want].to_dvec3());
        seen[want] += 1;
    }
    assert!(seen.iter().all(|&n| n > 100), "{seen:?}");
}

#[test]
fn cells_distances_palette_and_mortar() {
    let def = |output, jitter| TextureDef::Cells(CellsDef { output, jitter, seed: 3, ..Default::default() });
    // Jitter 0: feature points at cell centres.
    let (lib, id) = one(def(CellsOutput::F1, 0.0));
    assert!(lib.scalar(id, DVec3::new(2.5, -0.5, 7.5)) < 1e-12);
    assert!((lib.scalar(id, DVec3::new(2.6, -0.5, 7.5)) - 0.1).abs() < 1e-12);
    let (lib, id) = one(def(CellsOutput::F2, 0.0));
    assert!((lib.scalar(id, DVec3::new(2.5, -0.5, 7.5)) - 1.0).abs() < 1e-12);
    let (lib, id) = one(def(CellsOutput::F2MinusF1, 0.0));
    assert!(lib.scalar(id, DVec3::new(3.0, -0.5, 7.5)).abs() < 1e-12);
    // Jitter 1: near its feature point, F1 ≈ 0.
    let (lib, id) = one(def(CellsOutput::F1, 1.0));
    let h = hash_cell(-4, 1, 0, 3);
    let fp =
        DVec3::new(-4.0 + unit(hash32(h)), 1.0 + unit(hash32(hash32(h))), unit(hash32(hash32(hash32(h)))));
    assert!(lib.scalar(id, fp + DVec3::new(1e-5, 0.0, 0.0)) < 2e-5);
    // `id`: a palette colour per cell, mortar at the borders.
    let palette = three();
    let mortar_color = Color::linear(0.5, 0.5, 0.5);
    let (lib, id) = one(TextureDef::Cells(CellsDef {
        jitter: 0.0,
        colors: palette.clone(),
        mortar: 0.1,
        mortar_color,
        seed: 3,
        ..Default::default()
    }));
    let centre = rgb(&lib, id, DVec3::new(0.5, 0.5, 0.5));
    assert!(palette.iter().any(|c| c.to_dvec3() == centre));
    // The whole cell has the colour of its centre, away from the mortar.
    assert_eq!(rgb(&lib, id, DVec3::new(0.2, 0.8, 0.3)), centre);
    assert_eq!(rgb(&lib, id, DVec3::new(1.001, 0.5, 0.5)), mortar_color.to_dvec3());
    // Different cells get different palette entries (not all the same).
    let mut distinct = std::collections::HashSet::new();
    for i in 0..30 {
        distinct.insert(rgb(&lib, id, DVec3::new(i as f64 + 0.5, 0.5, 0.5)).to_array().map(f64::to_bits));
    }
    assert_eq!(distinct.len(), 3);
}

#[test]
fn ramp_endpoints_clamping_and_steps() {
    let (c0, c1) = (Color::linear(0.2, 0.4, 0.6), Color::linear(1.0, 0.8, 0.0));
    let stops = vec![Stop { t: 0.0, color: c0 }, Stop { t: 2.0, color: c1 }];
    let (lib, id) = one(TextureDef::Ramp(RampDef { stops, ..Default::default() }));
    let at = |f: f64| rgb(&lib, id, DVec3::new(f, 0.0, 0.0));
    assert_eq!(at(0.0), c0.to_dvec3());
    assert_eq!(at(2.0), c1.to_dvec3());
    assert_eq!(at(-5.0), c0.to_dvec3());
    assert_eq!(at(9.0), c1.to_dvec3());
    assert!(close(at(0.5), c0.to_dvec3() * 0.75 + c1.to_dvec3() * 0.25, 1e-12));
    // Two stops at the same t make a step.
    let stops = vec![
        Stop { t: 0.0, color: Color::BLACK },
        Stop { t: 0.5, color: Color::BLACK },
        Stop { t: 0.5, color: Color::WHITE },
        Stop { t: 1.0, color: Color::WHITE },
    ];
    let (lib, id) = one(TextureDef::Ramp(RampDef { stops, ..Default::default() }));
    assert_eq!(rgb(&lib, id, DVec3::new(0.4999, 0.0, 0.0)), DVec3::ZERO);
    assert_eq!(rgb(&lib, id, DVec3::new(0.5, 0.0, 0.0)), DVec3::ONE);
}

#[test]
fn scalar_and_colour_conversions() {
    let c = Color::linear(0.9, 0.3, 0.1);
    let (lib, id) = one(TextureDef::Solid(SolidDef { color: c }));
    assert_eq!(lib.scalar(id, DVec3::ZERO), luminance(c.to_dvec3()));
    assert_eq!(lib.color(id, DVec3::ZERO), c.to_dvec3().as_vec3());
    let (lib, id) = one(TextureDef::Constant(ConstantDef { value: 0.3 }));
    assert_eq!(rgb(&lib, id, DVec3::ZERO), DVec3::splat(0.3));
    let (lib, id) = one(TextureDef::Constant(ConstantDef { value: -2.0 }));
    assert_eq!(rgb(&lib, id, DVec3::ZERO), grey(-2.0));
    assert_eq!(grey(-2.0), DVec3::ZERO);
    let (lib, id) = one(TextureDef::Coordinate(CoordinateDef {
        axis: Some(Axis::H),
        scale: Scale::Uniform(3.0),
        ..Default::default()
    }));
    assert_eq!(lib.scalar(id, DVec3::new(1.0, 0.25, 9.0)), 0.75);
    let (lib, id) = one(TextureDef::Noise(NoiseDef { scale: Scale::PerAxis([2.0, 1.0, 0.5]) }));
    let p = DVec3::new(0.3, 0.6, 0.9);
    assert_eq!(lib.scalar(id, p), noise3(0.6, 0.6, 0.45));
}

#[test]
fn mix_endpoints_and_clamping() {
    let (ca, cb) = (Color::linear(1.0, 0.0, 0.0), Color::linear(0.0, 0.0, 1.0));
    let mix = |by: TextureRef| {
        TextureDef::Mix(MixDef {
            a: TextureDef::Solid(SolidDef { color: ca }).into(),
            b: TextureDef::Solid(SolidDef { color: cb }).into(),
            by,
        })
    };
    for (by, want) in
        [(0.0, ca.to_dvec3()), (1.0, cb.to_dvec3()), (-3.0, ca.to_dvec3()), (7.0, cb.to_dvec3())]
    {
        let (lib, id) = one(mix(by.into()));
        assert_eq!(rgb(&lib, id, DVec3::ZERO), want, "by = {by}");
    }
    let (lib, id) = one(mix(0.25.into()));
    assert!(close(rgb(&lib, id, DVec3::ZERO), DVec3::new(0.75, 0.0, 0.25), 1e-12));
    // The scalar mixes the scalars (here: the luminances).
    assert!((lib.scalar(id, DVec3::ZERO) - (0.75 * ca.luminance() + 0.25 * cb.luminance())).abs() < 1e-12);
    // `by` a texture: the f coordinate.
    let by = TextureDef::Coordinate(CoordinateDef::default());
    let (lib, id) = one(mix(by.into()));
    assert!(close(rgb(&lib, id, DVec3::new(0.5, 0.0, 0.0)), DVec3::new(0.5, 0.0, 0.5), 1e-12));
}

#[test]
fn layers_composite_bottom_to_top() {
    let solid = |r, g, b| TextureRef::from(TextureDef::Solid(SolidDef { color: Color::linear(r, g, b) }));
    let (lib, id) = one(TextureDef::Layers(LayersDef {
        stack: vec![
            Layer { texture: solid(1.0, 0.0, 0.0), opacity: 1.0.into() },
            Layer { texture: solid(0.0, 1.0, 0.0), opacity: 0.5.into() },
            Layer { texture: solid(0.0, 0.0, 1.0), opacity: 0.0.into() },
        ],
    }));
    assert!(close(rgb(&lib, id, DVec3::ZERO), DVec3::new(0.5, 0.5, 0.0), 1e-12));
    // An opaque top layer hides everything below.
    let (lib, id) = one(TextureDef::Layers(LayersDef {
        stack: vec![
            Layer { texture: solid(1.0, 0.0, 0.0), opacity: 1.0.into() },
            Layer { texture: solid(0.0, 0.0, 1.0), opacity: 1.0.into() },
        ],
    }));
    assert_eq!(rgb(&lib, id, DVec3::ZERO), DVec3::Z);
}

#[test]
fn transform_scale_two_halves_the_period() {
    let stripes = TextureDef::Stripes(StripesDef { period: 1.0, colors: three(), ..Default::default() });
    let t = |scale, rotation, offset| {
        TextureDef::Transform(TransformDef { texture: stripes.clone().into(), scale, rotation, offset })
    };
    let colors = three();
    let (lib, id) = one(t(Scale::Uniform(2.0), [0.0; 3], [0.0; 3]));
    for k in 0..6 {
        let f = k as f64 * 0.5 + 1e-6;
        assert_eq!(rgb(&lib, id, DVec3::new(f, 0.0, 0.0)), colors[k % 3].to_dvec3(), "k = {k}");
    }
    // Per-axis: only the f factor matters to stripes along f.
    let (lib, id) = one(t(Scale::PerAxis([0.5, 9.0, 9.0]), [0.0; 3], [0.0; 3]));
    assert_eq!(rgb(&lib, id, DVec3::new(2.1, 0.3, 0.3)), colors[1].to_dvec3());
    // p' = R·(S·p) + offset: rotating 90° about c turns stripes along f into stripes along h
    // (h = 0.5 → f' = −0.5, band −1).
    let (lib, id) = one(t(Scale::Uniform(1.0), [0.0, 0.0, 90.0], [0.0; 3]));
    assert_eq!(rgb(&lib, id, DVec3::new(0.0, 0.5, 0.0)), colors[2].to_dvec3());
    assert_eq!(rgb(&lib, id, DVec3::new(0.7, -0.5, 0.0)), colors[0].to_dvec3());
    // The offset is added after scaling: scale 2, offset 1 maps f = 0.25 to 1.5.
    let (lib, id) = one(t(Scale::Uniform(2.0), [0.0; 3], [1.0, 0.0, 0.0]));
    assert_eq!(rgb(&lib, id, DVec3::new(0.25, 0.0, 0.0)), colors[1].to_dvec3());
}

// ---------------------------------------------------------------------------------------------
// Gradients and bumps

#[test]
fn scalar_gradients_match_differences() {
    let noise_def =
        TextureDef::Fbm(FractalDef { scale: Scale::PerAxis([3.0, 2.0, 1.5]), ..Default::default() });
    let defs = [
        ("noise", TextureDef::Noise(NoiseDef { scale: Scale::Uniform(2.5) })),
        ("fbm", noise_def.clone()),
        ("turb", TextureDef::Turbulence(FractalDef::default())),
        (
            "moved",
            TextureDef::Transform(TransformDef {
                texture: TextureRef::name("fbm"),
                scale: Scale::PerAxis([1.0, 2.0, 0.5]),
                rotation: [10.0, 20.0, 30.0],
                offset: [0.3, 0.0, -1.0],
            }),
        ),
        (
            "mixed",
            TextureDef::Mix(MixDef {
                a: TextureRef::name("noise"),
                b: TextureRef::name("moved"),
                by: TextureDef::Coordinate(CoordinateDef { axis: Some(Axis::C), ..Default::default() })
                    .into(),
            }),
        ),
        (
            "ramped",
            TextureDef::Ramp(RampDef {
                input: TextureRef::name("noise"),
                stops: vec![
                    Stop { t: -1.0, color: Color::BLACK },
                    Stop { t: 0.0, color: Color::linear(0.3, 0.1, 0.0) },
                    Stop { t: 1.0, color: Color::WHITE },
                ],
            }),
        ),
        ("marble", TextureDef::Marble(MarbleDef::default())),
        (
            "layered",
            TextureDef::Layers(LayersDef {
                stack: vec![
                    Layer { texture: TextureRef::name("noise"), opacity: 1.0.into() },
                    Layer { texture: TextureRef::name("turb"), opacity: TextureRef::name("mixed") },
                ],
            }),
        ),
    ];
    let lib = lib_of(&defs).unwrap();
    let mut rng = Rng(99);
    for (name, _) in &defs {
        let id = lib.id(name).unwrap();
        for _ in 0..50 {
            let p = rng.point(1.0) + DVec3::new(0.0, 0.0, 0.5);
            let (v, g) = lib.scalar_gradient(id, p);
            assert_eq!(v.to_bits(), lib.scalar(id, p).to_bits(), "{name}");
            let h = 1e-6;
            let fd = DVec3::new(
                lib.scalar(id, p + DVec3::X * h) - lib.scalar(id, p - DVec3::X * h),
                lib.scalar(id, p + DVec3::Y * h) - lib.scalar(id, p - DVec3::Y * h),
                lib.scalar(id, p + DVec3::Z * h) - lib.scalar(id, p - DVec3::Z * h),
            ) / (2.0 * h);
            assert!(
                (fd - g).length() <= 1e-4 * (1.0 + fd.length()),
                "{name} at {p}: analytic {g}, differences {fd}"
            );
        }
    }
}

#[test]
fn a_constant_texture_leaves_the_normal_alone() {
    let (lib, id) = one(TextureDef::Constant(ConstantDef { value: 0.7 }));
    let n = DVec3::new(0.2, -0.4, 0.8).normalize();
    let j = DMat3::from_cols(DVec3::new(1.0, 0.3, 0.0), DVec3::new(0.0, 2.0, 0.1), DVec3::new(0.5, 0.0, 1.0));
    assert_eq!(lib.bump_blinn(id, DVec3::new(0.1, 0.2, 0.3), n, j, 5.0), n);
    assert_eq!(lib.bump_angular(id, id, DVec3::ZERO, n, j, 0.0), n);
    assert!((bump::angular(n, j, 0.0, 0.0) - n).length() < 1e-15);
}

#[test]
fn a_linear_height_tilts_the_normal_by_atan_strength_k() {
    for (k, strength) in [(0.5, 1.0), (2.0, 0.3), (-1.5, 2.0)] {
        // h = k·f (a negative k as the direction −f: scales are > 0).
        let (direction, scale) = if k < 0.0 { (Some([-1.0, 0.0, 0.0]), -k) } else { (None, k) };
        let (lib, id) = one(TextureDef::Coordinate(CoordinateDef {
            direction,
            scale: Scale::Uniform(scale),
            ..Default::default()
        }));
        let n = lib.bump_blinn(id, DVec3::new(0.3, 0.1, 0.0), DVec3::Z, DMat3::IDENTITY, strength);
        let angle = n.dot(DVec3::Z).clamp(-1.0, 1.0).acos();
        let want = f64::atan(strength * k);
        assert!((angle - want.abs()).abs() < 1e-12, "k {k} strength {strength}: {angle} vs {want}");
        // Leaning away from the rise (towards −f for k > 0), staying in the f-c plane.
        assert!(n.y.abs() < 1e-15 && n.x * k < 0.0, "{n}");
        // The angular form with α = atan(strength·k) gives the same normal.
        let a = bump::angular(DVec3::Z, DMat3::IDENTITY, want, 0.0);
        assert!((a - n).length() < 1e-12, "{a} vs {n}");
    }
}

#[test]
fn angular_bumps_follow_the_jacobian_frame() {
    // β tilts in the h direction (v = n × u = +h for J = I, n = +c), by exactly β.
    let n = bump::angular(DVec3::Z, DMat3::IDENTITY, 0.0, 0.3);
    assert!((n - DVec3::new(0.0, -0.3f64.sin(), 0.3f64.cos())).length() < 1e-12, "{n}");
    // A texture space rotated 90° about c (f = y): u follows ∇f = +y.
    let j = DMat3::from_cols(DVec3::new(0.0, -1.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::Z);
    assert_eq!(j.row(0), DVec3::Y);
    let n = bump::angular(DVec3::Z, j, 0.2, 0.0);
    assert!((n - DVec3::new(0.0, -0.2f64.sin(), 0.2f64.cos())).length() < 1e-12, "{n}");
    // Blinn through a scaling Jacobian: h = f with f = 2x rises twice as fast in world space.
    let (lib, id) = one(TextureDef::Coordinate(CoordinateDef::default()));
    let j = DMat3::from_diagonal(DVec3::new(2.0, 1.0, 1.0));
    let n = lib.bump_blinn(id, DVec3::ZERO, DVec3::Z, j, 1.0);
    assert!((n.dot(DVec3::Z).acos() - 2f64.atan()).abs() < 1e-12);
    // In-betweening α halfway between two textures' angles.
    let (lib, a) = one(TextureDef::Constant(ConstantDef { value: 0.4 }));
    let n = lib.bump_angular(a, a, DVec3::ZERO, DVec3::Z, DMat3::IDENTITY, 0.5);
    let want = bump::angular(DVec3::Z, DMat3::IDENTITY, 0.2, 0.2);
    assert!((n - want).length() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Scene files

#[test]
fn the_example_reads_as_documented() {
    let defs = parse(EXAMPLE);
    assert_eq!(
        defs["slices"],
        TextureDef::Stripes(StripesDef {
            axis: Some(Axis::H),
            direction: None,
            period: 0.4,
            colors: vec![hex("#d9482b"), hex("#f2e3c6"), hex("#3a6ea5")],
            width: 0.0,
        })
    );
    assert_eq!(
        defs["grain"],
        TextureDef::Turbulence(FractalDef { scale: Scale::Uniform(6.0), octaves: 4, ..Default::default() })
    );
    assert_eq!(
        defs["stone"],
        TextureDef::Mix(MixDef {
            a: TextureRef::name("slices"),
            b: TextureDef::Solid(SolidDef { color: Color::linear(0.2, 0.2, 0.2) }).into(),
            by: TextureRef::name("grain"),
        })
    );
    let lib = TextureLibrary::compile(&defs).unwrap();
    let stone = lib.id("stone").unwrap();
    let slices = lib.id("slices").unwrap();
    let grain = lib.id("grain").unwrap();
    let p = DVec3::new(0.1, 0.5, 0.2);
    let w = lib.scalar(grain, p);
    let want = lib.color_f64(slices, p).lerp(DVec3::splat(0.2), w);
    assert!(close(lib.color_f64(stone, p), want, 1e-12));
    // sRGB hex is decoded to linear: #d9482b's red 0xd9 = 217 → 0.693.
    assert!((hex("#d9482b").0[0] - 0.693_872).abs() < 1e-6);
}

#[test]
fn serde_round_trip_toml_and_json() {
    let file = toml::from_str::<File>(EXAMPLE).unwrap();
    let text = toml::to_string(&file).unwrap();
    assert_eq!(toml::from_str::<File>(&text).unwrap(), file, "{text}");
    let json = serde_json::to_value(&file).unwrap();
    let back = serde_json::to_value(serde_json::from_str::<File>(&json.to_string()).unwrap()).unwrap();
    assert!(json_close(&json, &back), "{json}");
    // Every node type with non-default parameters survives a round trip.
    let all = [
        TextureDef::Solid(SolidDef::default()),
        TextureDef::Stripes(StripesDef {
            direction: Some([1.0, 2.0, 3.0]),
            width: 0.1,
            ..Default::default()
        }),
        TextureDef::Checks(ChecksDef { size: 0.3, width: 0.01, ..Default::default() }),
        TextureDef::Rings(RingsDef {
            axis: Some(Axis::F),
            amount: 0.2,
            scale: Scale::PerAxis([1.0, 2.0, 3.0]),
            ..Default::default()
        }),
        TextureDef::Onion(OnionDef { period: 0.2, ..Default::default() }),
        TextureDef::Marble(MarbleDef { octaves: 6, ..Default::default() }),
        TextureDef::Granite(GraniteDef {
            thresholds: Some(vec![-0.5, 0.25]),
            width: 0.02,
            ..Default::default()
        }),
        TextureDef::Cells(CellsDef {
            output: CellsOutput::F2MinusF1,
            seed: 4_000_000_000,
            mortar: 0.05,
            ..Default::default()
        }),
        TextureDef::Ramp(RampDef::default()),
        TextureDef::Noise(NoiseDef { scale: Scale::Uniform(3.0) }),
        TextureDef::Fbm(FractalDef { lacunarity: 2.5, gain: 0.4, ..Default::default() }),
        TextureDef::Turbulence(FractalDef::default()),
        TextureDef::Constant(ConstantDef { value: -1.5 }),
        TextureDef::Coordinate(CoordinateDef { axis: Some(Axis::C), ..Default::default() }),
        TextureDef::Mix(MixDef {
            a: "x".into(),
            b: 0.25.into(),
            by: TextureDef::Noise(NoiseDef::default()).into(),
        }),
        TextureDef::Layers(LayersDef { stack: vec![Layer { texture: "x".into(), opacity: "y".into() }] }),
        TextureDef::Transform(TransformDef {
            texture: "x".into(),
            scale: Scale::Uniform(2.0),
            rotation: [0.0, 90.0, 0.0],
            offset: [1.0, 2.0, 3.0],
        }),
    ];
    assert_eq!(all.len(), Kind::ALL.len());
    let file = File { textures: all.iter().enumerate().map(|(i, d)| (format!("t{i}"), d.clone())).collect() };
    let text = toml::to_string(&file).unwrap();
    assert_eq!(toml::from_str::<File>(&text).unwrap(), file, "{text}");
    // serde_json (without its `float_roundtrip` feature) may read a float back 1 ulp off, so
    // JSON is compared to the last few bits.
    let json = serde_json::to_value(&file).unwrap();
    let back = serde_json::to_value(serde_json::from_str::<File>(&json.to_string()).unwrap()).unwrap();
    assert!(json_close(&json, &back), "{json}\n{back}");
}

fn json_close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 4.0 * f64::EPSILON * x.abs().max(y.abs())
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| json_close(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| json_close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn defaults_fill_missing_parameters() {
    let defs = parse(
        r##"
        [textures.s]
        type = "stripes"
        [textures.c]
        type = "cells"
        output = "f2_minus_f1"
        scale = [1, 2, 3]
        [textures.r]
        type = "ramp"
        stops = [[0, "#000000"], [1, [1, 1, 1]]]
        "##,
    );
    assert_eq!(defs["s"], TextureDef::Stripes(StripesDef::default()));
    assert_eq!(
        defs["c"],
        TextureDef::Cells(CellsDef {
            output: CellsOutput::F2MinusF1,
            scale: Scale::PerAxis([1.0, 2.0, 3.0]),
            ..Default::default()
        })
    );
    assert_eq!(defs["r"], TextureDef::Ramp(RampDef::default()));
}

#[test]
fn reading_errors_keep_their_path() {
    let cases = [
        ("[textures.a]\ntype = \"stripes\"\nperod = 1\n", "textures.a.perod", "unknown field `perod`"),
        (
            "[textures.a]\ntype = \"stripes\"\nperiod = -1\n",
            "textures.a.period",
            "expected a number > 0, found -1",
        ),
        ("[textures.a]\ntype = \"strips\"\n", "textures.a.type", "unknown variant `strips`"),
        ("[textures.a]\nperiod = 1\n", "textures.a", "missing field `type`"),
        (
            "[textures.a]\ntype = \"stripes\"\noctaves = 3\n",
            "textures.a",
            "`octaves` is not a parameter of a `stripes` texture",
        ),
        ("[textures.a]\ntype = \"stripes\"\naxis = \"h\"\ndirection = [1, 0, 0]\n", "textures.a", "not both"),
        ("[textures.a]\ntype = \"stripes\"\naxis = \"x\"\n", "textures.a.axis", "unknown variant `x`"),
        (
            "[textures.a]\ntype = \"stripes\"\ndirection = [0, 0, 0]\n",
            "textures.a.direction",
            "cannot be [0, 0, 0]",
        ),
        (
            "[textures.a]\ntype = \"stripes\"\ncolors = [\"#fff\"]\n",
            "textures.a.colors[0]",
            "is not a colour",
        ),
        (
            "[textures.a]\ntype = \"stripes\"\ncolors = [[1, 2, 0]]\n",
            "textures.a.colors[0]",
            "green channel is 2",
        ),
        ("[textures.a]\ntype = \"fbm\"\noctaves = 17\n", "textures.a.octaves", "integer in 1..=16, found 17"),
        ("[textures.a]\ntype = \"fbm\"\noctaves = 2.5\n", "textures.a.octaves", "integer in 1..=16"),
        ("[textures.a]\ntype = \"noise\"\nscale = [1, 0, 1]\n", "textures.a.scale", "element 1 is 0"),
        (
            "[textures.a]\ntype = \"mix\"\na = \"x\"\nb = { type = \"solid\", color = \"red\" }\n",
            "textures.a.b.color",
            "`red` is not a colour",
        ),
        (
            "[textures.a]\ntype = \"mix\"\na = \"x\"\nb = { type = \"solid\", colour = [0, 0, 0] }\n",
            "textures.a.b.colour",
            "unknown field `colour`",
        ),
        ("[textures.a]\ntype = \"mix\"\nb = \"x\"\n", "textures.a", "missing field `a`"),
        (
            "[textures.a]\ntype = \"mix\"\na = \"x\"\nb = \"y\"\nby = true\n",
            "textures.a.by",
            "a texture name, a number",
        ),
        (
            "[textures.a]\ntype = \"layers\"\nstack = [{ texture = \"x\", opacity = \"\" }]\n",
            "textures.a.stack[0].opacity",
            "cannot be empty",
        ),
        ("[textures.a]\ntype = \"cells\"\njitter = 1.5\n", "textures.a.jitter", "in 0..1"),
        ("[textures.a]\ntype = \"cells\"\nseed = -1\n", "textures.a.seed", "0..=4294967295"),
        (
            "[textures.a]\ntype = \"ramp\"\nstops = [[0, \"#000000\", 1]]\n",
            "textures.a.stops[0]",
            "two elements",
        ),
    ];
    for (src, path, message) in cases {
        let (p, m) = parse_err(src);
        assert_eq!(p, path, "{src}: {m}");
        assert!(m.contains(message), "{src}: `{m}` lacks `{message}`");
    }
    // JSON: the same paths.
    let e =
        serde_json::from_str::<File>(r#"{"textures": {"a": {"type": "onion", "period": 0}}}"#).unwrap_err();
    assert!(e.to_string().contains("expected a number > 0, found 0"), "{e}");
    let mut de = serde_json::Deserializer::from_str(
        r#"{"textures": {"a": {"period": 2, "type": "onion", "width": -1}}}"#,
    );
    let e = serde_path_to_error::deserialize::<_, File>(&mut de).unwrap_err();
    assert_eq!(e.path().to_string(), "textures.a.width");
}

// ---------------------------------------------------------------------------------------------
// The library

#[test]
fn unknown_names_suggest_the_nearest() {
    let mut defs = parse(EXAMPLE);
    defs.insert(
        "stone".into(),
        TextureDef::Mix(MixDef { a: "slics".into(), b: 0.0.into(), by: "grain".into() }),
    );
    let e = TextureLibrary::compile(&defs).unwrap_err();
    assert_eq!(e.path, "stone.a");
    assert_eq!(
        e.kind,
        TextureErrorKind::UnknownName { name: "slics".into(), suggestion: Some("slices".into()) }
    );
    assert!(e.message.contains("did you mean `slices`?"), "{}", e.message);
    assert!(e.to_string().starts_with("in `stone.a`: unknown texture `slics`"), "{e}");
    // Nothing close: no suggestion, but the defined names are listed.
    defs.insert(
        "stone".into(),
        TextureDef::Mix(MixDef { a: "zzzzzz".into(), b: 0.0.into(), by: 0.5.into() }),
    );
    let e = TextureLibrary::compile(&defs).unwrap_err();
    assert_eq!(e.kind, TextureErrorKind::UnknownName { name: "zzzzzz".into(), suggestion: None });
    assert!(e.message.contains("(defined: `grain`, `slices`, `stone`)"), "{}", e.message);
    // A colour where a texture is expected: a hint.
    defs.insert(
        "stone".into(),
        TextureDef::Mix(MixDef { a: "#ff0000".into(), b: 0.0.into(), by: 0.5.into() }),
    );
    let e = TextureLibrary::compile(&defs).unwrap_err();
    assert!(e.message.contains("{ type = \"solid\", color = \"#ff0000\" }"), "{}", e.message);
}

#[test]
fn reference_cycles_are_named() {
    let t = |name: &str| {
        TextureDef::Transform(TransformDef {
            texture: name.into(),
            scale: Scale::default(),
            rotation: [0.0; 3],
            offset: [0.0; 3],
        })
    };
    let e = lib_of(&[
        ("a", t("b")),
        ("b", TextureDef::Mix(MixDef { a: 0.0.into(), b: 1.0.into(), by: "c".into() })),
        ("c", t("a")),
    ])
    .unwrap_err();
    assert_eq!(
        e.kind,
        TextureErrorKind::Cycle { names: vec!["a".into(), "b".into(), "c".into(), "a".into()] }
    );
    assert_eq!(e.path, "c.texture");
    assert!(e.message.contains("`a` → `b` → `c` → `a`"), "{}", e.message);
    let e = lib_of(&[("self", t("self"))]).unwrap_err();
    assert_eq!(e.kind, TextureErrorKind::Cycle { names: vec!["self".into(), "self".into()] });
    // A name used twice is not a cycle.
    let shared = TextureDef::Mix(MixDef { a: "n".into(), b: "n".into(), by: "n".into() });
    let lib = lib_of(&[("m", shared), ("n", TextureDef::Noise(NoiseDef::default()))]).unwrap();
    assert_eq!(lib.len(), 2);
}

#[test]
fn bad_parameters_name_their_path() {
    let stripes = |s: StripesDef| TextureDef::Stripes(s);
    let cases: Vec<(TextureDef, &str, &str)> = vec![
        (stripes(StripesDef { period: 0.0, ..Default::default() }), "t.period", "> 0"),
        (stripes(StripesDef { period: f64::NAN, ..Default::default() }), "t.period", "> 0"),
        (stripes(StripesDef { width: 2.0, ..Default::default() }), "t.width", "at most `period`"),
        (stripes(StripesDef { colors: vec![], ..Default::default() }), "t.colors", "at least 1 colour"),
        (
            stripes(StripesDef { colors: vec![Color::linear(0.0, 1.5, 0.0)], ..Default::default() }),
            "t.colors[0]",
            "green channel is 1.5",
        ),
        (
            stripes(StripesDef {
                axis: Some(Axis::F),
                direction: Some([1.0, 0.0, 0.0]),
                ..Default::default()
            }),
            "t.direction",
            "not both",
        ),
        (
            stripes(StripesDef { direction: Some([0.0, 0.0, 0.0]), ..Default::default() }),
            "t.direction",
            "non-zero",
        ),
        (TextureDef::Checks(ChecksDef { colors: three(), ..Default::default() }), "t.colors", "exactly two"),
        (TextureDef::Fbm(FractalDef { octaves: 0, ..Default::default() }), "t.octaves", "1..=16"),
        (TextureDef::Fbm(FractalDef { octaves: 17, ..Default::default() }), "t.octaves", "1..=16"),
        (TextureDef::Fbm(FractalDef { gain: -0.5, ..Default::default() }), "t.gain", "> 0"),
        (TextureDef::Noise(NoiseDef { scale: Scale::PerAxis([1.0, -1.0, 1.0]) }), "t.scale[1]", "> 0"),
        (
            TextureDef::Granite(GraniteDef { thresholds: Some(vec![0.0]), ..Default::default() }),
            "t.thresholds",
            "3 colours need 2 thresholds",
        ),
        (
            TextureDef::Granite(GraniteDef { thresholds: Some(vec![0.2, 0.1]), ..Default::default() }),
            "t.thresholds[1]",
            "increase",
        ),
        (TextureDef::Cells(CellsDef { jitter: 2.0, ..Default::default() }), "t.jitter", "0..1"),
        (TextureDef::Cells(CellsDef { mortar: -0.1, ..Default::default() }), "t.mortar", ">= 0"),
        (TextureDef::Ramp(RampDef { stops: vec![], ..Default::default() }), "t.stops", "at least one stop"),
        (
            TextureDef::Ramp(RampDef {
                stops: vec![Stop { t: 1.0, color: Color::BLACK }, Stop { t: 0.0, color: Color::WHITE }],
                ..Default::default()
            }),
            "t.stops[1]",
            "in order of t",
        ),
        (TextureDef::Constant(ConstantDef { value: f64::INFINITY }), "t.value", "finite"),
        (TextureDef::Layers(LayersDef { stack: vec![] }), "t.stack", "at least one layer"),
        (
            TextureDef::Layers(LayersDef {
                stack: vec![Layer {
                    texture: 0.0.into(),
                    opacity: TextureDef::Fbm(FractalDef { octaves: 0, ..Default::default() }).into(),
                }],
            }),
            "t.stack[0].opacity.octaves",
            "1..=16",
        ),
        (
            TextureDef::Transform(TransformDef {
                texture: 1.0.into(),
                scale: Scale::Uniform(1.0),
                rotation: [0.0, f64::NAN, 0.0],
                offset: [0.0; 3],
            }),
            "t.rotation[1]",
            "finite",
        ),
        (
            TextureDef::Mix(MixDef {
                a: 0.0.into(),
                b: TextureDef::Onion(OnionDef { period: -1.0, ..Default::default() }).into(),
                by: 0.5.into(),
            }),
            "t.b.period",
            "> 0",
        ),
    ];
    for (def, path, message) in cases {
        let e = lib_of(&[("t", def.clone())]).unwrap_err();
        assert_eq!(e.path, path, "{def:?}: {e}");
        assert_eq!(e.kind, TextureErrorKind::Invalid);
        assert!(e.message.contains(message), "{path}: `{}` lacks `{message}`", e.message);
    }
}

#[test]
fn compile_inline_adds_nodes_and_resolves_names() {
    let mut lib = TextureLibrary::compile(&parse(EXAMPLE)).unwrap();
    let n = lib.len();
    assert_eq!(lib.compile_inline(&"grain".into(), "surface.bump").unwrap(), lib.id("grain").unwrap());
    assert_eq!(lib.len(), n);
    let r =
        TextureRef::from(TextureDef::Mix(MixDef { a: "slices".into(), b: "stone".into(), by: 0.0.into() }));
    let id = lib.compile_inline(&r, "surface.color").unwrap();
    assert_eq!(lib.len(), n + 2);
    let p = DVec3::new(0.3, 0.9, 0.1);
    assert_eq!(lib.color(id, p), lib.color(lib.id("slices").unwrap(), p));
    let c = lib.compile_inline(&0.25.into(), "surface.bump").unwrap();
    assert_eq!(lib.scalar(c, p), 0.25);
    // Errors carry the given path, and leave the library as it was.
    let bad =
        TextureRef::from(TextureDef::Mix(MixDef { a: "slices".into(), b: "stoen".into(), by: 0.0.into() }));
    let before = lib.len();
    let e = lib.compile_inline(&bad, "surface.color").unwrap_err();
    assert_eq!(e.path, "surface.color.b");
    assert_eq!(
        e.kind,
        TextureErrorKind::UnknownName { name: "stoen".into(), suggestion: Some("stone".into()) }
    );
    assert_eq!(lib.len(), before);
    // An empty library has no names to suggest.
    let e = TextureLibrary::default().compile_inline(&"x".into(), "surface.color").unwrap_err();
    assert!(e.message.contains("no textures are defined"), "{}", e.message);
}

#[test]
fn the_schema_lists_exactly_the_parameters_read() {
    let schema = serde_json::to_value(schemars::schema_for!(TextureDef)).unwrap();
    let variants = schema["oneOf"].as_array().expect("oneOf");
    assert_eq!(variants.len(), Kind::ALL.len());
    for v in variants {
        let props = v["properties"].as_object().unwrap();
        let name = props["type"]["const"].as_str().unwrap();
        let kind = Kind::ALL.into_iter().find(|k| k.name() == name).unwrap();
        let mut have: Vec<&str> = props.keys().map(String::as_str).filter(|k| *k != "type").collect();
        let mut want = kind.params().to_vec();
        have.sort_unstable();
        want.sort_unstable();
        assert_eq!(have, want, "{name}");
        assert_eq!(v["additionalProperties"], false, "{name}");
    }
}

// ---------------------------------------------------------------------------------------------
// In-betweening

#[test]
fn lerp_defs_interpolates_parameters() {
    let a = TextureDef::Stripes(StripesDef {
        period: 1.0,
        colors: vec![Color::BLACK, Color::WHITE],
        width: 0.0,
        ..Default::default()
    });
    let b = TextureDef::Stripes(StripesDef {
        period: 3.0,
        colors: vec![Color::WHITE, Color::grey(0.5)],
        width: 0.2,
        ..Default::default()
    });
    assert_eq!(lerp_defs(&a, &b, 0.0), Some(a.clone()));
    assert_eq!(lerp_defs(&a, &b, 1.0), Some(b.clone()));
    assert_eq!(
        lerp_defs(&a, &b, 0.5),
        Some(TextureDef::Stripes(StripesDef {
            period: 2.0,
            colors: vec![Color::grey(0.5), Color::grey(0.75)],
            width: 0.1,
            ..Default::default()
        }))
    );
    // Different types, lengths, axes, discrete choices: incompatible.
    assert_eq!(lerp_defs(&a, &TextureDef::Onion(OnionDef::default()), 0.5), None);
    let b3 = TextureDef::Stripes(StripesDef { colors: three(), ..Default::default() });
    assert_eq!(lerp_defs(&a, &b3, 0.5), None);
    let bh = TextureDef::Stripes(StripesDef { axis: Some(Axis::H), ..Default::default() });
    assert_eq!(lerp_defs(&a, &bh, 0.5), None);
    let f4 = TextureDef::Fbm(FractalDef::default());
    let f5 = TextureDef::Fbm(FractalDef { octaves: 5, ..Default::default() });
    assert_eq!(lerp_defs(&f4, &f5, 0.5), None);
    assert_eq!(lerp_defs(&a, &b, f64::NAN), None);
    // Scales: uniform with uniform stays uniform; with per-axis goes per-axis.
    let n1 = TextureDef::Noise(NoiseDef { scale: Scale::Uniform(1.0) });
    let n2 = TextureDef::Noise(NoiseDef { scale: Scale::Uniform(3.0) });
    let n3 = TextureDef::Noise(NoiseDef { scale: Scale::PerAxis([3.0, 5.0, 1.0]) });
    assert_eq!(lerp_defs(&n1, &n2, 0.5), Some(TextureDef::Noise(NoiseDef { scale: Scale::Uniform(2.0) })));
    assert_eq!(
        lerp_defs(&n1, &n3, 0.5),
        Some(TextureDef::Noise(NoiseDef { scale: Scale::PerAxis([2.0, 3.0, 1.0]) }))
    );
}

#[test]
fn lerp_defs_recurses_into_children() {
    let mix = |by: f64, c: f64, name: &str| {
        TextureDef::Mix(MixDef {
            a: name.into(),
            b: TextureDef::Solid(SolidDef { color: Color::grey(c) }).into(),
            by: by.into(),
        })
    };
    assert_eq!(lerp_defs(&mix(0.0, 0.2, "x"), &mix(1.0, 0.6, "x"), 0.25), Some(mix(0.25, 0.3, "x")));
    // Different names cannot be interpolated without inlining them.
    assert_eq!(lerp_defs(&mix(0.0, 0.2, "x"), &mix(1.0, 0.6, "y"), 0.5), None);
    let defs: BTreeMap<String, TextureDef> = [
        ("x".to_string(), TextureDef::Noise(NoiseDef { scale: Scale::Uniform(2.0) })),
        ("y".to_string(), TextureDef::Noise(NoiseDef { scale: Scale::Uniform(4.0) })),
    ]
    .into();
    let a = inline_names(&mix(0.0, 0.2, "x"), &defs, "").unwrap();
    let b = inline_names(&mix(1.0, 0.6, "y"), &defs, "").unwrap();
    let m = lerp_defs(&a, &b, 0.5).unwrap();
    let TextureDef::Mix(m) = m else { panic!() };
    assert_eq!(m.a, TextureDef::Noise(NoiseDef { scale: Scale::Uniform(3.0) }).into());
    // Layers and transforms too; the result compiles.
    let layers = |o: f64, s: f64| {
        TextureDef::Layers(LayersDef {
            stack: vec![Layer {
                texture: TextureDef::Transform(TransformDef {
                    texture: TextureDef::Checks(ChecksDef::default()).into(),
                    scale: Scale::Uniform(s),
                    rotation: [0.0, 0.0, 90.0 * o],
                    offset: [o; 3],
                })
                .into(),
                opacity: o.into(),
            }],
        })
    };
    let mid = lerp_defs(&layers(0.0, 1.0), &layers(1.0, 3.0), 0.5).unwrap();
    assert_eq!(mid, layers(0.5, 2.0));
    assert!(lib_of(&[("mid", mid)]).is_ok());
    // Cycles and unknown names are reported by inline_names.
    let cyclic: BTreeMap<String, TextureDef> = [("x".to_string(), mix(0.0, 0.0, "x"))].into();
    let e = inline_names(&mix(0.0, 0.0, "x"), &cyclic, "anim").unwrap_err();
    assert_eq!(e.kind, TextureErrorKind::Cycle { names: vec!["x".into(), "x".into()] });
    let e = inline_names(&mix(0.0, 0.0, "nope"), &cyclic, "anim").unwrap_err();
    assert_eq!(e.path, "anim.a");
}

// ---- issue 18: shared sub-trees, depth and size limits ------------------------------------

/// Every query of texture `name` of `lib` at `p` (filtered with `fp`), as bits.
fn all_queries(lib: &TextureLibrary, name: &str, p: DVec3, fp: &Footprint) -> Vec<u64> {
    let id = lib.id(name).unwrap();
    let (s, g) = lib.scalar_gradient(id, p);
    let (sf, gf) = lib.scalar_gradient_filtered(id, p, fp);
    let c = lib.color_f64(id, p);
    let cf = lib.color_filtered(id, p, fp);
    [c.x, c.y, c.z, lib.scalar(id, p), s, g.x, g.y, g.z, cf.x, cf.y, cf.z, lib.scalar_filtered(id, p, fp), sf]
        .into_iter()
        .chain([gf.x, gf.y, gf.z])
        .map(f64::to_bits)
        .collect()
}

/// A chain of `depth` textures `t1..`, each a node of `make(previous)` over `t0`.
fn chain(depth: usize, t0: TextureDef, make: impl Fn(&str) -> TextureDef) -> BTreeMap<String, TextureDef> {
    let mut defs = BTreeMap::from([("t0".to_string(), t0)]);
    for i in 1..=depth {
        defs.insert(format!("t{i}"), make(&format!("t{}", i - 1)));
    }
    defs
}

/// Finding 1: a chain of `mix`es of the previous texture with itself, 48 deep, would cost
/// 2⁴⁸ evaluations per point without sharing; it evaluates at once, in every query (plain,
/// gradient, filtered), and bit for bit what the same tree written out without sharing gives.
#[test]
fn shared_texture_subtrees_are_evaluated_once_per_point() {
    let stripes =
        || parse("[textures.s]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.3\n").remove("s").unwrap();
    let noise = || TextureDef::Noise(NoiseDef::default());
    let mix = |n: &str| TextureDef::Mix(MixDef { a: n.into(), b: n.into(), by: "w".into() });
    let mut defs = chain(48, stripes(), mix);
    defs.insert("w".into(), noise());
    let lib = TextureLibrary::compile(&defs).unwrap();
    // The same chain, 6 deep, with every reference an inline copy (no sharing): the values agree.
    let mut copy = TextureRef::Inline(Box::new(stripes()));
    for _ in 0..6 {
        copy = TextureDef::Mix(MixDef { a: copy.clone(), b: copy, by: noise().into() }).into();
    }
    let TextureRef::Inline(copy) = copy else { unreachable!() };
    let unshared = TextureLibrary::compile(&BTreeMap::from([("t6".to_string(), *copy)])).unwrap();
    let fp = Footprint { du: DVec3::new(0.05, 0.01, 0.0), dv: DVec3::new(0.0, 0.04, 0.02) };
    for i in 0..50 {
        let p = DVec3::new(i as f64 * 0.37 - 9.0, (i as f64 * 0.61).sin() * 3.0, i as f64 * 0.11);
        assert_eq!(all_queries(&lib, "t6", p, &fp), all_queries(&unshared, "t6", p, &fp), "at {p}");
        // A mix of a texture with itself is that texture, at every depth.
        assert_eq!(all_queries(&lib, "t48", p, &fp)[..4], all_queries(&lib, "t0", p, &fp)[..4]);
    }
    // A chain of ramps reads its input once per filtered gradient (it read it twice: 2^depth).
    let ramp = |n: &str| TextureDef::Ramp(RampDef { input: n.into(), ..RampDef::default() });
    let lib = TextureLibrary::compile(&chain(200, noise(), ramp)).unwrap();
    let id = lib.id("t200").unwrap();
    assert!(lib.scalar_gradient_filtered(id, DVec3::splat(0.3), &fp).0.is_finite());
}

/// Finding 1: where sharing cannot help (each level uses the previous one at two different
/// points), the tree's cost is bounded at compile time with an error naming the texture.
#[test]
fn costly_texture_trees_are_refused_at_compile_time() {
    let t = |n: &str| {
        TextureDef::Transform(TransformDef {
            texture: n.into(),
            scale: Scale::default(),
            rotation: [0.0, 0.0, 10.0],
            offset: [0.0; 3],
        })
    };
    let doubling = |n: &str| TextureDef::Mix(MixDef { a: n.into(), b: t(n).into(), by: 0.5.into() });
    let e =
        TextureLibrary::compile(&chain(20, TextureDef::Noise(NoiseDef::default()), doubling)).unwrap_err();
    assert_eq!(e.kind, TextureErrorKind::Invalid);
    assert!(e.message.contains("node evaluations per point, the limit is 10000"), "{}", e.message);
    // 11 levels cost 2¹³ − 3 = 8189 evaluations: allowed.
    assert!(TextureLibrary::compile(&chain(11, TextureDef::Noise(NoiseDef::default()), doubling)).is_ok());
}

/// Finding 8: a chain of thousands of named textures (unused) is refused with the depth limit,
/// not a stack overflow — even on a thread with a small stack.
#[test]
fn deep_texture_chains_are_refused_without_recursion() {
    let t = |n: &str| {
        TextureDef::Transform(TransformDef {
            texture: n.into(),
            scale: Scale::default(),
            rotation: [0.0; 3],
            offset: [0.0; 3],
        })
    };
    let defs = chain(30_000, TextureDef::Noise(NoiseDef::default()), t);
    let e = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || TextureLibrary::compile(&defs).unwrap_err())
        .unwrap()
        .join()
        .unwrap();
    assert!(e.message.contains("more than 256 levels deep"), "{}", e.message);
    assert!(e.path.starts_with('t'), "{}", e.path);
    // 256 levels are allowed, and evaluate on the same small stack.
    let defs = chain(255, TextureDef::Noise(NoiseDef::default()), t);
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let lib = TextureLibrary::compile(&defs).unwrap();
            let id = lib.id("t255").unwrap();
            let fp = Footprint { du: DVec3::X * 0.01, dv: DVec3::Y * 0.01 };
            assert!(lib.color_filtered(id, DVec3::splat(0.2), &fp).is_finite());
            assert!(lib.scalar_gradient(id, DVec3::splat(0.2)).0.is_finite());
        })
        .unwrap()
        .join()
        .unwrap();
    let deeper = chain(256, TextureDef::Noise(NoiseDef::default()), t);
    assert!(TextureLibrary::compile(&deeper).is_err());
    // Nesting inline nodes counts the same.
    let mut inline: TextureRef = TextureDef::Noise(NoiseDef::default()).into();
    for _ in 0..300 {
        let TextureDef::Transform(mut tr) = t("x") else { unreachable!() };
        tr.texture = inline;
        inline = TextureDef::Transform(tr).into();
    }
    let e = TextureLibrary::default().compile_inline(&inline, "surface.color").unwrap_err();
    assert!(e.message.contains("more than 256 levels deep"), "{}", e.message);
    assert!(e.path.starts_with("surface.color.texture.texture"), "{}", e.path);
}

/// Finding 8: a reference cycle of 100 000 names is reported as the cycle (its first and last
/// names, the count between), not a stack overflow.
#[test]
fn long_reference_cycles_are_reported_as_cycles() {
    let n = 100_000;
    let defs: BTreeMap<String, TextureDef> = (0..n)
        .map(|i| {
            let next = format!("y{}", (i + 1) % n);
            (
                format!("y{i}"),
                TextureDef::Mix(MixDef { a: 0.0.into(), b: next.as_str().into(), by: 0.5.into() }),
            )
        })
        .collect();
    let e = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || TextureLibrary::compile(&defs).unwrap_err())
        .unwrap()
        .join()
        .unwrap();
    let TextureErrorKind::Cycle { names } = &e.kind else { panic!("{e:?}") };
    assert_eq!(names.len(), n + 1);
    assert_eq!(names.first(), names.last());
    assert!(e.message.contains("more) …") && e.message.len() < 400, "{}", e.message);
    assert!(e.path.ends_with(".b"), "{}", e.path);
}
