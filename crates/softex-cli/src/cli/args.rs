//! The arguments several commands share — the scene and its time ([`SceneArgs`]), the render
//! options ([`ImageArgs`]), the summary format ([`SummaryFormat`]) — and every value parser,
//! defined once (clap reports their errors as usage errors, exit status 2).

use std::path::PathBuf;

use softex::{RenderOverrides, RendererKind, TextureFilter};

/// A scene file, as it is at one time (check, eval, mesh, render).
#[derive(clap::Args)]
pub struct SceneArgs {
    /// Scene file (.toml, or .json); the built-in default scene (two droplets merging, the
    /// paper's Figure 3) when omitted.
    pub scene: Option<PathBuf>,
    /// Scene time in seconds: the scene as its animation has it then (tracks hold their first
    /// and last values outside the animation; a still scene is the same at every time).
    #[arg(long, value_name = "T", default_value_t = 0.0, value_parser = parse_time, allow_hyphen_values = true)]
    pub time: f64,
}

/// How to render one image: the options `softex render` and `softex animate` share.
#[derive(clap::Args)]
pub struct ImageArgs {
    /// Image size, e.g. 1920x1080 (default: the scene's `[render]`, else 640x480).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    // The help text is built from `RendererKind`, where the sample counts are defined.
    #[arg(long, value_name = "N", value_parser = parse_samples, help = samples_help())]
    pub samples: Option<u32>,
    /// Polygonizer cell size (world units; rasterizer only); default: from the pixel size at the
    /// object and the smallest key's curvature, so that silhouettes stay within 0.1 pixel of
    /// the true surface (1 to 6 pixels per cell, at most the polygonizer's own default).
    #[arg(long, value_name = "S", value_parser = parse_cell, allow_hyphen_values = true)]
    pub cell: Option<f64>,
    /// Raise (or lower) the polygonizer's cap on triangles (default 20 000 000; rasterizer).
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub max_triangles: Option<u64>,
    /// Raise (or lower) the polygonizer's cap on lattice cells sampled (default 50 000 000;
    /// rasterizer).
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub max_cells: Option<u64>,
    /// Mesh the whole surface, not only the part the camera can see (rasterizer). The image is
    /// the same either way; this is slower, and is there to check that claim and to time it.
    #[arg(long)]
    pub no_visibility_culling: bool,
    /// Also skip the parts of the surface hidden behind solid parts nearer the eye
    /// (rasterizer; the image is the same; experimental: not yet faster on the benchmarks).
    #[arg(long)]
    pub occlusion_culling: bool,
    // The help text and the accepted names come from `RendererKind`.
    #[arg(long, value_name = "NAME", value_parser = parse_renderer, help = renderer_help())]
    pub renderer: Option<RendererKind>,
    /// Hard shadows from every light (ray tracer only; default: the scene's `[render]
    /// shadows`, else off).
    #[arg(long)]
    pub shadows: bool,
    /// Ray tracer's adaptive antialiasing: a pixel is supersampled where its centre sample and
    /// a 4-neighbour's differ by more than T (sum of |difference| over sRGB R, G, B and
    /// alpha), or its centre ray passes within a pixel of the surface: four corner samples
    /// first; where those disagree, the samples on the middle row and column, then the rest of
    /// each quarter of the pixel whose corners still disagree. 0 gives every pixel all N
    /// samples. Default 0.1 (POV-Ray's +A default is 0.3).
    #[arg(long, value_name = "T", value_parser = parse_threshold, allow_hyphen_values = true)]
    pub aa_threshold: Option<f32>,
    /// Texture filtering, in both renderers: `box` (antialiased: every texture averaged over
    /// the pixel's footprint in <f,h,c>, bumps from the filtered heights; docs/textures.md) or
    /// `none` (the paper's exact look: each texture read at one <f,h,c>). Default: the scene's
    /// `[render] texture_filter`, else box.
    #[arg(long, value_name = "NAME", value_parser = parse_texture_filter)]
    pub texture_filter: Option<TextureFilter>,
}

impl ImageArgs {
    /// The flags as overrides of a scene's `[render]` settings.
    pub fn overrides(&self) -> RenderOverrides {
        let mut o = RenderOverrides::NONE;
        o.size = self.size;
        o.samples = self.samples;
        o.renderer = self.renderer;
        o.cell = self.cell;
        o.max_triangles = self.max_triangles;
        o.max_cells = self.max_cells;
        o.visibility_culling = self.no_visibility_culling.then_some(false);
        o.occlusion_culling = self.occlusion_culling.then_some(true);
        o.shadows = self.shadows.then_some(true);
        o.aa_threshold = self.aa_threshold;
        o.texture_filter = self.texture_filter;
        o
    }
}

/// `--summary`: how a command reports what it did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum SummaryFormat {
    /// One line for people, on standard error.
    #[default]
    Human,
    /// One JSON object on one line, on standard output (and no human line).
    Json,
}

/// `--size`: `WIDTHxHEIGHT` (`x`, `X` or `×`), each side 1 to [`softex::MAX_IMAGE_SIDE`].
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("`{s}` is not a size: write WIDTHxHEIGHT, e.g. 1920x1080"))?;
    let side = |v: &str| -> Result<u32, String> {
        let n: u32 =
            v.trim().parse().map_err(|_| format!("`{v}` in `{s}` is not a whole number of pixels"))?;
        if n == 0 || n > softex::MAX_IMAGE_SIDE {
            return Err(format!("each side must be 1 to {} pixels, got {n}", softex::MAX_IMAGE_SIDE));
        }
        Ok(n)
    };
    Ok((side(w)?, side(h)?))
}

/// `--samples`: a count some renderer takes (checked against the one chosen later).
pub fn parse_samples(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(n) if RendererKind::ALL.iter().any(|k| k.supports_samples(n)) => Ok(n),
        _ => Err(format!(
            "`{s}`: the rasterizer takes {} sub-samples per pixel; the ray tracer {}",
            RendererKind::Raster.describe_samples(),
            RendererKind::Raytrace.describe_samples()
        )),
    }
}

/// `--samples`' help: the counts each renderer takes.
fn samples_help() -> String {
    format!(
        "Sub-samples per pixel: the rasterizer takes {} (regular n×n grids); the ray tracer {} \
         (correlated multi-jittered rays). Default: the scene's `[render]`, else 16",
        RendererKind::Raster.describe_samples(),
        RendererKind::Raytrace.describe_samples()
    )
}

/// `--renderer`'s help: every renderer and what it is.
fn renderer_help() -> String {
    let each: Vec<String> =
        RendererKind::ALL.iter().map(|k| format!("`{}` ({})", k.name(), k.describe())).collect();
    format!("Renderer: {}. Default: the scene's `[render] renderer`, else raster", each.join(" or "))
}

/// `--renderer`: one of [`RendererKind::ALL`] by name.
pub fn parse_renderer(s: &str) -> Result<RendererKind, String> {
    RendererKind::from_name(s.trim()).ok_or_else(|| {
        let names: Vec<String> = RendererKind::ALL.iter().map(|k| format!("`{}`", k.name())).collect();
        format!("`{s}` is not a renderer: use {}", names.join(" or "))
    })
}

/// `--texture-filter`: one of [`TextureFilter::ALL`] by name.
pub fn parse_texture_filter(s: &str) -> Result<TextureFilter, String> {
    TextureFilter::ALL.into_iter().find(|f| f.name() == s.trim()).ok_or_else(|| {
        let names: Vec<String> = TextureFilter::ALL.iter().map(|f| format!("`{}`", f.name())).collect();
        format!("`{s}` is not a texture filter: use {}", names.join(" or "))
    })
}

/// `--aa-threshold`: a finite number ≥ 0.
pub fn parse_threshold(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("the antialiasing threshold must be a finite number >= 0, got {s}")),
    }
}

/// `--cell`: a finite number > 0.
pub fn parse_cell(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("the cell size must be a finite number > 0, got {s}")),
    }
}

/// `--time`: a finite number of seconds.
pub fn parse_time(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("the time must be a finite number of seconds, got {s}")),
    }
}

/// `--max-triangles`, `--max-cells`: a whole number ≥ 1.
pub fn parse_count(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(0) => Err("must be at least 1".to_string()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{s}` is not a whole number ≥ 1 (at most {})", u64::MAX)),
    }
}

/// `--fps`: a finite number > 0.
pub fn parse_fps(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("the frame rate must be a finite number of frames per second > 0, got {s}")),
    }
}

/// `--frames`: `A..B` (inclusive) or `N`.
pub fn parse_frames(s: &str) -> Result<(u64, u64), String> {
    let number = |v: &str| -> Result<u64, String> {
        v.trim().parse::<u64>().map_err(|_| {
            format!("`{s}` is not a frame range: write A..B (frames A through B, numbered from 0) or N")
        })
    };
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (number(a)?, number(b)?);
            if a > b {
                return Err(format!("`{s}` is empty: in A..B, A must not exceed B"));
            }
            Ok((a, b))
        }
        None => number(s).map(|n| (n, n)),
    }
}

/// `--shard`: `K/N` with 1 ≤ K ≤ N.
pub fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("`{s}` is not a shard: write K/N with 1 ≤ K ≤ N, e.g. 2/4 (the second of four)");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n) = (k.trim().parse::<u64>().map_err(|_| bad())?, n.trim().parse::<u64>().map_err(|_| bad())?);
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges() {
        assert_eq!(parse_frames("1..3"), Ok((1, 3)));
        assert_eq!(parse_frames(" 4 "), Ok((4, 4)));
        assert_eq!(parse_frames("2..2"), Ok((2, 2)));
        assert!(parse_frames("3..1").unwrap_err().contains("A must not exceed B"));
        assert!(parse_frames("-1..3").unwrap_err().contains("write A..B"));
        assert!(parse_frames("1..").unwrap_err().contains("write A..B"));
        assert!(parse_frames("x").is_err());
    }

    #[test]
    fn shards() {
        assert_eq!(parse_shard("1/2"), Ok((1, 2)));
        assert_eq!(parse_shard("3/3"), Ok((3, 3)));
        for bad in ["0/2", "3/2", "1", "a/b", "1/0"] {
            assert!(parse_shard(bad).unwrap_err().contains("K/N"), "{bad}");
        }
    }

    #[test]
    fn numbers() {
        assert_eq!(parse_cell("0.5"), Ok(0.5));
        assert_eq!(parse_time(" -2.5 "), Ok(-2.5));
        for bad in ["0", "-1", "nan", "inf", "abc", ""] {
            assert!(parse_cell(bad).unwrap_err().contains("finite number > 0"), "{bad}");
        }
        assert!(parse_time("inf").unwrap_err().contains("finite number of seconds"));
        assert_eq!(parse_count("0"), Err("must be at least 1".to_string()));
        assert!(parse_fps("0").is_err());
        assert_eq!(parse_size("64×48"), Ok((64, 48)));
        assert!(parse_size("0x10").unwrap_err().contains("1 to 16384"));
    }
}
