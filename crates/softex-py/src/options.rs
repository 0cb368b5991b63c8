//! Keyword arguments checked as the command line checks its flags: times, counts, and the
//! render options over a scene's `[render]` table ([`RenderOverrides`], resolved by the core).

use std::path::Path;

use pyo3::exceptions::{PyFileNotFoundError, PyIsADirectoryError, PyNotADirectoryError, PyOSError};
use pyo3::prelude::*;
use softex::{RenderOverrides, RendererKind, TextureFilter};
use softex_cli::CliError;

use crate::error::value_error;

/// `time`: a finite number of seconds (the words of `softex --time`).
pub fn check_time(time: f64) -> PyResult<f64> {
    if time.is_finite() {
        Ok(time)
    } else {
        Err(value_error(format!("the time must be a finite number of seconds, got {time}")))
    }
}

/// `max_triangles`, `max_cells`: a whole number >= 1.
pub fn check_count(name: &str, n: Option<u64>) -> PyResult<Option<u64>> {
    match n {
        Some(0) => Err(value_error(format!("{name} must be at least 1"))),
        n => Ok(n),
    }
}

/// `renderer`: `"raster"` or `"raytrace"`.
pub fn renderer(name: Option<&str>) -> PyResult<Option<RendererKind>> {
    name.map(|n| {
        RendererKind::from_name(n).ok_or_else(|| {
            let names: Vec<String> = RendererKind::ALL.iter().map(|k| format!("\"{}\"", k.name())).collect();
            value_error(format!("renderer must be {}, got \"{n}\"", names.join(" or ")))
        })
    })
    .transpose()
}

/// `texture_filter`: `"box"` or `"none"`.
pub fn texture_filter(name: Option<&str>) -> PyResult<Option<TextureFilter>> {
    name.map(|n| {
        TextureFilter::ALL.into_iter().find(|f| f.name() == n).ok_or_else(|| {
            let names: Vec<String> = TextureFilter::ALL.iter().map(|f| format!("\"{}\"", f.name())).collect();
            value_error(format!("texture_filter must be {}, got \"{n}\"", names.join(" or ")))
        })
    })
    .transpose()
}

/// The render keyword arguments, as overrides of the scene's `[render]` table (`None` keeps
/// the scene's value); checked against the scene later, by the core's
/// [`RenderRequest::resolve`](softex::RenderRequest::resolve).
pub struct RenderArgs<'a> {
    /// `(width, height)`, pixels.
    pub size: Option<(i64, i64)>,
    /// Sub-samples per pixel.
    pub samples: Option<u32>,
    /// `"raster"` or `"raytrace"`.
    pub renderer: Option<&'a str>,
    /// The rasterizer's polygonizer cell.
    pub cell: Option<f64>,
    /// Hard shadows (ray tracer).
    pub shadows: Option<bool>,
    /// The ray tracer's antialiasing threshold.
    pub aa_threshold: Option<f32>,
    /// The polygonizer's triangle cap.
    pub max_triangles: Option<u64>,
    /// The polygonizer's lattice-cell cap.
    pub max_cells: Option<u64>,
    /// `"box"` or `"none"`.
    pub texture_filter: Option<&'a str>,
}

impl RenderArgs<'_> {
    /// The overrides, with the checks that need no scene.
    pub fn overrides(&self, aov: bool) -> PyResult<RenderOverrides> {
        let mut o = RenderOverrides::NONE;
        o.size = match self.size {
            None => None,
            Some((w, h)) => match (u32::try_from(w), u32::try_from(h)) {
                (Ok(w), Ok(h)) => Some((w, h)),
                _ => {
                    return Err(value_error(format!(
                        "size must be (width, height) in pixels, each 1 to {}, got ({w}, {h})",
                        softex::MAX_IMAGE_SIDE
                    )))
                }
            },
        };
        o.samples = self.samples;
        o.renderer = renderer(self.renderer)?;
        o.cell = self.cell;
        o.shadows = self.shadows;
        o.aa_threshold = self.aa_threshold;
        o.max_triangles = check_count("max_triangles", self.max_triangles)?;
        o.max_cells = check_count("max_cells", self.max_cells)?;
        o.texture_filter = texture_filter(self.texture_filter)?;
        o.aov = aov;
        Ok(o)
    }
}

/// The engine's error about the output `path` (from its checks or from creating the file): an
/// `OSError` of the kind the path shows (a missing directory, a directory in the way), with
/// the command line's words.
pub fn output_error(path: &Path, e: &CliError) -> PyErr {
    let text = e.to_string();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if path.is_dir() {
        PyIsADirectoryError::new_err(text)
    } else if !dir.exists() {
        PyFileNotFoundError::new_err(text)
    } else if !dir.is_dir() {
        PyNotADirectoryError::new_err(text)
    } else {
        PyOSError::new_err(text)
    }
}
