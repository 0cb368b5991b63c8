//! Fuzz targets for softex, and what the driver (`src/main.rs`) needs to run them.
//!
//! Each target takes raw bytes and drives one part of softex the way a front end does; it
//! returns an *outcome class* (a short string such as `ok:keys2` or the first words of the
//! error) that the driver uses as cheap feedback: an input whose outcome was not seen before
//! joins the mutation pool. A target fails by panicking (the driver catches it), by taking too
//! long (the driver's watchdog), or by aborting the process (stack overflow; the driver's
//! signal handler saves the input first).
//!
//! | target | input | what runs |
//! |---|---|---|
//! | `scene-toml`, `scene-json` | scene text | `Animation::parse`, the scene at a few times, its field |
//! | `fhc` | one expression | `Expr::parse`, evaluation at ordinary and extreme points, `FhcMap` |
//! | `texture` | bytes → a texture table | `TextureLibrary::compile`, colour, scalar, gradient, filtered |
//! | `eval-lines` | `softex eval`'s standard input | `softex_cli::points`, the field, the JSON rows |
//! | `render` | bytes → a small scene | parse, polygonize, the three mesh formats, both renderers, PNG |
//!
//! The texture and render targets are structure-aware: the bytes are read through
//! [`arbitrary::Unstructured`] into a scene in JSON, so every mutation of the bytes is a
//! mutation of a *valid-looking* scene. Values come from tables of ordinary and extreme numbers
//! (zero, signed zero, 1e-300 … 1e300, integers past `u32`); [`Limits::known`] widens them into
//! the ranges of issue 18's known bugs, which [`Limits::DEFAULT`] leaves out so that a campaign
//! keeps finding *other* bugs.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;

use arbitrary::Unstructured;
use glam::DVec3;
use serde_json::{json, Value};
use softex::texture::{Footprint, TextureDef, TextureLibrary};
use softex::{
    polygonize, render_cancellable, write_mesh, Animation, ExportOptions, Expr, FhcMap, Field, MeshFormat,
    PlyEncoding, PngDepth, PolygonizeOptions, RenderOverrides, RenderRequest, SceneSyntax,
};

pub mod engine;
mod gen;

/// Set by the driver's watchdog when an input has run too long: the polygonizer and the
/// renderers stop at their next check, so that a campaign records the hang and goes on.
pub static CANCEL: AtomicBool = AtomicBool::new(false);

/// What a target may generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Also generate values in the ranges of known, separately tracked bugs (issue 18: radii
    /// from 1.34e154, positions near 1e308 and axes near 1e300 panic in the camera; texture
    /// trees whose shared sub-trees multiply the work; `fhc` expressions that give NaN).
    pub known: bool,
    /// Keep the render target's scenes within magnitudes 1e-6 … 1e6 of the origin's scale,
    /// with no far offsets: the CI smoke run's range, where softex is known to hold, until
    /// issue 18's numeric-range fixes (camera panics, slow refusals) have landed.
    pub moderate: bool,
}

impl Limits {
    /// The campaign default: the known bugs' ranges left out.
    pub const DEFAULT: Limits = Limits { known: false, moderate: false };
    /// The CI smoke run's: [`Limits::DEFAULT`] within moderate magnitudes.
    pub const SMOKE: Limits = Limits { known: false, moderate: true };
}

/// One fuzz target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// Scene files in TOML.
    SceneToml,
    /// Scene files in JSON.
    SceneJson,
    /// `fhc` expressions.
    Fhc,
    /// Texture trees (structure-aware).
    Texture,
    /// `softex eval`'s input lines.
    EvalLines,
    /// Polygonize and render small scenes with extreme values (structure-aware).
    Render,
}

impl Target {
    /// Every target, in the order the driver runs them.
    pub const ALL: [Target; 6] = [
        Target::SceneToml,
        Target::SceneJson,
        Target::Fhc,
        Target::Texture,
        Target::EvalLines,
        Target::Render,
    ];

    /// The target's name (also its corpus folder, `fuzz/corpus/NAME/`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Target::SceneToml => "scene-toml",
            Target::SceneJson => "scene-json",
            Target::Fhc => "fhc",
            Target::Texture => "texture",
            Target::EvalLines => "eval-lines",
            Target::Render => "render",
        }
    }

    /// The target called `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The longest input the driver makes for this target, in bytes.
    #[must_use]
    pub fn max_len(self) -> usize {
        match self {
            // Long enough for `softex eval`'s 64 KiB line limit to be reached.
            Target::EvalLines => 80 * 1024,
            Target::Fhc => 1024,
            _ => 4096,
        }
    }

    /// Tokens the driver inserts while mutating this target's inputs (text targets only).
    #[must_use]
    pub fn dictionary(self) -> &'static [&'static str] {
        match self {
            Target::SceneToml | Target::SceneJson => SCENE_WORDS,
            Target::Fhc => FHC_WORDS,
            Target::EvalLines => EVAL_WORDS,
            Target::Texture | Target::Render => &[],
        }
    }

    /// The input as the target reads it: the text, or the generated document of a
    /// structure-aware target (what a regression test needs).
    #[must_use]
    pub fn show(self, data: &[u8], limits: Limits) -> String {
        let mut u = Unstructured::new(data);
        match self {
            Target::Texture => {
                let (table, surface) = gen::textures(&mut u, limits);
                serde_json::to_string_pretty(&json!({"textures": table, "surface": {"color": surface}}))
                    .unwrap_or_default()
            }
            Target::Render => serde_json::to_string_pretty(&gen::scene(&mut u, limits)).unwrap_or_default(),
            _ => String::from_utf8_lossy(data).into_owned(),
        }
    }

    /// Run the target on `data`; its outcome class. Panics where softex does.
    #[must_use]
    pub fn run(self, data: &[u8], limits: Limits) -> String {
        match self {
            Target::SceneToml => scene_text(data, SceneSyntax::Toml),
            Target::SceneJson => scene_text(data, SceneSyntax::Json),
            Target::Fhc => fhc(data, limits),
            Target::Texture => texture(data, limits),
            Target::EvalLines => eval_lines(data),
            Target::Render => render_scene(data, limits),
        }
    }
}

const SCENE_WORDS: &[&str] = &[
    "[[key]]\nposition = [0, 0, 0]\nradius = 1\n",
    "[textures.t]\ntype = \"mix\"\na = \"t\"\nb = 0.5\n",
    "[[track]]\ntarget = \"key[0].radius\"\nkeys = [[0, 1], [1, 2]]\n",
    "[render]\nwidth = 4\nheight = 3\n",
    "[camera]\nposition = [0, 0, 5]\n",
    "radius",
    "position",
    "fhc",
    "type",
    "\"stripes\"",
    "\"cells\"",
    "\"ramp\"",
    "\"layers\"",
    "\"segment\"",
    "length",
    "axes",
    "rotation",
    "strength",
    "kernel",
    "\"blinn\"",
    "magic",
    "duration",
    "fps",
    "rest_time",
    "morph",
    "[[group]]",
    "[[morph]]",
    "[params]\n",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "0x10",
    "1_000",
    "\"\\u0000\"",
    "\"\u{1F600}\"",
    "\u{00e9}",
    "\"#ffffff\"",
    "\"#fff\"",
    "[",
    "]",
    "{",
    "}",
    "\"",
    "'''",
    "\"\"\"",
    "=",
    ",",
    "\n",
    "#",
    "null",
    "true",
    "{\"key\":[{\"position\":[0,0,0],\"radius\":1}]}",
    "\"key\":",
    "\"textures\":",
];

const FHC_WORDS: &[&str] = &[
    "x",
    "y",
    "z",
    "R",
    "t",
    "k",
    "pi",
    "tau",
    "e",
    "+",
    "-",
    "*",
    "/",
    "%",
    "^",
    "(",
    ")",
    ",",
    "sin(",
    "asin(",
    "atan2(",
    "pow(",
    "clamp(",
    "mix(",
    "smoothstep(",
    "mod(",
    "step(",
    "hypot(",
    "sqrt(",
    "ln(",
    "log(",
    "exp(",
    "fract(",
    "floor(",
    "sign(",
    "1e308",
    "1e-308",
    "5e-324",
    "0",
    "-0",
    "1e400",
    "0.5",
    "2",
    "3",
    ".",
    "e+",
    "E-",
    " ",
    "--",
    "^-",
    "nan",
    "inf",
    "\u{00b2}",
    "\u{2212}",
];

const EVAL_WORDS: &[&str] = &[
    "0 0 0\n",
    "1 2 3\n",
    "1,2,3\n",
    " \t",
    "#",
    "\r\n",
    "\n",
    "1e308",
    "-1e308",
    "5e-324",
    "1e400",
    "nan",
    "inf",
    "-0",
    "+1",
    ".5",
    "5.",
    "1_0",
    "0x1",
    "\u{00a0}",
    "\u{2009}",
    "\u{FEFF}",
    "\u{00e9}",
    "\u{1F600}",
    "\u{0}",
];

/// The first words of an error message, with numbers and quoted names dropped: the class of
/// error, not the instance (so that the pool does not fill with one error per number).
pub(crate) fn class(prefix: &str, msg: &str) -> String {
    let mut out = String::from(prefix);
    let mut quoted = false;
    for c in msg.chars() {
        if out.len() >= prefix.len() + 40 {
            break;
        }
        match c {
            '`' | '"' => quoted = !quoted,
            _ if quoted => {}
            'a'..='z' | 'A'..='Z' | ' ' | ':' => out.push(c),
            _ => {}
        }
    }
    out
}

/// The scene targets: parse, build the scene at its rest time and at a later time, query its
/// field, and format the error (whose snippet and path must be cut at character boundaries).
fn scene_text(data: &[u8], syntax: SceneSyntax) -> String {
    let Ok(src) = std::str::from_utf8(data) else {
        return "not-utf8".into();
    };
    let name = if syntax == SceneSyntax::Json { "fuzz.json" } else { "fuzz.toml" };
    let anim = match Animation::parse(src, name, syntax) {
        Ok(a) => a,
        Err(e) => return class("parse:", &e.to_string()),
    };
    let timing = anim.timing();
    let mut out = format!("ok:anim{}", u8::from(anim.is_animated()));
    for t in [anim.rest_time(), 0.0, timing.duration * 0.5, timing.duration] {
        match anim.scene_at(t) {
            Ok(scene) => {
                let field = scene.model.field();
                let n = scene.model.keys.len();
                for k in scene.model.keys.iter().take(4) {
                    let _ = field.sample(k.position);
                }
                let _ = field.sample(DVec3::ZERO);
                out.push_str(&format!(":k{}", n.min(3)));
            }
            Err(e) => {
                out.push_str(&class(":at:", &e.to_string()));
                break;
            }
        }
    }
    out
}

/// Points at which expressions, textures and fields are evaluated.
const POINTS: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [-0.0, 1.0, -1.0],
    [0.25, -3.7, 12.5],
    [1e-300, -1e-300, 5e-324],
    [1e8, -1e8, 3.0],
    [1e15, 2.5, -1e15],
    [1e300, -1e300, 1e300],
    [f64::MAX, f64::MIN, f64::MAX],
];

/// The `fhc` target: an expression parsed with the constants a key has (`R`, `t`, a `[params]`
/// name), evaluated, tested for affinity, blended and used in a map.
fn fhc(data: &[u8], limits: Limits) -> String {
    let Ok(src) = std::str::from_utf8(data) else {
        return "not-utf8".into();
    };
    let constants = [("R", 1.5), ("t", 0.25), ("k", -2.0)];
    let expr = match Expr::parse(src, &constants) {
        Ok(e) => e,
        Err(e) => return class("parse:", &e.to_string()),
    };
    let mut finite = true;
    for p in POINTS {
        finite &= expr.eval(p).is_finite();
    }
    if limits.known {
        let _ = expr.eval([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    }
    let affine = expr.as_affine();
    if let Some(a) = &affine {
        // The affine form is exact: it must agree with the bytecode where both are finite.
        for p in &POINTS[..5] {
            let (v, w) = (expr.eval(*p), a.eval(*p));
            assert!(
                !(v.is_finite() && w.is_finite()) || (v - w).abs() <= 1e-9 * (1.0 + v.abs()),
                "affine form of `{src}` gives {w} at {p:?}, the bytecode {v}"
            );
        }
    }
    let _ = expr.uses();
    let _ = expr.uses_constant("t");
    let blended = Expr::blend(&expr, &expr, 0.5);
    let _ = blended.eval([0.5, 0.5, 0.5]);
    if let Ok(map) = FhcMap::parse([src, "y", src], &constants) {
        let _ = map.eval(DVec3::new(0.3, -0.2, 0.9));
        let _ = FhcMap::blend(&map, &FhcMap::identity(), 0.25).eval(DVec3::ONE);
    }
    format!("ok:affine{}:finite{}", u8::from(affine.is_some()), u8::from(finite))
}

/// The texture target: a generated `textures` table compiled and evaluated every way a
/// renderer evaluates it.
fn texture(data: &[u8], limits: Limits) -> String {
    let mut u = Unstructured::new(data);
    let (table, surface) = gen::textures(&mut u, limits);
    let defs: BTreeMap<String, TextureDef> = match serde_json::from_value(Value::Object(table.clone())) {
        Ok(d) => d,
        Err(e) => return class("read:", &e.to_string()),
    };
    let mut lib = match TextureLibrary::compile(&defs) {
        Ok(l) => l,
        Err(e) => return class("compile:", &e.to_string()),
    };
    let inline = serde_json::from_value(surface).ok().map(|r| lib.compile_inline(&r, "surface.color"));
    if !limits.known && gen::expanded_size(&table) > gen::MAX_EXPANDED_NODES {
        // Issue 18 (shared sub-trees evaluated once per use): compiled, not evaluated.
        return "ok:too-big".into();
    }
    let fp = Footprint { du: DVec3::new(0.01, 0.0, 0.002), dv: DVec3::new(0.0, 0.03, 0.0) };
    let wide = Footprint { du: DVec3::splat(1e6), dv: DVec3::new(-1e-9, 1e9, 0.0) };
    let mut ids: Vec<_> = lib.names().map(|(_, id)| id).collect();
    if let Some(Ok(id)) = inline {
        ids.push(id);
    }
    let mut points: Vec<DVec3> = POINTS.iter().map(|p| DVec3::from_array(*p)).collect();
    for _ in 0..4 {
        points.push(DVec3::new(gen::coord(&mut u), gen::coord(&mut u), gen::coord(&mut u)));
    }
    if limits.known {
        points.push(DVec3::new(f64::NAN, 0.0, f64::INFINITY));
    }
    for &id in &ids {
        for &p in &points {
            let _ = lib.color(id, p);
            let _ = lib.scalar(id, p);
            let _ = lib.scalar_gradient(id, p);
            let _ = lib.color_filtered(id, p, &fp);
            let _ = lib.scalar_gradient_filtered(id, p, &wide);
        }
        // Ordinary points give finite answers (colours and scalars; gradients may overflow).
        for &p in &points[..4] {
            let c = lib.color_f64(id, p);
            assert!(c.is_finite(), "texture {} gives colour {c} at {p}", id.index());
            let s = lib.scalar(id, p);
            assert!(s.is_finite(), "texture {} gives scalar {s} at {p}", id.index());
        }
    }
    format!("ok:n{}", ids.len().min(8))
}

/// The default scene's field, for the eval target (built once).
fn default_field() -> &'static Field {
    static FIELD: OnceLock<Field> = OnceLock::new();
    FIELD.get_or_init(|| softex::Scene::default_scene().model.field())
}

/// The eval target: `softex eval`'s reading of standard input, its evaluation and JSON rows.
fn eval_lines(data: &[u8]) -> String {
    use softex_cli::points::{parse_point, read_line};
    let field = default_field();
    let mut input = BufReader::with_capacity(256, data);
    let mut line = Vec::new();
    let mut out = Vec::new();
    let mut n = 0;
    loop {
        match read_line(&mut input, &mut line) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return class("line:", &e),
        }
        let point =
            match std::str::from_utf8(&line).map_err(|_| "not UTF-8".to_string()).and_then(parse_point) {
                Ok(Some(p)) => p,
                Ok(None) => continue,
                Err(e) => return class("point:", &e),
            };
        let s = field.sample(point);
        let row =
            json!({"field": s.value, "gradient": s.gradient.to_array(), "fhc": s.fhc.map(|f| f.to_array())});
        serde_json::to_writer(&mut out, &row).expect("a row serialises");
        n += 1;
    }
    format!("ok:rows{}", n.min(3))
}

/// The render target: a generated small scene through the scene reader, the polygonizer,
/// the mesh writers, both renderers and the PNG writer.
fn render_scene(data: &[u8], limits: Limits) -> String {
    let mut u = Unstructured::new(data);
    let doc = gen::scene(&mut u, limits);
    let src = doc.to_string();
    let scene = match Animation::parse(&src, "fuzz.json", SceneSyntax::Json)
        .and_then(|a| a.scene_at(a.rest_time()))
    {
        Ok(s) => s,
        Err(e) => return class("parse:", &e.to_string()),
    };
    let mut out = String::from("ok");
    let field = scene.model.field();
    // A lattice of at most some 40³ cells over the surface's box: a finer cell's refusal takes
    // the polygonizer seconds (tests/fuzz_regressions.rs in the core), so only with `known`.
    let coarse = (!limits.known)
        .then(|| scene.model.surface_bounds().size().max_element() / 40.0)
        .filter(|c| c.is_finite() && *c > 0.0);
    let mut options =
        PolygonizeOptions::DEFAULT.with_max_cells(40_000).with_max_triangles(40_000).with_cancel(&CANCEL);
    if let Some(c) = coarse {
        options.cell = Some(
            options.cell.unwrap_or(0.0).max(c).max(PolygonizeOptions::default_cell(&field).unwrap_or(0.0)),
        );
    }
    match polygonize(&field, &options) {
        Ok((mesh, stats)) => {
            out.push_str(&format!(":mesh{}", stats.triangles.min(1)));
            for format in MeshFormat::ALL {
                let mut bytes = Vec::new();
                let mut opts = ExportOptions::default();
                opts.ply_encoding =
                    if u.arbitrary().unwrap_or(false) { PlyEncoding::Ascii } else { opts.ply_encoding };
                if let Err(e) = write_mesh(&mesh, format, &opts, &mut bytes) {
                    // A clear error, as `softex mesh` reports it (non-finite vertices).
                    out.push_str(&class(":write:", &e.to_string()));
                    break;
                }
            }
        }
        Err(e) => out.push_str(&class(":mesh:", &e.to_string())),
    }
    let mut overrides = RenderOverrides::default();
    overrides.max_cells = Some(40_000);
    overrides.max_triangles = Some(40_000);
    overrides.aov = u.arbitrary().unwrap_or(false);
    if scene.render.renderer == softex::RendererKind::Raster {
        overrides.cell = coarse.map(|c| scene.render.cell.unwrap_or(0.0).max(c));
    }
    let request = match RenderRequest::resolve(&scene, &overrides) {
        Ok(r) => r,
        Err(e) => return out + &class(":request:", &e.to_string()),
    };
    match render_cancellable(&scene, &request, &|_| {}, &CANCEL) {
        Ok(rendered) => {
            let img = &rendered.image;
            assert_eq!(img.pixels.len() as u64, u64::from(img.width) * u64::from(img.height));
            let mut png = Vec::new();
            softex::write_png(img, PngDepth::Eight, false, &mut png).expect("a PNG writes to memory");
            out.push_str(":image");
        }
        Err(e) => out.push_str(&class(":render:", &e.to_string())),
    }
    out
}
