//! `softex gallery`: every figure scene of `examples/` rendered into one directory, with an
//! `index.html` contact sheet that says what each one shows.
//!
//! Each entry becomes a PNG strip `ID.png` (the scene at a few stage times side by side, or the
//! still scenes side by side) and, when its scene is animated, a video `ID.mp4` (H.264 through
//! ffmpeg) or, without ffmpeg, `ID.gif`. The scenes are embedded in the binary, so the gallery
//! renders from any directory. Every file is written atomically; `index.html` comes last, so a
//! page exists only when everything it shows does.

use std::fmt::Write as _;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use softex::{
    srgb_to_linear, write_png, Animation, Image, PngDepth, RenderOverrides, SceneFiles, SceneSyntax,
};
use softex_cli::animate::{self, AnimateProgress, Job, Output};
use softex_cli::atomic::AtomicFile;
use softex_cli::renderer::Renderer;
use softex_cli::sink::{self, OutputKind};
use softex_cli::CliError;

use super::args::parse_size;
use super::interrupt;

/// One scene file of `examples/`, embedded in the binary.
pub(crate) struct Example {
    /// File name inside `examples/`.
    pub file: &'static str,
    /// Its text.
    pub text: &'static str,
}

/// Embed `examples/FILE`.
macro_rules! example {
    ($file:literal) => {
        Example { file: $file, text: include_str!(concat!("../../../../examples/", $file)) }
    };
}

/// What an entry's strip shows.
pub(crate) enum Show {
    /// Its one (animated) scene at these times, seconds.
    Stages(&'static [f64]),
    /// Each of its scenes, still, side by side.
    Stills,
}

/// One entry of the gallery.
pub(crate) struct Entry {
    /// File stem of its outputs and its `--only` name.
    pub id: &'static str,
    /// Heading on the page.
    pub heading: &'static str,
    /// Its scenes; more than one only for [`Show::Stills`].
    pub examples: &'static [Example],
    /// What its strip shows.
    pub show: Show,
    /// What it shows, in a sentence or two; `code` between backticks.
    pub caption: &'static str,
    /// The files its scenes name (particle frames), generated in memory; `None`: it names none.
    pub files: Option<fn() -> Arc<dyn SceneFiles>>,
}

/// The gallery, in page order.
pub(crate) const ENTRIES: &[Entry] = &[
    Entry {
        id: "fig1",
        heading: "Figure 1 — a texture fixed in world space",
        examples: &[example!("fig1-world-texture.toml")],
        show: Show::Stages(&[0.0, 1.0, 2.0]),
        caption: "The texture coordinates are world coordinates (`texture_space = \"world\"`): the \
                  droplet moves, the stripes do not, and it slides through them like a ghost through a \
                  wall — the failure the paper starts from.",
        files: None,
    },
    Entry {
        id: "fig2",
        heading: "Figure 2 — a texture tied to the centre of gravity",
        examples: &[example!("fig2-centroid-split.toml")],
        show: Show::Stages(&[0.0, 0.67, 1.33, 2.0]),
        caption: "Texture space follows the centre of gravity of the keys (`\"centroid\"`). As the \
                  droplet splits, the centre stays between the halves, so each droplet slides through \
                  its slices: the texture belongs to \"the object\", not to the parts that carry it.",
        files: None,
    },
    Entry {
        id: "fig3",
        heading: "Figure 3 — two keys with identical texture spaces merging",
        examples: &[example!("fig3-merging-slices.toml")],
        show: Show::Stages(&[0.0, 0.67, 1.33, 2.0]),
        caption: "Each key carries its own texture space (F, H, C = x, y, z of the key), so the slices \
                  ride with each droplet. Where they merge, the field-weighted blend of the two keys' \
                  coordinates squeezes the slices together, continuously.",
        files: None,
    },
    Entry {
        id: "fig4",
        heading: "Figure 4 — the lower key's H = y − R",
        examples: &[example!("fig4-offset.toml")],
        show: Show::Stages(&[0.0, 0.67, 1.33, 2.0]),
        caption: "As Figure 3, but the lower key's texture space is shifted by its radius. Once the keys \
                  are R apart both give the same H, and the slices run straight through the neck: far \
                  less distortion.",
        files: None,
    },
    Entry {
        id: "fig5",
        heading: "Figure 5 — droplets with several textures",
        examples: &[example!("fig5-textures.toml")],
        show: Show::Stages(&[0.0, 1.0, 2.0]),
        caption: "Marble, wood, granite and slices, each looked up in its own key's texture space; where \
                  droplets merge, the colours blend by the keys' field weights.",
        files: None,
    },
    Entry {
        id: "fig6",
        heading: "Figure 6 — a bump map",
        examples: &[example!("fig6-bumps.toml")],
        show: Show::Stills,
        caption: "The shading normal is perturbed by the gradient of a scalar texture of <f,h,c> (Blinn), \
                  so the bumps stay on the droplets like the colour does.",
        files: None,
    },
    Entry {
        id: "fig7",
        heading: "Figure 7 — bumps and colour together",
        examples: &[example!("fig7-bumps-and-colour.toml")],
        show: Show::Stills,
        caption: "Concrete: Worley-cell stones coloured from a palette and raised above the mortar by a \
                  bump map from the same cells, so relief and colour always agree.",
        files: None,
    },
    Entry {
        id: "fig8",
        heading: "Figure 8 — a sphere in-betweened into a torus",
        examples: &[example!("fig8-sphere-to-torus.toml")],
        show: Show::Stages(&[0.25, 1.1, 1.9, 2.75]),
        caption: "Twelve weak keys gathered at the centre spread onto a ring; the surface opens a hole \
                  exactly once. Meanwhile the texture's features are in-betweened, \
                  v = ((n − i)·v₁ + i·v₂)/n: the stripes turn, narrow and change colour.",
        files: None,
    },
    Entry {
        id: "fig9",
        heading: "Figure 9 — turning with and without its texture space",
        examples: &[example!("fig9-rotating-ellipsoid.toml")],
        show: Show::Stages(&[0.0, 1.0, 2.0]),
        caption: "Left, the texture space does not rotate (`texture = \"stays\"`): the stripes stay level \
                  while the ellipsoid turns under them. Right, it rotates with the key (`\"follows\"`): \
                  a rigid, painted object.",
        files: None,
    },
    Entry {
        id: "concrete",
        heading: "Concrete being poured",
        examples: &[example!("concrete-pour.toml")],
        show: Show::Stages(&[0.0, 1.0, 2.0, 3.0]),
        caption: "The paper's motivating example: lumps of concrete fall and merge with the slab. Each \
                  lump's stones live in its own texture space, so they ride down with it and stay put \
                  once it has landed.",
        files: None,
    },
    Entry {
        id: "blend",
        heading: "Blending coordinates vs blending colours",
        examples: &[example!("blend-coordinates.toml"), example!("blend-colours.toml")],
        show: Show::Stills,
        caption: "Left, the paper's way (`blend = \"coordinates\"`): blend <f,h,c>, then look the texture \
                  up once, so the stripes bend smoothly from one key's direction into the other's. \
                  Right, POV-Ray's way (`\"colours\"`): each key's texture in its own space, colours \
                  blended by weight, so the two patterns cross-fade (ghosting).",
        files: None,
    },
    Entry {
        id: "ellipsoids",
        heading: "Ellipsoidal keys",
        examples: &[example!("ellipsoids.toml")],
        show: Show::Stills,
        caption: "Ellipsoidal keys and a capsule (segment key), each with a texture space that turns with \
                  it, so the wood grain follows each limb; a negative key dents the body.",
        files: None,
    },
    Entry {
        id: "particles",
        heading: "A marble that flows with the fluid",
        examples: &[example!("particles/swirl.toml")],
        show: Show::Stages(&[0.0, 1.0, 1.9]),
        caption: "3000 particles of a generated fluid sequence (`[[particles]]`, one PLY file per \
                  frame, matched by `id`) swirl, the middle faster than the rim. Each particle's \
                  texture space is its rest position, so the marble's veins are carried and sheared by \
                  the flow instead of staying put in space. (The gallery makes the frames in memory; \
                  `python3 examples/particles/make-fluid.py` writes them for `softex animate`.)",
        files: Some(|| Arc::new(softex_cli::fluid::FluidFiles)),
    },
];

/// Stage size, samples per pixel, video size and video frame rate (`None`: the scene's) of
/// the normal mode.
const NORMAL: Mode = Mode { stage: (480, 360), samples: 16, video: (640, 480), fps: None };

/// The same for `--quick`.
const QUICK: Mode = Mode { stage: (160, 120), samples: 4, video: (160, 120), fps: Some(6.0) };

/// How big and how fine the gallery renders.
#[derive(Clone, Copy)]
struct Mode {
    stage: (u32, u32),
    samples: u32,
    video: (u32, u32),
    fps: Option<f64>,
}

/// The seam drawn between the panels of a strip (sRGB 0.55 grey).
const SEAM_SRGB: f32 = 0.55;

/// The arguments of `softex gallery`.
#[derive(clap::Args)]
pub struct GalleryArgs {
    /// Output directory (created if missing): ID.png strips, ID.mp4 or ID.gif videos, and
    /// index.html, the page that shows them.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Small and fast: 160x120 stages, 4 samples per pixel, videos at 160x120 and 6 fps.
    /// Default: 480x360 stages, 16 samples, videos at 640x480 and each scene's fps.
    #[arg(long)]
    pub quick: bool,
    /// Size of each stage of a strip, e.g. 240x180 (overrides the mode's; videos keep theirs).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Render the strips only, no videos (and no need for ffmpeg).
    #[arg(long)]
    pub no_video: bool,
    /// Render only these entries (comma-separated ids: fig1 … fig9, concrete, blend, ellipsoids,
    /// particles); the page then shows just them.
    #[arg(long, value_name = "ID,...", value_delimiter = ',', value_parser = parse_id)]
    pub only: Vec<String>,
}

/// `--only`: the id of an entry.
fn parse_id(s: &str) -> Result<String, String> {
    let id = s.trim();
    if ENTRIES.iter().any(|e| e.id == id) {
        return Ok(id.to_string());
    }
    let ids: Vec<&str> = ENTRIES.iter().map(|e| e.id).collect();
    Err(format!("unknown gallery entry `{id}`; the entries are: {}", ids.join(", ")))
}

/// How the animations are stored, decided once for the whole gallery.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Video {
    /// `--no-video`.
    None,
    /// H.264 MP4 through ffmpeg.
    Mp4,
    /// GIF: ffmpeg (with libx264) is missing.
    Gif,
}

impl Video {
    /// The format of `softex animate` that writes it.
    fn kind(self) -> Option<&'static OutputKind> {
        match self {
            Video::None => None,
            Video::Mp4 => Some(&sink::MP4),
            Video::Gif => Some(&sink::GIF),
        }
    }
}

/// One entry made ready to render: its animations and what to render of them.
struct Plan {
    entry: &'static Entry,
    /// `examples/FILE` for each of its scenes.
    names: Vec<String>,
    anims: Vec<Animation>,
    /// The strip's panels: (scene, time, label).
    panels: Vec<(usize, f64, Option<String>)>,
    /// The video, when there is one: frame rate and frame count.
    video: Option<(f64, u64)>,
}

/// What the page says about one rendered entry.
struct Done {
    entry: &'static Entry,
    names: Vec<String>,
    strip: String,
    strip_size: (u32, u32),
    labels: Vec<Option<String>>,
    video: Option<String>,
    /// The commands that render the entry alone.
    commands: Vec<String>,
}

/// Run `softex gallery`; progress and the summary line go to standard error.
pub fn run(args: &GalleryArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let dir = &args.output;
    let dir_name = dir.display().to_string();
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::new(&dir_name, "exists and is not a directory (the gallery is a directory)"));
    }
    let mut mode = if args.quick { QUICK } else { NORMAL };
    if let Some(size) = args.size {
        mode.stage = size;
    }
    let entries: Vec<&'static Entry> =
        ENTRIES.iter().filter(|e| args.only.is_empty() || args.only.iter().any(|id| id == e.id)).collect();

    let plans = entries.iter().map(|&e| plan(e, mode, args.no_video)).collect::<Result<Vec<_>, _>>()?;
    let any_video = plans.iter().any(|p| p.video.is_some());
    let video = match (any_video, sink::check_ffmpeg("ffmpeg", "libx264")) {
        (false, _) => Video::None,
        (true, Ok(())) => Video::Mp4,
        (true, Err(_)) => Video::Gif,
    };

    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::new(&dir_name, format!("cannot create the directory: {e}")))?;
    interrupt::set_interrupt_message(format!(
        "interrupted: the entries finished so far are in {dir_name}; index.html was not written"
    ));
    interrupt::remove_on_interrupt()?;

    let total: u64 = plans.iter().map(|p| p.panels.len() as u64 + p.video.map_or(0, |(_, n)| n)).sum();
    let bar = ProgressBar::new(total);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} images, {msg}, {elapsed} elapsed, ETA {eta}")
            .expect("valid template"),
    );
    let ticker = super::progress::PlainTicker::start("softex gallery", "image", &bar);
    let mut done = Vec::with_capacity(plans.len());
    for p in &plans {
        bar.set_message(p.entry.id);
        done.push(render_entry(p, mode, video, dir, &bar)?);
    }
    drop(ticker);
    bar.finish_and_clear();

    let index = dir.join("index.html");
    let mut file = AtomicFile::create(&index)?;
    let mut made_by = "softex gallery".to_string();
    for (set, flag) in [(args.quick, " --quick"), (args.no_video, " --no-video")] {
        if set {
            made_by.push_str(flag);
        }
    }
    if let Some((w, h)) = args.size {
        let _ = write!(made_by, " --size {w}x{h}");
    }
    let html = page(&done, mode, video, &made_by);
    let io = |e: std::io::Error| CliError::new(index.display(), format!("cannot write the page: {e}"));
    file.file().write_all(html.as_bytes()).map_err(io)?;
    file.commit()?;

    let stages: usize = done.iter().map(|d| d.labels.len()).sum();
    let videos = done.iter().filter(|d| d.video.is_some()).count();
    let videos = match video {
        Video::None if args.no_video => "no videos (--no-video)".to_string(),
        Video::None => "no videos (nothing animated)".to_string(),
        Video::Mp4 => format!("{videos} H.264 MP4 video{}", plural(videos)),
        Video::Gif => format!(
            "{videos} GIF{} (ffmpeg with libx264 not found: install ffmpeg for MP4 video)",
            plural(videos)
        ),
    };
    eprintln!(
        "{}: {} entr{}, {stages} stage image{}, {videos}, stages {}×{}, {} samples/pixel, {:.2} s",
        index.display(),
        done.len(),
        if done.len() == 1 { "y" } else { "ies" },
        plural(stages),
        mode.stage.0,
        mode.stage.1,
        mode.samples,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// Parse an entry's scenes and decide its panels and video.
fn plan(entry: &'static Entry, mode: Mode, no_video: bool) -> Result<Plan, CliError> {
    let names: Vec<String> = entry.examples.iter().map(|x| format!("examples/{}", x.file)).collect();
    let anims = entry
        .examples
        .iter()
        .zip(&names)
        .map(|(x, name)| match entry.files {
            None => Animation::parse(x.text, name, SceneSyntax::from_name(x.file)),
            Some(files) => Animation::parse_with(x.text, name, SceneSyntax::from_name(x.file), files()),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (panels, video) = match entry.show {
        Show::Stages(times) => {
            let panels = times.iter().map(|&t| (0, t, Some(format!("t = {t} s")))).collect();
            let anim = &anims[0];
            let video = (!no_video && anim.is_animated()).then(|| {
                let fps = mode.fps.unwrap_or(anim.timing().fps);
                (fps, anim.timing().frame_count(fps))
            });
            (panels, video)
        }
        Show::Stills => {
            let labels = names.len() > 1;
            let panels = (0..names.len())
                .map(|i| (i, 0.0, labels.then(|| entry.examples[i].file.to_string())))
                .collect();
            (panels, None)
        }
    };
    Ok(Plan { entry, names, anims, panels, video })
}

/// Render options of `size` and `samples`, everything else the scene's.
fn overrides(size: (u32, u32), samples: u32) -> RenderOverrides {
    let mut o = RenderOverrides::NONE;
    o.size = Some(size);
    o.samples = Some(samples);
    o
}

/// Counts an entry's video frames on the gallery's progress bar.
struct VideoFrames<'a>(&'a ProgressBar);

impl AnimateProgress for VideoFrames<'_> {
    fn written(&self, _k: u64) {
        self.0.inc(1);
    }
}

/// Render one entry's strip (and video) into `dir`.
fn render_entry(p: &Plan, mode: Mode, video: Video, dir: &Path, bar: &ProgressBar) -> Result<Done, CliError> {
    let id = p.entry.id;
    let strip = format!("{id}.png");
    let strip_path = dir.join(&strip);
    let strip_name = strip_path.display().to_string();
    let stage_options = overrides(mode.stage, mode.samples);

    // The panels in parallel (each render is itself parallel; this keeps both cores busy on
    // the small --quick images too).
    let images = p
        .panels
        .par_iter()
        .map(|&(i, t, _)| {
            let fail = |e: &str| CliError::new(&strip_name, format!("{} at t = {t} s: {e}", p.names[i]));
            let scene = p.anims[i].scene_at(t).map_err(|e| fail(&e.to_string()))?;
            let renderer = Renderer::resolve(&scene, &stage_options, &p.names[i])?;
            let image = renderer.render(&scene, false, &|_| {}).map_err(|e| fail(&e))?.image;
            bar.inc(1);
            Ok(image)
        })
        .collect::<Result<Vec<Image>, CliError>>()?;
    let image = side_by_side(&images);
    let strip_size = (image.width, image.height);
    let mut file = AtomicFile::create(&strip_path)?;
    let mut buf = BufWriter::new(file.file());
    let io = |e: &dyn std::fmt::Display| CliError::new(&strip_name, format!("cannot write the PNG: {e}"));
    write_png(&image, PngDepth::Eight, false, &mut buf).map_err(|e| io(&e))?;
    buf.flush().map_err(|e| io(&e))?;
    drop(buf);
    file.commit()?;

    let mut commands = Vec::new();
    let mut video_file = None;
    if let Show::Stages(_) = p.entry.show {
        // The command that makes the video (also under --no-video: how to get one).
        let anim = &p.anims[0];
        let fps = mode.fps.unwrap_or(anim.timing().fps);
        let ext = if video == Video::Gif { "gif" } else { "mp4" };
        let name = format!("{id}.{ext}");
        let probe = anim.scene_at(0.0)?;
        let video_options = overrides(mode.video, mode.samples);
        let renderer = Renderer::resolve(&probe, &video_options, &p.names[0])?;
        let fps_flag = if fps == anim.timing().fps { String::new() } else { format!(" --fps {fps}") };
        commands.push(format!(
            "softex animate {} -o {name}{}{fps_flag}",
            p.names[0],
            flags(&probe, &renderer)
        ));
        if let (Some((fps, _)), Some(kind)) = (p.video, video.kind()) {
            // The animation engine of `softex animate`: the same file that command writes.
            let job = Job {
                animation: anim,
                scene_name: &p.names[0],
                output: Output::file(dir.join(&name), kind)?,
                frames: None,
                fps: Some(fps),
                overrides: video_options,
            };
            animate::run(&job, &VideoFrames(bar), &AtomicBool::new(false))?;
            video_file = Some(name);
        }
    } else {
        for (i, name) in p.names.iter().enumerate() {
            let scene = p.anims[i].scene_at(0.0)?;
            let renderer = Renderer::resolve(&scene, &stage_options, name)?;
            let stem = if p.names.len() > 1 { file_stem(name) } else { id.to_string() };
            commands.push(format!("softex render {name} -o {stem}.png{}", flags(&scene, &renderer)));
        }
    }
    Ok(Done {
        entry: p.entry,
        names: p.names.clone(),
        strip,
        strip_size,
        labels: p.panels.iter().map(|(_, _, l)| l.clone()).collect(),
        video: video_file,
        commands,
    })
}

/// `--size` and `--samples` flags where `renderer` differs from the scene's own settings.
fn flags(scene: &softex::Scene, renderer: &Renderer) -> String {
    let mut s = String::new();
    let (w, h) = renderer.size();
    if (w, h) != (scene.render.width, scene.render.height) {
        let _ = write!(s, " --size {w}x{h}");
    }
    if renderer.samples() != scene.render.samples {
        let _ = write!(s, " --samples {}", renderer.samples());
    }
    s
}

/// `examples/blend-colours.toml` → `blend-colours`.
fn file_stem(name: &str) -> String {
    Path::new(name).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Images of one height side by side, a thin seam between neighbours.
fn side_by_side(images: &[Image]) -> Image {
    let height = images.iter().map(|i| i.height).max().unwrap_or(1);
    let width = images.iter().map(|i| i.width).sum::<u32>().max(1);
    let seam = Vec3::splat(srgb_to_linear(SEAM_SRGB));
    let mut out = Image::new(width, height, Vec3::ZERO);
    let mut x0 = 0;
    for (n, img) in images.iter().enumerate() {
        for y in 0..img.height {
            for x in 0..img.width {
                let (src, dst) = ((x + img.width * y) as usize, (x0 + x + width * y) as usize);
                let edge = (n > 0 && x == 0) || (n + 1 < images.len() && x + 1 == img.width);
                out.pixels[dst] = if edge { seam } else { img.pixels[src] };
                out.alpha[dst] = img.alpha[src];
            }
        }
        x0 += img.width;
    }
    out
}

/// Escape text for HTML content and double-quoted attributes.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// A caption as HTML: escaped, with `backticked` spans as `<code>`.
fn caption_html(s: &str) -> String {
    s.split('`')
        .enumerate()
        .map(|(i, part)| if i % 2 == 1 { format!("<code>{}</code>", escape(part)) } else { escape(part) })
        .collect()
}

/// The inline style sheet.
const CSS: &str = "\
body{margin:0;background:#12151c;color:#e6e1d8;font:16px/1.5 system-ui,-apple-system,'Segoe UI',sans-serif}
header,main{max-width:1280px;margin:0 auto;padding:0 1.5rem}
header{padding-top:2rem}
h1{margin:0 0 .3rem;font-size:2rem}
header p{margin:.3rem 0;color:#b8b2a7}
nav{margin:1rem 0 0;display:flex;flex-wrap:wrap;gap:.4rem .9rem}
a{color:#8fb8e8}
figure{margin:2.5rem 0;padding-top:1.5rem;border-top:1px solid #2a3040}
h2{margin:0 0 .8rem;font-size:1.3rem}
.strip{display:grid;gap:0 0}
.strip img{grid-column:1/-1;width:100%;height:auto;display:block;border-radius:4px}
.strip span{text-align:center;font-size:.85rem;color:#9a9487}
.anim{margin-top:.9rem}
.anim video,.anim img{max-width:100%;height:auto;border-radius:4px;display:block}
.anim p,.src{font-size:.85rem;color:#9a9487;margin:.3rem 0}
figcaption{margin-top:.8rem;max-width:54rem}
figcaption p{margin:.4rem 0}
code{font:.9em ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;background:#1f2430;padding:.05em .3em;border-radius:3px}
footer{max-width:1280px;margin:0 auto;padding:1rem 1.5rem 3rem;color:#7d786e;font-size:.85rem}
";

/// The page; `made_by` is the command that made it (without its output and `--only`).
fn page(done: &[Done], mode: Mode, video: Video, made_by: &str) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>softex gallery</title>\n<style>\n{CSS}</style>\n</head>\n<body>\n<header>\n\
         <h1>softex gallery</h1>\n\
         <p>Soft objects — blobby implicit surfaces summed from <em>keys</em> — with solid textures \
         that stay attached to the keys while the objects move, split, merge and turn: the figures of \
         Wyvill, Wyvill, Pearce and McPheeters, <em>Solid Texturing of Soft Objects</em> (1987), \
         rendered by softex from the scene files in <code>examples/</code>.</p>\n"
    );
    let videos = match video {
        Video::None => String::new(),
        Video::Mp4 => format!(
            " Animations: H.264 MP4, {}×{}, {}.",
            mode.video.0,
            mode.video.1,
            mode.fps.map_or("at each scene's frame rate".to_string(), |f| format!("{f} fps"))
        ),
        Video::Gif => " Animations: GIF, because ffmpeg (with libx264) was not found when this page was \
                        made; install ffmpeg and rerun for MP4 video."
            .to_string(),
    };
    let _ = writeln!(
        h,
        "<p>Made by <code>{}</code>: stages {}×{}, {} samples per pixel.{}</p>",
        escape(made_by),
        mode.stage.0,
        mode.stage.1,
        mode.samples,
        escape(&videos)
    );
    h.push_str("<nav>");
    for d in done {
        let _ = write!(h, "<a href=\"#{}\">{}</a>", d.entry.id, escape(short_heading(d.entry.heading)));
    }
    h.push_str("</nav>\n</header>\n<main>\n");
    for d in done {
        let _ = writeln!(h, "<figure id=\"{}\">", d.entry.id);
        let _ = writeln!(h, "<h2>{}</h2>", escape(d.entry.heading));
        let n = d.labels.len();
        let _ = writeln!(
            h,
            "<div class=\"strip\" style=\"grid-template-columns:repeat({n},1fr);max-width:{}px\">",
            d.strip_size.0
        );
        let _ = writeln!(
            h,
            "<img src=\"{}\" width=\"{}\" height=\"{}\" alt=\"{}\">",
            escape(&d.strip),
            d.strip_size.0,
            d.strip_size.1,
            escape(&format!("{}: {}", d.entry.heading, strip_alt(d)))
        );
        if d.labels.iter().any(Option::is_some) {
            for l in &d.labels {
                let _ = writeln!(h, "<span>{}</span>", escape(l.as_deref().unwrap_or("")));
            }
        }
        h.push_str("</div>\n");
        if let Some(v) = &d.video {
            h.push_str("<div class=\"anim\">\n");
            let (w, ht) = mode.video;
            if video == Video::Gif {
                let _ = writeln!(
                    h,
                    "<img src=\"{}\" width=\"{w}\" height=\"{ht}\" alt=\"{} (animated)\">",
                    escape(v),
                    escape(d.entry.heading)
                );
                h.push_str("<p>GIF: ffmpeg was not found, so this animation is a GIF, not an MP4.</p>\n");
            } else {
                let _ = writeln!(
                    h,
                    "<video controls loop muted playsinline width=\"{w}\" height=\"{ht}\" src=\"{}\"></video>",
                    escape(v)
                );
            }
            h.push_str("</div>\n");
        }
        let _ = writeln!(h, "<figcaption>\n<p>{}</p>", caption_html(d.entry.caption));
        let files: Vec<String> = d.names.iter().map(|n| format!("<code>{}</code>", escape(n))).collect();
        let commands: Vec<String> =
            d.commands.iter().map(|c| format!("<code>{}</code>", escape(c))).collect();
        let _ = writeln!(
            h,
            "<p class=\"src\">Scene{}: {}. Alone: {}</p>\n</figcaption>\n</figure>",
            plural(files.len()),
            files.join(", "),
            commands.join("; ")
        );
    }
    h.push_str(
        "</main>\n<footer>Every scene file is plain TOML: open it next to its picture, change a number, \
         and render it again with the command under it.</footer>\n</body>\n</html>\n",
    );
    h
}

/// "Figure 1 — a texture ..." → "Figure 1"; other headings whole.
fn short_heading(heading: &str) -> &str {
    heading.split(" — ").next().unwrap_or(heading)
}

/// What the strip's panels are, for its `alt` text.
fn strip_alt(d: &Done) -> String {
    let labels: Vec<&str> = d.labels.iter().flatten().map(String::as_str).collect();
    if labels.is_empty() {
        "still".to_string()
    } else {
        labels.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The repository's `examples/` directory.
    fn examples_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
    }

    #[test]
    fn embedded_scenes_are_the_files_on_disk() {
        for e in ENTRIES {
            assert!(!e.examples.is_empty(), "{}", e.id);
            for x in e.examples {
                let path = examples_dir().join(x.file);
                assert!(path.is_file(), "{}: {} does not exist", e.id, path.display());
                assert_eq!(std::fs::read_to_string(&path).unwrap(), x.text, "{}", x.file);
            }
        }
    }

    #[test]
    fn entries_are_consistent() {
        let mut ids = std::collections::HashSet::new();
        for e in ENTRIES {
            assert!(ids.insert(e.id), "duplicate id {}", e.id);
            let anims: Vec<Animation> = e
                .examples
                .iter()
                .map(|x| {
                    let syntax = SceneSyntax::from_name(x.file);
                    match e.files {
                        None => Animation::parse(x.text, x.file, syntax),
                        Some(files) => Animation::parse_with(x.text, x.file, syntax, files()),
                    }
                    .unwrap()
                })
                .collect();
            match e.show {
                Show::Stages(times) => {
                    assert_eq!(anims.len(), 1, "{}", e.id);
                    assert!(anims[0].is_animated(), "{}: stages of a still scene", e.id);
                    let d = anims[0].timing().duration;
                    assert!(
                        times.iter().all(|&t| (0.0..=d).contains(&t)),
                        "{}: {times:?} outside 0..{d}",
                        e.id
                    );
                }
                Show::Stills => assert!(anims.iter().all(|a| !a.is_animated()), "{}", e.id),
            }
            // Backticks come in pairs.
            assert_eq!(e.caption.matches('`').count() % 2, 0, "{}", e.id);
        }
        for n in 1..=9 {
            let e = &ENTRIES[n - 1];
            assert_eq!(e.id, format!("fig{n}"));
            assert!(e.heading.starts_with(&format!("Figure {n} — ")), "{}", e.heading);
        }
    }

    #[test]
    fn ids_parse() {
        assert_eq!(parse_id(" fig3 "), Ok("fig3".to_string()));
        let e = parse_id("fig10").unwrap_err();
        assert!(e.contains("unknown gallery entry `fig10`"), "{e}");
        assert!(e.contains(
            "fig1, fig2, fig3, fig4, fig5, fig6, fig7, fig8, fig9, concrete, blend, ellipsoids, particles"
        ));
    }

    #[test]
    fn html_escaping() {
        assert_eq!(escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; 'd'&gt;");
        assert_eq!(caption_html("x `a<b` y <f,h,c>"), "x <code>a&lt;b</code> y &lt;f,h,c&gt;");
    }

    #[test]
    fn strips_have_seams() {
        let a = Image::new(3, 2, Vec3::ONE);
        let b = Image::new(2, 2, Vec3::ZERO);
        let s = side_by_side(&[a, b]);
        assert_eq!((s.width, s.height), (5, 2));
        let seam = srgb_to_linear(SEAM_SRGB);
        let row: Vec<f32> = (0..5).map(|x| s.get(x, 1).x).collect();
        assert_eq!(row, [1.0, 1.0, seam, seam, 0.0]);
    }
}
