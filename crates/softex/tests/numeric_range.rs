//! The numeric-range rule (issue 18; docs/limits.md), property-tested across magnitudes
//! 1e-30 … 1e30: every scene the rule accepts evaluates, meshes and renders correctly, and the
//! picture does not depend on the scene's scale.

use proptest::prelude::*;
use softex::{
    polygonize, render, MeshTopology, PolygonizeOptions, RenderRequest, RendererKind, Scene, MAX_MAGNITUDE,
    MIN_POSITIVE,
};

/// A two-key scene file: keys of radius `r` (and axes) at `±d` along a direction, every length
/// times `scale`.
fn scene_text(scale: f64, r: f64, axes: [f64; 3], d: f64, offset: [f64; 3]) -> String {
    let l = |v: f64| format!("{:e}", v * scale);
    let pos =
        |s: f64| format!("[{}, {}, {}]", l(offset[0] + s * d), l(offset[1] + 0.3 * s * d), l(offset[2]));
    format!(
        "[[key]]\nposition = {}\nradius = {}\naxes = [{}, {}, {}]\n\
         [[key]]\nposition = {}\nradius = {}\n",
        pos(1.0),
        l(r),
        axes[0],
        axes[1],
        axes[2],
        pos(-1.0),
        l(r)
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Across scales 1e-28 … 1e28 (so that the scaled lengths stay inside 1e-30 … 1e30): the
    /// scene is accepted; the field at a key's centre is the sum of both keys' values there
    /// (scale-free, so equal to the unit scene's to 1e-12); the mesh is a clean closed manifold
    /// whose vertices lie on the surface; both renderers draw the unit scene's picture (to
    /// rounding: at most 2 % of the pixels differ by more than 0.02).
    #[test]
    fn scenes_in_range_evaluate_mesh_and_render_alike_at_every_scale(
        exp in -28i32..=28,
        r in 0.8f64..1.5,
        ax in 0.6f64..1.4,
        d in 0.3f64..0.9,
        off in -3.0f64..3.0,
    ) {
        let scale = 10f64.powi(exp);
        let axes = [ax, 1.0, 1.0 / ax];
        let offset = [off, -0.5 * off, 0.25];
        let unit = Scene::from_toml_str(&scene_text(1.0, r, axes, d, offset), "unit.toml").unwrap();
        let scaled = Scene::from_toml_str(&scene_text(scale, r, axes, d, offset), "scaled.toml")
            .unwrap_or_else(|e| panic!("scale {scale:e}: {e}"));
        let (fu, fs) = (unit.model.field(), scaled.model.field());
        let c = scaled.model.keys[0].position;
        let (vu, vs) = (fu.value(unit.model.keys[0].position), fs.value(c));
        prop_assert!((vu - vs).abs() < 1e-12, "scale {scale:e}: {vs} vs {vu}");

        let (mesh, _) = polygonize(&fs, &PolygonizeOptions::DEFAULT).unwrap();
        prop_assert!(MeshTopology::analyze(&mesh).is_clean_closed_manifold());
        let magic = scaled.model.magic;
        for i in (0..mesh.vertex_count()).step_by(7) {
            let s = fs.sample(mesh.world_position(i));
            // |F − magic| ≤ |∇F|·(a few f32 ulps of the position): relative to the key size.
            let tol = s.gradient.length() * scale * r * 1e-5;
            prop_assert!((s.value - magic).abs() <= tol, "scale {scale:e}: F = {}", s.value);
        }

        for renderer in [RendererKind::Raster, RendererKind::Raytrace] {
            let req = |s: &Scene| {
                let mut q = RenderRequest::for_scene(s).with_size(24, 18).with_samples(4);
                q.renderer = renderer;
                q
            };
            let a = render(&unit, &req(&unit), &|_| {}).unwrap();
            let b = render(&scaled, &req(&scaled), &|_| {}).unwrap();
            let (a, b) = (&a.image, &b.image);
            let differ = (0..a.pixels.len())
                .filter(|&i| (a.pixels[i] - b.pixels[i]).abs().max_element() > 0.02 || (a.alpha[i] - b.alpha[i]).abs() > 0.1)
                .count();
            prop_assert!(a.alpha.iter().sum::<f32>() > 10.0, "scale {scale:e}: {renderer:?} image empty");
            prop_assert!(differ * 50 <= a.pixels.len(), "scale {scale:e}: {renderer:?}: {differ} pixels differ");
        }
    }
}

/// The bounds of the rule itself: the extremes are accepted, one step beyond is refused.
#[test]
fn the_range_ends_are_accepted_and_beyond_them_refused() {
    let one = |pos: &str, radius: &str| format!("[[key]]\nposition = [{pos}]\nradius = {radius}\n");
    for (pos, radius) in
        [("0, 0, 0", "1e30"), ("0, 0, 0", "1e-30"), ("1e30, 0, 0", "1e18"), ("-1e-18, 0, 0", "1e-30")]
    {
        let s = Scene::from_toml_str(&one(pos, radius), "ok.toml");
        assert!(s.is_ok(), "{pos} {radius}: {:?}", s.err());
    }
    for (pos, radius) in
        [("0, 0, 0", "1.1e30"), ("0, 0, 0", "9e-31"), ("1.1e30, 0, 0", "1e25"), ("1e13, 0, 0", "1")]
    {
        let e = Scene::from_toml_str(&one(pos, radius), "bad.toml").unwrap_err().to_string();
        assert!(e.contains("docs/limits.md"), "{pos} {radius}: {e}");
    }
    assert_eq!((MAX_MAGNITUDE, MIN_POSITIVE), (1e30, 1e-30));
    // The JSON schema states the same bounds (editors check them as you type).
    let schema = softex::json_schema().to_string();
    assert!(schema.contains("\"maximum\":1e+30") && schema.contains("\"minimum\":1e-30"), "{schema}");
}
