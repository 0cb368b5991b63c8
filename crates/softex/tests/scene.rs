//! Scene files: the documented example, TOML/JSON equivalence, and one test per error class
//! checking both the message and the location.

use glam::DVec3;
use proptest::prelude::*;
use softex::{json_schema, Kernel, KeyShape, Scene, SceneError, TextureSpaceMode, DEFAULT_SCENE_TOML};

const MINIMAL: &str = r#"magic = 0.5
kernel = "wyvill"

[[key]]
position = [0.0, 0.8, 0.0]
radius = 1.5
fhc = ["x", "y", "z"]

[[key]]
position = [0.0, -0.8, 0.0]
radius = 1.5
strength = 1.0
rotation = [0.0, 0.0, 0.0]
axes = [1.0, 1.0, 1.0]
fhc = ["x", "y - 1.5", "z"]
"#;

fn toml_err(src: &str) -> SceneError {
    Scene::from_toml_str(src, "s.toml").unwrap_err()
}

fn json_err(src: &str) -> SceneError {
    Scene::from_json_str(src, "s.json").unwrap_err()
}

/// Assert line, column, field path and a message fragment.
#[track_caller]
fn check(e: &SceneError, line: usize, column: usize, path: &str, fragment: &str) {
    assert_eq!((e.line, e.column), (line, column), "location of: {e}");
    assert_eq!(e.path, path, "path of: {e}");
    assert!(e.message.contains(fragment), "message of `{e}` lacks `{fragment}`");
    let shown = e.to_string();
    assert!(shown.starts_with(&format!("{}:{line}:{column}: error: ", e.origin)), "{shown}");
}

#[test]
fn the_documented_minimal_example_works_as_written() {
    let s = Scene::from_toml_str(MINIMAL, "minimal.toml").unwrap();
    let m = &s.model;
    assert_eq!(m.keys.len(), 2);
    assert_eq!(m.magic, 0.5);
    assert_eq!(m.texture_space, TextureSpaceMode::Keys);
    assert_eq!(m.keys[1].position, DVec3::new(0.0, -0.8, 0.0));
    assert_eq!(m.keys[1].fhc.exprs()[1].source(), "y - 1.5");
    let f = m.field();
    // At the origin both keys weigh equally: h = (−0.8 + (0.8 − 1.5)) / 2.
    let fhc = f.fhc(DVec3::ZERO).unwrap();
    assert!((fhc.y - (-0.75)).abs() < 1e-12, "{fhc}");
}

#[test]
fn the_shipped_example_files_are_valid() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.display().to_string();
        let Some(ext) = path.extension().and_then(|e| e.to_str()) else { continue };
        if ext == "toml" || ext == "json" {
            let src = std::fs::read_to_string(&path).unwrap();
            Scene::parse(&src, &name, softex::SceneSyntax::from_name(&name))
                .unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 5, "found only {n} examples");
    let _ = Scene::default_scene();
    assert!(DEFAULT_SCENE_TOML.contains("[[key]]"));
}

#[test]
fn json_and_toml_describe_the_same_scene() {
    let json = r#"{"magic": 0.5, "kernel": "wyvill", "key": [
        {"position": [0, 0.8, 0], "radius": 1.5, "fhc": ["x", "y", "z"]},
        {"position": [0, -0.8, 0], "radius": 1.5, "strength": 1, "rotation": [0, 0, 0],
         "axes": [1, 1, 1], "fhc": ["x", "y - 1.5", "z"]}]}"#;
    assert_eq!(
        Scene::from_json_str(json, "j").unwrap().model,
        Scene::from_toml_str(MINIMAL, "t").unwrap().model
    );
}

#[test]
fn defaults_and_overrides() {
    let s = Scene::from_toml_str(
        r#"kernel = "povray"
texture_space = "centroid"
[[key]]
position = [0, 0, 0]
radius = 2
[[key]]
position = [1, 0, 0]
radius = 1
kernel = "metaball"
shape = "segment"
length = 0.5
"#,
        "d",
    )
    .unwrap();
    let m = &s.model;
    assert_eq!(m.magic, 0.5);
    assert_eq!(m.texture_space, TextureSpaceMode::Centroid);
    assert_eq!(m.keys[0].kernel, Kernel::Povray);
    assert_eq!(m.keys[1].kernel, Kernel::Metaball);
    assert_eq!(m.keys[1].shape, KeyShape::Segment { length: 0.5 });
    assert_eq!(m.keys[0].strength, 1.0);
    assert_eq!(m.keys[0].axes, DVec3::ONE);
    assert_eq!(m.keys[0].radius, 2.0, "integers are accepted as numbers");
}

#[test]
fn the_radius_constant_in_fhc_is_the_keys_own() {
    let s = Scene::from_toml_str(
        "[[key]]\nposition = [0, 0, 0]\nradius = 2\nfhc = [\"x\", \"y - R\", \"z\"]\n",
        "r",
    )
    .unwrap();
    let fhc = s.model.field().fhc(DVec3::new(0.0, 0.5, 0.0)).unwrap();
    assert_eq!(fhc.y, 0.5 - 2.0);
}

// --- one test per error class ---

#[test]
fn unknown_field_suggests_the_nearest_name() {
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nraduis = 1.5\n");
    check(&e, 3, 1, "key[0].raduis", "unknown field `raduis`; did you mean `radius`?");
    assert!(e.message.contains("`position`, `radius`"), "lists what is allowed: {e}");
    let e = toml_err("magik = 0.5\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n");
    check(&e, 1, 1, "magik", "did you mean `magic`?");
    let e = json_err("{\"key\": [{\"position\": [0, 0, 0], \"raduis\": 1}]}");
    check(&e, 1, 34, "key[0].raduis", "did you mean `radius`?");
}

#[test]
fn unknown_kernel_or_mode_suggests_the_nearest_value() {
    let e = toml_err("kernel = \"wyvil\"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n");
    check(&e, 1, 10, "kernel", "unknown value `wyvil`; did you mean `wyvill`?");
    assert!(e.message.contains("`blinn`, `metaball`, `soft`, `povray`"), "{e}");
    let e = toml_err("texture_space = \"word\"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n");
    check(&e, 1, 17, "texture_space", "did you mean `world`?");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nshape = \"capsule\"\n");
    check(&e, 4, 9, "key[0].shape", "unknown value `capsule`");
}

#[test]
fn wrong_types_name_what_is_expected() {
    let e = toml_err("[[key]]\nposition = [0.0, \"a\", 0.0]\nradius = 1.5\n");
    check(&e, 2, 18, "key[0].position[1]", "expected a number");
    let e = toml_err("[[key]]\nposition = [0.0, 0.0]\nradius = 1.5\n");
    check(&e, 2, 12, "key[0].position", "invalid length 2");
    let e = toml_err("magic = \"high\"\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n");
    check(&e, 1, 9, "magic", "expected a number > 0");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = [\"x\", \"y\"]\n");
    check(&e, 4, 7, "key[0].fhc", "invalid length 2");
    let e = toml_err("key = 3\n");
    check(&e, 1, 7, "key", "expected an array of key tables");
    let e = json_err("{\"key\": [{\"position\": [0, 0, 0], \"radius\": true}]}");
    check(&e, 1, 44, "key[0].radius", "invalid type: boolean `true`, expected a number > 0");
}

#[test]
fn non_finite_numbers_are_rejected() {
    let e = toml_err("[[key]]\nposition = [0.0, nan, 0.0]\nradius = 1.5\n");
    check(&e, 2, 18, "key[0].position", "y is NaN; expected a finite number");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = inf\n");
    check(&e, 3, 10, "key[0].radius", "expected a finite number, found inf");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nstrength = -inf\n");
    check(&e, 4, 12, "key[0].strength", "finite");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nrotation = [0, 0, nan]\n");
    check(&e, 4, 19, "key[0].rotation", "z is NaN");
}

#[test]
fn radius_and_magic_must_be_positive() {
    let e = toml_err("[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = -1.5\n");
    check(&e, 3, 10, "key[0].radius", "expected a number > 0, found -1.5");
    let e = toml_err("[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = 0\n");
    check(&e, 3, 10, "key[0].radius", "expected a number > 0, found 0");
    let e = toml_err("magic = 0\n[[key]]\nposition = [0, 0, 0]\nradius = 1\n");
    check(&e, 1, 9, "magic", "expected a number > 0");
    let e = json_err("{\n  \"key\": [\n    {\"position\": [0, 0, 0], \"radius\": -1}\n  ]\n}");
    check(&e, 3, 39, "key[0].radius", "expected a number > 0, found -1");
}

#[test]
fn zero_axes_are_rejected_at_the_offending_axis() {
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\naxes = [1, 0, 1]\n");
    check(&e, 4, 12, "key[0].axes", "axis y is 0; each axis scale must be a finite number > 0");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\naxes = [1, 1, -2]\n");
    check(&e, 4, 15, "key[0].axes", "axis z is -2");
    let e = json_err("{\"key\": [{\"position\": [0, 0, 0], \"radius\": 1, \"axes\": [0, 1, 1]}]}");
    check(&e, 1, 56, "key[0].axes", "axis x is 0");
}

#[test]
fn bad_expressions_point_inside_the_string() {
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = [\"x\", \"y - 1.5 +\", \"z\"]\n");
    // The `+` is column 9 of the expression; the string's text starts at file column 14.
    check(&e, 4, 22, "key[0].fhc[1]", "in the expression `y - 1.5 +`, column 9");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = [\"x\", \"y\", \"2*x + sn(z)\"]\n");
    check(&e, 4, 25, "key[0].fhc[2]", "unknown function `sn`; did you mean `sin`?");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nfhc = ['w', 'y', 'z']\n");
    check(&e, 4, 9, "key[0].fhc[0]", "column 1");
    let e =
        json_err("{\"key\": [{\"position\": [0, 0, 0], \"radius\": 1, \"fhc\": [\"x\", \"(y\", \"z\"]}]}");
    check(&e, 1, 61, "key[0].fhc[1]", "column 1");
}

#[test]
fn missing_and_inconsistent_fields() {
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\n");
    check(&e, 1, 2, "key[0]", "missing required field `radius`");
    let e = toml_err("magic = 0.5\n");
    check(&e, 1, 1, "", "a scene needs at least one key");
    let e = toml_err("key = []\n");
    check(&e, 1, 7, "key", "a scene needs at least one key");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nshape = \"segment\"\n");
    check(&e, 1, 2, "key[0]", "`shape = \"segment\"` needs `length`");
    let e = toml_err("[[key]]\nposition = [0, 0, 0]\nradius = 1\nlength = 2\n");
    check(&e, 1, 2, "key[0]", "`length` is only allowed with `shape = \"segment\"`");
    let e = toml_err("[[key]]\nname = \"a\"\nposition = [0, 0, 0]\nradius = 1\n[[key]]\nname = \"a\"\nposition = [1, 0, 0]\nradius = 1\n");
    assert!(e.message.contains("key[1] is named `a`, but key[0] already has that name"), "{e}");
}

#[test]
fn syntax_errors_are_located() {
    let e = toml_err("[[key]\nposition = [0, 0, 0]\n");
    check(&e, 1, 7, "", "expected `]`");
    let e = json_err("{\"key\": [{\"position\": [0, 0, 0], \"radius\": 1,}]}");
    // At the `}` that follows the trailing comma.
    assert_eq!((e.line, e.column, e.path.as_str()), (1, 46, "key[0]"), "{e}");
    assert!(e.message.contains("trailing comma"), "{e}");
    let e = json_err("{\"key\": [{\"position\": [0,0,0], \"radius\": 1}]} x");
    check(&e, 1, 47, "", "unexpected text after the scene's closing `}`");
}

#[test]
fn the_snippet_underlines_the_offending_text() {
    let e = toml_err("[[key]]\nposition = [0.0, 0.8, 0.0]\nradius = -1.5\n");
    let shown = e.to_string();
    assert!(shown.ends_with("3 | radius = -1.5\n  |          ^^^^"), "{shown}");
}

#[test]
fn the_schema_lists_every_field() {
    let s = json_schema();
    let text = s.to_string();
    for field in [
        "magic",
        "kernel",
        "texture_space",
        "key",
        "position",
        "radius",
        "strength",
        "rotation",
        "axes",
        "fhc",
        "shape",
        "length",
        "name",
    ] {
        assert!(text.contains(&format!("\"{field}\"")), "schema lacks {field}");
    }
    for kernel in Kernel::ALL {
        assert!(text.contains(&format!("\"{}\"", kernel.name())), "schema lacks kernel {kernel:?}");
    }
    assert_eq!(s["additionalProperties"], serde_json::Value::Bool(false));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// No input makes the parser panic; errors always carry a location inside the text.
    #[test]
    fn arbitrary_text_never_panics(src in ".{0,200}") {
        for r in [Scene::from_toml_str(&src, "p.toml"), Scene::from_json_str(&src, "p.json")] {
            if let Err(e) = r {
                let _ = e.to_string();
                prop_assert!(e.line <= src.lines().count().max(1) + 1);
            }
        }
    }

    /// Mutations of a valid scene (a char replaced, removed or inserted) never panic.
    #[test]
    fn mutated_scenes_never_panic(pos in 0usize..400, c in prop::char::any(), op in 0u8..3) {
        for base in [MINIMAL, DEFAULT_SCENE_TOML] {
            let mut chars: Vec<char> = base.chars().collect();
            let i = pos % chars.len();
            match op {
                0 => chars[i] = c,
                1 => { chars.remove(i); }
                _ => chars.insert(i, c),
            }
            let src: String = chars.into_iter().collect();
            if let Err(e) = Scene::from_toml_str(&src, "m.toml") {
                let _ = e.to_string();
                prop_assert!(e.line >= 1, "unlocated error: {e}");
            }
        }
    }
}

/// Regression (found by `arbitrary_text_never_panics`): a JSON error position inside a
/// multi-byte character used to slice the source off a char boundary.
#[test]
fn json_error_inside_a_multibyte_char_does_not_panic() {
    for src in ["\"ß", "\"🕴", "{\"key\": [\"緕"] {
        let e = json_err(src);
        assert_eq!(e.line, 1, "{e}");
        let _ = e.to_string();
    }
}

#[test]
fn texture_filter_is_read_from_render_and_checked() {
    let key = "[[key]]\nposition = [0, 0, 0]\nradius = 1\n";
    let s = Scene::from_toml_str(key, "s.toml").unwrap();
    assert_eq!(s.render.texture_filter, softex::TextureFilter::Box, "filtering is the default");
    let s = Scene::from_toml_str(&format!("[render]\ntexture_filter = \"none\"\n{key}"), "s.toml").unwrap();
    assert_eq!(s.render.texture_filter, softex::TextureFilter::None);
    assert_eq!(softex::RenderRequest::for_scene(&s).texture_filter, softex::TextureFilter::None);
    let e = toml_err(&format!("[render]\ntexture_filter = \"gauss\"\n{key}"));
    check(&e, 2, 18, "render.texture_filter", "unknown value `gauss` (allowed: `box`, `none`)");
    assert!(json_schema().to_string().contains("\"texture_filter\""));
}
