//! `softex render`: a still image of a scene (PNG, with an optional OpenEXR of the A-buffer).
//!
//! The rendering options shared with `softex animate` ([`ImageArgs`]) and the function that
//! renders one scene with them ([`Renderer::render`]) live here too, so both commands take the
//! same flags with the same checks and messages.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use softex::{
    write_exr, write_png, AovPlanes, Image, PngDepth, RenderError, RenderOverrides, RenderRequest,
    RenderSetting, RendererKind, Scene, Stage,
};

use crate::atomic::{self, AtomicFile};

/// The arguments of `softex render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// Scene file (.toml, or .json); the built-in default scene (two droplets merging, the
    /// paper's Figure 3) when omitted.
    pub scene: Option<PathBuf>,
    /// Output PNG file.
    #[arg(short, long, value_name = "OUT.png", default_value = "softex.png")]
    pub output: PathBuf,
    /// Scene time in seconds: the scene as its animation has it then (tracks hold their first
    /// and last values outside the animation; a still scene is the same at every time).
    #[arg(long, value_name = "T", default_value_t = 0.0, value_parser = parse_time, allow_hyphen_values = true)]
    pub time: f64,
    #[command(flatten)]
    pub image: ImageArgs,
    /// Write 16-bit PNG channels instead of 8-bit.
    #[arg(long)]
    pub png16: bool,
    /// Include the coverage as an alpha channel in the PNG.
    #[arg(long)]
    pub alpha: bool,
    /// Also write OUT.exr: beauty (R G B), coverage (A), <f,h,c> (fhc.f fhc.h fhc.c), normal
    /// (N.X N.Y N.Z) and depth (Z), for retexturing in a compositor.
    #[arg(long)]
    pub aov: bool,
}

/// How to render one image: the options `softex render` and `softex animate` share.
#[derive(clap::Args)]
pub struct ImageArgs {
    /// Image size, e.g. 1920x1080 (default: the scene's `[render]`, else 640x480).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Sub-samples per pixel: 1, 4, 16 (4×4) or 64 (8×8); the ray tracer also takes 9, 25, 36
    /// and 49 (any n×n up to 8×8: correlated multi-jittered rays). Default: the scene's `[render]`,
    /// else 16.
    #[arg(long, value_name = "N", value_parser = parse_samples)]
    pub samples: Option<u32>,
    /// Polygonizer cell size (world units; rasterizer only); default: from the pixel size at the
    /// object and the smallest key's curvature, so that silhouettes stay within 0.1 pixel of
    /// the true surface (1 to 6 pixels per cell, at most the polygonizer's own default).
    #[arg(long, value_name = "S", value_parser = parse_cell, allow_hyphen_values = true)]
    pub cell: Option<f64>,
    /// Raise (or lower) the polygonizer's cap on triangles (default 20 000 000; rasterizer).
    #[arg(long, value_name = "N", value_parser = crate::mesh::parse_count)]
    pub max_triangles: Option<u64>,
    /// Raise (or lower) the polygonizer's cap on lattice cells sampled (default 50 000 000;
    /// rasterizer).
    #[arg(long, value_name = "N", value_parser = crate::mesh::parse_count)]
    pub max_cells: Option<u64>,
    /// Renderer: `raster` (the paper's pipeline: mesh, A-buffer, deferred shading) or
    /// `raytrace` (rays against the exact iso-surface, no mesh; the same shading). Default:
    /// the scene's `[render] renderer`, else raster.
    #[arg(long, value_name = "NAME", value_parser = ["raster", "raytrace"])]
    pub renderer: Option<String>,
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
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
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

fn parse_samples(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(n) if RendererKind::ALL.iter().any(|k| k.supports_samples(n)) => Ok(n),
        _ => Err(format!(
            "`{s}`: the rasterizer takes {} sub-samples per pixel; the ray tracer {}",
            RendererKind::Raster.describe_samples(),
            RendererKind::Raytrace.describe_samples()
        )),
    }
}

fn parse_threshold(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("the antialiasing threshold must be a finite number >= 0, got {s}")),
    }
}

fn parse_cell(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("the cell size must be a finite number > 0, got {s}")),
    }
}

fn parse_time(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("the time must be a finite number of seconds, got {s}")),
    }
}

/// [`ImageArgs`] checked and resolved against a scene's `[render]` settings: renders any
/// number of scenes (the frames of an animation) with the same size, samples and renderer.
pub struct Renderer {
    request: RenderRequest,
}

/// One rendered image and a summary of how it was made.
pub struct Rendered {
    /// The image.
    pub image: Image,
    /// The A-buffer's planes, when asked for.
    pub planes: Option<AovPlanes>,
    /// What the renderer did, for the summary line (no size or sample count).
    pub summary: String,
}

impl ImageArgs {
    /// The flags as overrides of a scene's `[render]` settings.
    fn overrides(&self) -> RenderOverrides {
        let mut o = RenderOverrides::NONE;
        o.size = self.size;
        o.samples = self.samples;
        o.renderer = self.renderer.as_deref().and_then(RendererKind::from_name);
        o.cell = self.cell;
        o.max_triangles = self.max_triangles;
        o.max_cells = self.max_cells;
        o.shadows = self.shadows.then_some(true);
        o.aa_threshold = self.aa_threshold;
        o
    }

    /// Check the options and resolve the defaults from `scene` (size, samples and cell from
    /// its `[render]` table; the rules are the core's, [`RenderRequest::resolve`]). Errors are
    /// complete messages prefixed with `name`.
    pub fn renderer(&self, scene: &Scene, name: &str) -> Result<Renderer, String> {
        let request = RenderRequest::resolve(scene, &self.overrides()).map_err(|e| {
            let message = match e {
                RenderError::RaytraceOnly(setting) => {
                    format!("{} needs the ray tracer (--renderer raytrace)", flag(setting))
                }
                RenderError::RasterOnly(setting) => {
                    format!("{} sets the rasterizer's mesh; the ray tracer uses none", flag(setting))
                }
                other => other.to_string(),
            };
            format!("{name}: error: {message}")
        })?;
        Ok(Renderer { request })
    }
}

/// The command-line flag of a render setting.
fn flag(setting: RenderSetting) -> &'static str {
    match setting {
        RenderSetting::Shadows => "--shadows",
        RenderSetting::AaThreshold => "--aa-threshold",
        RenderSetting::Cell => "--cell",
    }
}

impl Renderer {
    /// Image width and height, pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.request.width, self.request.height)
    }

    /// Samples per pixel.
    pub fn samples(&self) -> u32 {
        self.request.samples
    }

    /// Render `scene` (with its A-buffer planes when `aov`), reporting stages to `progress`.
    /// The error is the reason alone, without a file name or `error:`.
    pub fn render(
        &self,
        scene: &Scene,
        aov: bool,
        progress: &(dyn Fn(Stage) + Sync),
    ) -> Result<Rendered, String> {
        let request = self.request.with_aov(aov);
        let r = softex::render(scene, &request, progress).map_err(|e| match e {
            RenderError::Mesh(m) => {
                format!("{m} (raise --max-cells or --max-triangles, or use a larger --cell)")
            }
            other => other.to_string(),
        })?;
        let st = &r.stats;
        let summary = match (st.mesh, st.trace) {
            (_, Some(t)) => format!(
                "raytrace{}, {} camera rays ({} pixels supersampled), {} shadow rays, trace {:.2} s",
                if request.shadows { " with shadows" } else { "" },
                t.primary_rays,
                t.supersampled_pixels,
                t.shadow_rays,
                st.trace_time.as_secs_f64()
            ),
            (Some(m), None) => format!(
                "{} triangles (cell {:.6}), mesh {:.2} s, raster {:.2} s, shade {:.2} s",
                m.triangles,
                m.cell,
                st.mesh_time.as_secs_f64(),
                st.raster_time.as_secs_f64(),
                st.shade_time.as_secs_f64()
            ),
            (None, None) => unreachable!("every renderer reports its figures"),
        };
        Ok(Rendered { image: r.image, planes: r.aov, summary })
    }
}

/// Run `softex render`; the summary goes to standard error.
pub fn run(args: RenderArgs) -> Result<ExitCode, String> {
    let started = Instant::now();
    let out = &args.output;
    let name = out.display().to_string();
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("png") {
        return Err(format!(
            "{name}: error: the output must be a .png file (for an animation, use softex animate)"
        ));
    }
    atomic::check_destination(out)?;
    let exr_path = args.aov.then(|| out.with_extension("exr"));
    let (_, scene) = crate::load_scene(args.scene.as_deref(), args.time)?;
    let renderer = args.image.renderer(&scene, &name)?;

    atomic::remove_on_interrupt()?;
    let mut png_file = AtomicFile::create(out)?;
    let mut exr_file = exr_path.as_deref().map(AtomicFile::create).transpose()?;

    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}").expect("valid template"));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let progress = |stage: Stage| bar.set_message(stage.describe());
    let result = renderer.render(&scene, exr_path.is_some(), &progress);
    bar.finish_and_clear();
    let Rendered { image, planes, summary } = result.map_err(|e| format!("{name}: error: {e}"))?;
    let depth = if args.png16 { PngDepth::Sixteen } else { PngDepth::Eight };
    let mut buf = std::io::BufWriter::new(png_file.file());
    write_png(&image, depth, args.alpha, &mut buf)
        .map_err(|e| format!("{name}: error: cannot write the PNG: {e}"))?;
    buf.flush().map_err(|e| format!("{name}: error: cannot write the PNG: {e}"))?;
    drop(buf);
    if let (Some(f), Some(p), Some(planes)) = (exr_file.as_mut(), exr_path.as_deref(), planes.as_ref()) {
        write_aov(&image, planes, f, p)?;
    }
    png_file.commit()?;
    if let Some(f) = exr_file {
        f.commit()?;
    }
    let (width, height) = renderer.size();
    eprintln!(
        "{name}: {width}×{height}, {} samples/pixel, {summary}, total {:.2} s{}",
        renderer.samples(),
        started.elapsed().as_secs_f64(),
        exr_path.map(|p| format!(", AOVs in {}", p.display())).unwrap_or_default()
    );
    Ok(ExitCode::SUCCESS)
}

fn write_aov(image: &Image, planes: &AovPlanes, f: &mut AtomicFile, path: &Path) -> Result<(), String> {
    let mut buf = std::io::BufWriter::new(f.file());
    write_exr(image, planes, &mut buf)
        .map_err(|e| format!("{}: error: cannot write the EXR: {e}", path.display()))?;
    buf.flush().map_err(|e| format!("{}: error: cannot write the EXR: {e}", path.display()))
}
