//! glTF 2.0 binary (`.glb`): one scene, one node, one mesh with one triangle primitive.
//!
//! The JSON is built with the `gltf-json` crate's typed structures; the binary chunk holds one
//! buffer, a tightly packed buffer view per attribute (4-byte aligned), in this order:
//!
//! | attribute | accessor | content |
//! | --- | --- | --- |
//! | `POSITION` | float VEC3, with `min`/`max` | positions |
//! | `NORMAL` | float VEC3 | unit outward normals |
//! | `_FHC` | float VEC3 | `<f,h,c>`, exact (an application-specific attribute: leading underscore) |
//! | `TEXCOORD_0` | float VEC2 | `(f, 1 − h)`, for tools that only read UVs |
//! | `COLOR_0` | unsigned byte normalized VEC4, only when the mesh has colours | **linear** RGB, A = 1 |
//! | indices | unsigned int SCALAR | triangles, counter-clockwise from outside |
//!
//! `TEXCOORD_0`: glTF's V axis points down the image (its origin is the top-left corner), and
//! the importers that put UVs in the usual bottom-left convention — Blender's, trimesh's —
//! flip it (`v ↦ 1 − v`). Writing `(f, 1 − h)` therefore makes them show `(f, h)` (to `f32`
//! rounding of `1 − h`); three.js keeps glTF's convention (its `uv` attribute is the stored
//! `(f, 1 − h)`, its glTF textures unflipped). `_FHC` is the exact `<f,h,c>` in every tool
//! (three.js names it `_fhc`).
//!
//! `COLOR_0`: the mesh stores colours as sRGB-encoded bytes while glTF defines `COLOR_0` as
//! linear, so each byte is decoded with the sRGB transfer function and rounded to a linear
//! byte ([`srgb_to_linear_byte`]); a viewer that re-encodes to sRGB shows the original colour
//! within the rounding: exactly from sRGB 124 up, within 1 level from 49 up, and at most 6
//! levels off in the darkest codes, which 8 linear bits cannot tell apart. Normalized RGBA bytes rather than floats because that is
//! what trimesh's glTF writer assumes of a colour it read: with float RGB it failed to
//! re-export the file. The primitive uses one default material (grey, non-metallic, fairly
//! rough), which `COLOR_0` multiplies. The mesh's `extras` say what `_FHC` and `TEXCOORD_0`
//! hold.
//!
//! An empty mesh is written as a scene with a single node and no mesh (glTF accessors may not
//! be empty).

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};

use gltf_json as json;
use json::validation::{Checked::Valid, USize64};

use super::{unit_normals, validate_mesh, ExportError, MeshFormat, BUFFER_BYTES};
use crate::mesh::Mesh;

/// The custom attribute holding `<f,h,c>`.
pub const FHC_ATTRIBUTE: &str = "_FHC";

/// `glTF` magic at the start of every GLB file.
const GLB_MAGIC: u32 = 0x4654_6C67;
/// The JSON chunk's type, `JSON`.
const CHUNK_JSON: u32 = 0x4E4F_534A;
/// The binary chunk's type, `BIN\0`.
const CHUNK_BIN: u32 = 0x004E_4942;

/// The linear value of an sRGB-encoded byte (the sRGB transfer function, IEC 61966-2-1).
#[must_use]
pub fn srgb_to_linear(byte: u8) -> f64 {
    let s = f64::from(byte) / 255.0;
    if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// An sRGB-encoded byte as the nearest linear byte (`COLOR_0`'s normalized encoding).
#[must_use]
pub fn srgb_to_linear_byte(byte: u8) -> u8 {
    (srgb_to_linear(byte) * 255.0).round() as u8
}

/// One vertex attribute's buffer view: what it holds and how it is laid out.
struct View {
    name: &'static str,
    offset: u64,
    len: u64,
    components: u32,
    /// Bytes per component: 4 (float, unsigned int) or 1 (normalized unsigned byte).
    component_bytes: u32,
    target: json::buffer::Target,
}

/// Offsets of every view in the binary chunk.
fn layout(mesh: &Mesh) -> Vec<View> {
    let n = mesh.vertex_count() as u64;
    let mut views = Vec::new();
    let mut offset = 0u64;
    let mut push = |name, components: u32, component_bytes: u32, count: u64, target| {
        // Every view is a multiple of 4 bytes long (RGBA bytes are 4 a vertex), so every view
        // starts 4-byte aligned.
        let len = count * u64::from(components * component_bytes);
        views.push(View { name, offset, len, components, component_bytes, target });
        offset += len;
    };
    use json::buffer::Target::{ArrayBuffer, ElementArrayBuffer};
    push("POSITION", 3, 4, n, ArrayBuffer);
    push("NORMAL", 3, 4, n, ArrayBuffer);
    push(FHC_ATTRIBUTE, 3, 4, n, ArrayBuffer);
    push("TEXCOORD_0", 2, 4, n, ArrayBuffer);
    if mesh.colors.is_some() {
        push("COLOR_0", 4, 1, n, ArrayBuffer);
    }
    push("indices", 1, 4, mesh.triangle_count() as u64 * 3, ElementArrayBuffer);
    views
}

/// Per-component minimum and maximum of the positions.
fn position_bounds(mesh: &Mesh) -> ([f32; 3], [f32; 3]) {
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    (min, max)
}

fn extras(value: serde_json::Value) -> json::Extras {
    Some(serde_json::value::to_raw_value(&value).expect("JSON values serialise"))
}

/// The glTF document for `mesh`, its binary chunk laid out as [`layout`] says.
fn document(mesh: &Mesh, views: &[View]) -> json::Root {
    let mut root = json::Root {
        asset: json::Asset { generator: Some(super::generator()), ..Default::default() },
        ..Default::default()
    };
    let mut node = json::Node { name: Some("softex".into()), ..Default::default() };
    if mesh.has_origin() {
        // glTF positions are f32: a mesh far from the world's origin keeps its f32 offsets,
        // and the node's translation carries the origin (f32 too: the whole mesh moves by at
        // most half an f32 step of the origin, its shape is kept).
        node.translation = Some(mesh.origin.map(|x| x as f32));
    }
    if mesh.vertex_count() > 0 && mesh.triangle_count() > 0 {
        let total: u64 = views.iter().map(|v| v.len).sum();
        let buffer = root.push(json::Buffer {
            byte_length: USize64(total),
            name: Some("softex mesh data".into()),
            uri: None,
            extensions: None,
            extras: None,
        });
        let mut attributes = BTreeMap::new();
        let mut indices = None;
        for v in views {
            let view = root.push(json::buffer::View {
                buffer,
                byte_length: USize64(v.len),
                byte_offset: Some(USize64(v.offset)),
                byte_stride: None,
                name: Some(v.name.to_string()),
                target: Some(Valid(v.target)),
                extensions: None,
                extras: None,
            });
            let is_index = matches!(v.target, json::buffer::Target::ElementArrayBuffer);
            let (component, type_) = match (is_index, v.components) {
                (true, _) => (json::accessor::ComponentType::U32, json::accessor::Type::Scalar),
                (false, 2) => (json::accessor::ComponentType::F32, json::accessor::Type::Vec2),
                (false, 4) => (json::accessor::ComponentType::U8, json::accessor::Type::Vec4),
                (false, _) => (json::accessor::ComponentType::F32, json::accessor::Type::Vec3),
            };
            let (min, max) = if v.name == "POSITION" {
                let (lo, hi) = position_bounds(mesh);
                (Some(serde_json::json!(lo)), Some(serde_json::json!(hi)))
            } else {
                (None, None)
            };
            let accessor = root.push(json::Accessor {
                buffer_view: Some(view),
                byte_offset: None,
                count: USize64(v.len / u64::from(v.components * v.component_bytes)),
                component_type: Valid(json::accessor::GenericComponentType(component)),
                extensions: None,
                extras: None,
                type_: Valid(type_),
                min,
                max,
                name: Some(v.name.to_string()),
                normalized: v.component_bytes == 1,
                sparse: None,
            });
            if is_index {
                indices = Some(accessor);
            } else {
                let semantic = match v.name {
                    "POSITION" => json::mesh::Semantic::Positions,
                    "NORMAL" => json::mesh::Semantic::Normals,
                    "TEXCOORD_0" => json::mesh::Semantic::TexCoords(0),
                    "COLOR_0" => json::mesh::Semantic::Colors(0),
                    other => json::mesh::Semantic::Extras(other.trim_start_matches('_').to_string()),
                };
                attributes.insert(Valid(semantic), accessor);
            }
        }
        let material = root.push(json::Material {
            name: Some("softex default".into()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([0.8, 0.8, 0.8, 1.0]),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.7),
                ..Default::default()
            },
            ..Default::default()
        });
        let primitive = json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: None,
            indices,
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        };
        let mesh_index = root.push(json::Mesh {
            extensions: None,
            extras: extras(serde_json::json!({
                "softex": {
                    FHC_ATTRIBUTE: "abstract texture coordinates <f,h,c> per vertex",
                    "TEXCOORD_0": "(f, 1 - h) of <f,h,c>: importers that flip glTF's V (Blender, trimesh) show (f, h)",
                }
            })),
            name: Some("softex".into()),
            primitives: vec![primitive],
            weights: None,
        });
        node.mesh = Some(mesh_index);
    }
    let node = root.push(node);
    let scene = root.push(json::Scene { extensions: None, extras: None, name: None, nodes: vec![node] });
    root.scene = Some(scene);
    root
}

/// Write `mesh` as a GLB file.
pub fn write_glb<W: Write>(mesh: &Mesh, w: W) -> Result<(), ExportError> {
    validate_mesh(mesh)?;
    // A mesh with vertices but no triangles has nothing to draw: written like an empty one.
    let drawable = mesh.vertex_count() > 0 && mesh.triangle_count() > 0;
    let views = if drawable { layout(mesh) } else { Vec::new() };
    let root = document(mesh, &views);
    let mut json_bytes = root.to_vec().map_err(|e| ExportError::Io(e.into()))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let bin_len: u64 = views.iter().map(|v| v.len).sum();
    let total = 12 + 8 + json_bytes.len() as u64 + if drawable { 8 + bin_len } else { 0 };
    let total = u32::try_from(total).map_err(|_| ExportError::TooLarge {
        format: MeshFormat::Glb,
        message: format!("{total} bytes; a GLB file holds at most {} bytes", u32::MAX),
    })?;

    let normals = unit_normals(mesh);
    let mut w = BufWriter::with_capacity(BUFFER_BYTES, w);
    let u32s = |w: &mut BufWriter<W>, xs: &[u32]| -> std::io::Result<()> {
        xs.iter().try_for_each(|x| w.write_all(&x.to_le_bytes()))
    };
    u32s(&mut w, &[GLB_MAGIC, 2, total])?;
    u32s(&mut w, &[json_bytes.len() as u32, CHUNK_JSON])?;
    w.write_all(&json_bytes)?;
    if drawable {
        u32s(&mut w, &[bin_len as u32, CHUNK_BIN])?;
        fn floats<W: Write>(w: &mut W, mut xs: impl Iterator<Item = f32>) -> std::io::Result<()> {
            xs.try_for_each(|x| w.write_all(&x.to_le_bytes()))
        }
        floats(&mut w, mesh.positions.iter().flatten().copied())?;
        floats(&mut w, normals.iter().flatten().copied())?;
        floats(&mut w, mesh.fhc.iter().flatten().copied())?;
        floats(&mut w, mesh.fhc.iter().flat_map(|t| [t[0], 1.0 - t[1]]))?;
        if let Some(c) = &mesh.colors {
            for rgb in c {
                let [r, g, b] = rgb.map(srgb_to_linear_byte);
                w.write_all(&[r, g, b, 255])?;
            }
        }
        for t in &mesh.triangles {
            u32s(&mut w, t)?;
        }
    }
    w.flush()?;
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::super::test_meshes::{icosphere, octahedron};
    use super::*;
    use serde_json::Value;

    /// What a tiny GLB reader recovers: the JSON and the binary chunk.
    pub(crate) fn split_glb(bytes: &[u8]) -> (Value, Vec<u8>) {
        let u = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
        assert_eq!(&bytes[0..4], b"glTF");
        assert_eq!(u(4), 2, "version");
        assert_eq!(u(8), bytes.len(), "total length");
        let json_len = u(12);
        assert_eq!(&bytes[16..20], b"JSON");
        assert_eq!(json_len % 4, 0);
        let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        let rest = &bytes[20 + json_len..];
        if rest.is_empty() {
            return (json, Vec::new());
        }
        let bin_len = u32::from_le_bytes(rest[0..4].try_into().unwrap()) as usize;
        assert_eq!(&rest[4..8], b"BIN\0");
        assert_eq!(bin_len % 4, 0);
        assert_eq!(rest.len(), 8 + bin_len);
        (json, rest[8..].to_vec())
    }

    /// The float, u32 or u8 data of accessor `i`, as f64s (u8 as stored, not normalized), with
    /// its component count.
    fn accessor_data(json: &Value, bin: &[u8], i: usize) -> (Vec<f64>, usize) {
        let a = &json["accessors"][i];
        let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let comps = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            t => panic!("{t}"),
        };
        let kind = a["componentType"].as_u64().unwrap();
        let size = if kind == 5121 { 1 } else { 4 };
        assert_eq!(a["normalized"].as_bool().unwrap_or(false), kind == 5121);
        let count = a["count"].as_u64().unwrap() as usize;
        let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
        assert_eq!(v["byteLength"].as_u64().unwrap() as usize, count * comps * size);
        assert_eq!(off % 4, 0);
        let data = (0..count * comps)
            .map(|k| {
                if kind == 5121 {
                    return f64::from(bin[off + k]);
                }
                let b: [u8; 4] = bin[off + 4 * k..off + 4 * k + 4].try_into().unwrap();
                match kind {
                    5126 => f64::from(f32::from_le_bytes(b)),
                    5125 => f64::from(u32::from_le_bytes(b)),
                    t => panic!("{t}"),
                }
            })
            .collect();
        (data, comps)
    }

    fn write(mesh: &Mesh) -> Vec<u8> {
        let mut out = Vec::new();
        write_glb(mesh, &mut out).unwrap();
        out
    }

    fn triples(d: &[f64]) -> Vec<[f32; 3]> {
        d.chunks(3).map(|c| [c[0] as f32, c[1] as f32, c[2] as f32]).collect()
    }

    /// Read back what [`write_glb`] wrote; the colours are `COLOR_0`'s linear bytes (RGB, after
    /// checking that A is opaque).
    pub(crate) fn read_glb(bytes: &[u8]) -> Mesh {
        let (json, bin) = split_glb(bytes);
        let mut m = Mesh::default();
        let Some(prim) = json["meshes"][0]["primitives"].get(0) else { return m };
        let attr = |name: &str| prim["attributes"][name].as_u64().map(|i| i as usize);
        m.positions = triples(&accessor_data(&json, &bin, attr("POSITION").unwrap()).0);
        m.normals = triples(&accessor_data(&json, &bin, attr("NORMAL").unwrap()).0);
        m.fhc = triples(&accessor_data(&json, &bin, attr("_FHC").unwrap()).0);
        let (uv, comps) = accessor_data(&json, &bin, attr("TEXCOORD_0").unwrap());
        assert_eq!(comps, 2);
        for (t, f) in uv.chunks(2).zip(&m.fhc) {
            assert_eq!([t[0] as f32, t[1] as f32], [f[0], 1.0 - f[1]], "TEXCOORD_0 = (f, 1 - h)");
        }
        m.colors = attr("COLOR_0").map(|i| {
            let (rgba, comps) = accessor_data(&json, &bin, i);
            assert_eq!(comps, 4);
            rgba.chunks(4)
                .map(|c| {
                    assert_eq!(c[3], 255.0, "opaque");
                    [c[0] as u8, c[1] as u8, c[2] as u8]
                })
                .collect()
        });
        let idx = accessor_data(&json, &bin, prim["indices"].as_u64().unwrap() as usize).0;
        m.triangles = idx.chunks(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
        m
    }

    #[test]
    fn header_and_chunks() {
        let m = octahedron(false);
        let out = write(&m);
        let (json, bin) = split_glb(&out);
        // 6 vertices × (3+3+3+2 floats) + 24 indices.
        assert_eq!(bin.len(), 6 * 11 * 4 + 24 * 4);
        assert_eq!(
            json["meshes"][0]["extras"]["softex"]["TEXCOORD_0"].as_str().unwrap().get(..10),
            Some("(f, 1 - h)")
        );
        assert_eq!(json["asset"]["version"], "2.0");
        assert!(json["asset"]["generator"].as_str().unwrap().starts_with("softex "));
        assert_eq!(json["buffers"][0]["byteLength"], bin.len() as u64);
        assert_eq!(json["scene"], 0);
        assert_eq!(json["scenes"][0]["nodes"], serde_json::json!([0]));
        assert_eq!(json["nodes"][0]["mesh"], 0);
        let prim = &json["meshes"][0]["primitives"][0];
        assert_eq!(prim["material"], 0);
        assert!(prim.get("mode").is_none() || prim["mode"] == 4);
        let attrs: Vec<&str> = prim["attributes"].as_object().unwrap().keys().map(|k| k.as_str()).collect();
        for a in ["POSITION", "NORMAL", "_FHC", "TEXCOORD_0"] {
            assert!(attrs.contains(&a), "{attrs:?}");
        }
        assert!(!attrs.contains(&"COLOR_0"));
        let pos = &json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
        assert_eq!(pos["min"], serde_json::json!([-1.0, -1.0, -1.0]));
        assert_eq!(pos["max"], serde_json::json!([1.0, 1.0, 1.0]));
        let idx = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
        assert_eq!(idx["componentType"], 5125);
        assert_eq!(idx["count"], 24);
        assert_eq!(json["bufferViews"][idx["bufferView"].as_u64().unwrap() as usize]["target"], 34963);
        assert!(json["meshes"][0]["extras"]["softex"]["_FHC"].as_str().unwrap().contains("<f,h,c>"));
        // The JSON chunk is padded with spaces.
        let json_len = u32::from_le_bytes(out[12..16].try_into().unwrap()) as usize;
        assert!(out[20..20 + json_len].ends_with(b"}") || out[20 + json_len - 1] == b' ');
    }

    #[test]
    fn round_trips() {
        for colored in [false, true] {
            let m = icosphere(3, 2.5, [1.0, 2.0, -3.0], colored);
            let want = Mesh {
                colors: m.colors.as_ref().map(|c| c.iter().map(|rgb| rgb.map(srgb_to_linear_byte)).collect()),
                ..m.clone()
            };
            assert_eq!(read_glb(&write(&m)), want, "colored={colored}");
        }
        let (json, _) = split_glb(&write(&octahedron(true)));
        let c = &json["accessors"]
            [json["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"].as_u64().unwrap() as usize];
        assert_eq!((c["componentType"].as_u64(), c["type"].as_str()), (Some(5121), Some("VEC4")));
        assert_eq!(c["normalized"], true);
    }

    #[test]
    fn position_bounds_are_exact() {
        let mut m = icosphere(1, 0.3, [0.1, 0.2, 0.3], false);
        m.positions[4] = [0.123_456_79, -7.0e-8, 1.0e7];
        let (json, bin) = split_glb(&write(&m));
        let a = json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize;
        let (data, _) = accessor_data(&json, &bin, a);
        for k in 0..3 {
            let col = data.iter().skip(k).step_by(3);
            let lo = col.clone().copied().fold(f64::INFINITY, f64::min);
            let hi = col.copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(json["accessors"][a]["min"][k].as_f64().unwrap(), lo);
            assert_eq!(json["accessors"][a]["max"][k].as_f64().unwrap(), hi);
        }
    }

    #[test]
    fn srgb_decoding() {
        assert_eq!(srgb_to_linear(0), 0.0);
        assert_eq!(srgb_to_linear(255), 1.0);
        assert!((srgb_to_linear(188) - 0.5029).abs() < 1e-3);
        assert!((srgb_to_linear(10) - 10.0 / 255.0 / 12.92).abs() < 1e-12);
        // The linear bytes, re-encoded to sRGB as a viewer does: the byte itself from 124 up,
        // within 1 level from 49 up, at most 6 levels off below (the module's documentation).
        let encode = |l: f64| if l <= 0.0031308 { l * 12.92 } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
        for b in 0..=255u8 {
            let back = (encode(f64::from(srgb_to_linear_byte(b)) / 255.0) * 255.0).round() as i32;
            let off = (back - i32::from(b)).abs();
            let allowed = match b {
                124.. => 0,
                49.. => 1,
                _ => 6,
            };
            assert!(off <= allowed, "sRGB {b} comes back as {back}");
        }
        assert_eq!(
            (srgb_to_linear_byte(0), srgb_to_linear_byte(255), srgb_to_linear_byte(188)),
            (0, 255, 128)
        );
    }

    #[test]
    fn gltf_json_validation_passes() {
        use json::validation::Validate;
        let m = octahedron(true);
        let views = layout(&m);
        let root = document(&m, &views);
        let mut errors = Vec::new();
        root.validate(&root, json::Path::new, &mut |path, err| errors.push(format!("{}: {err:?}", path())));
        assert!(errors.is_empty(), "{errors:?}");
    }

    #[test]
    fn empty_mesh_is_a_scene_without_mesh() {
        for m in [Mesh::default(), Mesh { triangles: vec![], ..octahedron(false) }] {
            let out = write(&m);
            let (json, bin) = split_glb(&out);
            assert!(bin.is_empty());
            assert!(
                json.get("meshes").is_none()
                    && json.get("buffers").is_none()
                    && json.get("accessors").is_none()
            );
            assert_eq!(json["nodes"][0]["name"], "softex");
            assert_eq!(read_glb(&out), Mesh::default());
        }
    }
}
