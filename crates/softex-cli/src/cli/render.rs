//! `softex render`: a still image of a scene (PNG, with an optional OpenEXR of the A-buffer).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use softex::{write_exr, write_png, AovPlanes, Image, PngDepth, RenderStats, Rendered, Stage};
use softex_cli::atomic::{self, AtomicFile};
use softex_cli::renderer::Renderer;
use softex_cli::{load, CliError};

use super::args::{ImageArgs, SceneArgs, SummaryFormat};
use super::interrupt;
use super::summary;

/// The arguments of `softex render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output PNG file.
    #[arg(short, long, value_name = "OUT.png", default_value = "softex.png")]
    pub output: PathBuf,
    #[command(flatten)]
    pub image: ImageArgs,
    /// Write 16-bit PNG channels instead of 8-bit.
    #[arg(long)]
    pub png16: bool,
    /// Include the coverage as an alpha channel in the PNG.
    #[arg(long)]
    pub alpha: bool,
    /// Also write OUT.exr, for retexturing in a compositor: the beauty premultiplied by the
    /// coverage (R G B A), <f,h,c> (fhc.X fhc.Y fhc.Z), normal (N.X N.Y N.Z) and depth (Z,
    /// 1e10 where nothing is visible), one part without a part name (docs/compositing.md).
    #[arg(long)]
    pub aov: bool,
    /// The summary: `human`, one line on standard error; or `json`, one line on standard
    /// output instead: {"command": "render", "scene", "time", "output", "aov" (the EXR's
    /// path, or null), "png16", "alpha", "total_s", "stats": {"renderer", "width", "height",
    /// "samples", "mesh" (the polygonizer's counts; null for the ray tracer), "trace" (ray
    /// counts; null for the rasterizer), "visible_triangles" (the mesh's triangles that show in
    /// the image; null for the ray tracer), "mesh_s", "raster_s", "shade_s", "trace_s"}}.
    #[arg(long, value_enum, value_name = "FORMAT", default_value_t)]
    pub summary: SummaryFormat,
}

/// `--summary json`.
#[derive(Serialize)]
struct Json<'a> {
    command: &'static str,
    scene: &'a str,
    time: f64,
    output: &'a str,
    aov: Option<String>,
    png16: bool,
    alpha: bool,
    total_s: f64,
    stats: &'a RenderStats,
}

/// Run `softex render`; the summary goes to standard error (or, as JSON, to standard output).
pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let out = &args.output;
    let name = out.display().to_string();
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("png") {
        return Err(CliError::new(
            &name,
            "the output must be a .png file (for an animation, use softex animate)",
        ));
    }
    atomic::check_destination(out)?;
    load::refuse_overwriting_scene(args.scene.scene.as_deref(), out)?;
    let exr_path = args.aov.then(|| out.with_extension("exr"));
    if let Some(exr) = &exr_path {
        load::refuse_overwriting_scene(args.scene.scene.as_deref(), exr)?;
    }
    let (scene_name, scene) = load::load_scene(args.scene.scene.as_deref(), args.scene.time)?;
    let renderer = Renderer::resolve(&scene, &args.image.overrides(), &name)?;

    interrupt::remove_on_interrupt()?;
    let mut png_file = AtomicFile::create(out)?;
    let mut exr_file = exr_path.as_deref().map(AtomicFile::create).transpose()?;

    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}").expect("valid template"));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let progress = |stage: Stage| bar.set_message(stage.describe());
    let ticker = super::progress::PlainTicker::start("softex render", "", &bar);
    let result = renderer.render(&scene, exr_path.is_some(), &progress);
    drop(ticker);
    bar.finish_and_clear();
    let rendered = result.map_err(|e| CliError::new(&name, e))?;
    if let Some(w) = softex_cli::renderer::blank_image_warning(&rendered) {
        eprintln!("{name}: warning: {w}");
    }
    let Rendered { image, aov: planes, stats } = rendered;
    let depth = if args.png16 { PngDepth::Sixteen } else { PngDepth::Eight };
    let png_error = |e: &dyn std::fmt::Display| CliError::new(&name, format!("cannot write the PNG: {e}"));
    let mut buf = std::io::BufWriter::new(png_file.file());
    write_png(&image, depth, args.alpha, &mut buf).map_err(|e| png_error(&e))?;
    buf.flush().map_err(|e| png_error(&e))?;
    drop(buf);
    if let (Some(f), Some(p), Some(planes)) = (exr_file.as_mut(), exr_path.as_deref(), planes.as_ref()) {
        write_aov(&image, planes, f, p)?;
    }
    png_file.commit()?;
    if let Some(f) = exr_file {
        f.commit()?;
    }
    let total_s = started.elapsed().as_secs_f64();
    match args.summary {
        SummaryFormat::Human => {
            let (width, height) = renderer.size();
            eprintln!(
                "{name}: {width}×{height}, {} samples/pixel, {}, total {total_s:.2} s{}",
                renderer.samples(),
                describe(&stats, renderer.request().shadows),
                exr_path.map(|p| format!(", AOVs in {}", p.display())).unwrap_or_default()
            );
        }
        SummaryFormat::Json => summary::print_json(&Json {
            command: "render",
            scene: &scene_name,
            time: args.scene.time,
            output: &name,
            aov: exr_path.map(|p| p.display().to_string()),
            png16: args.png16,
            alpha: args.alpha,
            total_s,
            stats: &stats,
        })?,
    }
    Ok(())
}

/// What the renderer did, for the summary line (no size or sample count).
fn describe(st: &RenderStats, shadows: bool) -> String {
    match (st.mesh, st.trace) {
        (_, Some(t)) => format!(
            "raytrace{}, {} camera rays ({} pixels supersampled), {} shadow rays, trace {:.2} s",
            if shadows { " with shadows" } else { "" },
            t.primary_rays,
            t.supersampled_pixels,
            t.shadow_rays,
            st.trace_time.as_secs_f64()
        ),
        (Some(m), None) => format!(
            "{} triangles (cell {}), mesh {:.2} s, raster {:.2} s, shade {:.2} s",
            m.triangles,
            // Six decimals at ordinary scales (as always); significant digits at tiny or huge ones.
            if (1e-3..1e6).contains(&m.cell) { format!("{:.6}", m.cell) } else { format!("{:.6e}", m.cell) },
            st.mesh_time.as_secs_f64(),
            st.raster_time.as_secs_f64(),
            st.shade_time.as_secs_f64()
        ),
        (None, None) => unreachable!("every renderer reports its figures"),
    }
}

fn write_aov(image: &Image, planes: &AovPlanes, f: &mut AtomicFile, path: &Path) -> Result<(), CliError> {
    let exr_error =
        |e: &dyn std::fmt::Display| CliError::new(path.display(), format!("cannot write the EXR: {e}"));
    let mut buf = std::io::BufWriter::new(f.file());
    write_exr(image, planes, &mut buf).map_err(|e| exr_error(&e))?;
    buf.flush().map_err(|e| exr_error(&e))
}
