//! `softex mesh`: polygonize a scene and write the mesh (PLY, OBJ or GLB, by extension).
//!
//! Everything that can be checked without work is checked first: the option values, the output
//! format, `--ascii` against the format, the output directory, the scene, and then that the
//! directory is writable (by creating the temporary file the mesh goes to). The mesh is written
//! through [`AtomicFile`], so a failure or an interrupt leaves no partial output.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use softex::{
    polygonize, write_mesh, ExportOptions, MeshFormat, PlyEncoding, PolygonizeError, PolygonizeOptions,
};

use crate::atomic::{self, AtomicFile};

/// The arguments of `softex mesh`.
#[derive(clap::Args)]
pub struct MeshArgs {
    /// Scene file (.toml, or .json); the built-in default scene when omitted.
    pub scene: Option<PathBuf>,
    /// Output file; the format comes from its extension: .ply, .obj or .glb (any case).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Polygonizer cell size (world units, finite > 0); smaller is finer. Default: the smallest
    /// key's R·min(axes)/8, so that key's own sphere is about 8 cells across.
    #[arg(long, value_name = "S", value_parser = parse_cell, allow_hyphen_values = true)]
    pub cell: Option<f64>,
    /// Scene time in seconds: the scene as its animation has it then (a still scene is the
    /// same at every time).
    #[arg(long, value_name = "T", default_value_t = 0.0, value_parser = parse_time, allow_hyphen_values = true)]
    pub time: f64,
    /// Write ASCII PLY instead of binary little-endian (PLY only).
    #[arg(long)]
    pub ascii: bool,
    /// Give every vertex the colour of the scene's surface texture at its <f,h,c> (8-bit sRGB,
    /// for Gouraud shading as in the paper): PLY `red green blue`, GLB `COLOR_0`, and OBJ
    /// `v x y z r g b` (the common extension Blender and MeshLab read).
    #[arg(long)]
    pub colors: bool,
    /// Raise (or lower) the polygonizer's cap on triangles (default 20 000 000); past it the
    /// command fails and writes nothing.
    #[arg(long, value_name = "N", value_parser = parse_count, allow_hyphen_values = true)]
    pub max_triangles: Option<u64>,
    /// Raise (or lower) the polygonizer's cap on lattice cells sampled (default 50 000 000); past
    /// it the command fails and writes nothing.
    #[arg(long, value_name = "N", value_parser = parse_count, allow_hyphen_values = true)]
    pub max_cells: Option<u64>,
}

/// `--cell`: a finite number > 0.
fn parse_cell(s: &str) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!("the cell size must be a finite number > 0, got {s}"))
    }
}

/// `--time`: a finite number.
fn parse_time(s: &str) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("the time must be a finite number of seconds, got {s}"))
    }
}

/// `--max-triangles`, `--max-cells`: a whole number ≥ 1.
pub(crate) fn parse_count(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(0) => Err("must be at least 1".to_string()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{s}` is not a whole number ≥ 1 (at most {})", u64::MAX)),
    }
}

/// Run `softex mesh`; the summary line goes to standard error.
pub fn run(args: MeshArgs) -> Result<ExitCode, String> {
    let started = Instant::now();
    let out = &args.output;
    let name = out.display().to_string();
    let format = MeshFormat::from_path(out).map_err(|e| format!("{name}: error: {}", e.problem()))?;
    if args.ascii && format != MeshFormat::Ply {
        return Err(format!(
            "{name}: error: --ascii applies to PLY only, and `{name}` is {format} (from its extension)"
        ));
    }
    let ply_encoding = if args.ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
    atomic::check_destination(out)?;
    let (_scene_name, scene) = crate::load_scene(args.scene.as_deref(), args.time)?;

    atomic::remove_on_interrupt()?;
    let mut file = AtomicFile::create(out)?;

    let field = scene.model.field();
    let surface = &scene.surface;
    let vertex_color = |fhc: glam::DVec3, _p: glam::DVec3| -> [u8; 3] {
        surface.textures.color(surface.color, fhc).to_array().map(softex::linear_to_srgb8)
    };
    let mut opts = PolygonizeOptions::DEFAULT;
    if let Some(cell) = args.cell {
        opts = opts.with_cell(cell);
    }
    if args.colors {
        opts = opts.with_color(&vertex_color);
    }
    if let Some(n) = args.max_triangles {
        opts = opts.with_max_triangles(n);
    }
    if let Some(n) = args.max_cells {
        opts = opts.with_max_cells(n);
    }
    let (mesh, stats) = polygonize(&field, &opts).map_err(|e| polygonize_error(&e))?;
    if mesh.triangle_count() == 0 {
        eprintln!(
            "{name}: warning: the mesh is empty: the field reaches magic = {} nowhere at this resolution \
             (keys too weak, or too small for the cell size?); writing an empty {format} file",
            scene.model.magic
        );
    }
    write(&mesh, format, ply_encoding, &mut file, &name)?;
    file.commit()?;
    let secs = started.elapsed().as_secs_f64();
    let encoding = match (format, ply_encoding) {
        (MeshFormat::Ply, PlyEncoding::Ascii) => " ascii",
        (MeshFormat::Ply, PlyEncoding::BinaryLittleEndian) => " binary",
        _ => "",
    };
    eprintln!(
        "{name}: {}{encoding}, {} vertices, {} triangles, {} component{}, {secs:.2} s",
        format.extension().to_uppercase(),
        mesh.vertex_count(),
        mesh.triangle_count(),
        stats.components,
        if stats.components == 1 { "" } else { "s" },
    );
    Ok(ExitCode::SUCCESS)
}

/// The polygonizer's error, with the caps named as this command's options.
fn polygonize_error(e: &PolygonizeError) -> String {
    let detail = match e {
        PolygonizeError::TooManyCells { cell, limit, estimate } => format!(
            "cell size {cell} needs more than {limit} lattice cells (at least {estimate}); raise \
             --max-cells or use a larger --cell"
        ),
        PolygonizeError::TooManyTriangles { cell, limit, estimate } => format!(
            "cell size {cell} gives more than {limit} triangles (about {estimate}); raise \
             --max-triangles or use a larger --cell"
        ),
        other => other.to_string(),
    };
    format!("error: cannot polygonize: {detail}")
}

fn write(
    mesh: &softex::Mesh,
    format: MeshFormat,
    ply_encoding: PlyEncoding,
    file: &mut AtomicFile,
    name: &str,
) -> Result<(), String> {
    let f = file.file();
    write_mesh(mesh, format, &ExportOptions { ply_encoding }, &mut *f)
        .map_err(|e| format!("{name}: error: {e}"))?;
    f.flush().map_err(|e| format!("{name}: error: cannot write the file: {e}"))
}
