//! Arbitrary output variables: the G-buffer written as OpenEXR, so that compositors can
//! retexture after rendering, as the paper did by post-processing its pixel buffer.
//!
//! Channels (one part, 32-bit float, scanline order, ZIP compression):
//! `R G B` (the beauty render, linear), `A` (coverage), `fhc.f fhc.h fhc.c` (`<f,h,c>`),
//! `N.X N.Y N.Z` (world-space unit normal), `Z` (view depth; +∞ where nothing is visible).
//! Per pixel, the attributes are those of the fragment covering most of the pixel (the nearest
//! one on ties); pixels without a fragment hold 0 (and `Z = +∞`).

use exr::prelude::*;

use super::image::Image;
use super::raster::GBuffer;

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
}

impl AovPlanes {
    /// Extract the planes from a G-buffer.
    #[must_use]
    pub fn from_gbuffer(g: &GBuffer) -> AovPlanes {
        let n = g.width as usize * g.height as usize;
        let mut a = AovPlanes {
            fhc: vec![[0.0; 3]; n],
            normal: vec![[0.0; 3]; n],
            depth: vec![f32::INFINITY; n],
            coverage: vec![0.0; n],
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

/// Write the beauty image and the AOV planes as one multi-channel OpenEXR file.
pub fn write_exr(
    beauty: &Image,
    aov: &AovPlanes,
    out: impl std::io::Write + std::io::Seek,
) -> std::result::Result<(), exr::error::Error> {
    let size = (beauty.width as usize, beauty.height as usize);
    let plane = |name: &str, v: Vec<f32>| AnyChannel::new(name, FlatSamples::F32(v));
    let comp = |v: &[[f32; 3]], k: usize| v.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let rgb = |k: usize| beauty.pixels.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let channels = smallvec::smallvec![
        plane("R", rgb(0)),
        plane("G", rgb(1)),
        plane("B", rgb(2)),
        plane("A", aov.coverage.clone()),
        plane("fhc.f", comp(&aov.fhc, 0)),
        plane("fhc.h", comp(&aov.fhc, 1)),
        plane("fhc.c", comp(&aov.fhc, 2)),
        plane("N.X", comp(&aov.normal, 0)),
        plane("N.Y", comp(&aov.normal, 1)),
        plane("N.Z", comp(&aov.normal, 2)),
        plane("Z", aov.depth.clone()),
    ];
    let mut attrs = LayerAttributes::named("softex");
    attrs.software_name = Some(Text::from("softex"));
    attrs.comments =
        Some(Text::from("fhc.* = abstract texture coordinates <f,h,c>; N.* = world normal; Z = view depth"));
    let layer = Layer::new(size, attrs, Encoding::SMALL_LOSSLESS, AnyChannels::sort(channels));
    exr::image::Image::from_layer(layer).write().to_buffered(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn exr_round_trips_every_channel() {
        let (w, h) = (5u32, 3u32);
        let mut img = Image::new(w, h, Vec3::new(0.1, 0.2, 0.3));
        img.pixels[4] = Vec3::new(1.5, 0.0, 0.25);
        let n = (w * h) as usize;
        let aov = AovPlanes {
            fhc: (0..n).map(|i| [i as f32, -(i as f32), 0.5]).collect(),
            normal: vec![[0.0, 0.0, 1.0]; n],
            depth: (0..n).map(|i| if i == 2 { f32::INFINITY } else { i as f32 * 0.1 }).collect(),
            coverage: (0..n).map(|i| (i % 2) as f32).collect(),
        };
        let mut buf = std::io::Cursor::new(Vec::new());
        write_exr(&img, &aov, &mut buf).unwrap();
        let image = exr::image::read::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(buf.into_inner()))
            .unwrap();
        let layer = &image.layer_data[0];
        let get = |name: &str| -> Vec<f32> {
            let c = layer.channel_data.list.iter().find(|c| c.name == *name).unwrap();
            c.sample_data.values_as_f32().collect()
        };
        assert_eq!(get("fhc.f")[7], 7.0);
        assert_eq!(get("fhc.h")[7], -7.0);
        assert_eq!(get("R")[4], 1.5, "linear values above 1 survive");
        assert_eq!(get("Z")[2], f32::INFINITY);
        assert_eq!(get("A")[3], 1.0);
        assert_eq!(get("N.Z")[0], 1.0);
        assert_eq!(layer.channel_data.list.len(), 11);
    }
}
