//! Animation: tracks, texture continuity in time, rigid groups (follows / stays), shape and
//! texture in-betweening, rest-pose texture spaces, and located errors.

use glam::{DMat3, DVec3};
use softex::{
    polygonize, render_trace, Animation, Camera, Field, Image, MeshTopology, PolygonizeOptions,
    RenderRequest, RendererKind, Scene, TextureDef,
};

fn anim(src: &str) -> Animation {
    Animation::from_toml_str(src, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn err(src: &str) -> String {
    Animation::from_toml_str(src, "test.toml").map(|_| ()).expect_err("should fail").to_string()
}

fn at(a: &Animation, t: f64) -> Scene {
    a.scene_at(t).unwrap_or_else(|e| panic!("{e}"))
}

/// The surface point straight above `from` (bisection on the field along +y).
fn surface_above(field: &Field, magic: f64, from: DVec3) -> DVec3 {
    let (mut lo, mut hi) = (0.0, 10.0);
    assert!(field.value(from) > magic);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if field.value(from + DVec3::Y * mid) > magic {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    from + DVec3::Y * lo
}

const SPLIT: &str = r#"
magic = 0.5
duration = 2.0
texture_space = "MODE"
[[key]]
name = "upper"
position = [0.0, 0.7, 0.0]
radius = 1.5
[[key]]
name = "lower"
position = [0.0, -0.7, 0.0]
radius = 1.5
[[track]]
target = "key.upper.position"
interpolation = "smooth"
keys = [[0.0, [0.0, 0.7, 0.0]], [2.0, [0.0, 1.8, 0.0]]]
[[track]]
target = "key.lower.position"
interpolation = "smooth"
keys = [[0.0, [0.0, -0.7, 0.0]], [2.0, [0.0, -1.8, 0.0]]]
"#;

#[test]
fn keyframes_move_keys_and_hold_outside_their_span() {
    let a = anim(&SPLIT.replace("MODE", "keys"));
    assert!(a.is_animated());
    assert_eq!(a.timing().frame_count(24.0), 48);
    let y = |t: f64| at(&a, t).model.keys[0].position.y;
    assert_eq!(y(0.0), 0.7);
    assert_eq!(y(2.0), 1.8);
    assert_eq!(y(-5.0), 0.7);
    assert_eq!(y(9.0), 1.8);
    assert!((y(1.0) - 1.25).abs() < 1e-12, "smooth midpoint {}", y(1.0));
    // Smooth: eases out of the first key (slower than linear at the start).
    assert!(y(0.2) - 0.7 < 0.1 * 1.1);
}

/// The paper's Figures 2–3: as two droplets part, a point on top of the upper one keeps its
/// <f,h,c> with per-key texture spaces; tied to the centroid, it drifts.
#[test]
fn texture_stays_on_a_separating_droplet_in_keys_mode_and_drifts_in_centroid_mode() {
    let mut drift = Vec::new();
    for mode in ["keys", "centroid"] {
        let a = anim(&SPLIT.replace("MODE", mode));
        let mut first = None;
        let mut worst: f64 = 0.0;
        for k in 0..=24 {
            let s = at(&a, k as f64 / 12.0);
            let field = s.model.try_field().unwrap();
            let top = surface_above(&field, s.model.magic, s.model.keys[0].position);
            let fhc = field.fhc(top).unwrap();
            let f0 = *first.get_or_insert(fhc);
            worst = worst.max((fhc - f0).length());
        }
        drift.push(worst);
    }
    println!(
        "<f,h,c> drift at the top of the upper droplet: keys {:.3e}, centroid {:.3}",
        drift[0], drift[1]
    );
    assert!(drift[0] < 1e-9, "keys mode drifted by {}", drift[0]);
    assert!(drift[1] > 1.0, "centroid mode should drift by the key's travel (1.1), got {}", drift[1]);
}

#[test]
fn velocity_and_orbit_move_from_the_scene_value() {
    let a = anim(
        r#"
duration = 4.0
[[key]]
name = "a"
position = [1.0, 0.0, 0.0]
radius = 1.0
rotation = [0.0, 0.0, 0.0]
[[track]]
target = "key.a.position"
orbit = { center = [0.0, 0.0, 0.0], axis = [0.0, 1.0, 0.0], period = 4.0 }
[[track]]
target = "key.a.rotation"
velocity = [0.0, 90.0, 0.0]
start = 1.0
end = 3.0
"#,
    );
    let k = |t: f64| at(&a, t).model.keys[0].clone();
    // A quarter turn about +y takes +x to −z.
    assert!((k(1.0).position - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12);
    assert!((k(2.0).position - DVec3::new(-1.0, 0.0, 0.0)).length() < 1e-12);
    assert_eq!(k(0.5).rotation, DVec3::ZERO);
    assert_eq!(k(2.0).rotation, DVec3::new(0.0, 90.0, 0.0));
    assert_eq!(k(10.0).rotation, DVec3::new(0.0, 180.0, 0.0));
}

#[test]
fn params_and_time_drive_fhc_maps() {
    let a = anim(
        r#"
[params]
shift = 0.0
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
fhc = ["x + 2*t", "y - shift", "z"]
[[track]]
target = "params.shift"
keys = [[0.0, 0.0], [1.0, 0.5]]
"#,
    );
    let fhc = |t: f64| at(&a, t).model.try_field().unwrap().fhc(DVec3::ZERO).unwrap();
    assert_eq!(fhc(0.0), DVec3::ZERO);
    assert!((fhc(1.0) - DVec3::new(2.0, -0.5, 0.0)).length() < 1e-12);
    assert!((fhc(0.5) - DVec3::new(1.0, -0.25, 0.0)).length() < 1e-12);
}

/// Colour, number of a texture, camera and light: any numeric property.
#[test]
fn texture_camera_and_light_properties_animate() {
    let a = anim(
        r##"
[camera]
position = [0.0, 0.0, 5.0]
fov = 30
[[light]]
direction = [0.0, 0.0, -1.0]
intensity = 1.0
[textures.s]
type = "stripes"
axis = "h"
period = 0.5
colors = ["#ff0000", "#0000ff"]
[surface]
color = "s"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "textures.s.period"
keys = [[0.0, 0.5], [1.0, 1.5]]
[[track]]
target = "textures.s.colors[0]"
keys = [[0.0, "#ff0000"], [1.0, [0.0, 1.0, 0.0]]]
[[track]]
target = "camera.fov"
keys = [[0.0, 30.0], [1.0, 50.0]]
[[track]]
target = "light[0].intensity"
keys = [[0.0, 1.0], [1.0, 3.0]]
"##,
    );
    let s = at(&a, 0.5);
    match &s.texture_defs["s"] {
        TextureDef::Stripes(d) => {
            assert!((d.period - 1.0).abs() < 1e-12);
            let c = d.colors[0].0;
            assert!((c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && c[2].abs() < 1e-12, "{c:?}");
        }
        other => panic!("{other:?}"),
    }
    match s.camera.unwrap().projection {
        softex::Projection::Perspective { fov_y } => assert!((fov_y - 40.0).abs() < 1e-12),
        p => panic!("{p:?}"),
    }
    match s.lighting.lights[0] {
        softex::Light::Directional { intensity, .. } => assert!((intensity - 2.0).abs() < 1e-6),
        ref l => panic!("{l:?}"),
    }
}

/// Rotate `v` about the y axis through the origin by `deg`.
fn rot_y(deg: f64) -> DMat3 {
    DMat3::from_rotation_y(deg.to_radians())
}

const BODY: &str = r##"
ambient = [1.0, 1.0, 1.0]
light = []
background = [0.0, 0.0, 0.0]
[textures.checks]
type = "checks"
size = 0.35
colors = ["#e04010", "#20a0f0"]
[surface]
color = "checks"
specular = 0.0
diffuse = 0.0
[[key]]
name = "a"
position = [-0.5, 0.0, 0.2]
radius = 1.4
axes = [1.3, 0.8, 1.0]
rotation = [0.0, 0.0, 20.0]
[[key]]
name = "b"
position = [0.7, 0.3, -0.1]
radius = 1.2
[[group]]
name = "body"
pivot = [0.1, 0.0, 0.0]
texture = "MODE"
[[track]]
target = "group.body.rotation"
keys = [[0.0, [0.0, 0.0, 0.0]], [1.0, [0.0, 50.0, 0.0]]]
"##;

fn trace(scene: &Scene, camera: Camera) -> Image {
    let mut s = scene.clone();
    s.camera = Some(camera);
    let field = s.model.try_field().unwrap();
    let opts = RenderRequest::default()
        .with_renderer(RendererKind::Raytrace)
        .with_size(96, 72)
        .with_samples(1)
        .with_aa_threshold(0.0);
    render_trace(&s, &field, &opts, &|_| {}).unwrap().image
}

fn mean_abs_diff(a: &Image, b: &Image) -> (f64, f32) {
    let mut sum = 0.0;
    let mut max: f32 = 0.0;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let d = (*p - *q).abs().max_element();
        sum += f64::from(d);
        max = max.max(d);
    }
    (sum / a.pixels.len() as f64, max)
}

/// A rigid body with `texture = "follows"` looks the same from a camera that turns with it;
/// with `"stays"` its texture slides over it.
#[test]
fn group_rotation_with_following_texture_is_rigid_and_with_staying_texture_is_not() {
    let pivot = DVec3::new(0.1, 0.0, 0.0);
    let eye = DVec3::new(0.3, 1.0, 6.0);
    let cam = |r: DMat3| Camera {
        position: pivot + r * (eye - pivot),
        look_at: pivot,
        up: r * DVec3::Y,
        projection: softex::Projection::Perspective { fov_y: 40.0 },
    };
    let mut diffs = Vec::new();
    for mode in ["follows", "stays"] {
        let a = anim(&BODY.replace("MODE", mode));
        let before = trace(&at(&a, 0.0), cam(DMat3::IDENTITY));
        let after = trace(&at(&a, 1.0), cam(rot_y(50.0)));
        let covered = before.alpha.iter().filter(|&&x| x > 0.5).count();
        assert!(covered > 500, "the body fills part of the image ({covered} pixels)");
        diffs.push(mean_abs_diff(&before, &after));
    }
    println!("image change in the body's frame: follows {:?}, stays {:?}", diffs[0], diffs[1]);
    // Rays differ only by rounding: a pixel may flip only where a ray grazes a check edge.
    assert!(diffs[0].0 < 2e-3, "follows: mean difference {}", diffs[0].0);
    assert!(diffs[1].0 > 2e-2, "stays: mean difference {}", diffs[1].0);
}

#[test]
fn group_members_move_rigidly_and_texture_frames_follow_or_stay() {
    for (mode, follows) in [("follows", true), ("stays", false)] {
        let a = anim(&BODY.replace("MODE", mode));
        let (s0, s1) = (at(&a, 0.0), at(&a, 1.0));
        let r = rot_y(50.0);
        let pivot = DVec3::new(0.1, 0.0, 0.0);
        for (k0, k1) in s0.model.keys.iter().zip(&s1.model.keys) {
            assert!((k1.position - (pivot + r * (k0.position - pivot))).length() < 1e-12);
            let d = (k1.world_from_key() - r * k0.world_from_key()).to_cols_array();
            assert!(d.iter().all(|x| x.abs() < 1e-12));
            let want = if follows { r * k0.world_from_texture() } else { k0.world_from_texture() };
            let d = (k1.world_from_texture() - want).to_cols_array();
            assert!(d.iter().all(|x| x.abs() < 1e-12), "{mode}");
        }
    }
}

/// The paper's Figure 8: a sphere in-betweened into a torus. The surface is closed at every
/// frame and its Euler characteristic goes from 2 to 0 exactly once.
#[test]
fn sphere_morphs_into_a_torus_closed_at_every_frame_with_one_change_of_genus() {
    // As the paper does it: the sphere is the ring of keys gathered at the centre (weak, wide
    // keys); in-betweening spreads them out, narrows and strengthens them.
    let ring = |rho: f64, radius: f64, strength: f64, table: &str| -> String {
        (0..12)
            .map(|i| {
                let a = std::f64::consts::TAU * f64::from(i) / 12.0;
                format!(
                    "[[{table}]]\nposition = [{:.6}, 0.0, {:.6}]\nradius = {radius}\nstrength = {strength}\n",
                    rho * a.cos(),
                    rho * a.sin()
                )
            })
            .collect()
    };
    let src = format!(
        "magic = 0.5\nduration = 2.0\nfps = 12\n{}[[morph]]\nstart = 0.0\nend = 2.0\neasing = \"linear\"\n{}",
        ring(0.2, 1.6, 1.0 / 6.0, "key"),
        ring(1.3, 0.75, 1.0, "morph.key")
    );
    let a = anim(&src);
    let frames = a.timing().frame_count(12.0);
    let mut chis = Vec::new();
    for k in 0..=frames {
        let s = at(&a, k as f64 / 12.0);
        let field = s.model.try_field().unwrap();
        let opts = PolygonizeOptions::DEFAULT.with_cell(0.05);
        let (mesh, _) = polygonize(&field, &opts).unwrap();
        let t = MeshTopology::analyze(&mesh);
        assert!(t.is_clean_closed_manifold(), "frame {k}: {t:?}");
        assert_eq!(t.components, 1, "frame {k}");
        chis.push(t.euler_characteristic);
    }
    println!("χ per frame: {chis:?}");
    assert_eq!(chis[0], 2);
    assert_eq!(*chis.last().unwrap(), 0);
    let changes = chis.windows(2).filter(|w| w[0] != w[1]).count();
    assert_eq!(changes, 1, "χ must change once: {chis:?}");
}

/// Texture in-betweening interpolates features: at frame i of n the stripes' period is
/// ((n − i)·p₁ + i·p₂)/n, and their colours likewise; incompatible textures cross-fade.
#[test]
fn texture_morph_interpolates_parameters_by_the_papers_formula() {
    let a = anim(
        r##"
duration = 1.0
fps = 10
[textures.skin]
type = "stripes"
axis = "h"
period = 0.3
colors = ["#000000", "#ffffff"]
[textures.later]
type = "stripes"
axis = "h"
period = 0.9
colors = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
[textures.checks]
type = "checks"
size = 0.5
colors = ["#000000", "#ffffff"]
[surface]
color = "skin"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[texture_morph]]
texture = "skin"
to = "later"
start = 0.0
end = 1.0
"##,
    );
    let n = 10;
    for i in 0..=n {
        let s = at(&a, f64::from(i) / 10.0);
        let TextureDef::Stripes(d) = &s.texture_defs["skin"] else { panic!("still stripes at frame {i}") };
        let want = (f64::from(n - i) * 0.3 + f64::from(i) * 0.9) / f64::from(n);
        assert!((d.period - want).abs() < 1e-12, "frame {i}: period {} vs {want}", d.period);
        let want_red = f64::from(i) / f64::from(n);
        assert!((d.colors[0].0[0] - want_red).abs() < 1e-12);
    }
    let b = anim(
        r##"
duration = 1.0
[textures.skin]
type = "stripes"
axis = "h"
period = 0.3
colors = ["#000000", "#ffffff"]
[surface]
color = "skin"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[texture_morph]]
texture = "skin"
to = { type = "checks", size = 0.5, colors = ["#ff0000", "#00ff00"] }
start = 0.0
end = 1.0
"##,
    );
    match &at(&b, 0.25).texture_defs["skin"] {
        TextureDef::Mix(m) => assert_eq!(m.by, softex::texture::TextureRef::Constant(0.25)),
        other => panic!("expected a cross-fade, got {other:?}"),
    }
    assert!(matches!(at(&b, 1.0).texture_defs["skin"], TextureDef::Checks(_)));
    assert!(matches!(at(&b, 0.0).texture_defs["skin"], TextureDef::Stripes(_)));
}

/// Unmatched keys fade: a key that only the target set has grows from strength 0.
#[test]
fn morph_matches_by_name_and_fades_unmatched_keys() {
    let a = anim(
        r#"
[[key]]
name = "a"
position = [0.0, 0.0, 0.0]
radius = 1.0
[[key]]
name = "gone"
position = [3.0, 0.0, 0.0]
radius = 1.0
[[morph]]
start = 1.0
end = 3.0
easing = "linear"
[[morph.key]]
name = "a"
position = [0.0, 2.0, 0.0]
radius = 2.0
rotation = [0.0, 90.0, 0.0]
[[morph.key]]
name = "new"
position = [-3.0, 0.0, 0.0]
radius = 1.0
"#,
    );
    let s = at(&a, 2.0);
    let by = |n: &str| s.model.keys.iter().find(|k| k.name.as_deref() == Some(n)).unwrap().clone();
    assert_eq!(by("a").position, DVec3::new(0.0, 1.0, 0.0));
    assert_eq!(by("a").radius, 1.5);
    assert!((by("a").rotation - DVec3::new(0.0, 45.0, 0.0)).length() < 1e-9);
    assert_eq!(by("gone").strength, 0.5);
    assert_eq!(by("new").strength, 0.5);
    assert_eq!(at(&a, 0.5).model.keys.len(), 2);
    let end = at(&a, 3.0);
    assert_eq!(end.model.keys.len(), 2);
    assert_eq!(end.model.keys[1].name.as_deref(), Some("new"));
    assert_eq!(end.model.keys[1].strength, 1.0);
}

const REST: &str = r#"
magic = 0.5
duration = 2.0
rest_time = 0.0
[[key]]
name = "upper"
position = [0.0, 0.7, 0.0]
radius = 1.5
fhc = MAP_UPPER
[[key]]
name = "lower"
position = [0.0, -0.7, 0.0]
radius = 1.5
fhc = MAP_LOWER
[[track]]
target = "key.upper.position"
keys = [[0.0, [0.0, 0.7, 0.0]], [2.0, [0.0, 1.5, 0.0]]]
[[track]]
target = "key.lower.position"
keys = [[0.0, [0.0, -0.7, 0.0]], [2.0, [0.0, -1.5, 0.0]]]
"#;

fn rest_scene(upper: &str, lower: &str) -> Animation {
    anim(&REST.replace("MAP_UPPER", upper).replace("MAP_LOWER", lower))
}

/// `fhc = "rest"`: at the rest time the whole object shows the world-space texture; later each
/// part follows its own key.
#[test]
fn rest_maps_are_world_space_at_rest_and_follow_the_keys_after() {
    let a = rest_scene("\"rest\"", "\"rest\"");
    let s = at(&a, 0.0);
    let field = s.model.try_field().unwrap();
    for p in [DVec3::new(0.3, 0.2, -0.1), DVec3::new(1.0, -1.1, 0.4), DVec3::new(0.0, 1.9, 0.0)] {
        let fhc = field.fhc(p).unwrap();
        assert!((fhc - p).length() < 1e-12, "{fhc} at {p}");
    }
    // At t = 2 the top of the upper key has moved by 0.8 and its texture with it.
    let s2 = at(&a, 2.0);
    let f2 = s2.model.try_field().unwrap();
    let top0 = surface_above(&field, 0.5, DVec3::new(0.0, 0.7, 0.0));
    let top2 = surface_above(&f2, 0.5, DVec3::new(0.0, 1.5, 0.0));
    let fhc2 = f2.fhc(top2).unwrap();
    assert!((fhc2 - DVec3::new(0.0, top2.y - 0.8, 0.0)).length() < 1e-9, "{fhc2} at {top2}");
    // The point keeps the <f,h,c> it had at rest: the texture moved with the key.
    assert!((fhc2 - field.fhc(top0).unwrap()).length() < 1e-9);
}

/// Distortion of the H stripes at the neck: |∂h/∂y| at the neck's surface point, 1 meaning
/// undistorted, > 1 stripes compressed, < 1 stretched. Identity maps distort; the Figure 4
/// offset (H = y − R on the lower key) less; "rest" not at all at rest time.
#[test]
fn neck_stretch_identity_vs_figure4_offset_vs_rest() {
    let measure = |a: &Animation, t: f64| -> f64 {
        let s = at(a, t);
        let field = s.model.try_field().unwrap();
        // The neck: the surface point on +x in the plane y = 0 (bisection along x).
        let (mut lo, mut hi) = (0.0, 5.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if field.value(DVec3::new(mid, 0.0, 0.0)) > s.model.magic {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let p = DVec3::new(lo, 0.0, 0.0);
        let e = 1e-5;
        let h = |q: DVec3| field.fhc(q).unwrap().y;
        ((h(p + DVec3::Y * e) - h(p - DVec3::Y * e)) / (2.0 * e)).abs()
    };
    let identity = rest_scene(r#"["x", "y", "z"]"#, r#"["x", "y", "z"]"#);
    let fig4 = rest_scene(r#"["x", "y", "z"]"#, r#"["x", "y - R", "z"]"#);
    let rest = rest_scene("\"rest\"", "\"rest\"");
    let mut rows = Vec::new();
    for t in [0.0, 0.5, 1.0] {
        rows.push((t, measure(&identity, t), measure(&fig4, t), measure(&rest, t)));
    }
    for (t, i, f, r) in &rows {
        println!(
            "t = {t}: stretch |dh/dy| at the neck: identity {i:.3}, figure-4 offset {f:.3}, rest {r:.3}"
        );
    }
    // Distortion: |ln(dh/dy)|, 0 when undistorted, the same for a stretch and a compression
    // by the same factor.
    let (_, i0, f0, r0) = rows[0];
    assert!((r0 - 1.0).abs() < 1e-6, "rest maps are undistorted at rest: {r0}");
    assert!(i0.ln().abs() > 0.15, "identity maps distort at the neck: {i0}");
    assert!(f0.ln().abs() < i0.ln().abs(), "the offset reduces the distortion: {f0} vs {i0}");
    // While the keys part, identity maps compress the neck's stripes more and more (the two
    // keys' coordinates disagree by their separation); rest maps stretch them, as the neck
    // material itself stretches.
    let (_, i1, _, r1) = rows[2];
    assert!(i1 > 2.0 && i1 > i0, "identity compresses the parting neck: {i1}");
    assert!(r1 < 1.0, "rest maps stretch the parting neck: {r1}");
}

#[test]
fn errors_are_located_and_name_the_time() {
    let e = err(r#"
[[key]]
name = "a"
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "key.b.radius"
keys = [[0.0, 1.0]]
"#);
    assert!(e.contains("test.toml:7:") && e.contains("no element of `key` is named `b`"), "{e}");
    let e = err(r#"
[[key]]
name = "a"
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "key.a.radius"
keys = [[0.0, 1.0], [1.0, -1.0]]
"#);
    assert!(e.contains("track[0]") && e.contains("at t = ") && e.contains("> 0"), "{e}");
    let e = err(r#"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "key[0].radius"
keys = [[1.0, 1.0], [0.5, 2.0]]
"#);
    assert!(e.contains("track[0].keys[1]") && e.contains("must increase"), "{e}");
    let e = err(r#"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "key[0].position"
keys = [[0.0, 1.0]]
"#);
    assert!(e.contains("an array of 3 numbers") && e.contains("a number"), "{e}");
    let e = err(r#"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[track]]
target = "key[0].positon"
keys = [[0.0, [1.0, 0.0, 0.0]]]
"#);
    assert!(e.contains("positon") && e.contains("track[0]"), "{e}");
    let e = err(r#"
[[key]]
name = "a"
position = [0.0, 0.0, 0.0]
radius = 1.0
[[group]]
keys = ["b"]
"#);
    assert!(e.contains("group[0].keys[0]") && e.contains("no key is named `b`"), "{e}");
    let e = err(r#"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
[[morph]]
start = 1.0
end = 1.0
[[morph.key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
"#);
    assert!(e.contains("morph[0].end") && e.contains("after"), "{e}");
    let e = err(r#"
[params]
sin = 1.0
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
"#);
    assert!(e.contains("params.sin") && e.contains("cannot name a parameter"), "{e}");
    let e = err(r#"
[[key]]
position = [0.0, 0.0, 0.0]
radius = 1.0
fhc = "resting"
"#);
    assert!(e.contains("\"rest\""), "{e}");
}

#[test]
fn a_still_scene_is_the_same_at_every_time() {
    let a = anim("[[key]]\nposition = [0.0, 0.0, 0.0]\nradius = 1.0\n");
    assert!(!a.is_animated());
    assert_eq!(a.timing().frame_count(24.0), 1);
    assert_eq!(at(&a, 0.0).model.keys, at(&a, 5.0).model.keys);
}

#[test]
fn the_default_animation_splits() {
    let a = Animation::default_animation();
    assert!(a.is_animated());
    let count = |t: f64| {
        let s = at(&a, t);
        let (m, _) =
            polygonize(&s.model.try_field().unwrap(), &PolygonizeOptions::DEFAULT.with_cell(0.08)).unwrap();
        MeshTopology::analyze(&m).components
    };
    assert_eq!(count(0.0), 1);
    assert_eq!(count(a.timing().duration), 2);
}
