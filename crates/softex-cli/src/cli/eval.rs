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
    let mut points: Vec<DVec3> = Vec::with_capacity(CHUNK);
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
                Ok(Some(p)) => points.push(p),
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
        let rows: Vec<Row> = points
            .par_iter()
            .map(|&p| {
                let s = field.sample(p);
                Row { field: s.value, gradient: s.gradient.to_array(), fhc: s.fhc.map(|f| f.to_array()) }
            })
            .collect();
        for r in &rows {
            serde_json::to_writer(&mut out, r).map_err(|e| output(&e))?;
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
    out.flush().map_err(|e| output(&e))
}
