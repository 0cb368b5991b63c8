//! Renders a 128×128 PNG swatch of each example texture of `docs/textures.md` into a directory:
//!
//! ```text
//! cargo run -p softex --release --example texture_swatches -- docs/images/textures
//! ```
//!
//! Each swatch is the plane `c = 0.3`, `f` and `h` from -1 to 1 (h up), 3×3 samples per pixel.
//! Colour textures are shown as they are; `noise`, `fbm` and `coordinate` (signed scalars) as
//! the grey `0.5 + 0.5·s`. The `bumps*` swatches shade the plane (normal +c, `J = I`) with a light from
//! the upper left, their normals perturbed by the height or angle textures.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use softex::texture::color::linear_to_srgb8;
use softex::texture::{lerp_defs, TextureDef, TextureId, TextureLibrary};

/// The textures shown: the contents of a scene's `[textures]` table (`[slices]` here is
/// `[textures.slices]` in a scene file).
const LIBRARY: &str = r##"
[solid]
type = "solid"
color = "#3a6ea5"

[slices]                    # the paper's Figure 3
type = "stripes"
axis = "h"
period = 0.4
colors = ["#d9482b", "#f2e3c6", "#3a6ea5"]
width = 0.02

[diagonal]
type = "stripes"
direction = [1, 1, 0]
period = 0.25
colors = ["#1d3557", "#f1faee"]
width = 0.05

[checks]
type = "checks"
size = 0.5
colors = ["#222222", "#e8e8e8"]
width = 0.01

[wood]
type = "rings"
axis = "h"
period = 0.12
colors = ["#c8925a", "#8b5a2b"]
width = 0.1
amount = 0.08
scale = [3, 0.5, 3]
octaves = 3

[wood_grain]                # the wood rings seen from their end
type = "transform"
texture = "wood"
rotation = [90, 0, 0]

[constant]
type = "constant"
value = 0.6

[onion]
type = "onion"
period = 0.2
colors = ["#264653", "#2a9d8f", "#e9c46a", "#f4a261", "#e76f51"]
width = 0.02

[marble]
type = "marble"
direction = [1, 0.4, 0]
period = 1.0
amount = 1.2
scale = 1.2
octaves = 5

[granite]
type = "granite"
scale = 24
octaves = 2
colors = ["#d9cfc7", "#b59c90", "#6f6660", "#161414"]
thresholds = [-0.1, 0.1, 0.25]

[concrete]                  # the paper's motivating example: small stones in mortar
type = "cells"
scale = 8
mortar = 0.15
width = 0.05
seed = 1

[cells_f1]
type = "cells"
output = "f1"
scale = 5

[cells_f2_minus_f1]
type = "cells"
output = "f2_minus_f1"
scale = 5

[ramp]                      # fbm through colour stops
type = "ramp"
input = { type = "fbm", scale = 2.5, octaves = 5 }
stops = [[-0.5, "#08306b"], [0.0, "#6baed6"], [0.08, "#f7e8b0"], [0.2, "#41ab5d"], [0.45, "#ffffff"]]

[noise]
type = "noise"
scale = 4

[fbm]
type = "fbm"
scale = 3
octaves = 6

[turbulence]
type = "turbulence"
scale = 3
octaves = 6

[coordinate]
type = "coordinate"
axis = "f"

[stone]                     # the mix of the brief's example
type = "mix"
a = "slices"
b = { type = "solid", color = [0.2, 0.2, 0.2] }
by = "grain"

[grain]
type = "turbulence"
scale = 6.0
octaves = 4

[layers]
type = "layers"
stack = [
    { texture = "wood_grain" },
    { texture = { type = "solid", color = "#2f6f4e" }, opacity = { type = "ramp", input = { type = "fbm", scale = 3 }, stops = [[0.05, [0, 0, 0]], [0.15, [0.9, 0.9, 0.9]]] } },
    { texture = "slices", opacity = { type = "onion", period = 0.9, colors = [[0, 0, 0], [0.6, 0.6, 0.6]], width = 0.05 } },
]

[transform]                 # the checks, scaled 2 (features half as large) and turned 30°
type = "transform"
texture = "checks"
scale = 2
rotation = [0, 0, 30]

[bump_height]               # for the bumps swatch (Figure 6)
type = "fbm"
scale = 5
octaves = 4

[concrete_height]           # stones raised above the mortar (Figure 7)
type = "ramp"
input = { type = "cells", output = "f2_minus_f1", scale = 8, seed = 1 }
stops = [[0.1, [0, 0, 0]], [0.35, [1, 1, 1]]]

[alpha]                     # the paper's angular bumps: α and β (radians)
type = "noise"
scale = 6

[beta]
type = "transform"
texture = "alpha"
offset = [17.3, 5.1, 2.7]
"##;

/// The in-betweening swatch: halfway between two stripe textures.
const TWEEN_A: &str = r##"
type = "stripes"
axis = "h"
period = 0.4
colors = ["#d9482b", "#f2e3c6", "#3a6ea5"]
width = 0.02
"##;
const TWEEN_B: &str = r##"
type = "stripes"
axis = "h"
period = 0.15
colors = ["#1d3557", "#a8dadc", "#e63946"]
width = 0.02
"##;

const SIZE: usize = 128;
const SUB: usize = 3;

enum Shade {
    Color(TextureId),
    Signed(TextureId),
    Blinn { base: TextureId, height: TextureId, strength: f64 },
    Angular { base: TextureId, alpha: TextureId, beta: TextureId, strength: f64 },
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir =
        std::env::args_os().nth(1).map(PathBuf::from).ok_or("usage: texture_swatches <output directory>")?;
    std::fs::create_dir_all(&dir)?;
    let defs: BTreeMap<String, TextureDef> = toml::from_str(LIBRARY)?;
    let mut lib = TextureLibrary::compile(&defs)?;
    let id = |name: &str| lib.id(name).ok_or(format!("no texture `{name}`"));
    let mut swatches: Vec<(String, Shade)> = Vec::new();
    for (name, def) in &defs {
        if ["grain", "bump_height", "concrete_height", "alpha", "beta"].contains(&name.as_str()) {
            continue;
        }
        let shade = match def {
            TextureDef::Noise(_) | TextureDef::Fbm(_) | TextureDef::Coordinate(_) => Shade::Signed(id(name)?),
            _ => Shade::Color(id(name)?),
        };
        swatches.push((name.clone(), shade));
    }
    let bumps = Shade::Blinn { base: id("solid")?, height: id("bump_height")?, strength: 0.06 };
    swatches.push(("bumps".into(), bumps));
    let concrete = Shade::Blinn { base: id("concrete")?, height: id("concrete_height")?, strength: 0.01 };
    swatches.push(("bumps_concrete".into(), concrete));
    let angular =
        Shade::Angular { base: id("slices")?, alpha: id("alpha")?, beta: id("beta")?, strength: 0.7 };
    swatches.push(("bumps_angular".into(), angular));
    let a: TextureDef = toml::from_str(TWEEN_A)?;
    let b: TextureDef = toml::from_str(TWEEN_B)?;
    let mid = lerp_defs(&a, &b, 0.5).ok_or("the two stripes interpolate")?;
    let tween = lib.compile_inline(&mid.into(), "tween")?;
    swatches.push(("lerp_stripes".into(), Shade::Color(tween)));

    for (name, shade) in &swatches {
        let path = dir.join(format!("{name}.png"));
        write_png(&path, &render(&lib, shade))?;
        println!("{}", path.display());
    }
    Ok(())
}

fn render(lib: &TextureLibrary, shade: &Shade) -> Vec<u8> {
    let light = DVec3::new(-0.5, 0.6, 0.8).normalize();
    let mut out = Vec::with_capacity(SIZE * SIZE * 3);
    for j in 0..SIZE {
        for i in 0..SIZE {
            let mut sum = DVec3::ZERO;
            for sj in 0..SUB {
                for si in 0..SUB {
                    let x = (i as f64 + (si as f64 + 0.5) / SUB as f64) / SIZE as f64;
                    let y = (j as f64 + (sj as f64 + 0.5) / SUB as f64) / SIZE as f64;
                    let p = DVec3::new(2.0 * x - 1.0, 1.0 - 2.0 * y, 0.3);
                    sum += sample(lib, shade, p, light);
                }
            }
            let c = sum / (SUB * SUB) as f64;
            out.extend([c.x, c.y, c.z].map(linear_to_srgb8));
        }
    }
    out
}

fn sample(lib: &TextureLibrary, shade: &Shade, p: DVec3, light: DVec3) -> DVec3 {
    let lit = |base: DVec3, n: DVec3| base * (0.2 + 0.8 * n.dot(light).max(0.0));
    match *shade {
        Shade::Color(id) => lib.color_f64(id, p),
        Shade::Signed(id) => DVec3::splat((0.5 + 0.5 * lib.scalar(id, p)).clamp(0.0, 1.0)),
        Shade::Blinn { base, height, strength } => {
            let n = lib.bump_blinn(height, p, DVec3::Z, DMat3::IDENTITY, strength);
            lit(lib.color_f64(base, p), n)
        }
        Shade::Angular { base, alpha, beta, strength } => {
            let n = lib.bump_angular(alpha, beta, p, DVec3::Z, DMat3::IDENTITY, strength);
            lit(lib.color_f64(base, p), n)
        }
    }
}

fn write_png(path: &Path, rgb: &[u8]) -> Result<(), Box<dyn std::error::Error>> {
    let mut enc = png::Encoder::new(BufWriter::new(File::create(path)?), SIZE as u32, SIZE as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(png::Compression::High);
    let mut w = enc.write_header()?;
    w.write_image_data(rgb)?;
    w.finish()?;
    Ok(())
}
