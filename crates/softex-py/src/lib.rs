//! `softex` for Python: the extension module `softex._softex`, which the package `softex`
//! (`python/softex/`) re-exports.
//!
//! A thin layer over the core's front door (`softex::…`) and the command line's engine
//! (`softex_cli`: scene loading, atomic files, the animation engine), so that Python gets the
//! command line's defaults, limits, numbers, files and messages:
//!
//! - `scene.rs`: `Scene` (load, properties, `at`, `eval`), `load`/`loads`;
//! - `mesh.rs`: `Scene.mesh` and `Mesh`; `image.rs`: `Scene.render` and
//!   `Image`; `animate.rs`: `Scene.animate`;
//! - `run.rs`: long work on a thread of its own, the GIL released, stopped by Ctrl-C;
//! - `arrays.rs`: numpy in and out; `options.rs`: keyword arguments checked as the command
//!   line checks its flags; `error.rs`: errors as Python exceptions (`softex.SceneError`).

mod animate;
mod arrays;
mod error;
mod image;
mod mesh;
mod options;
mod run;
mod scene;

use std::path::PathBuf;

use pyo3::prelude::*;
use softex::SceneSyntax;

use crate::error::value_error;
use crate::scene::Scene;

/// A serde value (a summary, a render's figures) as Python dicts, lists and numbers.
pub(crate) fn to_python<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let json = serde_json::to_string(value).map_err(|e| value_error(e.to_string()))?;
    py.import("json")?.call_method1("loads", (json,))
}

/// Read a scene file: TOML, or JSON when the name ends in ``.json``; at most 64 MiB of UTF-8.
///
/// Raises :class:`SceneError` (a ``ValueError``) with the file, line, column and field when
/// the scene is invalid, and ``OSError`` (``FileNotFoundError``, ...) when it cannot be read.
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<Scene> {
    scene::load(py, path)
}

/// Read a scene from its text: ``format`` is ``"toml"`` or ``"json"``; ``name`` names it in
/// errors.
#[pyfunction]
#[pyo3(signature = (text, format = "toml", name = "<string>"))]
fn loads(py: Python<'_>, text: String, format: &str, name: &str) -> PyResult<Scene> {
    let syntax = match format {
        "toml" => SceneSyntax::Toml,
        "json" => SceneSyntax::Json,
        other => return Err(value_error(format!("format must be \"toml\" or \"json\", got \"{other}\""))),
    };
    Scene::parse(py, text, name.to_string(), syntax)
}

/// The built-in default scene (two droplets merging, the paper's Figure 3): what ``softex``
/// commands use without a scene file.
#[pyfunction]
fn default_scene(py: Python<'_>) -> PyResult<Scene> {
    Scene::parse(
        py,
        softex::DEFAULT_SCENE_TOML.to_string(),
        softex::DEFAULT_SCENE_NAME.to_string(),
        SceneSyntax::Toml,
    )
}

/// The built-in default animation (two droplets splitting): what ``softex animate`` uses
/// without a scene file.
#[pyfunction]
fn default_animation(py: Python<'_>) -> PyResult<Scene> {
    Scene::parse(
        py,
        softex::DEFAULT_ANIMATION_TOML.to_string(),
        softex_cli::load::DEFAULT_ANIMATION_NAME.to_string(),
        SceneSyntax::Toml,
    )
}

/// The JSON Schema of scene files (what ``softex schema`` prints), as a dict.
#[pyfunction]
fn schema(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    to_python(py, &softex::json_schema())
}

/// The extension module; `softex/__init__.py` re-exports it.
#[pymodule]
#[pyo3(name = "_softex")]
fn softex_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<mesh::Mesh>()?;
    m.add_class::<image::Image>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(loads, m)?)?;
    m.add_function(wrap_pyfunction!(default_scene, m)?)?;
    m.add_function(wrap_pyfunction!(default_animation, m)?)?;
    m.add_function(wrap_pyfunction!(schema, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
