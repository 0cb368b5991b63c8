//! `examples/particles/make-fluid.py` writes byte for byte the frames that `softex gallery`
//! generates in memory for its `particles` entry (`softex_cli::fluid`): the example a user
//! animates from files is the one the gallery shows. Needs `python3` (fails, never skips,
//! without it).

use std::process::Command;

use softex_cli::fluid::{frame_ply, FRAMES};

#[test]
fn make_fluid_py_writes_the_gallery_frames() {
    let dir = tempfile::tempdir().unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/particles/make-fluid.py");
    let o = Command::new("python3")
        .arg(script)
        .arg(dir.path())
        .output()
        .expect("this test runs examples/particles/make-fluid.py with `python3`, which is missing");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for k in 0..FRAMES {
        let name = format!("fluid_{k:04}.ply");
        let py = std::fs::read(dir.path().join("frames").join(&name)).unwrap();
        assert!(py == frame_ply(k).unwrap(), "{name}: make-fluid.py and softex_cli::fluid differ");
    }
    assert!(!dir.path().join("frames").join(format!("fluid_{FRAMES:04}.ply")).exists());
    assert!(frame_ply(FRAMES).is_none());
}
