//! `[[particles]]`: particle files as keys. Each format read through a scene; the same keys
//! written inline give the identical mesh; a rigidly moved block keeps `<f,h,c>` at attached
//! points; particles appearing and disappearing; located errors for bad files.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use glam::{DMat3, DVec3};
use softex::{polygonize, Animation, MeshTopology, PolygonizeOptions, SceneError, SceneFiles, SceneSyntax};

/// Files in memory.
#[derive(Default)]
struct Mem(Mutex<HashMap<String, Vec<u8>>>);

impl Mem {
    fn put(&self, name: &str, bytes: Vec<u8>) {
        self.0.lock().unwrap().insert(name.to_string(), bytes);
    }
}

impl SceneFiles for Mem {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        self.0.lock().unwrap().get(name).cloned().ok_or_else(|| format!("cannot read `{name}`: no such file"))
    }
    fn exists(&self, name: &str) -> bool {
        self.0.lock().unwrap().contains_key(name)
    }
}

fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Binary little-endian PLY: `x y z` as doubles and, when given, an `int id`.
fn ply(points: &[DVec3], ids: Option<&[u32]>) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\n{}end_header\n",
        points.len(),
        if ids.is_some() { "property int id\n" } else { "" }
    )
    .into_bytes();
    for (i, p) in points.iter().enumerate() {
        for c in p.to_array() {
            b.extend_from_slice(&c.to_le_bytes());
        }
        if let Some(ids) = ids {
            b.extend_from_slice(&(ids[i] as i32).to_le_bytes());
        }
    }
    b
}

fn parse(src: &str, files: &Arc<Mem>) -> Result<Animation, SceneError> {
    Animation::parse_with(src, "s.toml", SceneSyntax::Toml, Arc::clone(files) as Arc<dyn SceneFiles>)
}

fn block(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = rng(seed);
    (0..n).map(|_| DVec3::new(r(), 0.4 * r(), 0.7 * r())).collect()
}

const R: f64 = 0.12;

#[test]
fn particles_and_the_same_keys_inline_give_the_identical_mesh() {
    let pts = block(400, 1);
    let files = Arc::new(Mem::default());
    files.put("p.ply", ply(&pts, None));
    // The same points as f32 in splashsurf's .xyz and as a float32 .npy: the same mesh as a PLY
    // of the f32-rounded points.
    let p32: Vec<DVec3> = pts.iter().map(|p| p.as_vec3().as_dvec3()).collect();
    files.put("p32.ply", ply(&p32, None));
    files.put("p.xyz", p32.iter().flat_map(|p| p.as_vec3().to_array()).flat_map(f32::to_le_bytes).collect());
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    let mut h = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}", pts.len());
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    npy.extend_from_slice(&(h.len() as u16).to_le_bytes());
    npy.extend_from_slice(h.as_bytes());
    npy.extend(p32.iter().flat_map(|p| p.as_vec3().to_array()).flat_map(f32::to_le_bytes));
    files.put("p.npy", npy);

    let mesh_of = |src: &str| {
        let scene = parse(src, &files).unwrap().scene_at(0.0).unwrap();
        let field = scene.model.field();
        polygonize(&field, &PolygonizeOptions::DEFAULT).unwrap().0
    };
    let from_file = |name: &str| mesh_of(&format!("[[particles]]\nfile = \"{name}\"\nradius = {R}\n"));
    let mut inline = String::new();
    for p in &pts {
        inline +=
            &format!("[[key]]\nposition = [{:?}, {:?}, {:?}]\nradius = {R}\nfhc = \"rest\"\n", p.x, p.y, p.z);
    }
    let a = from_file("p.ply");
    let b = mesh_of(&inline);
    assert!(a.triangle_count() > 5000);
    assert!(MeshTopology::analyze(&a).is_clean_closed_manifold());
    // Positions, normals, triangles and <f,h,c>, bitwise.
    assert!(a == b, "particles and inline keys differ");
    let c = from_file("p32.ply");
    assert!(c == from_file("p.xyz"), ".xyz differs from the PLY of the same f32 points");
    assert!(c == from_file("p.npy"), ".npy differs from the PLY of the same f32 points");
}

#[test]
fn a_rigidly_moved_block_keeps_its_texture_and_new_particles_rest_where_they_appear() {
    let rest = block(600, 2);
    let q = DMat3::from_euler(glam::EulerRot::ZYX, 0.6, 0.3, -0.8);
    let t = DVec3::new(0.3, -0.2, 0.5);
    let centre = DVec3::new(0.5, 0.2, 0.35);
    let moved = |p: DVec3| q * (p - centre) + centre + t;
    let ids: Vec<u32> = (0..rest.len() as u32).map(|i| 1000 + 7 * i).collect();
    // Frame 1: the block moved, the particles listed in another order, the last one gone and
    // a new one (id 5) added.
    let mut order: Vec<usize> = (0..rest.len() - 1).collect();
    order.reverse();
    let mut pts1: Vec<DVec3> = order.iter().map(|&i| moved(rest[i])).collect();
    let mut ids1: Vec<u32> = order.iter().map(|&i| ids[i]).collect();
    let newcomer = moved(DVec3::new(0.5, 0.2, 0.35));
    pts1.push(newcomer);
    ids1.push(5);
    let files = Arc::new(Mem::default());
    files.put("f_0000.ply", ply(&rest, Some(&ids)));
    files.put("f_0001.ply", ply(&pts1, Some(&ids1)));
    let anim =
        parse(&format!("fps = 10\n[[particles]]\nfile = \"f_{{frame:04}}.ply\"\nradius = {R}\n"), &files)
            .unwrap();
    assert!(anim.is_animated());
    assert!((anim.timing().duration - 0.2).abs() < 1e-12, "{:?}", anim.timing());
    let s0 = anim.scene_at(0.0).unwrap();
    let s1 = anim.scene_at(0.1).unwrap();
    assert_eq!(s0.model.keys.len(), rest.len());
    assert_eq!(s1.model.keys.len(), rest.len());
    let (f0, f1) = (s0.model.field(), s1.model.field());
    let mut r = rng(9);
    let mut checked = 0;
    for _ in 0..400 {
        let p = DVec3::new(0.2 + 0.6 * r(), 0.1 + 0.2 * r(), 0.1 + 0.5 * r());
        let (Some(a), Some(b)) = (f0.sample(p).fhc, f1.sample(moved(p)).fhc) else { continue };
        // Away from the newcomer (whose rest frame is its own, not the block's); the removed
        // particle changes only the weights of a blend whose terms all agree.
        if (p - centre).length() < R {
            continue;
        }
        // Frame 0 is the rest frame: <f,h,c> is the position itself.
        assert!((a - p).length() < 1e-12, "{a} vs {p}");
        assert!((a - b).length() < 1e-9, "attached point {p}: {a} vs {b}");
        checked += 1;
    }
    assert!(checked > 200, "{checked}");
    // The newcomer's texture frame rests where it appeared: its own <f,h,c> map gives its
    // frame-1 position at its centre.
    let k = s1.model.keys.last().unwrap();
    assert!((k.fhc.eval(DVec3::ZERO) - newcomer).length() < 1e-12);
    // The scene after the last frame holds the last frame.
    assert_eq!(anim.scene_at(5.0).unwrap().model.keys.len(), rest.len());
}

#[test]
fn bad_particle_files_give_located_errors() {
    let files = Arc::new(Mem::default());
    let mut truncated = ply(&block(10, 3), None);
    truncated.truncate(truncated.len() - 30);
    files.put("cut.ply", truncated);
    let mut nan = block(5, 3);
    nan[3].y = f64::NAN;
    files.put("nan.ply", ply(&nan, None));
    files.put("ok.ply", ply(&block(5, 3), None));
    let err = |src: &str| parse(src, &files).unwrap_err();
    let e = err(&format!("magic = 0.5\n[[particles]]\nfile = \"cut.ply\"\nradius = {R}\n"));
    assert_eq!(e.path, "particles[0].file");
    assert_eq!(e.line, 3);
    assert!(e.message.contains("`cut.ply`: truncated") && e.message.contains("10 vertices"), "{}", e.message);
    let e = err(&format!("[[particles]]\nfile = \"nan.ply\"\nradius = {R}\n"));
    assert!(e.message.contains("particle 3 has a non-finite position"), "{}", e.message);
    let e = err("[[particles]]\nfile = \"ok.ply\"\n");
    assert!(e.message.contains("no `radius` property"), "{}", e.message);
    let e = err(&format!("[[particles]]\nfile = \"sim/f_{{frame:04}}.ply\"\nradius = {R}\n"));
    assert!(e.message.contains("`sim/f_0000.ply`") && e.message.contains("does not exist"), "{}", e.message);
    let e = err(&format!("[[particles]]\nfile = \"gone.ply\"\nradius = {R}\n"));
    assert!(e.message.contains("cannot read `gone.ply`"), "{}", e.message);
    let e = err(&format!("[[particles]]\nfile = \"p.csv\"\nradius = {R}\n"));
    assert!(e.message.contains(".ply, .xyz"), "{}", e.message);
    let e = err(&format!("[[particles]]\nfile = \"f_{{frame:4}}.ply\"\nradius = {R}\n"));
    assert!(e.message.contains("{frame:0N}"), "{}", e.message);
    // Without a file reader (the browser), a particle file is an error, not a panic.
    let e = Animation::parse(
        &format!("[[particles]]\nfile = \"ok.ply\"\nradius = {R}\n"),
        "s.toml",
        SceneSyntax::Toml,
    )
    .unwrap_err();
    assert!(e.message.contains("reads no particle files"), "{}", e.message);
    // Still a scene needs keys of one kind or the other.
    assert!(err("magic = 0.5\n").message.contains("at least one key"));
}

/// A still scene's particles are compiled as they are made (`Animation::into_field_at`, what
/// `softex mesh` uses), never held as keys: the same field, bit for bit, as compiling the
/// scene's keys, with written keys before them, both texture spaces that read every key
/// (`centroid`), and groups that do and do not move particles; and the same errors.
#[test]
fn a_still_scenes_particles_compile_as_they_are_made_into_the_same_field() {
    let files = Arc::new(Mem::default());
    files.put("a.ply", ply(&block(300, 11), None));
    let moved: Vec<DVec3> = block(200, 12).iter().map(|p| *p + DVec3::new(0.3, 0.2, 0.1)).collect();
    files.put("b.ply", ply(&moved, None));
    let written = "[[key]]\nname = \"w\"\nposition = [0.5, 0.5, 0.3]\nradius = 0.3\nstrength = -0.4\n\
                   [[key]]\nposition = [0.1, 0.1, 0.1]\nradius = 0.2\naxes = [1, 2, 1]\n";
    let sections = format!(
        "[[particles]]\nfile = \"a.ply\"\nradius = {R}\n[[particles]]\nfile = \"b.ply\"\nradius = 0.1\nstrength = 0.8\nkernel = \"blinn\"\n"
    );
    let named = "[[group]]\nkeys = [\"w\"]\nrotation = [0, 30, 0]\n";
    let all = "[[group]]\nrotation = [10, 0, 20]\ntranslation = [0.1, 0, 0]\n";
    let mut r = rng(5);
    let points: Vec<DVec3> =
        (0..2000).map(|_| DVec3::new(1.6 * r() - 0.3, 1.2 * r() - 0.3, r() - 0.2)).collect();
    for head in ["", "texture_space = \"centroid\"\n", "texture_space = \"world\"\n"] {
        for groups in ["", named, all] {
            let src = format!("{head}{written}{sections}{groups}");
            let anim = parse(&src, &files).unwrap();
            let held = anim.scene_at(0.0).unwrap().model.field();
            let (scene, streamed) = anim.into_field_at(0.0).unwrap();
            assert!(scene.model.keys.is_empty(), "the keys are in the field");
            assert_eq!(streamed.key_count(), 502);
            assert_eq!(streamed.bounds(), held.bounds());
            let mut inside = 0;
            for &p in &points {
                let (a, b) = (streamed.sample(p), held.sample(p));
                assert!(a == b, "{src}\nat {p}: {a:?} vs {b:?}");
                inside += usize::from(a.value > 0.5);
            }
            assert!(inside > 100, "{inside} points inside");
            let opts = PolygonizeOptions::DEFAULT;
            assert!(polygonize(&streamed, &opts).unwrap().0 == polygonize(&held, &opts).unwrap().0);
        }
    }
    // A particle out of range: named by its index in the scene, after a written key's error,
    // whether the particles are checked as they are made or held (a group of every key).
    files.put("far.ply", ply(&[DVec3::new(0.2, 0.2, 0.2), DVec3::new(0.5, 0.1, 0.1)], None));
    let far = format!("{sections}[[particles]]\nfile = \"far.ply\"\nradius = 1e-13\n");
    for groups in ["", named, all] {
        let e = parse(&format!("{written}{far}{groups}"), &files).unwrap_err();
        assert!(e.path == "key[502].position" && e.message.contains("from the origin"), "{e:?}");
        let bad = "[[key]]\nposition = [0.5, 0, 0]\nradius = 1e-13\n";
        let e = parse(&format!("{written}{bad}{far}{groups}"), &files).unwrap_err();
        assert!(e.path == "key[2].position" && e.message.contains("from the origin"), "{e:?}");
    }
}
