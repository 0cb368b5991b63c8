//! `Scene.mesh` and `softex.Mesh`: the polygonizer of `softex mesh`, its mesh as numpy arrays,
//! and the command line's writers (PLY, OBJ, GLB) through its atomic files.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use glam::DVec3;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softex::{
    polygonize as core_polygonize, write_mesh, ExportOptions, MeshFormat, PlyEncoding, PolygonizeError,
    PolygonizeOptions, PolygonizeStats,
};
use softex_cli::atomic::AtomicFile;

use crate::arrays::copy_rows;
use crate::error::value_error;
use crate::options::{check_count, check_time, output_error};
use crate::run::{detached, interruptible, quiet};
use crate::scene::Inner;

/// The keyword arguments of `Scene.mesh`.
pub struct MeshArgs {
    pub cell: Option<f64>,
    pub time: f64,
    pub colors: bool,
    pub max_triangles: Option<u64>,
    pub max_cells: Option<u64>,
}

/// Why meshing failed, carried out of the work thread.
enum Failure {
    Scene(softex::SceneError),
    Mesh(PolygonizeError),
}

/// `Scene.mesh`: polygonize the scene at `args.time` as `softex mesh` does.
pub fn polygonize(py: Python<'_>, inner: &Arc<Inner>, args: MeshArgs) -> PyResult<Mesh> {
    let time = check_time(args.time)?;
    let max_triangles = check_count("max_triangles", args.max_triangles)?;
    let max_cells = check_count("max_cells", args.max_cells)?;
    let cancel = AtomicBool::new(false);
    let work = || -> Result<(softex::Mesh, PolygonizeStats, f64), Failure> {
        let frame = inner.frame(time).map_err(Failure::Scene)?;
        let surface = &frame.scene.surface;
        // What `softex mesh --colors` gives each vertex.
        let vertex_color = |fhc: DVec3, _p: DVec3| -> [u8; 3] {
            surface.textures.color(surface.color, fhc).to_array().map(softex::linear_to_srgb8)
        };
        let mut opts = PolygonizeOptions::DEFAULT.with_cancel(&cancel);
        if let Some(cell) = args.cell {
            opts = opts.with_cell(cell);
        }
        if args.colors {
            opts = opts.with_color(&vertex_color);
        }
        if let Some(n) = max_triangles {
            opts = opts.with_max_triangles(n);
        }
        if let Some(n) = max_cells {
            opts = opts.with_max_cells(n);
        }
        let (mesh, stats) =
            core_polygonize(frame.field(), &opts).map_err(|e| Failure::Mesh(e.named(&frame.scene.model)))?;
        Ok((mesh, stats, frame.scene.model.magic))
    };
    let (mesh, stats, magic) = interruptible(py, &cancel, quiet, work)?.map_err(|e| match e {
        Failure::Scene(e) => crate::error::from_scene(py, &e),
        Failure::Mesh(e) => value_error(polygonize_error(&e)),
    })?;
    if mesh.triangle_count() == 0 {
        // The warning `softex mesh` prints.
        let message = format!(
            "the mesh is empty: the field reaches magic = {magic} nowhere at this resolution (keys too \
             weak, or too small for the cell size?)"
        );
        let warnings = py.import("warnings")?;
        warnings.call_method1("warn", (message, py.get_type::<pyo3::exceptions::PyRuntimeWarning>(), 3))?;
    }
    Ok(Mesh { mesh: Arc::new(mesh), stats })
}

/// The polygonizer's error, with the caps named as `Scene.mesh`'s keyword arguments.
pub fn polygonize_error(e: &PolygonizeError) -> String {
    let detail = match e {
        PolygonizeError::TooManyCells { cell, limit, estimate } => format!(
            "cell size {cell} needs more than {limit} lattice cells (at least {estimate}); raise \
             max_cells or use a larger cell"
        ),
        PolygonizeError::TooManyTriangles { cell, limit, estimate } => format!(
            "cell size {cell} gives more than {limit} triangles (about {estimate}); raise \
             max_triangles or use a larger cell"
        ),
        // Not a polygonizer limit: the message names the key and expression itself.
        PolygonizeError::NonFiniteFhc(e) => return e.to_string(),
        other => other.to_string(),
    };
    format!("cannot polygonize: {detail}")
}

/// A triangle mesh of a scene's surface, from :meth:`Scene.mesh`: closed, oriented
/// (counter-clockwise seen from outside), every vertex on the surface with the analytic
/// normal and its texture coordinates ``<f,h,c>``.
///
/// The arrays are new copies on every access (the mesh itself never changes): keep the one
/// you use, ``v = mesh.vertices``.
#[pyclass(module = "softex", name = "Mesh", frozen)]
pub struct Mesh {
    mesh: Arc<softex::Mesh>,
    stats: PolygonizeStats,
}

#[pymethods]
impl Mesh {
    /// Vertex positions, world space: ``(V, 3)`` float32 (a mesh far from the origin, meshed
    /// relative to a local origin, is shifted back to world space here, rounded to float32).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        if self.mesh.has_origin() {
            let world: Vec<[f32; 3]> = (0..self.mesh.vertex_count())
                .map(|i| self.mesh.world_position(i).as_vec3().to_array())
                .collect();
            return copy_rows(py, &world);
        }
        copy_rows(py, &self.mesh.positions)
    }

    /// Unit outward normals, ``-grad F / |grad F|``: ``(V, 3)`` float32.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        copy_rows(py, &self.mesh.normals)
    }

    /// Texture coordinates ``<f,h,c>`` per vertex: ``(V, 3)`` float32.
    #[getter]
    fn fhc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        copy_rows(py, &self.mesh.fhc)
    }

    /// Triangles as vertex indices, counter-clockwise seen from outside: ``(F, 3)`` uint32.
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<u32>> {
        copy_rows(py, &self.mesh.triangles)
    }

    /// Vertex colours, 8-bit sRGB: ``(V, 3)`` uint8, or ``None`` (mesh made without
    /// ``colors=True``).
    #[getter]
    fn colors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArrayDyn<u8>>> {
        self.mesh.colors.as_deref().map(|c| copy_rows(py, c))
    }

    /// Number of vertices.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.mesh.vertex_count()
    }

    /// Number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.mesh.triangle_count()
    }

    /// The polygonizer's figures as a dict (``cell``, ``components``, ``bricks``, ...): the
    /// ``stats`` of ``softex mesh --summary json``.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::to_python(py, &self.stats)
    }

    /// Write the mesh to ``path``: ``.ply`` (binary, or ASCII with ``ascii=True``), ``.obj``
    /// or ``.glb``, by its extension, with normals, ``<f,h,c>`` and colours — the bytes
    /// ``softex mesh`` writes. The file appears complete or not at all (a temporary file
    /// renamed into place).
    #[pyo3(signature = (path, ascii = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, ascii: bool) -> PyResult<()> {
        let name = path.display().to_string();
        let format =
            MeshFormat::from_path(&path).map_err(|e| value_error(format!("{name}: {}", e.problem())))?;
        if ascii && format != MeshFormat::Ply {
            return Err(value_error(format!(
                "{name}: ascii=True applies to PLY only, and `{name}` is {format} (from its extension)"
            )));
        }
        let ply_encoding = if ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
        let mesh = &*self.mesh;
        detached(py, || {
            let mut file = AtomicFile::create(&path)?;
            let f = file.file();
            let failed = |e: &dyn std::fmt::Display| softex_cli::CliError::new(&name, e.to_string());
            write_mesh(mesh, format, &ExportOptions { ply_encoding }, &mut *f).map_err(|e| failed(&e))?;
            f.flush().map_err(|e| softex_cli::CliError::new(&name, format!("cannot write the file: {e}")))?;
            file.commit()
        })?
        .map_err(|e| output_error(&path, &e))
    }

    /// The mesh as a ``trimesh.Trimesh`` (needs the ``trimesh`` package): the same vertices in
    /// the same order, ``vertex_normals``, ``vertex_attributes["fhc"]``, and the vertex
    /// colours if any.
    fn to_trimesh<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let trimesh = py.import("trimesh")?;
        let kw = PyDict::new(py);
        kw.set_item("vertices", self.vertices(py))?;
        kw.set_item("faces", self.faces(py))?;
        kw.set_item("vertex_normals", self.normals(py))?;
        let attributes = PyDict::new(py);
        attributes.set_item("fhc", self.fhc(py))?;
        kw.set_item("vertex_attributes", attributes)?;
        if let Some(c) = self.colors(py) {
            kw.set_item("vertex_colors", c)?;
        }
        kw.set_item("process", false)?;
        trimesh.getattr("Trimesh")?.call((), Some(&kw))
    }

    fn __repr__(&self) -> String {
        format!(
            "<softex.Mesh: {} vertices, {} triangles, {} component{}, cell {}{}>",
            self.mesh.vertex_count(),
            self.mesh.triangle_count(),
            self.stats.components,
            if self.stats.components == 1 { "" } else { "s" },
            self.stats.cell,
            if self.mesh.colors.is_some() { ", colours" } else { "" }
        )
    }
}
