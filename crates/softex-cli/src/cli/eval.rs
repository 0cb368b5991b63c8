//! `softex eval`: the field, gradient and `<f,h,c>` at points read from standard input.

use std::io::{BufRead, BufWriter, Write};

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use softex_cli::{load, CliError};

use super::args::SceneArgs;

/// Lines parsed and evaluated together (bounded memory, parallel evaluation).
const CHUNK: usize = 1 << 16;

#[derive(Serialize)]
struct Row {
    field: f64,
    gradient: [f64; 3],
    fhc: Option<[f64; 3]>,
}

/// Evaluate every line of standard input at the scene; stop at the first malformed line.
pub fn run(args: &SceneArgs) -> Result<(), CliError> {
    let (_, scene) = load::load_scene(args.scene.as_deref(), args.time)?;
    let field = scene.model.field();
    let output = |e: &dyn std::fmt::Display| CliError::general(format!("cannot write the output: {e}"));
    let stdin = std::io::stdin().lock();
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut lines = stdin.lines();
    let mut line_no = 0usize;
    let mut points: Vec<DVec3> = Vec::with_capacity(CHUNK);
    loop {
        points.clear();
        let mut failure = None;
        while points.len() < CHUNK {
            let Some(line) = lines.next() else { break };
            line_no += 1;
            let line = line.map_err(|e| {
                CliError::new(format!("<stdin>:{line_no}"), format!("cannot read the line: {e}"))
            })?;
            match parse_point(&line) {
                Ok(Some(p)) => points.push(p),
                Ok(None) => {}
                Err(msg) => {
                    failure = Some(CliError::new(format!("<stdin>:{line_no}"), msg));
                    break;
                }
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
        if points.len() < CHUNK {
            break;
        }
    }
    out.flush().map_err(|e| output(&e))
}

/// `x y z` (spaces, tabs or commas between); blank lines and `#` comments are skipped.
fn parse_point(line: &str) -> Result<Option<DVec3>, String> {
    let body = line.split('#').next().unwrap_or("").trim();
    if body.is_empty() {
        return Ok(None);
    }
    let parts: Vec<&str> =
        body.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected three numbers `x y z`, found {} value{} in `{body}`",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        ));
    }
    let mut v = [0.0; 3];
    for (i, s) in parts.iter().enumerate() {
        let x: f64 =
            s.parse().map_err(|_| format!("`{s}` is not a number (coordinate {})", ["x", "y", "z"][i]))?;
        if !x.is_finite() {
            return Err(format!("coordinate {} is `{s}`; coordinates must be finite", ["x", "y", "z"][i]));
        }
        v[i] = x;
    }
    Ok(Some(DVec3::from_array(v)))
}

#[cfg(test)]
mod tests {
    use super::parse_point;

    #[test]
    fn point_lines() {
        assert_eq!(parse_point("1 2 3").unwrap().unwrap().to_array(), [1.0, 2.0, 3.0]);
        assert_eq!(parse_point(" 1,2,\t-3e-1 # c").unwrap().unwrap().to_array(), [1.0, 2.0, -0.3]);
        assert!(parse_point("   ").unwrap().is_none());
        assert!(parse_point("# only").unwrap().is_none());
        assert!(parse_point("1 2").unwrap_err().contains("three numbers"));
        assert!(parse_point("1 2 x").unwrap_err().contains("`x` is not a number (coordinate z)"));
        assert!(parse_point("1 nan 2").unwrap_err().contains("finite"));
    }
}
