//! `softex mesh`: polygonize a scene and write the mesh (PLY, OBJ or GLB, by extension).
//!
//! Everything that can be checked without work is checked first: the option values, the output
//! format, `--ascii` against the format, the output directory, the scene, and then that the
//! directory is writable (by creating the temporary file the mesh goes to). The mesh is written
//! through [`AtomicFile`], so a failure or an interrupt leaves no partial output.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;
use softex::{
    polygonize, write_mesh, ExportOptions, MeshFormat, PlyEncoding, PolygonizeError, PolygonizeOptions,
    PolygonizeStats,
};
use softex_cli::atomic::{self, AtomicFile};
use softex_cli::{load, CliError};

use super::args::{parse_cell, parse_count, SceneArgs, SummaryFormat};
use super::interrupt;
use super::summary;

/// The arguments of `softex mesh`.
#[derive(clap::Args)]
pub struct MeshArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output file; the format comes from its extension: .ply, .obj or .glb (any case).
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Polygonizer cell size (world units, finite > 0); smaller is finer. Default: the smallest
    /// key's R·min(axes)/8, so that key's own sphere is about 8 cells across.
    #[arg(long, value_name = "S", value_parser = parse_cell, allow_hyphen_values = true)]
    pub cell: Option<f64>,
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
    /// The summary: `human`, one line on standard error; or `json`, one line on standard
    /// output instead: {"command": "mesh", "scene", "time", "output", "format" (ply, obj,
    /// glb), "encoding" (binary, ascii; null but for PLY), "colors", "vertices",
    /// "triangles", "components", "cell", "empty", "mesh_s", "total_s", "stats" (the
    /// polygonizer's counts)}.
    #[arg(long, value_enum, value_name = "FORMAT", default_value_t)]
    pub summary: SummaryFormat,
}

/// `--summary json`.
#[derive(Serialize)]
struct Json<'a> {
    command: &'static str,
    scene: &'a str,
    time: f64,
    output: &'a str,
    format: &'static str,
    encoding: Option<&'static str>,
    colors: bool,
    vertices: usize,
    triangles: usize,
    components: usize,
    cell: f64,
    empty: bool,
    mesh_s: f64,
    total_s: f64,
    stats: &'a PolygonizeStats,
}

/// Run `softex mesh`; the summary goes to standard error (or, as JSON, to standard output).
pub fn run(args: &MeshArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let out = &args.output;
    let name = out.display().to_string();
    let format = MeshFormat::from_path(out).map_err(|e| CliError::new(&name, e.problem()))?;
    if args.ascii && format != MeshFormat::Ply {
        return Err(CliError::new(
            &name,
            format!("--ascii applies to PLY only, and `{name}` is {format} (from its extension)"),
        ));
    }
    let ply_encoding = if args.ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
    atomic::check_destination(out)?;
    load::refuse_overwriting_scene(args.scene.scene.as_deref(), out)?;
    let (scene_name, anim) = load::load_animation(args.scene.scene.as_deref())?;

    interrupt::remove_on_interrupt()?;
    let mut file = AtomicFile::create(out)?;

    // The field holds the keys in its own form, and a still scene's particles are compiled as
    // they are made: a million particle keys are never held as keys (a third of a kilobyte
    // each). Only an error message names a key; it reads the scene again for that.
    let (scene, field) = anim.into_field_at(args.scene.time)?;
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
    let meshing = Instant::now();
    let (mesh, stats) = polygonize(&field, &opts).map_err(|e| {
        let again = matches!(e, PolygonizeError::NonFiniteFhc(_))
            .then(|| load::load_scene(args.scene.scene.as_deref(), args.scene.time).ok())
            .flatten();
        match again {
            Some((_, s)) => polygonize_error(&e.named(&s.model)),
            None => polygonize_error(&e),
        }
    })?;
    let mesh_s = meshing.elapsed().as_secs_f64();
    let empty = mesh.triangle_count() == 0;
    if empty {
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
        (MeshFormat::Ply, PlyEncoding::Ascii) => Some("ascii"),
        (MeshFormat::Ply, PlyEncoding::BinaryLittleEndian) => Some("binary"),
        _ => None,
    };
    match args.summary {
        SummaryFormat::Human => eprintln!(
            "{name}: {}{}, {} vertices, {} triangles, {} component{}, {secs:.2} s",
            format.extension().to_uppercase(),
            encoding.map(|e| format!(" {e}")).unwrap_or_default(),
            mesh.vertex_count(),
            mesh.triangle_count(),
            stats.components,
            if stats.components == 1 { "" } else { "s" },
        ),
        SummaryFormat::Json => summary::print_json(&Json {
            command: "mesh",
            scene: &scene_name,
            time: args.scene.time,
            output: &name,
            format: format.extension(),
            encoding,
            colors: args.colors,
            vertices: mesh.vertex_count(),
            triangles: mesh.triangle_count(),
            components: stats.components,
            cell: stats.cell,
            empty,
            mesh_s,
            total_s: secs,
            stats: &stats,
        })?,
    }
    Ok(())
}

/// The polygonizer's error, with the caps named as this command's options.
fn polygonize_error(e: &PolygonizeError) -> CliError {
    // Not a polygonizer limit: the message names the key and expression itself.
    if let PolygonizeError::NonFiniteFhc(e) = e {
        return CliError::general(e.to_string());
    }
    CliError::general(format!("cannot polygonize: {}", softex_cli::renderer::polygonize_problem(e)))
}

fn write(
    mesh: &softex::Mesh,
    format: MeshFormat,
    ply_encoding: PlyEncoding,
    file: &mut AtomicFile,
    name: &str,
) -> Result<(), CliError> {
    let f = file.file();
    write_mesh(mesh, format, &ExportOptions { ply_encoding }, &mut *f)
        .map_err(|e| CliError::new(name, e.to_string()))?;
    f.flush().map_err(|e| CliError::new(name, format!("cannot write the file: {e}")))
}
