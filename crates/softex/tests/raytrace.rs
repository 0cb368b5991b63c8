//! The ray tracer: known silhouettes, thin and grazing hits, agreement with the rasterizer
//! (SSIM), thread independence, shadows.

use glam::{DVec3, Vec3};
use softex::{
    render_raster, render_trace, Image, Kernel, Key, KeyShape, Model, RayQuery, RayScratch, RenderError,
    RenderRequest, RendererKind, Scene, SceneSyntax, TraceOutput, Tracer, DEFAULT_AA_THRESHOLD,
};

fn scene(src: &str) -> Scene {
    Scene::from_toml_str(src, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The ray tracer's request: size, samples, shadows and threshold.
fn trace_request(w: u32, h: u32, samples: u32, shadows: bool, aa_threshold: f32) -> RenderRequest {
    RenderRequest::default()
        .with_renderer(RendererKind::Raytrace)
        .with_size(w, h)
        .with_samples(samples)
        .with_shadows(shadows)
        .with_aa_threshold(aa_threshold)
}

fn trace(scene: &Scene, w: u32, h: u32, samples: u32, shadows: bool) -> TraceOutput {
    trace_with(scene, w, h, samples, shadows, DEFAULT_AA_THRESHOLD)
}

/// With an antialiasing threshold (0: every pixel gets all its samples).
fn trace_with(scene: &Scene, w: u32, h: u32, samples: u32, shadows: bool, aa_threshold: f32) -> TraceOutput {
    let field = scene.model.try_field().unwrap();
    let opts = trace_request(w, h, samples, shadows, aa_threshold);
    let r = render_trace(scene, &field, &opts, &|_| {}).unwrap();
    assert_eq!(r.stats.step_limit_hits, 0, "a sub-interval ran out of steps");
    r
}

fn raster(scene: &Scene, w: u32, h: u32, samples: u32, cell: Option<f64>) -> Image {
    let field = scene.model.try_field().unwrap();
    let opts = RenderRequest::for_scene(scene)
        .with_size(w, h)
        .with_samples(samples)
        .with_cell(cell.or(scene.render.cell));
    render_raster(scene, &field, &opts, &|_| {}).unwrap().image
}

/// Flat lighting (ambient 1, no lights), orthographic, looking down −z, 4 units tall.
const FLAT: &str = r#"
ambient = [1.0, 1.0, 1.0]
light = []
background = [0.0, 0.0, 0.0]
[camera]
position = [0.0, 0.0, 10.0]
projection = "orthographic"
height = 4.0
"#;

/// `t` with `K(t) = target` (bisection; every kernel decreases).
fn kernel_radius(kernel: Kernel, target: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if kernel.value(mid) >= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[test]
fn the_silhouette_of_one_key_is_the_circle_of_the_known_radius() {
    for kernel in Kernel::ALL {
        let src =
            format!("{FLAT}\n[[key]]\nposition = [0, 0, 0]\nradius = 2.0\nkernel = \"{}\"\n", kernel.name());
        let s = scene(&src);
        // 200 px for 4 units: 50 px per unit; the surface is the sphere of radius R·t*.
        let radius_px = 2.0 * kernel_radius(kernel, 0.5) * 50.0;
        if kernel == Kernel::Wyvill {
            assert!((radius_px - 50.0).abs() < 1e-9, "wyvill: R/2");
        }
        let r = trace(&s, 200, 200, 1, false);
        // One sample at each pixel centre: covered exactly when the centre is inside the circle.
        let mut wrong = 0;
        for y in 0..200u32 {
            for x in 0..200u32 {
                let d = ((f64::from(x) + 0.5 - 100.0).powi(2) + (f64::from(y) + 0.5 - 100.0).powi(2)).sqrt();
                let covered = r.image.alpha[(x + 200 * y) as usize] > 0.5;
                if (d - radius_px).abs() > 1e-6 && covered != (d < radius_px) {
                    wrong += 1;
                }
                assert!(
                    (d - radius_px).abs() < 1.0 || covered == (d < radius_px),
                    "{kernel:?}: pixel ({x}, {y}) at {d:.3} px from the centre, radius {radius_px:.3}"
                );
            }
        }
        assert_eq!(wrong, 0, "{kernel:?}: pixels on the wrong side of the circle");
        // The AOVs of pixel (100, 100), whose centre is 0.01 units right of and below the
        // sphere's front point: depth, normal and <f,h,c> (= local xyz) of the sphere there.
        let c = (100 + 200 * 100) as usize;
        let (rs, off) = (radius_px / 50.0, 0.01);
        let z = (rs * rs - 2.0 * off * off).sqrt();
        let want_fhc = [off, -off, z];
        assert!(
            (f64::from(r.aov.depth[c]) - (10.0 - z)).abs() < 1e-5,
            "{kernel:?}: depth {}",
            r.aov.depth[c]
        );
        for (k, want) in want_fhc.iter().enumerate() {
            let n = want / rs;
            assert!(
                (f64::from(r.aov.normal[c][k]) - n).abs() < 1e-5,
                "{kernel:?}: normal {:?}",
                r.aov.normal[c]
            );
            assert!((f64::from(r.aov.fhc[c][k]) - want).abs() < 1e-5, "{kernel:?}: fhc {:?}", r.aov.fhc[c]);
        }
        // 16 samples: the covered area is the disc's.
        let r = trace(&s, 200, 200, 16, false);
        let area: f64 = r.image.alpha.iter().map(|&a| f64::from(a)).sum();
        let want = std::f64::consts::PI * radius_px * radius_px;
        assert!((area - want).abs() / want < 0.004, "{kernel:?}: area {area} vs {want}");
        let partial = r.image.alpha.iter().filter(|a| **a > 0.0 && **a < 1.0).count();
        assert!(partial as f64 > 4.0 * radius_px, "{kernel:?}: only {partial} antialiased rim pixels");
    }
}

/// A thin ellipsoid (axes 1, 1, 0.02; R = 2, so the surface's half-thickness is 0.02) seen
/// along its thin axis and edge-on, orthographic, 100 px per unit.
fn thin(camera: &str) -> String {
    thinner(camera, 0.02)
}

/// As [`thin`], with the thin axis `az`.
fn thinner(camera: &str, az: f64) -> String {
    format!(
        "ambient = [1.0, 1.0, 1.0]\nlight = []\nbackground = [0.0, 0.0, 0.0]\n[camera]\n{camera}\nprojection = \"orthographic\"\nheight = 4.0\n\
         [[key]]\nposition = [0, 0, 0]\nradius = 2.0\naxes = [1.0, 1.0, {az}]\n"
    )
}

#[test]
fn a_thin_ellipsoid_is_hit_face_on_and_edge_on() {
    // Face on: a disc of radius 1 (100 px).
    let r = trace(&scene(&thin("position = [0.0, 0.0, 10.0]")), 400, 400, 16, false);
    let area: f64 = r.image.alpha.iter().map(|&a| f64::from(a)).sum();
    let want = std::f64::consts::PI * 100.0 * 100.0;
    assert!((area - want).abs() / want < 0.003, "face-on area {area} vs {want}");

    // Edge on, looking along −x: image x is world −z, the thin axis. The silhouette is the
    // ellipse |y| ≤ 1, |z| ≤ 0.02·√(1 − y²): at most 4 px wide.
    let r = trace(&scene(&thin("position = [10.0, 0.0, 0.0]")), 400, 400, 1, false);
    let mut rows = 0;
    for y in 0..400u32 {
        let wy = (200.0 - (f64::from(y) + 0.5)) / 100.0;
        let half_px = if wy.abs() < 1.0 { 0.02 * (1.0 - wy * wy).sqrt() * 100.0 } else { 0.0 };
        let count = (0..400u32).filter(|&x| r.image.alpha[(x + 400 * y) as usize] > 0.5).count();
        // Pixel centres at ±0.5, ±1.5 px from the slab's mid-plane: those within the half-width.
        let want = [0.5, 1.5, 2.5].iter().filter(|&&c| c < half_px).count() * 2;
        let near_edge = [0.5, 1.5, 2.5].iter().any(|&c| (c - half_px).abs() < 1e-6);
        assert!(near_edge || count == want, "row {y} (y = {wy:.3}): {count} px covered, want {want}");
        if count > 0 {
            rows += 1;
        }
    }
    // Rows with the slab at least 1 px thick: |y| < √(1 − 0.25²)·100 ≈ 96.8 px each side.
    assert!(rows >= 192, "only {rows} rows hit the edge-on slab");

    // Edge on with 16 samples, every pixel supersampled and adaptively: the coverage of each
    // row is the slab's thickness in pixels.
    for threshold in [0.0, DEFAULT_AA_THRESHOLD] {
        let r = trace_with(&scene(&thin("position = [10.0, 0.0, 0.0]")), 400, 400, 16, false, threshold);
        for y in (20..380u32).step_by(10) {
            let wy = (200.0 - (f64::from(y) + 0.5)) / 100.0;
            let width = 2.0 * 0.02 * (1.0 - wy * wy).max(0.0).sqrt() * 100.0;
            let covered: f64 = (0..400u32).map(|x| f64::from(r.image.alpha[(x + 400 * y) as usize])).sum();
            assert!(
                (covered - width).abs() < 0.35,
                "row {y}: coverage {covered:.3} px vs thickness {width:.3}"
            );
        }
    }
}

#[test]
fn adaptive_antialiasing_finds_a_sliver_between_pixel_centres() {
    // A key barely above magic (strength 0.51: the surface is where K = 0.98, t = 0.0895),
    // thin axis 0.02, seen edge on: a sliver at most 0.72 px wide and 36 px tall, centred on a
    // pixel boundary, so every centre ray misses it by at least 0.14 px. The near-miss test
    // still supersamples the pixels it crosses (their centre rays run through its support).
    let src = format!("{}strength = 0.51\n", thin("position = [10.0, 0.0, 0.0]"));
    let s = scene(&src);
    let t = kernel_radius(Kernel::Wyvill, 0.5 / 0.51);
    let centres = trace(&s, 400, 400, 1, false);
    assert!(centres.image.alpha.iter().all(|&a| a == 0.0), "a centre ray hit the sliver");
    let r = trace(&s, 400, 400, 16, false);
    let (mut total, mut want) = (0.0, 0.0);
    for y in 170..230u32 {
        let wy = (200.0 - (f64::from(y) + 0.5)) / 100.0;
        // The surface: (y/(R·t))² + (z/(R·0.02·t))² = 1.
        let q = wy / (2.0 * t);
        let width = if q.abs() < 1.0 { 2.0 * 2.0 * 0.02 * t * (1.0 - q * q).sqrt() * 100.0 } else { 0.0 };
        let covered: f64 = (0..400u32).map(|x| f64::from(r.image.alpha[(x + 400 * y) as usize])).sum();
        // 4×4 jittered samples over a strip 1/4 to 3/4 of a sample column wide: ±0.3 px a row.
        assert!((covered - width).abs() < 0.3, "row {y}: coverage {covered:.3} px vs thickness {width:.3}");
        total += covered;
        want += width;
    }
    assert!(want > 20.0 && (total - want).abs() < 0.05 * want, "sliver area {total} px vs {want}");
    assert!(r.stats.supersampled_pixels < 400 * 8, "{} pixels supersampled", r.stats.supersampled_pixels);
}

#[test]
fn grazing_rays_are_hit_just_inside_and_missed_just_outside() {
    let mut scratch = RayScratch::default();
    for kernel in Kernel::ALL {
        for radius in [2.0, 0.01] {
            let model = Model::new(vec![Key::new(DVec3::new(0.3, -0.2, 0.1), radius).with_kernel(kernel)]);
            let tracer = Tracer::new(&model);
            let field = model.field();
            let r = radius * kernel_radius(kernel, 0.5);
            let c = DVec3::new(0.3, -0.2, 0.1);
            for (dir, up) in [(DVec3::X, DVec3::Y), (DVec3::new(1.0, 2.0, -0.5).normalize(), DVec3::Z)] {
                let up = (up - dir * up.dot(dir)).normalize();
                let o = c - dir * (5.0 * radius);
                // Tangent at 1e-9 (relative to the radius) inside: hit.
                let inside = o + up * (r - 1e-9 * radius);
                let s = tracer.first_hit(&RayQuery::new(inside, dir), &mut scratch).at;
                let s = s.unwrap_or_else(|| panic!("{kernel:?} R={radius}: the grazing ray missed"));
                let p = inside + dir * s;
                assert!((field.value(p) - 0.5).abs() < 1e-9, "{kernel:?}: F = {} at the hit", field.value(p));
                assert!(((p - c).length() - r).abs() < 1e-9 * radius, "{kernel:?}: hit off the sphere");
                // 1e-9 outside: F < magic all along it, a miss.
                let outside = o + up * (r + 1e-9 * radius);
                assert_eq!(
                    tracer.first_hit(&RayQuery::new(outside, dir), &mut scratch).at,
                    None,
                    "{kernel:?}"
                );
            }
        }
    }
}

#[test]
fn a_thin_blade_seen_at_a_grazing_angle_has_no_holes() {
    // A blade 0.004 thick (axes 0.002·R) tilted 2° from the view direction (about x): every ray through
    // its projected silhouette crosses it over a short stretch; none may step over it.
    let model = Model::new(vec![Key::new(DVec3::ZERO, 2.0)
        .with_axes(DVec3::new(1.0, 1.0, 0.002))
        .with_rotation(DVec3::new(2.0, 0.0, 0.0))]);
    let tracer = Tracer::new(&model);
    let field = model.field();
    let mut scratch = RayScratch::default();
    let mut hits = 0;
    for i in 0..400 {
        let x = -0.95 + 1.9 * f64::from(i) / 399.0;
        let o = DVec3::new(x, 10.0, 0.0);
        let d = -DVec3::Y;
        let s = tracer.first_hit(&RayQuery::new(o, d), &mut scratch).at;
        // Where the blade's mid-plane crosses the ray the field is above magic (|x| < 1).
        assert!(field.value(DVec3::new(x, 0.0, 0.0)) > 0.5);
        let s = s.unwrap_or_else(|| panic!("ray at x = {x} went through the blade"));
        assert!((field.value(o + d * s) - 0.5).abs() < 1e-9);
        hits += 1;
    }
    assert_eq!(hits, 400);
}

#[test]
fn rays_of_a_bundle_hit_where_they_hit_alone() {
    // 300 keys (spheres, segments, ellipsoids) in a cloud; bundles of rays fanning out from
    // one origin within an angle, and parallel bundles offset within a distance (the two
    // camera kinds). Each ray traced from the bundle's recorded walk must hit at the same
    // place as when traced alone, and miss when it misses.
    let mut seed = 7u64;
    let mut r = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let keys: Vec<Key> = (0..300)
        .map(|i| {
            let k = Key::new(DVec3::new(r(), r(), r()) * 4.0, 0.2 + 0.3 * r());
            match i % 3 {
                0 => k,
                1 => k.with_axes(DVec3::new(1.0, 0.4 + r(), 0.3 + r())).with_rotation(DVec3::new(
                    90.0 * r(),
                    0.0,
                    40.0,
                )),
                _ => k.with_shape(KeyShape::Segment { length: 0.5 * r() }),
            }
        })
        .collect();
    let model = Model::new(keys);
    let tracer = Tracer::new(&model);
    let mut scratch = RayScratch::default();
    let mut bundle = Vec::new();
    let (mut hits, mut misses) = (0, 0);
    for b in 0..60 {
        let o = DVec3::new(-3.0 + 0.1 * f64::from(b), 2.0 + r(), -4.0);
        let d = (DVec3::new(2.0, 0.0, 4.0) + DVec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * 3.0).normalize();
        let (u, v) = d.any_orthonormal_pair();
        let fan = b % 2 == 0;
        let (angle, offset) = if fan { (0.04, 0.0) } else { (0.0, 0.3) };
        let grow = offset + angle * 15.0;
        tracer.bundle(o, d, 0.0, f64::INFINITY, grow, &mut bundle);
        for _ in 0..20 {
            let (a, c) = (r() * 2.0 - 1.0, r() * 2.0 - 1.0);
            let (ro, rd) = if fan {
                (o, (d + (u * a + v * c) * (angle * 0.7)).normalize())
            } else {
                (o + (u * a + v * c) * (offset * 0.7), d)
            };
            let alone = tracer.first_hit(&RayQuery::new(ro, rd), &mut scratch).at;
            let bundled =
                tracer.first_hit(&RayQuery { walk: Some(&bundle), ..RayQuery::new(ro, rd) }, &mut scratch).at;
            match (alone, bundled) {
                (Some(x), Some(y)) => {
                    assert!((x - y).abs() < 1e-9, "bundle {b}: hit at {y} instead of {x}");
                    hits += 1;
                }
                (None, None) => misses += 1,
                other => panic!("bundle {b}: alone / bundled {other:?}"),
            }
        }
    }
    assert!(hits > 100 && misses > 100, "{hits} hits, {misses} misses: a poor test");
}

/// Mean SSIM of the luminance of two images (sRGB-encoded, 0..1), Gaussian 11×11 window
/// (σ = 1.5), over every window inside the image (Wang et al. 2004).
fn ssim(a: &Image, b: &Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let luma = |img: &Image| -> Vec<f64> {
        img.to_srgb8()
            .chunks(3)
            .map(|p| (0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])) / 255.0)
            .collect()
    };
    let (x, y) = (luma(a), luma(b));
    let (w, h) = (a.width as usize, a.height as usize);
    let g: Vec<f64> = (0..11).map(|i| (-((i as f64 - 5.0).powi(2)) / (2.0 * 1.5 * 1.5)).exp()).collect();
    let gs: f64 = g.iter().sum::<f64>().powi(2);
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let mut total = 0.0;
    let mut n = 0;
    for wy in 0..h - 10 {
        for wx in 0..w - 10 {
            let (mut mx, mut my, mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for j in 0..11 {
                for i in 0..11 {
                    let k = g[i] * g[j] / gs;
                    let p = (wx + i) + w * (wy + j);
                    mx += k * x[p];
                    my += k * y[p];
                    xx += k * x[p] * x[p];
                    yy += k * y[p] * y[p];
                    xy += k * x[p] * y[p];
                }
            }
            let (vx, vy, cxy) = (xx - mx * mx, yy - my * my, xy - mx * my);
            total += ((2.0 * mx * my + c1) * (2.0 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
            n += 1;
        }
    }
    total / f64::from(n)
}

fn gallery() -> Vec<(String, Scene)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml" || e == "json"))
        .collect();
    names.sort();
    let mut out = vec![("<default>".to_string(), Scene::default_scene())];
    // Bumps (both forms) and the colours blend, which the examples do not exercise.
    let sphere = |tex: &str, surface: &str| {
        format!(
            "[camera]\nposition = [0.0, 0.0, 6.0]\nfov = 25\n[textures.t]\n{tex}\n[surface]\ncolor = \"t\"\n{surface}\n\
             [[key]]\nposition = [0, 0, 0]\nradius = 2.0\n"
        )
    };
    out.push((
        "<bump height>".into(),
        scene(&sphere(
            "type = \"marble\"\nperiod = 0.8\nscale = 2\namount = 1.5",
            "bump = { texture = { type = \"fbm\", scale = 3 }, strength = 0.15 }",
        )),
    ));
    out.push((
        "<bump angles>".into(),
        scene(&sphere(
            "type = \"solid\"\ncolor = \"#c0b8a8\"",
            "bump = { alpha = { type = \"noise\", scale = 3 }, beta = { type = \"noise\", scale = 3 }, strength = 0.4 }",
        )),
    ));
    out.push((
        "<colours blend>".into(),
        scene(
            "[textures.s]\ntype = \"stripes\"\naxis = \"h\"\nperiod = 0.3\ncolors = [[1, 0.2, 0], [0, 0.3, 1]]\n\
             [surface]\ncolor = \"s\"\nblend = \"colours\"\n\
             [[key]]\nposition = [0, 0.7, 0]\nradius = 1.5\n\
             [[key]]\nposition = [0, -0.7, 0]\nradius = 1.5\nfhc = [\"x\", \"y + 0.1\", \"z\"]\n\
             texture = { type = \"checks\", size = 0.4 }\n",
        ),
    ));
    for p in names {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let src = std::fs::read_to_string(&p).unwrap();
        out.push((name.clone(), Scene::parse(&src, &name, SceneSyntax::from_name(&name)).unwrap()));
    }
    out
}

#[test]
fn rasterizer_and_ray_tracer_agree_on_the_gallery_and_better_with_finer_meshes() {
    let (w, h) = (240, 180);
    for (name, s) in gallery() {
        let traced = trace(&s, w, h, 16, false).image;
        let view = s.camera_for(w, h).view(w, h);
        // The size of a pixel at the object's distance, and cells of 9, 3 and 3/4 pixels.
        let b = s.model.surface_bounds();
        let distance = if view.ortho { 1.0 } else { (b.center() - view.eye).dot(view.forward) };
        let pixel = 2.0 * view.half_h * distance / view.height;
        let at = |k: f64| ssim(&raster(&s, w, h, 16, Some(pixel * k)), &traced);
        let (coarse, medium, fine) = (at(9.0), at(3.0), at(0.75));
        eprintln!(
            "{name}: SSIM raster vs raytrace, cell 9 px {coarse:.4}, 3 px {medium:.4}, 3/4 px {fine:.4}"
        );
        assert!(fine >= 0.97, "{name}: SSIM {fine} between the rasterizer and the ray tracer");
        assert!(coarse < medium && medium < fine + 2e-3, "{name}: SSIM does not improve with finer cells");
        assert!(coarse < fine, "{name}: a finer mesh agrees less ({fine} vs {coarse})");
    }
}

#[test]
fn adaptive_antialiasing_agrees_with_full_supersampling() {
    // 16 (n = 4) and 25 (n = 5: the centre sample serves as the middle stratum's) samples.
    let (w, h) = (200, 150);
    for ((name, s), samples) in gallery().into_iter().flat_map(|g| [(g.clone(), 16), (g, 25)]) {
        let full = trace_with(&s, w, h, samples, false, 0.0);
        let adaptive = trace(&s, w, h, samples, false);
        let score = ssim(&full.image, &adaptive.image);
        let area = |r: &TraceOutput| r.image.alpha.iter().map(|&a| f64::from(a)).sum::<f64>();
        let (fa, aa) = (area(&full), area(&adaptive));
        eprintln!(
            "{name}, {samples} samples: SSIM adaptive vs full {score:.4}; coverage {aa:.1} vs {fa:.1} px; rays {} vs {}",
            adaptive.stats.primary_rays, full.stats.primary_rays
        );
        assert!(score > 0.99, "{name}: SSIM {score}");
        assert!((aa - fa).abs() < 1e-3 * fa, "{name}: coverage {aa} vs {fa}");
        assert_eq!(full.stats.supersampled_pixels, u64::from(w * h));
        assert!(adaptive.stats.primary_rays < full.stats.primary_rays / 2, "{name}: adaptive saves little");
    }
}

#[test]
fn one_and_two_threads_give_identical_pixels() {
    let s = gallery().into_iter().find(|(n, _)| n == "ellipsoid-and-capsule.toml").unwrap().1;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| trace(&s, 150, 110, 9, true))
    };
    let (a, b) = (run(1), run(2));
    let bits = |img: &Image| -> Vec<u32> {
        img.pixels
            .iter()
            .flat_map(|p| p.to_array())
            .chain(img.alpha.iter().copied())
            .map(f32::to_bits)
            .collect()
    };
    assert!(bits(&a.image) == bits(&b.image), "the image depends on the thread count");
    assert!(a.aov == b.aov, "the AOVs depend on the thread count");
    assert_eq!(a.stats, b.stats);
}

#[test]
fn shadows_darken_a_point_behind_a_blocker_and_nothing_else() {
    // A wide flat slab lit from straight above; a ball above it casts a disc of shadow.
    let src = r#"
ambient = [0.1, 0.1, 0.1]
background = [0.0, 0.0, 0.0]
[[light]]
direction = [0.0, -1.0, 0.0]
[camera]
position = [0.0, 4.0, 8.0]
look_at = [0.0, 0.0, 0.0]
[surface]
specular = 0.0
[[key]]
position = [0, 0, 0]
radius = 2.0
axes = [3.0, 0.3, 3.0]
[[key]]
position = [0, 2.0, 0]
radius = 1.0
"#;
    let s = scene(src);
    let (w, h) = (160, 120);
    let lit = trace(&s, w, h, 1, false);
    let shadowed = trace(&s, w, h, 1, true);
    assert!(shadowed.stats.shadow_rays > 0);
    let view = s.camera_for(w, h).view(w, h);
    let pixel = |p: DVec3| -> usize {
        let (x, y) = view.screen_from_view(view.view_from_world(p));
        (x as usize) + w as usize * (y as usize)
    };
    // The slab's top under the ball (the slab's half-thickness there is 0.3, the surface
    // a little lower): in the shadow; far to the side: lit.
    let under = pixel(DVec3::new(0.0, 0.29, 0.0));
    let aside = pixel(DVec3::new(2.5, 0.2, 0.0));
    let luma = |c: Vec3| c.x + c.y + c.z;
    assert_eq!(lit.image.alpha[under], 1.0);
    assert!(
        luma(shadowed.image.pixels[under]) < 0.5 * luma(lit.image.pixels[under]),
        "under the ball: {} with shadows, {} without",
        shadowed.image.pixels[under],
        lit.image.pixels[under]
    );
    assert_eq!(shadowed.image.pixels[aside], lit.image.pixels[aside], "a lit point changed");
    // Pixels change only by getting darker.
    for (a, b) in shadowed.image.pixels.iter().zip(&lit.image.pixels) {
        assert!(a.cmple(*b + Vec3::splat(1e-6)).all(), "shadows brightened a pixel: {a} vs {b}");
    }
}

#[test]
fn sample_counts_are_validated() {
    let s = Scene::default_scene();
    let field = s.model.field();
    for n in [1, 4, 9, 16, 25, 36, 49, 64] {
        assert!(trace_request(8, 8, n, false, 0.1).validate().is_ok(), "{n}");
    }
    for n in [0, 2, 3, 8, 10, 32, 81, 100] {
        let opts = trace_request(8, 8, n, false, 0.1);
        let e = render_trace(&s, &field, &opts, &|_| {}).unwrap_err();
        assert_eq!(e, RenderError::TraceSamples(n));
        assert!(e.to_string().contains("1, 4, 9, 16, 25, 36, 49 or 64"), "{e}");
    }
    // 9 samples render (the rasterizer has no 3×3 grid).
    let r = trace_with(&s, 40, 30, 9, false, 0.0);
    assert_eq!(r.stats.primary_rays, 40 * 30 * 9);
    let raster_opts = RenderRequest::for_scene(&s).with_samples(9);
    assert_eq!(raster_opts.validate(), Err(RenderError::Samples(9)));
}

#[test]
fn centre_rays_sharing_a_walk_hit_where_each_ray_hits_alone() {
    // 600 keys, a few pixels across, seen in perspective at one sample per pixel: pixel centre
    // rays are traced in blocks that share one walk of the key hierarchy, so a block's walk
    // must list keys its centre ray misses by pixels. Every pixel must be covered exactly when
    // its centre ray, traced alone, hits.
    let mut seed = 11u64;
    let mut r = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut src = String::from(
        "kernel = \"povray\"\nmagic = 0.5\n[camera]\nposition = [1.4, 1.2, 2.6]\nlook_at = [0.5, 0.5, 0.5]\nfov = 30.0\n",
    );
    for _ in 0..600 {
        let (x, y, z) = (0.2 + 0.6 * r(), 0.2 + 0.6 * r(), 0.2 + 0.6 * r());
        src += &format!("[[key]]\nposition = [{x}, {y}, {z}]\nradius = {}\n", 0.01 + 0.03 * r());
    }
    let s = scene(&src);
    let (w, h) = (64, 48);
    let traced = trace(&s, w, h, 1, false);
    let view = s.camera_for(w, h).view(w, h);
    let tracer = Tracer::new(&s.model);
    let mut scratch = RayScratch::default();
    let mut hits = 0;
    for y in 0..h {
        for x in 0..w {
            let (o, d) = view.ray(f64::from(x) + 0.5, f64::from(y) + 0.5);
            let alone = tracer.first_hit(&RayQuery::new(o, d), &mut scratch).at.is_some();
            let alpha = traced.image.alpha[(x + w * y) as usize];
            assert_eq!(alpha, if alone { 1.0 } else { 0.0 }, "pixel ({x}, {y})");
            hits += usize::from(alone);
        }
    }
    let n = (w * h) as usize;
    assert!(hits > n / 10 && hits < n * 9 / 10, "{hits} of {n} pixels hit: a poor test");
}
