//! `cells`: Worley / Voronoi cells.

use glam::DVec3;
use schemars::JsonSchema;
use serde::de;
use serde::{Deserialize, Serialize};

use super::{
    color, colors, filter, grey, hex, is_default_scale, join, luminance, noise, non_negative, one, same,
    scale, unit, Bag, Color, Compiler, Eval, Footprint, Lerp, NodeDef, Scale, TextureError, TextureLibrary,
};

/// `cells`: Worley noise of `scale · p` (one jittered feature point per unit cell).
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CellsDef {
    /// Cells per texture unit. Default 1.
    #[serde(default, skip_serializing_if = "is_default_scale")]
    pub scale: Scale,
    /// How far feature points stray from cell centres (0..=1; 0 = a cubic lattice). Default 1.
    #[serde(default = "one")]
    #[schemars(range(min = 0.0, max = 1.0))]
    pub jitter: f64,
    /// `"f1"`, `"f2"`, `"f2_minus_f1"` (scalars, in cell units) or `"id"` (a colour per cell).
    /// Default `"id"`.
    #[serde(default)]
    pub output: CellsOutput,
    /// `id`: the palette each cell's colour is drawn from. Default
    /// `["#a8988a", "#8a8580", "#c2b49c", "#9c7a64", "#6e6e74"]`.
    #[serde(default = "stone_colors")]
    #[schemars(length(min = 1))]
    pub colors: Vec<Color>,
    /// `id`: mortar where `F2 − F1 < mortar` (cell units, ≥ 0). Default 0 (no mortar).
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub mortar: f64,
    /// `id`: the mortar colour. Default `"#958f86"`.
    #[serde(default = "mortar_grey")]
    pub mortar_color: Color,
    /// `id`: the stone/mortar blend width in `F2 − F1` (cell units, ≥ 0). Default 0.
    #[serde(default)]
    #[schemars(range(min = 0.0))]
    pub width: f64,
    /// Seed of the feature points and colours (0..=4294967295). Default 0.
    #[serde(default)]
    pub seed: u32,
}

/// What a `cells` node outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
pub enum CellsOutput {
    /// Distance to the nearest feature point (scalar).
    #[serde(rename = "f1")]
    F1,
    /// Distance to the second nearest (scalar).
    #[serde(rename = "f2")]
    F2,
    /// `F2 − F1`: 0 on cell borders (scalar).
    #[serde(rename = "f2_minus_f1")]
    F2MinusF1,
    /// A colour per cell, drawn from `colors`, with `mortar` between (colour).
    #[default]
    #[serde(rename = "id")]
    Id,
}

/// Default `cells` palette.
const STONE_COLORS: [&str; 5] = ["#a8988a", "#8a8580", "#c2b49c", "#9c7a64", "#6e6e74"];
/// Default `cells` mortar colour.
const MORTAR_COLOR: &str = "#958f86";
fn stone_colors() -> Vec<Color> {
    STONE_COLORS.map(hex).to_vec()
}
fn mortar_grey() -> Color {
    hex(MORTAR_COLOR)
}

impl Default for CellsDef {
    fn default() -> Self {
        CellsDef {
            scale: Scale::default(),
            jitter: 1.0,
            output: CellsOutput::Id,
            colors: stone_colors(),
            mortar: 0.0,
            mortar_color: mortar_grey(),
            width: 0.0,
            seed: 0,
        }
    }
}

impl NodeDef for CellsDef {
    const PARAMS: &'static [&'static str] =
        &["scale", "jitter", "output", "colors", "mortar", "mortar_color", "width", "seed"];
    type Node = Cells;
    fn from_bag<E: de::Error>(b: Bag) -> Result<Self, E> {
        let d = CellsDef::default();
        Ok(CellsDef {
            scale: b.scale.unwrap_or(d.scale),
            jitter: b.jitter.map_or(d.jitter, |v| v.0),
            output: b.output.unwrap_or(d.output),
            colors: b.colors.unwrap_or(d.colors),
            mortar: b.mortar.map_or(d.mortar, |v| v.0),
            mortar_color: b.mortar_color.unwrap_or(d.mortar_color),
            width: b.width.map_or(d.width, |v| v.0),
            seed: b.seed.map_or(d.seed, |s| s.0),
        })
    }
    fn compile(&self, _: &mut Compiler, path: &str) -> Result<Cells, TextureError> {
        let jitter = unit(self.jitter, &join(path, "jitter"))?;
        let mut cells = Cells {
            scale: scale(self.scale, &join(path, "scale"))?,
            jitter,
            output: self.output,
            colors: colors(&self.colors, &join(path, "colors"), 1)?,
            mortar: non_negative(self.mortar, &join(path, "mortar"))?,
            mortar_color: color(&self.mortar_color, &join(path, "mortar_color"))?,
            width: non_negative(self.width, &join(path, "width"))?,
            seed: self.seed,
        };
        cells.colors = cells.with_means();
        Ok(cells)
    }
    fn lerp(&self, y: &Self, l: Lerp) -> Option<Self> {
        Some(CellsDef {
            scale: l.scale(self.scale, y.scale),
            jitter: l.num(self.jitter, y.jitter),
            output: same(self.output, y.output)?,
            colors: l.colors(&self.colors, &y.colors)?,
            mortar: l.num(self.mortar, y.mortar),
            mortar_color: l.color(self.mortar_color, y.mortar_color),
            width: l.num(self.width, y.width),
            seed: same(self.seed, y.seed)?,
        })
    }
}

/// Compiled `cells`.
#[derive(Debug, Clone)]
pub(crate) struct Cells {
    scale: DVec3,
    jitter: f64,
    output: CellsOutput,
    colors: Box<[DVec3]>,
    mortar: f64,
    mortar_color: DVec3,
    width: f64,
    seed: u32,
}

impl Eval for Cells {
    #[inline]
    fn color(&self, _: &TextureLibrary, p: DVec3) -> DVec3 {
        let w = noise::worley(self.scale * p, self.jitter, self.seed);
        match self.output {
            CellsOutput::Id => {
                let stones = self.stones();
                let k = ((u64::from(w.id) * stones.len() as u64) >> 32) as usize;
                let stone = stones[k];
                let e = w.f2 - w.f1;
                let m = if self.width > 0.0 {
                    1.0 - ((e - self.mortar) / self.width).clamp(0.0, 1.0)
                } else if e < self.mortar {
                    1.0
                } else {
                    0.0
                };
                stone.lerp(self.mortar_color, m)
            }
            _ => grey(cells_scalar(self.output, w)),
        }
    }
    #[inline]
    fn scalar(&self, lib: &TextureLibrary, p: DVec3) -> f64 {
        if self.output == CellsOutput::Id {
            luminance(self.color(lib, p))
        } else {
            cells_scalar(self.output, noise::worley(self.scale * p, self.jitter, self.seed))
        }
    }
    /// A colour per cell with neither mortar nor a blend width jumps from stone to stone:
    /// the filtered form keeps the border sharp.
    #[inline]
    fn filters_exactly(&self, _: &TextureLibrary, _: &[bool]) -> bool {
        !(self.output == CellsOutput::Id && self.mortar == 0.0 && self.width == 0.0)
    }
    /// The mortar's edge as a ramp across `F2 − F1`'s spread over the footprint (its gradient
    /// is about 2 across a border), the whole faded to the node's mean colour (scalar) as cells
    /// shrink past the Nyquist limit ([`filter::detail_weight`] of the footprint in cells).
    /// Borders between stones without mortar stay sharp: the renderers supersample them.
    #[inline]
    fn color_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> DVec3 {
        if fp.is_zero() {
            return self.color(lib, p);
        }
        let size = fp.size(self.scale);
        let fade = filter::detail_weight(size);
        let (mean, _) = self.means();
        if fade == 0.0 {
            return mean;
        }
        let c = match self.output {
            CellsOutput::Id => {
                let w = noise::worley(self.scale * p, self.jitter, self.seed);
                let stones = self.stones();
                let k = ((u64::from(w.id) * stones.len() as u64) >> 32) as usize;
                let width = filter::combined(self.width, 2.0 * size);
                let m = 1.0 - filter::box_step(w.f2 - w.f1 - self.mortar - 0.5 * self.width, width);
                let m = if self.mortar > 0.0 || self.width > 0.0 { m } else { 0.0 };
                stones[k].lerp(self.mortar_color, m)
            }
            _ => grey(cells_scalar(self.output, noise::worley(self.scale * p, self.jitter, self.seed))),
        };
        mean.lerp(c, fade)
    }
    #[inline]
    fn scalar_filtered(&self, lib: &TextureLibrary, p: DVec3, fp: &Footprint) -> f64 {
        if fp.is_zero() {
            return self.scalar(lib, p);
        }
        if self.output == CellsOutput::Id {
            return luminance(self.color_filtered(lib, p, fp));
        }
        let fade = filter::detail_weight(fp.size(self.scale));
        let (_, mean) = self.means();
        if fade == 0.0 {
            return mean;
        }
        let v = cells_scalar(self.output, noise::worley(self.scale * p, self.jitter, self.seed));
        mean + fade * (v - mean)
    }
}

impl Cells {
    /// The stone colours (the compiled `colors` without the two entries [`Cells::with_means`]
    /// appends).
    #[inline]
    fn stones(&self) -> &[DVec3] {
        &self.colors[..self.colors.len() - 2]
    }

    /// The mean colour and the mean scalar, stored after the stones.
    #[inline]
    fn means(&self) -> (DVec3, f64) {
        let n = self.colors.len();
        (self.colors[n - 2], self.colors[n - 1].x)
    }

    /// `colors` (the stones only) with the node's mean colour and mean scalar appended:
    /// averages over a fixed 16³ lattice of points spread across 8³ cells (kept with the
    /// colours to keep the node small).
    fn with_means(&self) -> Box<[DVec3]> {
        let probe =
            Cells { colors: self.colors.iter().copied().chain([DVec3::ZERO; 2]).collect(), ..self.clone() };
        let lib = TextureLibrary::default();
        let (mut c, mut s) = (DVec3::ZERO, 0.0);
        const N: usize = 16;
        for i in 0..N * N * N {
            let q = DVec3::new((i % N) as f64, ((i / N) % N) as f64, (i / (N * N)) as f64) * (8.0 / N as f64)
                + DVec3::new(0.237, 0.419, 0.113);
            let p = q / self.scale;
            c += probe.color(&lib, p);
            s += probe.scalar(&lib, p);
        }
        let n = (N * N * N) as f64;
        self.colors.iter().copied().chain([c / n, DVec3::new(s / n, 0.0, 0.0)]).collect()
    }
}

fn cells_scalar(output: CellsOutput, w: noise::Worley) -> f64 {
    match output {
        CellsOutput::F1 => w.f1,
        CellsOutput::F2 => w.f2,
        CellsOutput::F2MinusF1 | CellsOutput::Id => w.f2 - w.f1,
    }
}
