//! `softex.Scene`: a scene file read once (an animation: the scene at any time), its
//! properties, and the work on it — field queries here, meshes (`mesh.rs`), images
//! (`image.rs`) and animations (`animate.rs`) delegated.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use glam::DVec3;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyType};
use rayon::prelude::*;
use softex::{Animation, Field, Key, KeyShape, SceneSyntax, Timing};

use crate::arrays::{shape_text, to_array, Points};
use crate::error::{self, value_error};
use crate::options::check_time;
use crate::run::{detached, interruptible, quiet};
use crate::{animate, image, mesh};

/// Points evaluated together (one task of the parallel loop; the cancel flag is read per chunk).
const CHUNK: usize = 4096;

/// Fewer points than this are evaluated without a thread of their own (too quick to interrupt).
const SMALL: usize = 1 << 16;

/// A scene and the field compiled from it (once, when first needed).
pub struct Frame {
    /// The scene.
    pub scene: softex::Scene,
    field: OnceLock<Field>,
}

impl Frame {
    fn new(scene: softex::Scene) -> Frame {
        Frame { scene, field: OnceLock::new() }
    }

    /// The scene's field.
    pub fn field(&self) -> &Field {
        self.field.get_or_init(|| self.scene.model.field())
    }
}

/// A frame held by the scene, or built for another time.
pub enum FrameRef<'a> {
    /// The scene's own (time 0, or the time of a `Scene.at`).
    Held(&'a Frame),
    /// Built for the time asked for.
    Built(Box<Frame>),
}

impl std::ops::Deref for FrameRef<'_> {
    type Target = Frame;
    fn deref(&self) -> &Frame {
        match self {
            FrameRef::Held(f) => f,
            FrameRef::Built(f) => f,
        }
    }
}

/// Where a scene came from.
pub struct Source {
    /// The text, as read.
    pub text: String,
    /// Its syntax.
    pub syntax: SceneSyntax,
}

/// What a `softex.Scene` holds (shared, immutable).
pub struct Inner {
    /// The scene's name in messages (a file name, `<string>`, `<dict>`).
    pub name: String,
    /// The text it was read from (`None` for `Scene.at`).
    pub source: Option<Source>,
    /// The animation (`None` for `Scene.at`: a still).
    pub animation: Option<Animation>,
    /// The time a `Scene.at` was taken at.
    pub at: Option<f64>,
    /// Length and frame rate.
    pub timing: Timing,
    /// The scene at time 0 (or at `at`).
    pub rest: Frame,
}

impl Inner {
    /// The scene at `time`: the held one at time 0 (and always for a still or a `Scene.at`).
    pub fn frame(&self, time: f64) -> Result<FrameRef<'_>, softex::SceneError> {
        match &self.animation {
            Some(a) if time != 0.0 && a.is_animated() => {
                Ok(FrameRef::Built(Box::new(Frame::new(a.scene_at(time)?))))
            }
            _ => Ok(FrameRef::Held(&self.rest)),
        }
    }
}

/// A scene: read once from a scene file (TOML or JSON), giving the scene at any time.
///
/// Make one with :func:`softex.load`, :func:`softex.loads` or :meth:`Scene.from_dict`. A
/// still scene is the same at every time; an animated one (tracks, morphs, `t` in `fhc`)
/// changes with the ``time`` argument of :meth:`eval`, :meth:`mesh` and :meth:`render`, and
/// :meth:`animate` renders its frames. Scenes are immutable and safe to share between
/// threads; the work releases the GIL.
#[pyclass(module = "softex", name = "Scene", frozen)]
pub struct Scene {
    /// Shared with the work running without the GIL.
    pub inner: Arc<Inner>,
}

impl Scene {
    /// Read `text` (the scene file's content) named `name`, without the GIL.
    pub fn parse(py: Python<'_>, text: String, name: String, syntax: SceneSyntax) -> PyResult<Scene> {
        let parsed = detached(py, || {
            let a = softex_cli::load::parse_animation(&text, &name, syntax)?;
            let rest = a.scene_at(0.0)?;
            Ok::<_, softex::SceneError>((a, rest))
        })?;
        let (animation, rest) = parsed.map_err(|e| error::from_scene(py, &e))?;
        Ok(Scene {
            inner: Arc::new(Inner {
                name,
                source: Some(Source { text, syntax }),
                timing: animation.timing(),
                animation: Some(animation),
                at: None,
                rest: Frame::new(rest),
            }),
        })
    }

    fn is_animated(&self) -> bool {
        self.inner.animation.as_ref().is_some_and(Animation::is_animated)
    }
}

#[pymethods]
impl Scene {
    /// Read a scene from a dict shaped like the scene file (as ``json.load`` or ``tomllib``
    /// give it; numpy arrays and scalars are fine). ``name`` names it in errors.
    ///
    /// Errors raise :class:`SceneError` with the field's path (``e.field``); its line and
    /// column are those of the dict written as indented JSON.
    #[classmethod]
    #[pyo3(signature = (d, name = "<dict>"))]
    fn from_dict(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        d: &Bound<'_, PyAny>,
        name: &str,
    ) -> PyResult<Scene> {
        let json = py.import("json")?;
        let kw = PyDict::new(py);
        kw.set_item("indent", 2)?;
        kw.set_item("allow_nan", false)?;
        kw.set_item("default", py.import("softex._util")?.getattr("json_default")?)?;
        let text: String = json.call_method("dumps", (d,), Some(&kw))?.extract()?;
        Scene::parse(py, text, name.to_string(), SceneSyntax::Json)
    }

    /// The scene's name: its file name as given, or ``"<string>"``, ``"<dict>"``.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Length in seconds: the scene file's ``duration`` (an animated scene without one lasts
    /// 2 s; a still scene 0).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.timing.duration
    }

    /// Frames per second: the scene file's ``fps`` (default 24).
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.timing.fps
    }

    /// Frames at :attr:`fps`: ``round(duration * fps)``, at least 1 (frame k shows time k / fps).
    /// Raises ``ValueError`` past 1 000 000 frames, the limit ``softex check`` and
    /// ``softex animate`` refuse with the same words (docs/limits.md).
    #[getter]
    fn frame_count(&self) -> PyResult<u64> {
        self.inner.timing.frames(self.inner.timing.fps).map_err(value_error)
    }

    /// Whether anything changes with time (tracks, morphs, ``t`` in an ``fhc`` expression).
    #[getter]
    fn animated(&self) -> bool {
        self.is_animated()
    }

    /// The time this scene shows: 0, or the time given to :meth:`at`.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.at.unwrap_or(0.0)
    }

    /// The iso-value: the surface is where the field equals ``magic``.
    #[getter]
    fn magic(&self) -> f64 {
        self.inner.rest.scene.model.magic
    }

    /// The keys at this scene's time (0, or that of :meth:`at`), one dict each, with the
    /// scene file's names: ``position``, ``radius``, ``strength``, ``rotation`` (degrees about
    /// X, then Y, then Z; for a key in a ``[[group]]``, the whole rotation), ``axes``,
    /// ``shape`` (``"point"`` or ``"segment"``, then ``length``), ``kernel``, ``fhc`` (the
    /// three expressions), and ``name`` if it has one. A new list on every access.
    #[getter]
    fn keys<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let keys = &self.inner.rest.scene.model.keys;
        let dicts = keys.iter().map(|k| key_dict(py, k)).collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, dicts)
    }

    /// The scene file's text (``None`` for a scene from :meth:`at`).
    #[getter]
    fn text(&self) -> Option<&str> {
        self.inner.source.as_ref().map(|s| s.text.as_str())
    }

    /// The scene file as a dict (what :meth:`from_dict` reads back to the same scene).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let Some(source) = &self.inner.source else {
            return Err(value_error(
                "a scene from Scene.at has no scene file of its own: use the scene it came from",
            ));
        };
        let json = match source.syntax {
            SceneSyntax::Json => source.text.clone(),
            SceneSyntax::Toml => {
                let value: serde_json::Value = toml::from_str(&source.text)
                    .map_err(|e| value_error(format!("{}: {e}", self.inner.name)))?;
                value.to_string()
            }
        };
        py.import("json")?.call_method1("loads", (json,))
    }

    /// The scene at time ``t`` seconds, as a still scene (times outside ``[0, duration]``
    /// are allowed: tracks hold their end values). Raises :class:`SceneError` if the scene is
    /// invalid then (the message names the time and the track).
    fn at(&self, py: Python<'_>, t: f64) -> PyResult<Scene> {
        let t = check_time(t)?;
        let inner = &*self.inner;
        let scene = detached(py, || match &inner.animation {
            Some(a) => a.scene_at(t),
            None => Ok(inner.rest.scene.clone()),
        })?
        .map_err(|e| error::from_scene(py, &e))?;
        Ok(Scene {
            inner: Arc::new(Inner {
                name: inner.name.clone(),
                source: None,
                animation: None,
                // A scene from `at` is still: another `at` keeps its time.
                at: if inner.animation.is_some() { Some(t) } else { inner.at },
                timing: Timing { duration: 0.0, fps: inner.timing.fps },
                rest: Frame::new(scene),
            }),
        })
    }

    /// The field, its gradient and the texture coordinates ``<f,h,c>`` at ``points``.
    ///
    /// ``points``: an array-like of shape ``(N, 3)`` (or ``(..., 3)``), any real dtype and
    /// memory layout, finite. Returns ``(field, grad, fhc)``: new float64 arrays of shapes
    /// ``(N,)``, ``(N, 3)`` and ``(N, 3)``; ``fhc`` rows are NaN where no key reaches the
    /// point. Bitwise the numbers of ``softex eval`` at the same points.
    #[pyo3(signature = (points, time = 0.0))]
    #[allow(clippy::type_complexity)]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        time: f64,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)>
    {
        let time = check_time(time)?;
        let points = Points::read(py, points, "points")?;
        let (coords, n) = (points.coords(), points.len());
        let inner = &*self.inner;
        let cancel = AtomicBool::new(false);
        // The outputs are allocated here, on the calling thread, not on the worker: the
        // allocator then reuses the memory of earlier results (freed on this thread when
        // Python drops them) instead of faulting in fresh pages every call.
        let out = Sampled::zeroed(n);
        let stop = &cancel;
        let work = move || -> Result<Sampled, softex::SceneError> {
            let frame = inner.frame(time)?;
            let mut out = out;
            sample(frame.field(), coords, stop, &mut out);
            // The culprit key is looked up only on this path, as `softex eval` does.
            out.fhc_error = out.non_finite_fhc.map(|i| {
                let p = DVec3::new(coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]);
                frame.field().non_finite_fhc(p).named(&frame.scene.model).to_string()
            });
            Ok(out)
        };
        let sampled = if n < SMALL { detached(py, work)? } else { interruptible(py, &cancel, quiet, work)? };
        let s = sampled.map_err(|e| error::from_scene(py, &e))?;
        if let Some(i) = s.non_finite {
            let p = &coords[3 * i..3 * i + 3];
            let at = index_text(i, &points.shape);
            return Err(value_error(format!(
                "points{at} is [{}, {}, {}]: coordinates must be finite",
                p[0], p[1], p[2]
            )));
        }
        if let (Some(i), Some(message)) = (s.non_finite_fhc, &s.fhc_error) {
            // The rule of docs/limits.md, in `softex eval`'s words.
            return Err(value_error(format!("points{}: {message}", index_text(i, &points.shape))));
        }
        let mut rows = points.shape.clone();
        let value = to_array(py, &rows, s.value);
        rows.push(3);
        Ok((value, to_array(py, &rows, s.gradient), to_array(py, &rows, s.fhc)))
    }

    /// A triangle mesh of the surface (see :class:`Mesh`): the polygonizer of ``softex mesh``
    /// with the same defaults.
    ///
    /// ``cell``: the lattice spacing (default: the smallest key's R·min(axes)/8); ``colors``:
    /// give every vertex the surface texture's colour at its ``<f,h,c>`` (8-bit sRGB);
    /// ``max_triangles``, ``max_cells``: the polygonizer's caps (default 20 000 000 and
    /// 50 000 000; past one it raises ``ValueError``). Ctrl-C stops it within milliseconds.
    #[pyo3(signature = (cell = None, time = 0.0, colors = false, max_triangles = None, max_cells = None))]
    fn mesh(
        &self,
        py: Python<'_>,
        cell: Option<f64>,
        time: f64,
        colors: bool,
        max_triangles: Option<u64>,
        max_cells: Option<u64>,
    ) -> PyResult<mesh::Mesh> {
        mesh::polygonize(py, &self.inner, mesh::MeshArgs { cell, time, colors, max_triangles, max_cells })
    }

    /// An image of the scene (see :class:`Image`), rendered as ``softex render`` renders it.
    ///
    /// Every option defaults to the scene's ``[render]`` table, else to ``size=(640, 480)``,
    /// ``samples=16``, ``renderer="raster"``, ``shadows=False``. ``renderer``: ``"raster"``
    /// (polygonize, A-buffer, deferred shading; ``cell``, ``max_triangles``, ``max_cells`` set
    /// its mesh) or ``"raytrace"`` (rays against the exact surface; ``shadows``,
    /// ``aa_threshold``). ``samples``: 1, 4, 16 or 64 (the ray tracer also 9, 25, 36, 49).
    /// ``texture_filter``: ``"box"`` (antialiased textures, the default) or ``"none"`` (the
    /// paper's exact look), as ``softex render --texture-filter``. ``aov=True`` also keeps the A-buffer's planes (:attr:`Image.aov`). Ctrl-C stops a
    /// rasterizer render within a second.
    #[pyo3(signature = (size = None, samples = None, renderer = None, time = 0.0, shadows = None, aov = false,
                        cell = None, aa_threshold = None, max_triangles = None, max_cells = None,
                        texture_filter = None))]
    #[allow(clippy::too_many_arguments)]
    fn render(
        &self,
        py: Python<'_>,
        size: Option<(i64, i64)>,
        samples: Option<u32>,
        renderer: Option<&str>,
        time: f64,
        shadows: Option<bool>,
        aov: bool,
        cell: Option<f64>,
        aa_threshold: Option<f32>,
        max_triangles: Option<u64>,
        max_cells: Option<u64>,
        texture_filter: Option<&str>,
    ) -> PyResult<image::Image> {
        let args = crate::options::RenderArgs {
            size,
            samples,
            renderer,
            cell,
            shadows,
            aa_threshold,
            max_triangles,
            max_cells,
            texture_filter,
        };
        image::render(py, &self.inner, &args, time, aov)
    }

    /// Render the animation into ``output``, exactly as ``softex animate -o OUTPUT`` does:
    /// ``.mp4`` / ``.webm`` (need ffmpeg), ``.gif``, ``.png`` / ``.apng`` (animated PNG), or a
    /// directory of ``frame_00000.png``, ... (a name without extension, or ending in ``/``).
    ///
    /// ``frames``: frame N, or ``(A, B)``: frames A through B (default: all); ``fps``: frames
    /// per second instead of the scene's; the render options as in :meth:`render`;
    /// ``resume`` (directory only): keep the frames already there; ``shard=(K, N)``
    /// (directory only): render the frames whose index is K-1 modulo N. ``progress``:
    /// ``True`` shows ``frames done/total`` on standard error, or a callable
    /// ``progress(done, total)``; ``False`` is quiet. Returns the summary (what
    /// ``softex animate --summary json`` prints) as a dict. Ctrl-C stops it within a second,
    /// leaving no partial file (a directory keeps the frames already written).
    #[pyo3(signature = (output, frames = None, fps = None, size = None, samples = None, renderer = None,
                        shadows = None, cell = None, aa_threshold = None, max_triangles = None,
                        max_cells = None, resume = false, shard = None, progress = animate::Progress::Show(true),
                        texture_filter = None))]
    #[allow(clippy::too_many_arguments)]
    fn animate<'py>(
        &self,
        py: Python<'py>,
        output: PathBuf,
        frames: Option<&Bound<'py, PyAny>>,
        fps: Option<f64>,
        size: Option<(i64, i64)>,
        samples: Option<u32>,
        renderer: Option<&str>,
        shadows: Option<bool>,
        cell: Option<f64>,
        aa_threshold: Option<f32>,
        max_triangles: Option<u64>,
        max_cells: Option<u64>,
        resume: bool,
        shard: Option<(u64, u64)>,
        progress: animate::Progress,
        texture_filter: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let args = crate::options::RenderArgs {
            size,
            samples,
            renderer,
            cell,
            shadows,
            aa_threshold,
            max_triangles,
            max_cells,
            texture_filter,
        };
        let job = animate::Request { output, frames: frames.cloned(), fps, resume, shard, progress };
        animate::animate(py, &self.inner, &args, job)
    }

    fn __repr__(&self) -> String {
        let inner = &*self.inner;
        let n = inner.rest.scene.model.keys.len();
        let keys = format!("{n} key{}", if n == 1 { "" } else { "s" });
        let what = match inner.at {
            Some(t) => format!("at t = {t} s, {keys}"),
            None if self.is_animated() => {
                format!(
                    "{keys} at t = 0, animated: {} s at {} fps ({} frames)",
                    self.duration(),
                    self.fps(),
                    self.inner.timing.frame_count(self.inner.timing.fps)
                )
            }
            None => format!("{keys}, still"),
        };
        format!("<softex.Scene {:?}: {what}>", inner.name)
    }

    /// One line describing the scene at this time: key counts, magic, texture space, bounds.
    fn summary(&self) -> String {
        self.inner.rest.scene.summary()
    }
}

/// The results of [`sample`].
struct Sampled {
    value: Vec<f64>,
    gradient: Vec<f64>,
    fhc: Vec<f64>,
    /// The first point with a coordinate that is not finite, if any.
    non_finite: Option<usize>,
    /// The first point whose `<f,h,c>` is NaN or ±∞, if any, and what is wrong there.
    non_finite_fhc: Option<usize>,
    fhc_error: Option<String>,
}

/// `field.sample` at every point of `coords` (`x y z` each) into `out`, in parallel chunks;
/// stops early once `cancel` is set (the result is then discarded).
impl Sampled {
    /// Room for `n` points' answers.
    fn zeroed(n: usize) -> Sampled {
        Sampled {
            value: vec![0.0; n],
            gradient: vec![0.0; 3 * n],
            fhc: vec![0.0; 3 * n],
            non_finite: None,
            non_finite_fhc: None,
            fhc_error: None,
        }
    }
}

fn sample(field: &Field, coords: &[f64], cancel: &AtomicBool, out: &mut Sampled) {
    let Sampled { value, gradient, fhc, non_finite, non_finite_fhc, .. } = out;
    let bad = AtomicUsize::new(usize::MAX);
    let bad_fhc = AtomicUsize::new(usize::MAX);
    value
        .par_chunks_mut(CHUNK)
        .zip(gradient.par_chunks_mut(3 * CHUNK))
        .zip(fhc.par_chunks_mut(3 * CHUNK))
        .zip(coords.par_chunks(3 * CHUNK))
        .enumerate()
        .for_each(|(chunk, (((v, g), f), c))| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            for (i, (((v, g), f), c)) in v
                .iter_mut()
                .zip(g.chunks_exact_mut(3))
                .zip(f.chunks_exact_mut(3))
                .zip(c.chunks_exact(3))
                .enumerate()
            {
                let p = DVec3::new(c[0], c[1], c[2]);
                if !p.is_finite() {
                    bad.fetch_min(chunk * CHUNK + i, Ordering::Relaxed);
                    continue;
                }
                let s = field.sample(p);
                *v = s.value;
                g.copy_from_slice(&s.gradient.to_array());
                if s.fhc.is_some_and(|x| !x.is_finite()) {
                    bad_fhc.fetch_min(chunk * CHUNK + i, Ordering::Relaxed);
                }
                f.copy_from_slice(&s.fhc.map_or([f64::NAN; 3], |x| x.to_array()));
            }
        });
    let bad = bad.into_inner();
    *non_finite = (bad != usize::MAX).then_some(bad);
    let bad_fhc = bad_fhc.into_inner();
    *non_finite_fhc = (bad_fhc != usize::MAX).then_some(bad_fhc);
}

/// `[i]`, or `[i, j]` for points of shape `(..., 3)` with more axes.
fn index_text(flat: usize, shape: &[usize]) -> String {
    let mut rest = flat;
    let mut index = vec![0; shape.len()];
    for (slot, &n) in index.iter_mut().zip(shape).rev() {
        *slot = rest % n.max(1);
        rest /= n.max(1);
    }
    let text = shape_text(&index);
    format!("[{}]", text.trim_start_matches('(').trim_end_matches(')').trim_end_matches(','))
}

/// One key as a dict with the scene file's names.
fn key_dict<'py>(py: Python<'py>, k: &Key) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    if let Some(name) = &k.name {
        d.set_item("name", name)?;
    }
    d.set_item("position", k.position.to_array())?;
    d.set_item("radius", k.radius)?;
    d.set_item("strength", k.strength)?;
    let rotation = if k.body == glam::DMat3::IDENTITY {
        k.rotation
    } else {
        softex::degrees_from_rotation(k.world_from_key())
    };
    d.set_item("rotation", rotation.to_array())?;
    d.set_item("axes", k.axes.to_array())?;
    match k.shape {
        KeyShape::Point => d.set_item("shape", "point")?,
        KeyShape::Segment { length } => {
            d.set_item("shape", "segment")?;
            d.set_item("length", length)?;
        }
    }
    d.set_item("kernel", k.kernel.name())?;
    let fhc: Vec<&str> = k.fhc.exprs().iter().map(softex::Expr::source).collect();
    d.set_item("fhc", fhc)?;
    Ok(d)
}

/// `softex.load(path)`: read a scene file (TOML, or JSON by a ``.json`` extension).
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Scene> {
    let name = path.display().to_string();
    let text = softex_cli::load::read_scene_text(&path).map_err(|e| error::from_read(py, &path, &e))?;
    let syntax = SceneSyntax::from_name(&name);
    Scene::parse(py, text, name, syntax)
}
