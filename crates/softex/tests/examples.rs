//! Every scene in `examples/` (and `examples/tutorial/`) reads, and builds at its start, middle
//! and end.

use softex::{Animation, SceneSyntax};

fn scene_files() -> Vec<std::path::PathBuf> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let mut out = Vec::new();
    for dir in [root.clone(), root.join("tutorial")] {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries {
            let p = e.unwrap().path();
            if matches!(p.extension().and_then(|e| e.to_str()), Some("toml" | "json")) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_example_reads_and_builds_at_start_middle_and_end() {
    let files = scene_files();
    assert!(files.len() >= 15, "examples/ holds the figure scenes: {files:?}");
    for p in files {
        let name = p.display().to_string();
        let src = std::fs::read_to_string(&p).unwrap();
        let a =
            Animation::parse(&src, &name, SceneSyntax::from_name(&name)).unwrap_or_else(|e| panic!("{e}"));
        let d = a.timing().duration;
        for t in [0.0, 0.5 * d, d] {
            let s = a.scene_at(t).unwrap_or_else(|e| panic!("{e}"));
            s.model.try_field().unwrap_or_else(|e| panic!("{name} at t = {t}: {e}"));
        }
    }
}
