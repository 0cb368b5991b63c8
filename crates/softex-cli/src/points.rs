//! `softex eval`'s input: one point `x y z` a line, read with a bound on the line's length.
//!
//! In the library (not the binary) so that the fuzz harness (`fuzz/`) runs exactly the code
//! `softex eval` runs.

use std::io::{BufRead, Read};

use glam::DVec3;

/// The longest input line accepted, in bytes: a point is three numbers, so anything longer is a
/// mistake, and refusing it bounds the memory a runaway input can take.
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// The next line of `input` (without its `\n` or `\r\n`) into `line`; `false` at the end of the
/// input. A line over [`MAX_LINE_BYTES`] is an error, found without reading the rest of it.
pub fn read_line(input: &mut impl BufRead, line: &mut Vec<u8>) -> Result<bool, String> {
    line.clear();
    let mut limited = input.take(MAX_LINE_BYTES as u64 + 1);
    let n = limited.read_until(b'\n', line).map_err(|e| format!("cannot read the line: {e}"))?;
    if n == 0 {
        return Ok(false);
    }
    if line.last() == Some(&b'\n') {
        line.pop();
        if line.last() == Some(&b'\r') {
            line.pop();
        }
    } else if line.len() > MAX_LINE_BYTES {
        return Err(format!(
            "the line is longer than {} KiB; each line is one point `x y z`",
            MAX_LINE_BYTES / 1024
        ));
    }
    Ok(true)
}

/// `x y z` (spaces, tabs or commas between); blank lines and `#` comments are skipped.
pub fn parse_point(line: &str) -> Result<Option<DVec3>, String> {
    let body = line.split('#').next().unwrap_or("").trim();
    if body.is_empty() {
        return Ok(None);
    }
    let shown = softex::clip_text(body, 60);
    let parts: Vec<&str> =
        body.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected three numbers `x y z`, found {} value{} in `{shown}`",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        ));
    }
    let mut v = [0.0; 3];
    for (i, s) in parts.iter().enumerate() {
        let x: f64 = s.parse().map_err(|_| {
            format!("`{}` is not a number (coordinate {})", softex::clip_text(s, 60), ["x", "y", "z"][i])
        })?;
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
