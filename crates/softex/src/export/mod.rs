//! Mesh exports (PLY, OBJ, glTF binary) written to any `std::io::Write`; the caller owns files.
//!
//! Every format carries, per vertex, the position, the unit outward normal, the abstract texture
//! coordinates `<f,h,c>` and, when the mesh has them, colours; triangles keep the mesh's
//! counter-clockwise-from-outside winding.
//!
//! | format | `<f,h,c>` | colour |
//! | --- | --- | --- |
//! | PLY | float properties `f h c` | `red green blue` (uchar, the mesh's sRGB bytes) |
//! | OBJ | `vt f h c` (OBJ's optional third texture component) | `v x y z r g b` (0..1, sRGB) |
//! | GLB | attribute `_FHC` (float VEC3), and `(f, 1 − h)` as `TEXCOORD_0` (Blender and trimesh show `(f, h)`) | `COLOR_0`, linear RGBA bytes (normalized) |
//!
//! Writers buffer internally, so any [`Write`] will do; they call [`validate_mesh`] first and
//! write nothing when it fails. Use [`write_mesh`] with a [`MeshFormat`] (usually from
//! [`MeshFormat::from_path`]) or call a format's writer directly.

mod gltf;
mod obj;
mod ply;

use std::fmt;
use std::io::{self, Write};
use std::path::Path;

use crate::mesh::Mesh;

/// Buffer size the writers use around the caller's writer.
const BUFFER_BYTES: usize = 1 << 16;

/// A normal is rewritten (normalised) only if its length is this far from 1; unit normals are
/// written bit for bit as the mesh holds them.
const NORMAL_LENGTH_TOLERANCE: f32 = 1e-4;

/// A mesh file format, chosen by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Stanford PLY (binary little-endian, or ASCII): `.ply`.
    Ply,
    /// Wavefront OBJ: `.obj`.
    Obj,
    /// glTF 2.0 binary container: `.glb`.
    Glb,
}

impl MeshFormat {
    /// Every format, in the order error messages list them.
    pub const ALL: [MeshFormat; 3] = [MeshFormat::Ply, MeshFormat::Obj, MeshFormat::Glb];

    /// The file extension, without the dot (`"ply"`, `"obj"`, `"glb"`).
    #[must_use]
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Ply => "ply",
            MeshFormat::Obj => "obj",
            MeshFormat::Glb => "glb",
        }
    }

    /// The format for an extension (without the dot), any case; `None` if unknown.
    #[must_use]
    pub fn from_extension(ext: &str) -> Option<MeshFormat> {
        MeshFormat::ALL.into_iter().find(|f| f.extension().eq_ignore_ascii_case(ext))
    }

    /// The format for a path's extension, any case (`out.PLY` is PLY).
    pub fn from_path(path: &Path) -> Result<MeshFormat, UnknownFormat> {
        let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
        match ext.as_deref().and_then(MeshFormat::from_extension) {
            Some(f) => Ok(f),
            None => Err(UnknownFormat { path: path.display().to_string(), extension: ext }),
        }
    }

    /// The allowed extensions as error messages list them: `.ply, .obj or .glb`.
    #[must_use]
    pub fn allowed_list() -> String {
        let exts: Vec<String> = MeshFormat::ALL.iter().map(|f| format!(".{}", f.extension())).collect();
        match exts.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
            _ => exts.join(""),
        }
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MeshFormat::Ply => "PLY",
            MeshFormat::Obj => "OBJ",
            MeshFormat::Glb => "glTF binary (GLB)",
        })
    }
}

/// A path whose extension names no mesh format; the message lists the allowed ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.message())]
pub struct UnknownFormat {
    /// The path as given.
    pub path: String,
    /// Its extension, if it has one.
    pub extension: Option<String>,
}

impl UnknownFormat {
    /// What is wrong and what is allowed, without the path (for messages that name it already).
    #[must_use]
    pub fn problem(&self) -> String {
        let what = match &self.extension {
            Some(e) => format!("unknown mesh format `.{e}`"),
            None => "no file extension to choose the mesh format by".to_string(),
        };
        format!("{what}; the output must end in {}", MeshFormat::allowed_list())
    }

    fn message(&self) -> String {
        format!("{}: {}", self.path, self.problem())
    }
}

/// How a PLY file is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PlyEncoding {
    /// `binary_little_endian 1.0` (compact, exact).
    #[default]
    BinaryLittleEndian,
    /// `ascii 1.0`, numbers printed so that they read back to the same `f32`.
    Ascii,
}

/// Options for [`write_mesh`] that only some formats use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ExportOptions {
    /// PLY encoding (ignored by the other formats).
    pub ply_encoding: PlyEncoding,
}

/// Why a mesh could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The writer failed.
    #[error("cannot write the mesh: {0}")]
    Io(#[from] io::Error),
    /// The mesh breaks an invariant of [`Mesh`] (attribute counts, indices, finite values).
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// The mesh is too large for the format (e.g. a GLB over 4 GiB).
    #[error("mesh too large for {format}: {message}")]
    TooLarge {
        /// The format whose limit was hit.
        format: MeshFormat,
        /// Which limit, and the size.
        message: String,
    },
}

/// Write `mesh` in `format` to `w` (see the module docs for what each format holds).
pub fn write_mesh<W: Write>(
    mesh: &Mesh,
    format: MeshFormat,
    options: &ExportOptions,
    w: W,
) -> Result<(), ExportError> {
    match format {
        MeshFormat::Ply => ply::write_ply(mesh, options.ply_encoding, w),
        MeshFormat::Obj => obj::write_obj(mesh, w),
        MeshFormat::Glb => gltf::write_glb(mesh, w),
    }
}

/// Check what every writer relies on: one attribute entry per vertex (colours too, if present),
/// indices in range, and finite positions, normals and `<f,h,c>`.
pub fn validate_mesh(mesh: &Mesh) -> Result<(), ExportError> {
    let n = mesh.positions.len();
    let bad = |m: String| Err(ExportError::InvalidMesh(m));
    if mesh.normals.len() != n {
        return bad(format!("{} normals for {n} vertices", mesh.normals.len()));
    }
    if mesh.fhc.len() != n {
        return bad(format!("{} <f,h,c> values for {n} vertices", mesh.fhc.len()));
    }
    if let Some(c) = &mesh.colors {
        if c.len() != n {
            return bad(format!("{} colours for {n} vertices", c.len()));
        }
    }
    if u32::try_from(n).is_err() {
        return bad(format!("{n} vertices; 32-bit indices address at most {}", u32::MAX));
    }
    for (name, values) in [("position", &mesh.positions), ("normal", &mesh.normals), ("<f,h,c>", &mesh.fhc)] {
        if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.iter().all(|x| x.is_finite())) {
            return bad(format!("vertex {i} has a non-finite {name} {v:?}"));
        }
    }
    if let Some((t, tri)) =
        mesh.triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i as usize >= n))
    {
        return bad(format!("triangle {t} {tri:?} refers to a vertex past the last ({n} vertices)"));
    }
    Ok(())
}

/// The normals as written: each one as the mesh holds it when its length is 1 (to within
/// 1e-4), normalised otherwise; a zero normal is replaced by the normalised sum of the
/// (area-weighted) normals of the triangles around the vertex, or `[0, 0, 1]` if that is zero
/// too. Call after [`validate_mesh`].
#[must_use]
pub fn unit_normals(mesh: &Mesh) -> std::borrow::Cow<'_, [[f32; 3]]> {
    let ok = |n: &[f32; 3]| (length(*n) - 1.0).abs() <= NORMAL_LENGTH_TOLERANCE;
    if mesh.normals.iter().all(ok) {
        return std::borrow::Cow::Borrowed(&mesh.normals);
    }
    let mut out = mesh.normals.clone();
    let mut zero = Vec::new();
    for (i, n) in out.iter_mut().enumerate() {
        if !ok(n) {
            let l = length(*n);
            if l > 0.0 && l.is_finite() {
                *n = n.map(|x| x / l);
            } else {
                zero.push(i);
            }
        }
    }
    if !zero.is_empty() {
        let mut face_sum = vec![[0.0f32; 3]; mesh.positions.len()];
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let (u, v) = (sub(b, a), sub(c, a));
            let cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
            for &i in t {
                let s = &mut face_sum[i as usize];
                for k in 0..3 {
                    s[k] += cross[k];
                }
            }
        }
        for i in zero {
            let s = face_sum[i];
            let l = length(s);
            out[i] = if l > 0.0 && l.is_finite() { s.map(|x| x / l) } else { [0.0, 0.0, 1.0] };
        }
    }
    std::borrow::Cow::Owned(out)
}

fn length(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Append `x` as the shortest decimal that reads back to the same `f32` (plain notation for
/// ordinary magnitudes, exponent notation for very large or small ones).
pub(crate) fn push_f32(out: &mut String, x: f32) {
    use fmt::Write as _;
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        write!(out, "{x}").expect("writing to a String");
    } else {
        write!(out, "{x:e}").expect("writing to a String");
    }
}

/// `softex VERSION`, for headers and the glTF generator field.
pub(crate) fn generator() -> String {
    format!("softex {}", env!("CARGO_PKG_VERSION"))
}

#[cfg(test)]
pub(crate) mod test_meshes {
    //! Hand-built meshes for the writers' tests.

    use crate::mesh::Mesh;

    /// A unit octahedron: 6 vertices, 8 triangles, CCW from outside, `<f,h,c>` = position·2+1,
    /// optionally coloured.
    pub fn octahedron(colored: bool) -> Mesh {
        let positions: Vec<[f32; 3]> = vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let (px, nx, py, ny, pz, nz) = (0, 1, 2, 3, 4, 5);
        let triangles = vec![
            [px, py, pz],
            [py, nx, pz],
            [nx, ny, pz],
            [ny, px, pz],
            [py, px, nz],
            [nx, py, nz],
            [ny, nx, nz],
            [px, ny, nz],
        ];
        from_positions(positions, triangles, colored)
    }

    /// An icosphere of radius `r` centred at `c`, subdivided `levels` times (shared vertices).
    pub fn icosphere(levels: u32, r: f32, c: [f32; 3], colored: bool) -> Mesh {
        let t = (1.0 + 5f32.sqrt()) / 2.0;
        let mut pts: Vec<[f32; 3]> = vec![
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ];
        let mut tris: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..levels {
            let mut mid = std::collections::HashMap::new();
            let mut next = Vec::with_capacity(tris.len() * 4);
            let mut midpoint = |a: u32, b: u32, pts: &mut Vec<[f32; 3]>| {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (pts[a as usize], pts[b as usize]);
                    pts.push([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0, (p[2] + q[2]) / 2.0]);
                    (pts.len() - 1) as u32
                })
            };
            for [a, b, c] in tris {
                let ab = midpoint(a, b, &mut pts);
                let bc = midpoint(b, c, &mut pts);
                let ca = midpoint(c, a, &mut pts);
                next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            tris = next;
        }
        let unit: Vec<[f32; 3]> = pts
            .iter()
            .map(|p| {
                let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                p.map(|x| x / l)
            })
            .collect();
        let mut m = from_positions(unit, tris, colored);
        for p in &mut m.positions {
            *p = [p[0] * r + c[0], p[1] * r + c[1], p[2] * r + c[2]];
        }
        m
    }

    /// Normals from unit-sphere positions; arbitrary but distinct `<f,h,c>` and colours.
    fn from_positions(positions: Vec<[f32; 3]>, triangles: Vec<[u32; 3]>, colored: bool) -> Mesh {
        let normals = positions.clone();
        let fhc = positions.iter().map(|p| [p[0] * 2.0 + 1.0, p[1] - 0.1, p[2] * 1e-7 + 3.5]).collect();
        let colors = colored.then(|| {
            (0..positions.len())
                .map(|i| [(i * 37 % 256) as u8, (255 - i % 256) as u8, (i * 11) as u8])
                .collect()
        });
        Mesh { positions, normals, fhc, colors, origin: [0.0; 3], triangles }
    }
}

#[cfg(test)]
mod tests {
    use super::test_meshes::octahedron;
    use super::*;

    #[test]
    fn format_from_path() {
        assert_eq!(MeshFormat::from_path(Path::new("a/b.ply")).unwrap(), MeshFormat::Ply);
        assert_eq!(MeshFormat::from_path(Path::new("B.OBJ")).unwrap(), MeshFormat::Obj);
        assert_eq!(MeshFormat::from_path(Path::new("x.y.GlB")).unwrap(), MeshFormat::Glb);
        let e = MeshFormat::from_path(Path::new("out.stl")).unwrap_err().to_string();
        assert_eq!(e, "out.stl: unknown mesh format `.stl`; the output must end in .ply, .obj or .glb");
        let e = MeshFormat::from_path(Path::new("out")).unwrap_err().to_string();
        assert!(e.contains("no file extension") && e.contains(".ply, .obj or .glb"), "{e}");
        assert!(MeshFormat::from_path(Path::new(".ply")).is_err(), "a dot file has no extension");
    }

    #[test]
    fn validation() {
        let good = octahedron(true);
        validate_mesh(&good).unwrap();
        validate_mesh(&Mesh::default()).unwrap();
        let mut m = good.clone();
        m.normals.pop();
        assert!(validate_mesh(&m).unwrap_err().to_string().contains("5 normals for 6 vertices"));
        let mut m = good.clone();
        m.colors.as_mut().unwrap().push([0; 3]);
        assert!(validate_mesh(&m).unwrap_err().to_string().contains("7 colours"));
        let mut m = good.clone();
        m.fhc[2][1] = f32::NAN;
        assert!(validate_mesh(&m).unwrap_err().to_string().contains("vertex 2 has a non-finite <f,h,c>"));
        let mut m = good.clone();
        m.triangles[3][2] = 6;
        assert!(validate_mesh(&m).unwrap_err().to_string().contains("triangle 3"));
        // Writers refuse too, and write nothing.
        let mut out = Vec::new();
        assert!(write_mesh(&m, MeshFormat::Glb, &ExportOptions::default(), &mut out).is_err());
        assert!(out.is_empty());
    }

    #[test]
    fn normals_fixed_only_when_needed() {
        let mut m = octahedron(false);
        assert!(matches!(unit_normals(&m), std::borrow::Cow::Borrowed(_)));
        m.normals[0] = [2.0, 0.0, 0.0];
        m.normals[1] = [0.0, 0.0, 0.0];
        let n = unit_normals(&m);
        assert_eq!(n[0], [1.0, 0.0, 0.0]);
        // Vertex 1 is (-1,0,0): its triangles' normals sum along -x.
        assert!((n[1][0] + 1.0).abs() < 1e-6 && n[1][1].abs() < 1e-6 && n[1][2].abs() < 1e-6, "{:?}", n[1]);
        assert_eq!(n[2], m.normals[2]);
    }

    #[test]
    fn floats_round_trip() {
        for x in
            [0.0f32, -0.0, 1.0, 0.1, -3.25, 1e-7, 1.17e-38, 1e-45, 3.4e38, 123456.79, 1e15, 1e16, 0.00001]
        {
            let mut s = String::new();
            push_f32(&mut s, x);
            assert_eq!(s.parse::<f32>().unwrap().to_bits(), x.to_bits(), "{x} -> {s}");
            assert!(s.len() <= 16, "{s}");
        }
    }
}

#[cfg(test)]
mod fixtures {
    //! Not a check by itself: with `SOFTEX_EXPORT_FIXTURES=DIR`, writes the hand-built test meshes
    //! in every format, each with a JSON file of the exact values, for the independent readers
    //! of `tests/python` (which run this test) to compare against.

    use super::test_meshes::{icosphere, octahedron};
    use super::*;

    #[test]
    fn write_fixture_files() {
        let Some(dir) = std::env::var_os("SOFTEX_EXPORT_FIXTURES") else { return };
        let dir = std::path::PathBuf::from(dir);
        let meshes = [
            ("octahedron", octahedron(false)),
            ("octahedron-colored", octahedron(true)),
            ("icosphere-colored", icosphere(3, 1.5, [0.25, -1.0, 2.0], true)),
            ("empty", Mesh::default()),
        ];
        for (name, mesh) in &meshes {
            let files = [
                ("ply", MeshFormat::Ply, PlyEncoding::BinaryLittleEndian),
                ("ascii.ply", MeshFormat::Ply, PlyEncoding::Ascii),
                ("obj", MeshFormat::Obj, PlyEncoding::default()),
                ("glb", MeshFormat::Glb, PlyEncoding::default()),
            ];
            for (ext, format, ply_encoding) in files {
                let mut out = Vec::new();
                write_mesh(mesh, format, &ExportOptions { ply_encoding }, &mut out).unwrap();
                std::fs::write(dir.join(format!("{name}.{ext}")), out).unwrap();
            }
            let expected = serde_json::json!({
                "positions": mesh.positions,
                "normals": mesh.normals,
                "fhc": mesh.fhc,
                "colors": mesh.colors,
                "triangles": mesh.triangles,
            });
            std::fs::write(dir.join(format!("{name}.json")), expected.to_string()).unwrap();
        }
    }
}
