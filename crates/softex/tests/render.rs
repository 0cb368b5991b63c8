//! Renders with known answers: disc area and colour, stripe counts, blend modes, edges.

use glam::Vec3;
use softex::{render_raster, Image, RenderRequest, RendererKind, Scene, TextureFilter};

fn render(src: &str, w: u32, h: u32) -> Image {
    let scene = Scene::from_toml_str(src, "test.toml").unwrap_or_else(|e| panic!("{e}"));
    let field = scene.model.try_field().unwrap();
    let opts = RenderRequest::for_scene(&scene).with_size(w, h);
    render_raster(&scene, &field, &opts, &|_| {}).unwrap().image
}

/// Flat lighting (ambient 1, no lights, no highlights), orthographic, looking down −z, 4 units tall.
const FLAT: &str = r#"
ambient = [1.0, 1.0, 1.0]
light = []
background = [0.0, 0.0, 0.0]
[camera]
position = [0.0, 0.0, 10.0]
projection = "orthographic"
height = 4.0
"#;

#[test]
fn a_single_key_renders_a_disc_of_known_radius_and_colour() {
    let src = format!("{FLAT}\n[surface]\ncolor = {{ type = \"solid\", color = [0.25, 0.5, 0.75] }}\n[[key]]\nposition = [0, 0, 0]\nradius = 2.0\n");
    let img = render(&src, 200, 200);
    // Wyvill, strength 1, magic 0.5: a sphere of radius R/2 = 1 → a disc of 50 px radius.
    let area: f32 = img.alpha.iter().sum();
    let want = std::f32::consts::PI * 50.0 * 50.0;
    assert!((area - want).abs() / want < 0.005, "area {area} vs {want}");
    // Fully covered pixels carry exactly the texture colour (flat lighting).
    let mut n = 0;
    let mut mean = Vec3::ZERO;
    for (p, a) in img.pixels.iter().zip(&img.alpha) {
        if *a == 1.0 {
            mean += *p;
            n += 1;
        }
    }
    mean /= n as f32;
    assert!((mean - Vec3::new(0.25, 0.5, 0.75)).abs().max_element() < 1e-4, "mean {mean}");
    // Antialiased edge: the coverage across the rim rises smoothly (no staircase of 0/1 values).
    let partial = img.alpha.iter().filter(|a| **a > 0.0 && **a < 1.0).count();
    assert!(partial > 250, "only {partial} partially covered pixels along a 314 px rim");
}

#[test]
fn stripes_of_known_period_cross_the_sphere_a_known_number_of_times() {
    // Stripes along h, each 0.25 thick (`period` is one stripe), alternating red and blue.
    let src = format!(
        "{FLAT}\n[textures.s]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.25\ncolors = [[1, 0, 0], [0, 0, 1]]\n\
         [surface]\ncolor = \"s\"\n[[key]]\nposition = [0, 0, 0]\nradius = 2.0\n"
    );
    let img = render(&src, 100, 400);
    // Down the central column the sphere spans h ∈ (−1, 1): 8 stripes, whose 7 inner boundaries
    // sit at h = −0.75, −0.5, …, 0.75.
    let mut changes = 0;
    let mut last: Option<bool> = None;
    for y in 0..400 {
        let i = (50 + 100 * y) as usize;
        if img.alpha[i] < 1.0 {
            continue;
        }
        let p = img.pixels[i];
        if (p.x - p.z).abs() < 0.5 {
            continue; // an antialiased boundary pixel
        }
        let red = p.x > p.z;
        if last.is_some_and(|l| l != red) {
            changes += 1;
        }
        last = Some(red);
    }
    assert_eq!(changes, 7, "colour changes down the sphere");
}

#[test]
fn coordinate_and_colour_blending_agree_on_isolated_keys_and_differ_where_they_overlap() {
    let scene = |blend: &str, gap: f64| {
        format!(
            "{FLAT}\n[textures.s]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.3\ncolors = [[1, 0.2, 0], [0, 0.3, 1]]\n\
             [surface]\ncolor = \"s\"\nblend = \"{blend}\"\n\
             [[key]]\nposition = [0, {gap}, 0]\nradius = 1.5\n[[key]]\nposition = [0, -{gap}, 0]\nradius = 1.5\nfhc = [\"x\", \"y + 0.1\", \"z\"]\n"
        )
    };
    let diff = |a: &Image, b: &Image| -> f32 {
        a.pixels.iter().zip(&b.pixels).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f32::max)
    };
    // Far apart: each pixel sees one key, and both modes look its colour up at the same <f,h,c>.
    let (a, b) = (render(&scene("coordinates", 1.6), 80, 160), render(&scene("colours", 1.6), 80, 160));
    assert!(diff(&a, &b) < 1e-4, "isolated keys differ by {}", diff(&a, &b));
    // Merging: blending colours is not looking up blended coordinates.
    let (a, b) = (render(&scene("coordinates", 0.6), 80, 160), render(&scene("colours", 0.6), 80, 160));
    assert!(diff(&a, &b) > 0.3, "overlapping keys differ by only {}", diff(&a, &b));
}

#[test]
fn the_default_scene_renders() {
    let scene = Scene::default_scene();
    let field = scene.model.field();
    let opts = RenderRequest::for_scene(&scene).with_size(96, 72);
    let r = render_raster(&scene, &field, &opts, &|_| {}).unwrap();
    let covered = r.image.alpha.iter().filter(|a| **a > 0.5).count();
    assert!(covered > 96 * 72 / 8, "the droplets cover {covered} pixels");
    // One merged object (the renderer skips the polygonizer's own count).
    assert_eq!(r.mesh_stats.components, 0);
    assert_eq!(softex::MeshTopology::analyze(&r.mesh).components, 1);
}

#[test]
fn render_settings_in_the_scene_file() {
    let base = "[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n";
    let s = Scene::from_toml_str(
        &format!(
            "{base}[render]\nrenderer = \"raytrace\"\nsamples = 9\nshadows = true\naa_threshold = 0.3\n"
        ),
        "t.toml",
    )
    .unwrap();
    assert_eq!(s.render.renderer, softex::RendererKind::Raytrace);
    assert_eq!((s.render.samples, s.render.shadows, s.render.aa_threshold), (9, true, Some(0.3)));
    let d = Scene::from_toml_str(base, "t.toml").unwrap().render;
    assert_eq!(
        (d.renderer, d.samples, d.shadows, d.aa_threshold),
        (softex::RendererKind::Raster, 16, false, None)
    );
    for (extra, field, says) in [
        ("samples = 9\n", "render.samples", "also takes 9"),
        ("shadows = true\n", "render.shadows", "renderer = \"raytrace\""),
        ("aa_threshold = 0.2\n", "render.aa_threshold", "ray-tracer setting"),
        ("renderer = \"raytrace\"\ncell = 0.1\n", "render.cell", "uses none"),
        ("renderer = \"raytrace\"\nsamples = 10\n", "render.samples", "n = 1 to 8"),
        ("renderer = \"pathtrace\"\n", "render.renderer", "raster"),
    ] {
        let e = Scene::from_toml_str(&format!("{base}[render]\n{extra}"), "t.toml").unwrap_err().to_string();
        assert!(e.contains(field) && e.contains(says), "{extra}: {e}");
    }
}

#[test]
fn aov_planes_are_the_gbuffer_and_the_exr_holds_them() {
    use exr::prelude::{ReadChannels, ReadLayers};
    use softex::{write_exr, AovPlanes};
    let scene = Scene::default_scene();
    let field = scene.model.field();
    let opts = RenderRequest::for_scene(&scene).with_size(64, 48);
    let r = render_raster(&scene, &field, &opts, &|_| {}).unwrap();
    let planes = AovPlanes::from_gbuffer(&r.gbuffer, scene.background);
    let (w, h) = (64u32, 48u32);
    let mut covered = 0;
    for y in 0..h {
        for x in 0..w {
            let i = (x + w * y) as usize;
            let frags = r.gbuffer.pixel(x, y);
            assert!((planes.coverage[i] - r.image.alpha[i]).abs() < 1e-6, "coverage is the image's alpha");
            if frags.is_empty() {
                assert!(planes.depth[i].is_infinite() && planes.coverage[i] == 0.0);
                continue;
            }
            covered += 1;
            // The fragment covering most of the pixel, the nearest on ties.
            let best = frags.iter().fold(&frags[0], |b, f| if f.coverage > b.coverage { f } else { b });
            assert_eq!(planes.fhc[i], best.fhc.to_array());
            assert_eq!(planes.depth[i], best.depth);
            assert!((Vec3::from_array(planes.normal[i]).length() - 1.0).abs() < 1e-4);
        }
    }
    assert!(covered > 64 * 48 / 8, "the droplets cover {covered} pixels");
    let mut bytes = std::io::Cursor::new(Vec::new());
    write_exr(&r.image, &planes, &mut bytes).unwrap();
    let exr = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes.into_inner()))
        .unwrap();
    let layer = &exr.layer_data[0];
    let channel = |name: &str| -> Vec<f32> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no {name}"));
        c.sample_data.values_as_f32().collect()
    };
    assert_eq!(exr.layer_data.len(), 1);
    assert_eq!(layer.attributes.layer_name, None);
    assert_eq!(channel("A"), planes.coverage);
    let z = planes.depth.iter().map(|&d| if d.is_finite() { d } else { softex::EXR_BACKGROUND_DEPTH });
    assert_eq!(channel("Z"), z.collect::<Vec<_>>());
    assert_eq!(channel("fhc.Y"), planes.fhc.iter().map(|p| p[1]).collect::<Vec<_>>());
    assert_eq!(channel("N.Z"), planes.normal.iter().map(|p| p[2]).collect::<Vec<_>>());
    // Premultiplied: the PNG's straight colour is R + (1 − A)·background again.
    for (i, (&red, &a)) in channel("R").iter().zip(&planes.coverage).enumerate() {
        let straight = red + (1.0 - a) * scene.background.x;
        assert!((straight - r.image.pixels[i].x).abs() < 1e-6, "pixel {i}");
        if a == 0.0 {
            assert_eq!(red, 0.0);
        }
    }
}

#[test]
fn a_set_cancel_flag_stops_the_render_and_the_polygonizer() {
    use std::sync::atomic::AtomicBool;
    let scene = softex::Scene::default_scene();
    let stop = AtomicBool::new(true);
    let req = RenderRequest::for_scene(&scene).with_size(64, 48);
    let e = softex::render_cancellable(&scene, &req, &|_| {}, &stop).unwrap_err();
    assert_eq!(e, softex::RenderError::Cancelled);
    let traced = req.with_renderer(softex::RendererKind::Raytrace);
    let e = softex::render_cancellable(&scene, &traced, &|_| {}, &stop).unwrap_err();
    assert_eq!(e, softex::RenderError::Cancelled);
    let field = scene.model.field();
    let opts = softex::PolygonizeOptions::DEFAULT.with_cancel(&stop);
    assert_eq!(softex::polygonize(&field, &opts).unwrap_err(), softex::PolygonizeError::Cancelled);
    // An unset flag changes nothing.
    let go = AtomicBool::new(false);
    let a = softex::render_cancellable(&scene, &req, &|_| {}, &go).unwrap();
    let b = softex::render(&scene, &req, &|_| {}).unwrap();
    assert_eq!(a.image.pixels, b.image.pixels);
}

/// Issue 18, finding 7: a non-finite `<f,h,c>` is one error from both renderers and the
/// polygonizer, naming the key (index and name), the component and its expression, at a point
/// where the field's own `<f,h,c>` is indeed not finite.
#[test]
fn non_finite_texture_coordinates_name_the_key_and_expression() {
    use softex::{polygonize, render, PolygonizeError, PolygonizeOptions, RenderError, RendererKind};
    // Key 1 is finite everywhere; key 0's `c = ln(0)` is −∞ wherever it contributes.
    let src = format!(
        "{FLAT}\n[[key]]\nname = \"a\"\nposition = [0, 0, 0]\nradius = 2.0\nfhc = [\"x\", \"y\", \"ln(0)\"]\n\
         [[key]]\nposition = [3, 0, 0]\nradius = 2.0\n"
    );
    let scene = Scene::from_toml_str(&src, "test.toml").unwrap();
    let field = scene.model.try_field().unwrap();
    let check = |e: &softex::NonFiniteFhc| {
        assert_eq!((e.key, e.name.as_deref(), e.component), (Some(0), Some("a"), 2), "{e}");
        assert_eq!(e.expr.as_deref(), Some("ln(0)"), "{e}");
        assert_eq!(e.value, f64::NEG_INFINITY, "{e}");
        let at = field.sample(glam::DVec3::from_array(e.point)).fhc.unwrap();
        assert!(!at.is_finite(), "{e}: {at}");
        assert!(e.to_string().starts_with("key[0] (`a`).fhc[2] = \"ln(0)\" is not finite at ("), "{e}");
        assert!(
            e.to_string().ends_with(": -inf (texture coordinates must be finite; see docs/limits.md)"),
            "{e}"
        );
    };
    for renderer in [RendererKind::Raster, RendererKind::Raytrace] {
        for aov in [false, true] {
            let mut req = RenderRequest::for_scene(&scene).with_size(48, 32).with_aov(aov);
            req.renderer = renderer;
            match render(&scene, &req, &|_| {}) {
                Err(RenderError::NonFiniteFhc(e)) => check(&e),
                other => panic!("{renderer:?} aov {aov}: {:?}", other.map(|_| ())),
            }
        }
    }
    match polygonize(&field, &PolygonizeOptions::DEFAULT) {
        Err(e @ PolygonizeError::NonFiniteFhc(_)) => match e.named(&scene.model) {
            PolygonizeError::NonFiniteFhc(e) => check(&e),
            _ => unreachable!(),
        },
        other => panic!("{:?}", other.map(|_| ())),
    }
    // The finite key alone renders.
    let finite =
        Scene::from_toml_str(&format!("{FLAT}\n[[key]]\nposition = [3, 0, 0]\nradius = 2.0\n"), "t.toml")
            .unwrap();
    assert!(render(&finite, &RenderRequest::for_scene(&finite).with_size(48, 32), &|_| {}).is_ok());
}

/// A surface whose textures are all constant skips texture filtering (`Surface::ignores_fhc`),
/// in both renderers: its image is the same bytes as the filtered path's, which a `transform`
/// of the same solid colour (not a constant node) still takes, and as no filtering at all, in
/// both blend modes.
#[test]
fn constant_surfaces_skip_filtering_with_the_same_pixels() {
    let src = |blend: &str, color: &str| {
        format!(
            r##"
magic = 0.5
[camera]
position = [0.4, 0.6, 7.0]
fov = 30
[textures.paint]
type = "solid"
color = "#d9c7ab"
[textures.moved]
type = "transform"
texture = "paint"
scale = 2.0
rotation = [10, 20, 30]
[surface]
blend = "{blend}"
color = "{color}"
specular = 0.3
[[key]]
position = [0.0, 0.7, 0.0]
radius = 1.5
[[key]]
position = [0.3, -0.8, 0.2]
radius = 1.4
fhc = ["x", "y + 0.8*x", "z"]
"##
        )
    };
    let bits = |img: &Image| -> Vec<u32> {
        img.pixels
            .iter()
            .flat_map(|p| p.to_array())
            .chain(img.alpha.iter().copied())
            .map(f32::to_bits)
            .collect()
    };
    for blend in ["coordinates", "colours"] {
        let constant = Scene::from_toml_str(&src(blend, "paint"), "test.toml").unwrap();
        assert!(constant.surface.ignores_fhc(), "{blend}");
        let filtered = Scene::from_toml_str(&src(blend, "moved"), "test.toml").unwrap();
        assert!(!filtered.surface.ignores_fhc(), "{blend}");
        for renderer in [RendererKind::Raster, RendererKind::Raytrace] {
            let image = |s: &Scene, filter| {
                let req = RenderRequest::for_scene(s)
                    .with_size(160, 120)
                    .with_renderer(renderer)
                    .with_texture_filter(filter);
                softex::render(s, &req, &|_| {}).unwrap().image
            };
            let a = image(&constant, TextureFilter::Box);
            assert!(
                a.alpha.iter().filter(|&&x| x > 0.0).count() > 2000,
                "{blend} {renderer:?}: the blob is in view"
            );
            let b = image(&filtered, TextureFilter::Box);
            assert!(
                bits(&a) == bits(&b),
                "{blend} {renderer:?}: a constant surface renders as the filtered path"
            );
            let c = image(&constant, TextureFilter::None);
            assert!(bits(&a) == bits(&c), "{blend} {renderer:?}: a constant surface renders as no filter");
        }
    }
}
