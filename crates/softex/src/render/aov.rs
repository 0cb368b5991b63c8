//! Arbitrary output variables: the G-buffer written as OpenEXR, so that compositors can
//! retexture after rendering, as the paper did by post-processing its pixel buffer. The file's
//! layout, and why: [`write_exr`].

use exr::prelude::*;

use glam::Vec3;

use super::image::Image;
use super::raster::GBuffer;

/// The EXR's `Z` where no surface is visible: finite, so that filters never make NaN of it,
/// and the value Blender's Cycles (and Workbench) write for the background. (The in-memory
/// [`AovPlanes::depth`] keeps `+∞` there.)
pub const EXR_BACKGROUND_DEPTH: f32 = 1.0e10;

/// Per-pixel attribute planes, one value (or vector) per pixel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AovPlanes {
    /// `<f,h,c>`.
    pub fhc: Vec<[f32; 3]>,
    /// Unit normal.
    pub normal: Vec<[f32; 3]>,
    /// View depth, +∞ where empty.
    pub depth: Vec<f32>,
    /// Coverage 0..1.
    pub coverage: Vec<f32>,
    /// The colour the image was composited over (the scene's background, linear): the image's
    /// pixels are `colour + (1 − coverage)·background`, and [`write_exr`] subtracts it again
    /// to write premultiplied RGB.
    pub background: [f32; 3],
}

impl AovPlanes {
    /// Extract the planes from a G-buffer whose image was shaded over `background`.
    #[must_use]
    pub fn from_gbuffer(g: &GBuffer, background: Vec3) -> AovPlanes {
        let n = g.width as usize * g.height as usize;
        let mut a = AovPlanes {
            fhc: vec![[0.0; 3]; n],
            normal: vec![[0.0; 3]; n],
            depth: vec![f32::INFINITY; n],
            coverage: vec![0.0; n],
            background: background.to_array(),
        };
        for y in 0..g.height {
            for x in 0..g.width {
                let i = (x + g.width * y) as usize;
                let frags = g.pixel(x, y);
                // Fragments are nearest first, so `max_by` with `>` keeps the nearest on ties.
                if let Some(best) = frags.iter().reduce(|b, f| if f.coverage > b.coverage { f } else { b }) {
                    a.fhc[i] = best.fhc.to_array();
                    a.normal[i] = best.normal.to_array();
                    a.depth[i] = best.depth;
                    a.coverage[i] = g.coverage(x, y);
                }
            }
        }
        a
    }
}

/// The beauty's RGB premultiplied by coverage: `pixel − (1 − A)·background`, exactly 0 where
/// `A = 0` and the pixel itself where `A = 1`; in between within rounding of the colour the
/// renderer composited (never below 0, which only rounding could give).
#[must_use]
fn premultiplied(beauty: &Image, aov: &AovPlanes) -> Vec<[f32; 3]> {
    let bg = Vec3::from_array(aov.background);
    beauty
        .pixels
        .iter()
        .zip(&aov.coverage)
        .map(|(&p, &a)| (p - bg * (1.0 - a)).max(Vec3::ZERO).to_array())
        .collect()
}

/// Write the beauty image (premultiplied) and the AOV planes as one single-part OpenEXR file.
///
/// The file is what compositors read whole (checked with Blender 5.0's compositor and the
/// OpenEXR library; docs/compositing.md): one part without a part name, 32-bit float, scanline
/// order, ZIP compression, the channels
///
/// | channels | content | where nothing is visible |
/// | --- | --- | --- |
/// | `R G B A` | the beauty render, linear, **premultiplied** by `A` (coverage) | 0 |
/// | `fhc.X fhc.Y fhc.Z` | `<f,h,c>` (X = f, Y = h, Z = c) | 0 |
/// | `N.X N.Y N.Z` | world-space unit normal | 0 |
/// | `Z` | view depth | [`EXR_BACKGROUND_DEPTH`] (10¹⁰) |
///
/// Why each choice: EXR colour is premultiplied by convention (compositors' "over" adds the plate
/// times `1 − A` to RGB as it stands), so `RGB = pixel − (1 − A)·background`; the PNG (RGB over
/// the scene's background, the coverage as its optional alpha) is unchanged. The vector passes are named
/// `.X .Y .Z` because compositors group a layer's channels into one vector only under those
/// names (Blender read just `fhc.h` of `fhc.f fhc.h fhc.c`), and a part name made Blender 5.0's
/// Image node fail. The background depth is finite because an infinite `Z` turns into NaN when
/// a filter or a resize mixes it with its neighbours (`∞ · 0`, `∞ − ∞`); 10¹⁰ is what Blender's
/// Cycles writes there, so depth set-ups made for Cycles renders work unchanged, and it stays
/// finite through any weighted sum a filter takes.
///
/// Per pixel, the attributes are those of the fragment covering most of the pixel (the nearest
/// one on ties), not blends: a pixel on a silhouette keeps one surface's `<f,h,c>`.
pub fn write_exr(
    beauty: &Image,
    aov: &AovPlanes,
    out: impl std::io::Write + std::io::Seek,
) -> std::result::Result<(), exr::error::Error> {
    let size = (beauty.width as usize, beauty.height as usize);
    let plane = |name: &str, v: Vec<f32>| AnyChannel::new(name, FlatSamples::F32(v));
    let comp = |v: &[[f32; 3]], k: usize| v.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let rgb = premultiplied(beauty, aov);
    let depth = aov.depth.iter().map(|&z| if z.is_finite() { z } else { EXR_BACKGROUND_DEPTH }).collect();
    let channels = smallvec::smallvec![
        plane("R", comp(&rgb, 0)),
        plane("G", comp(&rgb, 1)),
        plane("B", comp(&rgb, 2)),
        plane("A", aov.coverage.clone()),
        plane("fhc.X", comp(&aov.fhc, 0)),
        plane("fhc.Y", comp(&aov.fhc, 1)),
        plane("fhc.Z", comp(&aov.fhc, 2)),
        plane("N.X", comp(&aov.normal, 0)),
        plane("N.Y", comp(&aov.normal, 1)),
        plane("N.Z", comp(&aov.normal, 2)),
        plane("Z", depth),
    ];
    // No layer name: a single-part file without a `name` attribute.
    let attrs = LayerAttributes {
        software_name: Some(Text::from("softex")),
        comments: Some(Text::from(
            "RGBA premultiplied; fhc.X fhc.Y fhc.Z = abstract texture coordinates <f,h,c>; \
             N.* = world normal; Z = view depth (1e10 where nothing is visible)",
        )),
        ..LayerAttributes::default()
    };
    let layer = Layer::new(size, attrs, Encoding::SMALL_LOSSLESS, AnyChannels::sort(channels));
    exr::image::Image::from_layer(layer).write().to_buffered(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_back(buf: Vec<u8>) -> exr::image::FlatImage {
        exr::image::read::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(buf))
            .unwrap()
    }

    #[test]
    fn exr_round_trips_every_channel() {
        let (w, h) = (5u32, 3u32);
        let bg = Vec3::new(0.1, 0.2, 0.3);
        let mut img = Image::new(w, h, bg);
        let n = (w * h) as usize;
        let coverage: Vec<f32> = (0..n).map(|i| [0.0, 1.0, 0.25][i % 3]).collect();
        // A surface colour composited over the background as the renderers do.
        let surface = |i: usize| Vec3::new(1.5, i as f32 * 0.05, 0.25);
        for (i, &a) in coverage.iter().enumerate() {
            img.pixels[i] = surface(i) * a + bg * (1.0 - a);
            img.alpha[i] = a;
        }
        let aov = AovPlanes {
            fhc: (0..n).map(|i| [i as f32, -(i as f32), 0.5]).collect(),
            normal: vec![[0.0, 0.0, 1.0]; n],
            depth: (0..n).map(|i| if i % 3 == 0 { f32::INFINITY } else { i as f32 * 0.1 }).collect(),
            coverage,
            background: bg.to_array(),
        };
        let mut buf = std::io::Cursor::new(Vec::new());
        write_exr(&img, &aov, &mut buf).unwrap();
        let image = read_back(buf.into_inner());
        assert_eq!(image.layer_data.len(), 1);
        let layer = &image.layer_data[0];
        assert_eq!(layer.attributes.layer_name, None, "no part name");
        let names: Vec<String> = layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
        assert_eq!(names, ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z", "fhc.X", "fhc.Y", "fhc.Z"]);
        let get = |name: &str| -> Vec<f32> {
            let c = layer.channel_data.list.iter().find(|c| c.name == *name).unwrap();
            c.sample_data.values_as_f32().collect()
        };
        assert_eq!(get("fhc.X")[7], 7.0);
        assert_eq!(get("fhc.Y")[7], -7.0);
        assert_eq!(get("fhc.Z")[7], 0.5);
        assert_eq!(get("N.Z")[0], 1.0);
        assert_eq!(get("A"), aov.coverage);
        let (r, g, b, z) = (get("R"), get("G"), get("B"), get("Z"));
        for i in 0..n {
            let a = aov.coverage[i];
            let want = surface(i) * a;
            let got = Vec3::new(r[i], g[i], b[i]);
            if a == 0.0 {
                assert_eq!(got, Vec3::ZERO, "RGB = 0 where A = 0");
                assert_eq!(z[i], EXR_BACKGROUND_DEPTH);
            } else {
                assert!((got - want).abs().max_element() < 1e-6, "{i}: {got} is {want} premultiplied");
                assert_eq!(z[i], aov.depth[i]);
            }
        }
        assert_eq!(r[1], 1.5, "linear values above 1 survive");
    }
}
