//! `Scene.render` and `softex.Image`: a render with the command line's rules, its pixels as
//! numpy arrays, and the command line's PNG and OpenEXR writers.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use softex::{render_cancellable, write_exr, write_png, PngDepth, RenderError, RenderRequest, Rendered};
use softex_cli::atomic::AtomicFile;
use softex_cli::CliError;

use crate::arrays::to_array;
use crate::error::value_error;
use crate::options::{check_time, output_error, RenderArgs};
use crate::run::{detached, interruptible, quiet};
use crate::scene::Inner;

/// Why a render failed, carried out of the work thread.
enum Failure {
    Scene(softex::SceneError),
    Render(RenderError),
}

/// `Scene.render`: resolve the options over the scene's `[render]` table with the core's rules,
/// then render without the GIL (stopped by Ctrl-C).
pub fn render(
    py: Python<'_>,
    inner: &Arc<Inner>,
    args: &RenderArgs<'_>,
    time: f64,
    aov: bool,
) -> PyResult<Image> {
    let time = check_time(time)?;
    let overrides = args.overrides(aov)?;
    let cancel = AtomicBool::new(false);
    let work = || -> Result<Rendered, Failure> {
        let frame = inner.frame(time).map_err(Failure::Scene)?;
        let request = RenderRequest::resolve(&frame.scene, &overrides).map_err(Failure::Render)?;
        render_cancellable(&frame.scene, &request, &|_| {}, &cancel).map_err(Failure::Render)
    };
    let rendered = interruptible(py, &cancel, quiet, work)?.map_err(|e| match e {
        Failure::Scene(e) => crate::error::from_scene(py, &e),
        Failure::Render(e) => value_error(render_error(&e)),
    })?;
    Ok(Image { rendered: Arc::new(rendered) })
}

/// A render's error, the polygonizer's caps named as keyword arguments.
pub fn render_error(e: &RenderError) -> String {
    match e {
        RenderError::Mesh(m) => format!("{m} (raise max_cells or max_triangles, or use a larger cell)"),
        other => other.to_string(),
    }
}

/// A rendered image, from :meth:`Scene.render`.
///
/// ``numpy.asarray(img)`` gives its pixels as the PNG has them: ``(H, W, 4)`` uint8, sRGB,
/// with the coverage as straight alpha (RGB is the surface over the scene's background).
/// :attr:`linear` has the linear values, :attr:`aov` the A-buffer's planes. Jupyter shows it
/// (``_repr_png_``). Each access makes new arrays.
#[pyclass(module = "softex", name = "Image", frozen)]
pub struct Image {
    rendered: Arc<Rendered>,
}

impl Image {
    fn shape(&self, channels: usize) -> [usize; 3] {
        let img = &self.rendered.image;
        [img.height as usize, img.width as usize, channels]
    }

    /// The PNG `softex render` writes (8-bit RGB by default).
    fn png(&self, alpha: bool, png16: bool) -> Result<Vec<u8>, String> {
        let depth = if png16 { PngDepth::Sixteen } else { PngDepth::Eight };
        let mut out = Vec::new();
        write_png(&self.rendered.image, depth, alpha, &mut out)
            .map_err(|e| format!("cannot write the PNG: {e}"))?;
        Ok(out)
    }
}

#[pymethods]
impl Image {
    /// Width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.rendered.image.width
    }

    /// Height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.rendered.image.height
    }

    /// ``(width, height)``.
    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.rendered.image.width, self.rendered.image.height)
    }

    /// The pixels, ``(H, W, 4)`` uint8: sRGB (as ``softex render`` writes them) and coverage
    /// alpha, ``round(255 a)``. ``dtype`` converts; the array is always new.
    #[pyo3(signature = (dtype = None, copy = None))]
    fn __array__<'py>(
        &self,
        py: Python<'py>,
        dtype: Option<&Bound<'py, PyAny>>,
        copy: Option<bool>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let _ = copy; // always a new array, which no copy=False forbids
        let img = &self.rendered.image;
        let bytes = detached(py, || img.to_srgb8_with_alpha(true))?;
        let a = to_array(py, &self.shape(4), bytes).into_any();
        match dtype {
            Some(d) if !d.is_none() => a.call_method1("astype", (d,)),
            _ => Ok(a),
        }
    }

    /// Linear RGB and coverage: ``(H, W, 4)`` float32, what the renderer computed.
    #[getter]
    fn linear<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        let img = &self.rendered.image;
        let data: Vec<f32> =
            img.pixels.iter().zip(&img.alpha).flat_map(|(p, &a)| [p.x, p.y, p.z, a]).collect();
        to_array(py, &self.shape(4), data)
    }

    /// The A-buffer's planes if rendered with ``aov=True``, else ``None``: a dict of
    /// float32 arrays, ``"fhc"`` ``(H, W, 3)`` (``<f,h,c>``), ``"normal"`` ``(H, W, 3)``
    /// (world-space unit normal), ``"depth"`` ``(H, W)`` (view depth, ``inf`` where empty),
    /// ``"coverage"`` ``(H, W)``. Per pixel, those of the fragment covering most of it.
    #[getter]
    fn aov<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(planes) = &self.rendered.aov else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("fhc", to_array(py, &self.shape(3), planes.fhc.as_flattened().to_vec()))?;
        d.set_item("normal", to_array(py, &self.shape(3), planes.normal.as_flattened().to_vec()))?;
        d.set_item("depth", to_array(py, &self.shape(1)[..2], planes.depth.clone()))?;
        d.set_item("coverage", to_array(py, &self.shape(1)[..2], planes.coverage.clone()))?;
        Ok(Some(d))
    }

    /// What the render did: the renderer, size, samples, the polygonizer's or the ray tracer's
    /// counts, and each stage's seconds (the ``stats`` of ``softex render --summary json``).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::to_python(py, &self.rendered.stats)
    }

    /// Write the image to ``path``: a ``.png`` as ``softex render`` writes it (8-bit sRGB
    /// RGB; ``alpha=True`` adds the coverage, ``png16=True`` 16-bit channels), or, for an
    /// image rendered with ``aov=True``, an ``.exr`` as ``softex render --aov`` writes it
    /// (beauty, coverage, ``<f,h,c>``, normal, depth). The file appears complete or not at
    /// all.
    #[pyo3(signature = (path, alpha = false, png16 = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, alpha: bool, png16: bool) -> PyResult<()> {
        let name = path.display().to_string();
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let exr = match ext.as_deref() {
            Some("png") => false,
            Some("exr") => true,
            _ => {
                return Err(value_error(format!(
                    "{name}: the output must be a .png file (or .exr, for the AOV planes of a render with aov=True)"
                )))
            }
        };
        if exr && self.rendered.aov.is_none() {
            return Err(value_error(format!("{name}: an .exr holds the AOV planes: render with aov=True")));
        }
        if exr && (alpha || png16) {
            return Err(value_error(format!("{name}: alpha and png16 apply to PNG files")));
        }
        let rendered = &*self.rendered;
        detached(py, || {
            let mut file = AtomicFile::create(&path)?;
            let mut buf = std::io::BufWriter::new(file.file());
            let result = match &rendered.aov {
                Some(planes) if exr => write_exr(&rendered.image, planes, &mut buf)
                    .map_err(|e| format!("cannot write the EXR: {e}")),
                _ => {
                    let depth = if png16 { PngDepth::Sixteen } else { PngDepth::Eight };
                    write_png(&rendered.image, depth, alpha, &mut buf)
                        .map_err(|e| format!("cannot write the PNG: {e}"))
                }
            };
            result.map_err(|e| CliError::new(&name, e))?;
            buf.flush().map_err(|e| CliError::new(&name, format!("cannot write the file: {e}")))?;
            drop(buf);
            file.commit()
        })?
        .map_err(|e| output_error(&path, &e))
    }

    /// The image as a ``PIL.Image.Image`` in mode ``"RGBA"`` (needs Pillow): the pixels of
    /// ``numpy.asarray(img)``.
    fn to_pil<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pil = py.import("PIL.Image")?;
        let pixels = self.__array__(py, None, None)?;
        pil.call_method1("fromarray", (pixels,))
    }

    /// The PNG Jupyter shows: what ``softex render`` writes (8-bit sRGB, no alpha).
    fn _repr_png_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let png = detached(py, || self.png(false, false))?.map_err(value_error)?;
        Ok(PyBytes::new(py, &png))
    }

    fn __repr__(&self) -> String {
        let s = &self.rendered.stats;
        format!(
            "<softex.Image: {}×{}, {} samples/pixel, {}{}>",
            s.width,
            s.height,
            s.samples,
            s.renderer.name(),
            if self.rendered.aov.is_some() { ", AOVs" } else { "" }
        )
    }
}
