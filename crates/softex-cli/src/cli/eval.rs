//! `softex eval`: the field, gradient and `<f,h,c>` at points read from standard input.

use std::io::{BufReader, BufWriter, Write};

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use softex_cli::points::{parse_point, read_line};
use softex_cli::{load, CliError};

use super::args::SceneArgs;

/// Most points evaluated together (bounded memory, parallel evaluation).
const CHUNK: usize = 1 << 16;

#[derive(Serialize)]
struct Row {
    field: f64,
    gradient: [f64; 3],
    fhc: Option<[f64; 3]>,
}

/// The answer to a point whose `<f,h,c>` is not finite: one line `{"error": "..."}` in its
/// place, so that answers stay line for line with the points; the run goes on and exits
/// non-zero at the end.
#[derive(Serialize)]
struct ErrorRow {
    error: String,
}

/// Evaluate every line of standard input at the scene; stop at the first malformed line.
///
/// Lines are answered as soon as no more input is waiting: the points read so far are evaluated
/// (in parallel) and the answers flushed before the next read can block, so a program that
/// writes one line and waits for its answer gets it.
pub fn run(args: &SceneArgs) -> Result<(), CliError> {
    let (_, scene) = load::load_scene(args.scene.as_deref(), args.time)?;
    let field = scene.model.field();
    let output = |e: &dyn std::fmt::Display| CliError::general(format!("cannot write the output: {e}"));
    let mut input = BufReader::with_capacity(1 << 20, std::io::stdin().lock());
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut line_no = 0usize;
    let mut line = Vec::new();
    let mut points: Vec<(usize, DVec3)> = Vec::with_capacity(CHUNK);
    let mut non_finite = 0usize;
    let mut first_non_finite = None;
    loop {
        points.clear();
        let mut failure = None;
        let mut eof = false;
        // Read while input is already waiting (an empty buffer means the next read may block).
        while points.len() < CHUNK {
            match read_line(&mut input, &mut line) {
                Ok(false) => {
                    eof = true;
                    break;
                }
                Ok(true) => line_no += 1,
                Err(msg) => {
                    line_no += 1;
                    failure = Some(CliError::new(format!("<stdin>:{line_no}"), msg));
                    break;
                }
            }
            match std::str::from_utf8(&line)
                .map_err(|_| "the line is not UTF-8 text".to_string())
                .and_then(parse_point)
            {
                Ok(Some(p)) => points.push((line_no, p)),
                Ok(None) => {}
                Err(msg) => {
                    failure = Some(CliError::new(format!("<stdin>:{line_no}"), msg));
                    break;
                }
            }
            if input.buffer().is_empty() {
                break;
            }
        }
        let rows: Vec<Result<Row, (usize, String)>> = points
            .par_iter()
            .map(|&(line, p)| {
                let s = field.sample(p);
                match s.fhc {
                    // The culprit is looked up only on this path.
                    Some(f) if !f.is_finite() => {
                        Err((line, field.non_finite_fhc(p).named(&scene.model).to_string()))
                    }
                    fhc => Ok(Row {
                        field: s.value,
                        gradient: s.gradient.to_array(),
                        fhc: fhc.map(|f| f.to_array()),
                    }),
                }
            })
            .collect();
        for r in rows {
            match r {
                Ok(r) => serde_json::to_writer(&mut out, &r),
                Err((line, msg)) => {
                    non_finite += 1;
                    let error = format!("<stdin>:{line}: {msg}");
                    first_non_finite.get_or_insert_with(|| error.clone());
                    serde_json::to_writer(&mut out, &ErrorRow { error })
                }
            }
            .map_err(|e| output(&e))?;
            out.write_all(b"\n").map_err(|e| output(&e))?;
        }
        if let Some(f) = failure {
            out.flush().map_err(|e| output(&e))?;
            return Err(f);
        }
        if eof {
            break;
        }
        if input.buffer().is_empty() {
            out.flush().map_err(|e| output(&e))?;
        }
    }
    out.flush().map_err(|e| output(&e))?;
    match first_non_finite {
        None => Ok(()),
        Some(first) => Err(CliError::general(format!(
            "{non_finite} point{} had no finite texture coordinates (an `{{\"error\": ...}}` line \
             answered each); the first: {first}",
            if non_finite == 1 { "" } else { "s" }
        ))),
    }
}
