//! The studio's state in plain Rust: the last good scene, its mesh and its last image.
//!
//! Every call either succeeds and moves the state forward, or fails with the errors as a JSON
//! array and leaves the state as it was: the page keeps showing the last good surface while
//! the text is broken. The wasm-bindgen wrapper (`lib.rs`) only hands this to JavaScript; the
//! native tests drive it directly.

use glam::DVec3;
use serde::Deserialize;
use serde_json::json;
use softex::{
    polygonize_into, render, write_mesh, write_png, Animation, Camera, ExportOptions, Image, Mesh,
    MeshFormat, PngDepth, PolygonizeOptions, PolygonizeStats, Projection, RenderOverrides, RenderRequest,
    RendererKind, Scene, SceneError, SceneSyntax, TextureFilter,
};

use crate::info;
use crate::source::{self, KeySource};

/// The errors of a failed call, as the page lists them: a JSON array of
/// `{line, column, path, message, text}` (line and column 1-based, 0 when the error has no
/// place in the text; `text` is the whole message as `softex check` prints it).
pub type Errors = String;

/// A scene read from text, with what the page needs to edit it.
struct Loaded {
    anim: Animation,
    /// Where each `[[key]]`'s position is written (TOML only; empty for JSON).
    keys: Vec<KeySource>,
}

/// The studio: scene, time, mesh, image.
#[derive(Default)]
pub struct Session {
    loaded: Option<Loaded>,
    /// The last good scene at `time`.
    scene: Option<Scene>,
    time: f64,
    mesh: Mesh,
    /// Where the next mesh is built.
    spare: Mesh,
    stats: Option<PolygonizeStats>,
    image: Option<Image>,
}

/// What the page asks of the Render button (JSON): size, the live view's camera, renderer.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderAsk {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The view to render; `None`: the scene's own camera.
    #[serde(default)]
    pub camera: Option<CameraAsk>,
    /// `"raster"` or `"raytrace"`; `None`: the scene's `[render] renderer`.
    #[serde(default)]
    pub renderer: Option<String>,
    /// Sub-samples per pixel; `None`: the scene's.
    #[serde(default)]
    pub samples: Option<u32>,
    /// `"box"` (antialiased textures) or `"none"`; `None`: the scene's `[render]
    /// texture_filter`.
    #[serde(default)]
    pub texture_filter: Option<String>,
}

/// A camera as the page holds it (the scene file's `[camera]` fields).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraAsk {
    /// Eye position.
    pub position: [f64; 3],
    /// The point at the image centre.
    pub look_at: [f64; 3],
    /// Up direction.
    pub up: [f64; 3],
    /// Vertical field of view, degrees (perspective).
    #[serde(default)]
    pub fov: Option<f64>,
    /// View height, world units (orthographic).
    #[serde(default)]
    pub height: Option<f64>,
}

impl Session {
    /// A session with no scene yet.
    #[must_use]
    pub fn new() -> Session {
        Session::default()
    }

    /// Read `src` (TOML, or JSON when `json`) and build it at `time`; on success it becomes
    /// the current scene and the result is the scene's facts as JSON (camera, lights, finish,
    /// keys, timing: `info.rs`) for an image of `width × height` (which the default camera
    /// frames).
    pub fn load(
        &mut self,
        src: &str,
        origin: &str,
        json: bool,
        time: f64,
        width: u32,
        height: u32,
    ) -> Result<String, Errors> {
        let syntax = if json { SceneSyntax::Json } else { SceneSyntax::Toml };
        let anim = Animation::parse(src, origin, syntax).map_err(|e| scene_errors(&e))?;
        let scene = anim.scene_at(time).map_err(|e| scene_errors(&e))?;
        let keys = if json { Vec::new() } else { source::key_sources(src) };
        self.loaded = Some(Loaded { anim, keys });
        self.commit(scene, time, width, height)
    }

    /// Move the current scene to `time` (seconds).
    pub fn set_time(&mut self, time: f64, width: u32, height: u32) -> Result<String, Errors> {
        let loaded = self.loaded.as_ref().ok_or_else(|| plain_error("no scene is loaded"))?;
        let scene = loaded.anim.scene_at(time).map_err(|e| scene_errors(&e))?;
        self.commit(scene, time, width, height)
    }

    fn commit(&mut self, scene: Scene, time: f64, width: u32, height: u32) -> Result<String, Errors> {
        let loaded = self.loaded.as_ref().expect("a scene is loaded");
        let out = info::scene_json(&scene, &loaded.anim, &loaded.keys, time, width, height);
        self.scene = Some(scene);
        self.time = time;
        Ok(out.to_string())
    }

    /// Polygonize the current scene with per-vertex texture colours (as `softex mesh
    /// --colors`) at the polygonizer's default cell (`softex mesh`'s) divided by `detail`:
    /// 1 is exactly `softex mesh`'s mesh, 2 a cell half as large, ½ twice as large (a preview).
    /// The result is the polygonizer's statistics as JSON (`cell` the cell used); the arrays
    /// are read with [`Session::mesh`].
    pub fn polygonize(&mut self, detail: f64) -> Result<String, Errors> {
        if !(detail.is_finite() && detail > 0.0) {
            return Err(plain_error(&format!("the mesh detail must be a finite number > 0, got {detail}")));
        }
        let scene = self.scene.as_ref().ok_or_else(|| plain_error("no scene is loaded"))?;
        let field = scene.model.try_field().map_err(|e| plain_error(&e.to_string()))?;
        let surface = &scene.surface;
        let vertex_color = |fhc: DVec3, _p: DVec3| -> [u8; 3] {
            surface.textures.color(surface.color, fhc).to_array().map(softex::linear_to_srgb8)
        };
        let cell = PolygonizeOptions::default_cell(&field).filter(|_| detail != 1.0).map(|c| c / detail);
        let mut opts = PolygonizeOptions::DEFAULT.with_color(&vertex_color);
        if let Some(cell) = cell {
            opts = opts.with_cell(cell);
        }
        // Into the spare buffer, so that a failure keeps the last good mesh; the two buffers
        // swap roles on success, and their allocations are reused.
        match polygonize_into(&field, &opts, &mut self.spare) {
            Ok(stats) => {
                std::mem::swap(&mut self.mesh, &mut self.spare);
                self.stats = Some(stats);
                Ok(serde_json::to_string(&stats).expect("stats serialize"))
            }
            Err(e) => Err(plain_error(&e.named(&scene.model).to_string())),
        }
    }

    /// The current mesh.
    #[must_use]
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Render the current scene as `ask` (JSON, [`RenderAsk`]) says; the image is kept for
    /// [`Session::rgba`] and [`Session::png`], and the result is the render's statistics as
    /// JSON (`softex render --summary json`'s fields).
    pub fn render(&mut self, ask: &str) -> Result<String, Errors> {
        let ask: RenderAsk =
            serde_json::from_str(ask).map_err(|e| plain_error(&format!("bad render request: {e}")))?;
        let mut scene = self.scene.clone().ok_or_else(|| plain_error("no scene is loaded"))?;
        if let Some(c) = &ask.camera {
            scene.camera = Some(camera_from(c).map_err(|e| plain_error(&e))?);
        }
        let mut o = RenderOverrides::NONE;
        o.size = Some((ask.width, ask.height));
        o.samples = ask.samples;
        o.renderer = match ask.renderer.as_deref() {
            None => None,
            Some(name) => Some(
                RendererKind::from_name(name)
                    .ok_or_else(|| plain_error(&format!("unknown renderer `{name}`")))?,
            ),
        };
        o.texture_filter = match ask.texture_filter.as_deref() {
            None => None,
            Some(name) => {
                Some(TextureFilter::ALL.into_iter().find(|f| f.name() == name).ok_or_else(|| {
                    plain_error(&format!("unknown texture filter `{name}` (allowed: `box`, `none`)"))
                })?)
            }
        };
        let request = RenderRequest::resolve(&scene, &o).map_err(|e| plain_error(&e.to_string()))?;
        let out = render(&scene, &request, &|_| {}).map_err(|e| plain_error(&e.to_string()))?;
        self.image = Some(out.image);
        Ok(serde_json::to_string(&out.stats).expect("stats serialize"))
    }

    /// The last rendered image as opaque 8-bit sRGB RGBA (the pixels of `softex render`'s
    /// PNG, which has no alpha), for a canvas; empty before the first render.
    #[must_use]
    pub fn rgba(&self) -> Vec<u8> {
        let Some(image) = &self.image else { return Vec::new() };
        let rgb = image.to_srgb8_with_alpha(false);
        let mut out = Vec::with_capacity(rgb.len() / 3 * 4);
        for px in rgb.chunks_exact(3) {
            out.extend_from_slice(&[px[0], px[1], px[2], 255]);
        }
        out
    }

    /// The last rendered image as `softex render` writes it (8-bit sRGB PNG, no alpha).
    pub fn png(&self) -> Result<Vec<u8>, Errors> {
        let image = self.image.as_ref().ok_or_else(|| plain_error("nothing rendered yet"))?;
        let mut out = Vec::new();
        write_png(image, PngDepth::Eight, false, &mut out).map_err(|e| plain_error(&e.to_string()))?;
        Ok(out)
    }

    /// The current mesh as `softex mesh --colors OUT.glb` writes it.
    pub fn glb(&self) -> Result<Vec<u8>, Errors> {
        let mut out = Vec::new();
        write_mesh(&self.mesh, MeshFormat::Glb, &ExportOptions::default(), &mut out)
            .map_err(|e| plain_error(&e.to_string()))?;
        Ok(out)
    }

    /// The current mesh's statistics, if there is one.
    #[must_use]
    pub fn stats(&self) -> Option<&PolygonizeStats> {
        self.stats.as_ref()
    }
}

/// A camera from the page's numbers, checked as a scene file's would be.
fn camera_from(c: &CameraAsk) -> Result<Camera, String> {
    let v = |a: [f64; 3]| DVec3::from_array(a);
    let projection = match (c.fov, c.height) {
        (Some(fov_y), None) => Projection::Perspective { fov_y },
        (None, Some(height)) => Projection::Orthographic { height },
        _ => return Err("the camera needs exactly one of `fov` and `height`".into()),
    };
    let camera = Camera { position: v(c.position), look_at: v(c.look_at), up: v(c.up), projection };
    camera.validate()?;
    Ok(camera)
}

/// A scene error as the page's error list.
fn scene_errors(e: &SceneError) -> Errors {
    json!([{
        "line": e.line,
        "column": e.column,
        "path": e.path,
        "message": e.message,
        "text": e.to_string(),
    }])
    .to_string()
}

/// An error that has no place in the text.
fn plain_error(message: &str) -> Errors {
    json!([{ "line": 0, "column": 0, "path": "", "message": message, "text": message }]).to_string()
}
