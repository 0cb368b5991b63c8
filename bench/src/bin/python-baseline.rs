//! `python-baseline`: the work of the Python package's `scene.eval`, `scene.mesh` and
//! `scene.render`, done by the core in Rust with nothing around it, for `bench/python.py`.
//!
//! - eval: `Field::sample` at every point (little-endian f64 triples from `--points`) in
//!   parallel chunks of 4096, into three new arrays (field, gradient, `<f,h,c>` with NaN where
//!   undefined), as `Scene.eval` fills them; the field compiled once, outside the timing.
//! - mesh: `polygonize` with the default options (the field compiled once).
//! - render: `RenderRequest::resolve` with no overrides (the scene's `[render]`, else
//!   640×480, 16 samples, the rasterizer), then `render_cancellable`.
//!
//! Each workload runs once as a warm-up, then `--reps` times, in rayon's global pool (all
//! cores, as in Python). Prints one JSON object: every time, in seconds, and checksums.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use glam::DVec3;
use rayon::prelude::*;
use serde_json::json;
use softex::{PolygonizeOptions, RenderOverrides, RenderRequest, Scene, SceneSyntax};

#[derive(Parser, Debug)]
#[command(about = "Time the Python package's work done by the core in Rust; prints JSON")]
struct Args {
    /// Scene for eval (TOML).
    #[arg(long)]
    eval_scene: PathBuf,
    /// Points: little-endian f64 triples.
    #[arg(long)]
    points: PathBuf,
    /// Scene for mesh and render (TOML).
    #[arg(long)]
    render_scene: PathBuf,
    /// Timed repetitions of each workload (after one warm-up).
    #[arg(long, default_value_t = 5)]
    reps: usize,
}

fn load(path: &PathBuf) -> Result<Scene> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    Ok(softex::parse_scene(&text, &path.display().to_string(), SceneSyntax::Toml)?)
}

/// One warm-up, then `reps` timed runs of `f`; the last result.
fn timed<T>(reps: usize, mut f: impl FnMut() -> T) -> (Vec<f64>, T) {
    let mut out = f();
    let mut times = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        out = f();
        times.push(t.elapsed().as_secs_f64());
    }
    (times, out)
}

fn main() -> Result<()> {
    let args = Args::parse();
    let bytes = std::fs::read(&args.points).context("reading the points")?;
    let coords: Vec<f64> = bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();

    let eval_scene = load(&args.eval_scene)?;
    let field = eval_scene.model.field();
    const CHUNK: usize = 4096;
    let (eval_s, sampled) = timed(args.reps, || {
        let n = coords.len() / 3;
        let (mut value, mut gradient, mut fhc) = (vec![0.0; n], vec![0.0; 3 * n], vec![0.0; 3 * n]);
        value
            .par_chunks_mut(CHUNK)
            .zip(gradient.par_chunks_mut(3 * CHUNK))
            .zip(fhc.par_chunks_mut(3 * CHUNK))
            .zip(coords.par_chunks(3 * CHUNK))
            .for_each(|(((v, g), f), c)| {
                for (((v, g), f), c) in
                    v.iter_mut().zip(g.chunks_exact_mut(3)).zip(f.chunks_exact_mut(3)).zip(c.chunks_exact(3))
                {
                    let s = field.sample(DVec3::new(c[0], c[1], c[2]));
                    *v = s.value;
                    g.copy_from_slice(&s.gradient.to_array());
                    f.copy_from_slice(&s.fhc.map_or([f64::NAN; 3], |x| x.to_array()));
                }
            });
        (value, gradient, fhc)
    });

    let scene = load(&args.render_scene)?;
    let render_field = scene.model.field();
    let (mesh_s, (mesh, _)) =
        timed(args.reps, || softex::polygonize(&render_field, &PolygonizeOptions::DEFAULT).expect("meshes"));
    let cancel = AtomicBool::new(false);
    let (render_s, rendered) = timed(args.reps, || {
        let request = RenderRequest::resolve(&scene, &RenderOverrides::NONE).expect("valid request");
        softex::render_cancellable(&scene, &request, &|_| {}, &cancel).expect("renders")
    });

    let out = json!({
        "threads": rayon::current_num_threads(),
        "points": coords.len() / 3,
        "eval_s": eval_s,
        "mesh_s": mesh_s,
        "render_s": render_s,
        "field_sum": sampled.0.iter().sum::<f64>(),
        "triangles": mesh.triangle_count(),
        "image": [rendered.image.width, rendered.image.height],
    });
    println!("{out}");
    Ok(())
}
