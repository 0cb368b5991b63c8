//! softex in the browser: the core's front door behind wasm-bindgen, for softex studio (`web/`).
//!
//! Built for `wasm32-unknown-unknown` (single-threaded: rayon runs every parallel loop on the
//! calling thread) and run inside a Web Worker, so that meshing and rendering never block the
//! page. Parsing, meshing, rendering and errors are the core's own (`softex::…`); this crate
//! only moves text and numbers across:
//!
//! - [`Studio::load`] / [`Studio::set_time`]: a scene from text at a time, or the errors as a
//!   JSON array of `{line, column, path, message, text}` (the last good scene stays current);
//! - [`Studio::polygonize`]: the mesh with per-vertex texture colours, as `softex mesh
//!   --colors` makes it;
//! - [`Studio::positions`], [`Studio::normals`], [`Studio::fhc`], [`Studio::colors`],
//!   [`Studio::indices`]: the mesh's arrays as typed-array **views into wasm memory**, not
//!   copies. A view is valid until the next call into this module (which may grow the memory);
//!   the worker copies each one once, into a buffer it transfers to the page without a copy.
//! - [`Studio::render`]: softex's full image (rasterizer or ray tracer), [`Studio::rgba`] its
//!   pixels (a view again), [`Studio::png`] and [`Studio::glb`] the downloads.
#![warn(missing_docs)]

mod info;
mod session;
mod source;

use js_sys::{Float32Array, Uint32Array, Uint8Array};
use wasm_bindgen::prelude::*;

pub use session::{CameraAsk, Errors, RenderAsk, Session};
pub use source::{key_sources, KeySource};

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_namespace = console, js_name = error)]
    fn console_error(message: &str);
}

/// The studio's state behind JavaScript: one per worker.
#[wasm_bindgen]
pub struct Studio {
    session: Session,
    /// The last image as RGBA bytes, kept here so that [`Studio::rgba`] can lend a view.
    rgba: Vec<u8>,
}

impl Default for Studio {
    fn default() -> Self {
        Studio::new()
    }
}

#[wasm_bindgen]
impl Studio {
    /// A studio with no scene. Also routes Rust panics to `console.error` (a panic is a bug:
    /// the worker reports it and the page starts a fresh worker).
    #[wasm_bindgen(constructor)]
    #[must_use]
    pub fn new() -> Studio {
        std::panic::set_hook(Box::new(|info| console_error(&format!("softex-wasm panicked: {info}"))));
        Studio { session: Session::new(), rgba: Vec::new() }
    }

    /// Read a scene (TOML, or JSON when `json`) and build it at `time`; returns the scene's
    /// facts as JSON (camera for a `width × height` view, lights, keys, timing), or throws the
    /// errors (a JSON array as a string).
    pub fn load(
        &mut self,
        src: &str,
        origin: &str,
        json: bool,
        time: f64,
        width: u32,
        height: u32,
    ) -> Result<String, JsValue> {
        self.session.load(src, origin, json, time, width, height).map_err(into_js)
    }

    /// The current scene at another time; as [`Studio::load`].
    pub fn set_time(&mut self, time: f64, width: u32, height: u32) -> Result<String, JsValue> {
        self.session.set_time(time, width, height).map_err(into_js)
    }

    /// Polygonize the current scene at `softex mesh`'s default cell divided by `detail` (1:
    /// exactly `softex mesh`'s mesh); returns the statistics as JSON (`vertices`, `triangles`,
    /// `components`, `cell`, …).
    pub fn polygonize(&mut self, detail: f64) -> Result<String, JsValue> {
        self.session.polygonize(detail).map_err(into_js)
    }

    /// Vertex positions, `x y z` per vertex (a view into wasm memory).
    #[must_use]
    pub fn positions(&self) -> Float32Array {
        // SAFETY (all views): the slice lives in `self`, which JavaScript cannot drop or change
        // while the view is read; the view is documented as invalid after the next call.
        unsafe { Float32Array::view(self.session.mesh().positions.as_flattened()) }
    }

    /// The world position the mesh's positions are relative to (`[0, 0, 0]` unless the mesh
    /// lies far from the origin: `Mesh::origin`); the view places the mesh there.
    #[must_use]
    pub fn origin(&self) -> Vec<f64> {
        self.session.mesh().origin.to_vec()
    }

    /// Unit normals, per vertex (a view).
    #[must_use]
    pub fn normals(&self) -> Float32Array {
        unsafe { Float32Array::view(self.session.mesh().normals.as_flattened()) }
    }

    /// Texture coordinates `<f,h,c>`, per vertex (a view).
    #[must_use]
    pub fn fhc(&self) -> Float32Array {
        unsafe { Float32Array::view(self.session.mesh().fhc.as_flattened()) }
    }

    /// Texture colours, 8-bit sRGB `r g b` per vertex (a view; empty without colours).
    #[must_use]
    pub fn colors(&self) -> Uint8Array {
        let colors = self.session.mesh().colors.as_deref().unwrap_or_default();
        unsafe { Uint8Array::view(colors.as_flattened()) }
    }

    /// Triangles, three vertex indices each, counter-clockwise seen from outside (a view).
    #[must_use]
    pub fn indices(&self) -> Uint32Array {
        unsafe { Uint32Array::view(self.session.mesh().triangles.as_flattened()) }
    }

    /// Render the current scene; `ask` is JSON: `{width, height, camera?: {position, look_at,
    /// up, fov | height}, renderer?: "raster" | "raytrace", samples?, texture_filter?: "box" |
    /// "none"}`. Returns the render's
    /// statistics as JSON; the pixels are [`Studio::rgba`].
    pub fn render(&mut self, ask: &str) -> Result<String, JsValue> {
        let stats = self.session.render(ask).map_err(into_js)?;
        self.rgba = self.session.rgba();
        Ok(stats)
    }

    /// The last image's pixels, opaque 8-bit sRGB RGBA, rows top to bottom (a view).
    #[must_use]
    pub fn rgba(&self) -> Uint8Array {
        unsafe { Uint8Array::view(&self.rgba) }
    }

    /// The last image as `softex render` writes it (PNG).
    pub fn png(&self) -> Result<Vec<u8>, JsValue> {
        self.session.png().map_err(into_js)
    }

    /// The current mesh as `softex mesh --colors` writes it (GLB).
    pub fn glb(&self) -> Result<Vec<u8>, JsValue> {
        self.session.glb().map_err(into_js)
    }
}

/// The built-in default scene (what `softex render` draws without a scene file): the page's
/// text when no example is asked for.
#[wasm_bindgen]
#[must_use]
pub fn default_scene_toml() -> String {
    softex::DEFAULT_SCENE_TOML.to_string()
}

fn into_js(errors: Errors) -> JsValue {
    JsValue::from_str(&errors)
}
