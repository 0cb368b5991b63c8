//! Errors as Python exceptions: a scene's own errors as `softex.SceneError` (a `ValueError`
//! with the file, line, column, field and message), the engine's as `ValueError` or `OSError`
//! with the command line's words.

use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use softex_cli::CliError;

/// `softex._errors.SceneError`, defined in Python (so that it has a plain constructor and
/// pickles), looked up once.
static SCENE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// A `softex.SceneError` with `text` as its message (what the command line prints) and the
/// located parts as attributes.
pub fn scene_error(
    py: Python<'_>,
    text: &str,
    path: &str,
    line: usize,
    column: usize,
    field: &str,
    message: &str,
) -> PyErr {
    match SCENE_ERROR.import(py, "softex._errors", "SceneError") {
        Ok(class) => match class.call1((text, path, line, column, field, message)) {
            Ok(e) => PyErr::from_value(e),
            Err(e) => e,
        },
        Err(e) => e,
    }
}

/// A scene file's error, located, as `softex.SceneError`; `str()` of it is what `softex check`
/// prints.
pub fn from_scene(py: Python<'_>, e: &softex::SceneError) -> PyErr {
    scene_error(py, &e.to_string(), &e.origin, e.line, e.column, &e.path, &e.message)
}

/// An error reading the scene file `path`: `OSError` (its subclass by cause) where the file
/// cannot be read, `softex.SceneError` (unlocated) where its content is refused (too large,
/// not UTF-8).
pub fn from_read(py: Python<'_>, path: &std::path::Path, e: &CliError) -> PyErr {
    let text = e.to_string();
    match std::fs::metadata(path) {
        Err(io) => match io.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(text),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(text),
            _ => PyOSError::new_err(text),
        },
        Ok(m) if m.is_dir() => PyIsADirectoryError::new_err(text),
        Ok(_) => match std::fs::File::open(path) {
            Err(io) if io.kind() == std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(text),
            Err(_) => PyOSError::new_err(text),
            Ok(_) => {
                let subject = e.subject().unwrap_or_default();
                scene_error(py, &text, subject, 0, 0, "", e.message())
            }
        },
    }
}

/// `ValueError(message)`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}
