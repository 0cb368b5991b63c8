//! `python-baseline`: the work of the Python package's `scene.eval`, `scene.mesh` and
//! `scene.render`, done by the core in Rust with nothing around it, for `bench/python.py`.
//!
//! - eval: `Field::sample` at every point (little-endian f64 triples from `--points`) in
//!   parallel chunks of 4096, into three new arrays (field, gradient, `<f,h,c>` with NaN where
//!   undefined), as `Scene.eval` fills them;
//! - mesh: `polygonize` with the default options;
//! - render: `RenderRequest::resolve` with no overrides (the scene's `[render]`, else
//!   640×480, 16 samples, the rasterizer), then `render_cancellable`.
//!
//! The fields are compiled once, at the start. Then it serves the driver: each line read from
//! standard input names a workload (`eval`, `mesh` or `render`), which runs once, in rayon's
//! global pool (all cores, as in Python); one JSON line answers with its seconds and a check
//! (the field's sum in index order, the triangle count, the image size). The driver alternates
//! these runs with its own, so that both sides see the same machine.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use glam::DVec3;
use rayon::prelude::*;
use serde_json::json;
use softex::{PolygonizeOptions, RenderOverrides, RenderRequest, Scene, SceneSyntax};

#[derive(Parser, Debug)]
#[command(about = "Run the Python package's work through the core in Rust, one workload per line of stdin")]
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
}

fn load(path: &PathBuf) -> Result<Scene> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    Ok(softex::parse_scene(&text, &path.display().to_string(), SceneSyntax::Toml)?)
}

/// Points evaluated together, as in `Scene.eval`.
const CHUNK: usize = 4096;

/// Field, gradient and `<f,h,c>` at every point, as `Scene.eval` computes them.
fn eval(field: &softex::Field, coords: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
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
}

fn main() -> Result<()> {
    let args = Args::parse();
    let bytes = std::fs::read(&args.points).context("reading the points")?;
    let coords: Vec<f64> =
        bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))).collect();
    let eval_field = load(&args.eval_scene)?.model.field();
    let scene = load(&args.render_scene)?;
    let render_field = scene.model.field();
    let cancel = AtomicBool::new(false);

    let mut out = std::io::stdout().lock();
    for line in std::io::stdin().lock().lines() {
        let line = line?;
        let t = Instant::now();
        let answer = match line.trim() {
            "eval" => {
                let (value, _, _) = eval(&eval_field, &coords);
                let s = t.elapsed().as_secs_f64();
                json!({ "s": s, "field_sum": value.iter().sum::<f64>() })
            }
            "mesh" => {
                let (mesh, _) = softex::polygonize(&render_field, &PolygonizeOptions::DEFAULT)?;
                let s = t.elapsed().as_secs_f64();
                json!({ "s": s, "triangles": mesh.triangle_count() })
            }
            "render" => {
                let request = RenderRequest::resolve(&scene, &RenderOverrides::NONE)?;
                let rendered = softex::render_cancellable(&scene, &request, &|_| {}, &cancel)?;
                let s = t.elapsed().as_secs_f64();
                json!({ "s": s, "image": [rendered.image.width, rendered.image.height] })
            }
            other => bail!("unknown workload `{other}` (eval, mesh or render)"),
        };
        // The results are dropped after the timing (at the end of their arm), as the driver
        // drops Python's before it starts the clock.
        writeln!(
            out,
            "{}",
            json!({ "threads": rayon::current_num_threads(), "workload": line.trim(), "result": answer })
        )?;
        out.flush()?;
    }
    Ok(())
}
