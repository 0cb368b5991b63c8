//! Particle files as bytes → [`ParticleData`]: PLY (ASCII, binary little and big endian),
//! splashsurf's raw `.xyz` (little-endian `f32` triples) and NumPy `.npy` arrays (N × 3,
//! `float32` or `float64`). Pure parsing: the front end reads the file; every error says
//! where (header line, particle index, byte count) and what is allowed.

use glam::DVec3;

/// What a particle file holds: positions, and optionally ids, radii, strengths and rest
/// positions (one per particle each).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleData {
    /// Particle positions.
    pub positions: Vec<DVec3>,
    /// Ids matching particles across frames (PLY `id`).
    pub ids: Option<Vec<u64>>,
    /// Per-particle radius (PLY `radius`).
    pub radius: Option<Vec<f64>>,
    /// Per-particle strength (PLY `strength`).
    pub strength: Option<Vec<f64>>,
    /// Rest positions (PLY `rest_x rest_y rest_z`).
    pub rest: Option<Vec<DVec3>>,
}

/// The particle file formats, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParticleFormat {
    /// Stanford PLY, ASCII or binary.
    Ply,
    /// splashsurf's binary `.xyz`: `x y z` as little-endian `f32`, no header.
    Xyz,
    /// A NumPy `.npy` array of shape (N, 3), `float32` or `float64`.
    Npy,
}

impl ParticleFormat {
    /// The format named by a file name's extension (any case), or why none is.
    pub fn from_name(name: &str) -> Result<ParticleFormat, String> {
        let lower = name.to_ascii_lowercase();
        if lower.ends_with(".ply") {
            Ok(ParticleFormat::Ply)
        } else if lower.ends_with(".xyz") {
            Ok(ParticleFormat::Xyz)
        } else if lower.ends_with(".npy") {
            Ok(ParticleFormat::Npy)
        } else {
            Err("particle files are .ply, .xyz (splashsurf's binary f32 x y z) or .npy (N × 3 float32/float64); the name has none of these extensions".into())
        }
    }
}

/// Parse `bytes` as `format`, checking every value (finite positions, radii > 0, finite
/// strengths); the message of an error names the particle or header line.
pub fn read_particles(bytes: &[u8], format: ParticleFormat) -> Result<ParticleData, String> {
    let data = match format {
        ParticleFormat::Ply => read_ply(bytes)?,
        ParticleFormat::Xyz => read_xyz(bytes)?,
        ParticleFormat::Npy => read_npy(bytes)?,
    };
    check(&data)?;
    Ok(data)
}

fn check(d: &ParticleData) -> Result<(), String> {
    let bad = |v: DVec3| !v.is_finite();
    if let Some(i) = d.positions.iter().position(|&p| bad(p)) {
        return Err(format!(
            "particle {i} has a non-finite position {:?} (positions must be finite numbers)",
            d.positions[i].to_array()
        ));
    }
    if let Some(r) = &d.rest {
        if let Some(i) = r.iter().position(|&p| bad(p)) {
            return Err(format!("particle {i} has a non-finite rest position {:?}", r[i].to_array()));
        }
    }
    if let Some(r) = &d.radius {
        if let Some(i) = r.iter().position(|&x| !(x.is_finite() && x > 0.0)) {
            return Err(format!("particle {i} has radius {}; radii must be finite numbers > 0", r[i]));
        }
    }
    if let Some(s) = &d.strength {
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(format!("particle {i} has strength {}; strengths must be finite", s[i]));
        }
    }
    if let Some(ids) = &d.ids {
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            let first = ids.iter().position(|&x| x == w[0]).unwrap_or(0);
            let second = ids.iter().skip(first + 1).position(|&x| x == w[0]).map_or(0, |p| p + first + 1);
            return Err(format!(
                "particles {first} and {second} have the same id {}; ids must be unique",
                w[0]
            ));
        }
    }
    Ok(())
}

fn read_xyz(bytes: &[u8]) -> Result<ParticleData, String> {
    if bytes.len() % 12 != 0 {
        return Err(format!(
            "the file is {} bytes, not a multiple of 12 (each particle is x y z as little-endian 32-bit floats); it holds {} whole particles and {} bytes more",
            bytes.len(),
            bytes.len() / 12,
            bytes.len() % 12
        ));
    }
    let positions = bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |o: usize| f64::from(f32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]));
            DVec3::new(f(0), f(4), f(8))
        })
        .collect();
    Ok(ParticleData { positions, ..ParticleData::default() })
}

fn read_npy(bytes: &[u8]) -> Result<ParticleData, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a NumPy .npy file (it does not start with \\x93NUMPY)".into());
    }
    let major = bytes[6];
    let (hlen, start) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        _ => return Err(format!("unsupported .npy format version {major} (1, 2 and 3 are read)")),
    };
    let header =
        bytes.get(start..start + hlen).ok_or("the .npy header is cut short (the file ends inside it)")?;
    let header = std::str::from_utf8(header).map_err(|_| "the .npy header is not text")?;
    let descr = dict_value(header, "descr").ok_or("the .npy header has no 'descr'")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let (little, size) = match descr {
        "<f4" => (true, 4),
        ">f4" => (false, 4),
        "<f8" => (true, 8),
        ">f8" => (false, 8),
        other => {
            return Err(format!(
                "the array's dtype is '{other}'; particle positions are float32 or float64 ('<f4', '<f8', or big-endian '>f4', '>f8')"
            ))
        }
    };
    let fortran = dict_value(header, "fortran_order").ok_or("the .npy header has no 'fortran_order'")?;
    let fortran = match fortran {
        "True" => true,
        "False" => false,
        other => return Err(format!("the .npy header's fortran_order is `{other}`, expected True or False")),
    };
    let shape = dict_value(header, "shape").ok_or("the .npy header has no 'shape'")?;
    let dims: Vec<&str> = shape
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    let parsed: Option<Vec<usize>> = dims.iter().map(|d| d.parse().ok()).collect();
    let n = match parsed.as_deref() {
        Some([n, 3]) => *n,
        _ => return Err(format!("the array's shape is {shape}; particle positions are an (N, 3) array")),
    };
    let data = &bytes[start + hlen..];
    let need = n.checked_mul(3 * size).ok_or("the array's shape is too large")?;
    if data.len() < need {
        return Err(format!(
            "the file is truncated: shape ({n}, 3) needs {need} bytes of data, the file has {} (particle {} is the first incomplete one)",
            data.len(),
            data.len() / (3 * size)
        ));
    }
    if data.len() > need {
        return Err(format!("the file has {} bytes after the ({n}, 3) array's data", data.len() - need));
    }
    let value = |i: usize| -> f64 {
        let b = &data[i * size..(i + 1) * size];
        match (size, little) {
            (4, true) => f64::from(f32::from_le_bytes(b.try_into().expect("4 bytes"))),
            (4, false) => f64::from(f32::from_be_bytes(b.try_into().expect("4 bytes"))),
            (_, true) => f64::from_le_bytes(b.try_into().expect("8 bytes")),
            (_, false) => f64::from_be_bytes(b.try_into().expect("8 bytes")),
        }
    };
    let positions = (0..n)
        .map(|p| {
            let at = |c: usize| if fortran { value(c * n + p) } else { value(p * 3 + c) };
            DVec3::new(at(0), at(1), at(2))
        })
        .collect();
    Ok(ParticleData { positions, ..ParticleData::default() })
}

/// The text of `key`'s value in a Python dict literal (the .npy header), up to the next
/// top-level comma.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let at = header.find(&format!("'{key}'")).or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[at + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let mut depth = 0;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' | '}' if depth == 0 => return Some(rest[..i].trim()),
            _ => {}
        }
    }
    Some(rest.trim())
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    /// The value at the start of `b` (at least `size()` bytes).
    fn read(self, b: &[u8], little: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().expect("enough bytes");
                if little {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }
            }};
        }
        match self {
            Scalar::I8 => f64::from(b[0] as i8),
            Scalar::U8 => f64::from(b[0]),
            Scalar::I16 => f64::from(get!(i16, 2)),
            Scalar::U16 => f64::from(get!(u16, 2)),
            Scalar::I32 => f64::from(get!(i32, 4)),
            Scalar::U32 => f64::from(get!(u32, 4)),
            Scalar::F32 => f64::from(get!(f32, 4)),
            Scalar::F64 => get!(f64, 8),
        }
    }
}

/// A PLY property: a scalar, or a list (count type, item type).
#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: Scalar,
    list: Option<Scalar>,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// Longest PLY header read (a header is a few lines; this catches a missing `end_header`).
const MAX_HEADER: usize = 1 << 16;

fn read_ply(bytes: &[u8]) -> Result<ParticleData, String> {
    let mut pos = 0;
    let mut lines = Vec::new();
    loop {
        let rest = &bytes[pos..];
        let end = rest.iter().position(|&b| b == b'\n').ok_or_else(|| {
            if pos == 0 {
                "not a PLY file (it has no header line)".to_string()
            } else {
                "the PLY header has no `end_header` line".to_string()
            }
        })?;
        let line = std::str::from_utf8(&rest[..end])
            .map_err(|_| format!("PLY header line {} is not text", lines.len() + 1))?
            .trim_end_matches('\r')
            .to_string();
        pos += end + 1;
        let done = line.trim() == "end_header";
        lines.push(line);
        if done {
            break;
        }
        if pos > MAX_HEADER {
            return Err(format!("the PLY header has no `end_header` line in its first {MAX_HEADER} bytes"));
        }
    }
    if lines[0].trim() != "ply" {
        return Err("not a PLY file (the first line is not `ply`)".into());
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.iter().enumerate().skip(1) {
        let at = |m: String| format!("PLY header line {}: {m}", n + 1);
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["end_header"] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    other => {
                        return Err(at(format!(
                            "unknown format `{other}` (ascii, binary_little_endian, binary_big_endian)"
                        )))
                    }
                });
            }
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| at(format!("element count `{count}` is not a whole number")))?;
                elements.push(Element { name: (*name).to_string(), count, props: Vec::new() });
            }
            ["property", "list", ct, it, name] => {
                let e = elements.last_mut().ok_or_else(|| at("a property before any element".into()))?;
                let (Some(c), Some(i)) = (Scalar::parse(ct), Scalar::parse(it)) else {
                    return Err(at(format!("unknown list types `{ct} {it}`")));
                };
                e.props.push(Property { name: (*name).to_string(), kind: i, list: Some(c) });
            }
            ["property", ty, name] => {
                let e = elements.last_mut().ok_or_else(|| at("a property before any element".into()))?;
                let kind = Scalar::parse(ty).ok_or_else(|| {
                    at(format!(
                        "unknown property type `{ty}` (char, uchar, short, ushort, int, uint, float, double)"
                    ))
                })?;
                e.props.push(Property { name: (*name).to_string(), kind, list: None });
            }
            _ => return Err(at(format!("cannot read `{line}`"))),
        }
    }
    let encoding = encoding.ok_or("the PLY header has no `format` line")?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or("the PLY file has no `vertex` element (particles are its vertices)")?;
    let find = |name: &str| elements[vi].props.iter().position(|p| p.name == name && p.list.is_none());
    let (Some(x), Some(y), Some(z)) = (find("x"), find("y"), find("z")) else {
        return Err("the PLY `vertex` element needs properties x, y and z".into());
    };
    let rest_cols = match (find("rest_x"), find("rest_y"), find("rest_z")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        (None, None, None) => None,
        _ => {
            return Err("the PLY `vertex` element has some of rest_x, rest_y, rest_z but not all three".into())
        }
    };
    let (id, radius, strength) = (find("id"), find("radius"), find("strength"));
    let count = elements[vi].count;
    let nprops = elements[vi].props.len();
    let mut row = vec![0.0f64; nprops];
    let mut d = ParticleData {
        positions: Vec::with_capacity(count.min(1 << 24)),
        ids: id.map(|_| Vec::with_capacity(count.min(1 << 24))),
        radius: radius.map(|_| Vec::with_capacity(count.min(1 << 24))),
        strength: strength.map(|_| Vec::with_capacity(count.min(1 << 24))),
        rest: rest_cols.map(|_| Vec::with_capacity(count.min(1 << 24))),
    };
    let push = |row: &[f64], d: &mut ParticleData, i: usize| -> Result<(), String> {
        d.positions.push(DVec3::new(row[x], row[y], row[z]));
        if let (Some(c), Some(v)) = (id, d.ids.as_mut()) {
            let raw = row[c];
            if !(raw >= 0.0 && raw.fract() == 0.0 && raw < 2f64.powi(53)) {
                return Err(format!("particle {i} has id {raw}; ids are whole numbers ≥ 0"));
            }
            v.push(raw as u64);
        }
        if let (Some(c), Some(v)) = (radius, d.radius.as_mut()) {
            v.push(row[c]);
        }
        if let (Some(c), Some(v)) = (strength, d.strength.as_mut()) {
            v.push(row[c]);
        }
        if let (Some(c), Some(v)) = (rest_cols, d.rest.as_mut()) {
            v.push(DVec3::new(row[c[0]], row[c[1]], row[c[2]]));
        }
        Ok(())
    };
    let body = &bytes[pos..];
    if encoding == Encoding::Ascii {
        let text = std::str::from_utf8(body)
            .map_err(|e| format!("the PLY data is not text (byte {} after the header)", e.valid_up_to()))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        for e in &elements[..vi] {
            for n in 0..e.count {
                lines.next().ok_or_else(|| {
                    format!("truncated: element `{}` has {} of its {} lines", e.name, n, e.count)
                })?;
            }
        }
        for i in 0..count {
            let line = lines.next().ok_or_else(|| {
                format!(
                    "truncated: the header declares {count} vertices (particles), the data ends after {i}"
                )
            })?;
            let mut words = line.split_whitespace();
            for (c, p) in elements[vi].props.iter().enumerate() {
                let mut word = || {
                    words.next().ok_or_else(|| {
                        format!("particle {i}: the line has too few values for the header's {nprops} vertex properties")
                    })
                };
                if p.list.is_some() {
                    let n: usize = word()?.parse().map_err(|_| {
                        format!("particle {i}: list count of `{}` is not a whole number", p.name)
                    })?;
                    for _ in 0..n {
                        word()?;
                    }
                    continue;
                }
                let w = word()?;
                row[c] = parse_ascii_number(w)
                    .ok_or_else(|| format!("particle {i}: `{w}` (property `{}`) is not a number", p.name))?;
            }
            if words.next().is_some() {
                return Err(format!(
                    "particle {i}: the line has more values than the header's {nprops} vertex properties"
                ));
            }
            push(&row, &mut d, i)?;
        }
    } else {
        let little = encoding == Encoding::Little;
        let mut at = 0usize;
        let short = |what: String| format!("truncated: the file ends inside {what}");
        for e in &elements[..vi] {
            for n in 0..e.count {
                for p in &e.props {
                    at = skip_binary(body, at, p, little)
                        .ok_or_else(|| short(format!("element `{}` {n}", e.name)))?;
                }
            }
        }
        // The common case, fixed-size records, reads without per-value bounds checks.
        let fixed: Option<usize> =
            elements[vi].props.iter().map(|p| p.list.is_none().then(|| p.kind.size())).sum();
        if let Some(size) = fixed {
            let need = count.checked_mul(size).ok_or("the vertex count is too large")?;
            if body.len() - at < need {
                return Err(format!(
                    "truncated: the header declares {count} vertices (particles) of {size} bytes, the data holds {} whole ones",
                    (body.len() - at) / size
                ));
            }
        }
        for i in 0..count {
            for (c, p) in elements[vi].props.iter().enumerate() {
                if p.list.is_some() {
                    at = skip_binary(body, at, p, little).ok_or_else(|| short(format!("particle {i}")))?;
                    continue;
                }
                let s = p.kind.size();
                let b = body.get(at..at + s).ok_or_else(|| {
                    format!("truncated: the header declares {count} vertices (particles), the data ends inside particle {i}")
                })?;
                row[c] = p.kind.read(b, little);
                at += s;
            }
            push(&row, &mut d, i)?;
        }
    }
    Ok(d)
}

fn parse_ascii_number(w: &str) -> Option<f64> {
    let v: f64 = w.parse().ok()?;
    Some(v)
}

/// The offset past property `p` of a binary record at `at`, or `None` if the data ends first.
fn skip_binary(body: &[u8], at: usize, p: &Property, little: bool) -> Option<usize> {
    match p.list {
        None => (at + p.kind.size() <= body.len()).then_some(at + p.kind.size()),
        Some(ct) => {
            let n = ct.read(body.get(at..at + ct.size())?, little);
            let end = at + ct.size() + (n.max(0.0) as usize) * p.kind.size();
            (end <= body.len()).then_some(end)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ply_header(format: &str, n: usize, props: &[&str]) -> Vec<u8> {
        let mut s = format!("ply\nformat {format} 1.0\ncomment test\nelement vertex {n}\n");
        for p in props {
            s += &format!("property {p}\n");
        }
        s += "end_header\n";
        s.into_bytes()
    }

    #[test]
    fn ascii_ply_with_every_property() {
        let mut b = ply_header(
            "ascii",
            2,
            &[
                "float x",
                "float y",
                "float z",
                "int id",
                "double radius",
                "float strength",
                "float rest_x",
                "float rest_y",
                "float rest_z",
            ],
        );
        b.extend_from_slice(b"0 1 2 7 0.5 1 0 0 0\n3 4 5 9 0.25 2 1 1 1\n");
        let d = read_particles(&b, ParticleFormat::Ply).unwrap();
        assert_eq!(d.positions, vec![DVec3::new(0.0, 1.0, 2.0), DVec3::new(3.0, 4.0, 5.0)]);
        assert_eq!(d.ids, Some(vec![7, 9]));
        assert_eq!(d.radius, Some(vec![0.5, 0.25]));
        assert_eq!(d.strength, Some(vec![1.0, 2.0]));
        assert_eq!(d.rest, Some(vec![DVec3::ZERO, DVec3::ONE]));
    }

    #[test]
    fn binary_ply_both_endians_agree_with_ascii() {
        let pts = [[0.5f32, -1.25, 3.0], [1e-3, 2.0, -7.5], [4.0, 5.0, 6.0]];
        let props = ["float x", "float y", "float z", "uint id", "uchar flag", "double radius"];
        let mut ascii = ply_header("ascii", 3, &props);
        let mut le = ply_header("binary_little_endian", 3, &props);
        let mut be = ply_header("binary_big_endian", 3, &props);
        for (i, p) in pts.iter().enumerate() {
            let w = p.map(f64::from);
            ascii.extend_from_slice(
                format!("{} {} {} {} 1 {}\n", w[0], w[1], w[2], i * 3, 0.1 * (i + 1) as f64).as_bytes(),
            );
            for c in p {
                le.extend_from_slice(&c.to_le_bytes());
                be.extend_from_slice(&c.to_be_bytes());
            }
            le.extend_from_slice(&((i * 3) as u32).to_le_bytes());
            be.extend_from_slice(&((i * 3) as u32).to_be_bytes());
            le.push(1);
            be.push(1);
            le.extend_from_slice(&(0.1 * (i + 1) as f64).to_le_bytes());
            be.extend_from_slice(&(0.1 * (i + 1) as f64).to_be_bytes());
        }
        let a = read_particles(&ascii, ParticleFormat::Ply).unwrap();
        let l = read_particles(&le, ParticleFormat::Ply).unwrap();
        let b = read_particles(&be, ParticleFormat::Ply).unwrap();
        assert_eq!(a, l);
        assert_eq!(a, b);
        assert_eq!(l.ids, Some(vec![0, 3, 6]));
    }

    #[test]
    fn ply_skips_other_elements_and_list_properties() {
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement meta 1\nproperty list uchar int vals\nelement vertex 1\nproperty float x\nproperty float y\nproperty list uchar float extra\nproperty float z\nend_header\n".to_vec();
        b.push(2);
        b.extend_from_slice(&5i32.to_le_bytes());
        b.extend_from_slice(&6i32.to_le_bytes());
        for v in [1.0f32, 2.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(1);
        b.extend_from_slice(&9.0f32.to_le_bytes());
        b.extend_from_slice(&3.0f32.to_le_bytes());
        let d = read_particles(&b, ParticleFormat::Ply).unwrap();
        assert_eq!(d.positions, vec![DVec3::new(1.0, 2.0, 3.0)]);
    }

    #[test]
    fn bad_ply_files_say_where() {
        let mut b = ply_header("binary_little_endian", 3, &["float x", "float y", "float z"]);
        b.extend_from_slice(&[0u8; 12 * 2 + 5]);
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.contains("truncated") && e.contains("3 vertices") && e.contains("2 whole"), "{e}");
        let mut b = ply_header("ascii", 3, &["float x", "float y", "float z"]);
        b.extend_from_slice(b"0 0 0\n1 1 1\n");
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.contains("truncated") && e.contains("after 2"), "{e}");
        let mut b = ply_header("ascii", 2, &["float x", "float y", "float z"]);
        b.extend_from_slice(b"0 0 0\n1 nan 1\n");
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.starts_with("particle 1 has a non-finite position"), "{e}");
        let mut b = ply_header("ascii", 1, &["float x", "float y", "float z"]);
        b.extend_from_slice(b"0 0 0 4\n");
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.contains("particle 0") && e.contains("more values"), "{e}");
        let b = ply_header("ascii", 1, &["float x", "float y"]);
        assert!(read_particles(&b, ParticleFormat::Ply).unwrap_err().contains("x, y and z"));
        let b = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quux x\nend_header\n".to_vec();
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.starts_with("PLY header line 4: unknown property type `quux`"), "{e}");
        let mut b = ply_header("ascii", 2, &["float x", "float y", "float z", "int id"]);
        b.extend_from_slice(b"0 0 0 5\n1 1 1 5\n");
        let e = read_particles(&b, ParticleFormat::Ply).unwrap_err();
        assert!(e.contains("particles 0 and 1 have the same id 5"), "{e}");
    }

    #[test]
    fn xyz_reads_f32_triples_and_rejects_partial_ones() {
        let mut b = Vec::new();
        for v in [1.0f32, 2.0, 3.0, -4.0, 5.5, 6.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let d = read_particles(&b, ParticleFormat::Xyz).unwrap();
        assert_eq!(d.positions, vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-4.0, 5.5, 6.0)]);
        b.extend_from_slice(&f32::INFINITY.to_le_bytes());
        b.extend_from_slice(&[0; 8]);
        let e = read_particles(&b, ParticleFormat::Xyz).unwrap_err();
        assert!(e.starts_with("particle 2 has a non-finite position"), "{e}");
        b.push(0);
        assert!(read_particles(&b, ParticleFormat::Xyz).unwrap_err().contains("not a multiple of 12"));
    }

    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut h = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn npy_float32_float64_and_fortran_order() {
        let vals = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0];
        let f8: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        let f4: Vec<u8> = vals.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect();
        let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
        let want = vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(4.0, 5.0, 6.0)];
        for b in [
            npy("<f8", false, "(2, 3)", &f8),
            npy("<f4", false, "(2, 3)", &f4),
            npy(">f8", false, "(2, 3)", &be),
        ] {
            assert_eq!(read_particles(&b, ParticleFormat::Npy).unwrap().positions, want);
        }
        // Column-major: the x column, then y, then z.
        let cols: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(
            read_particles(&npy("<f8", true, "(2, 3)", &cols), ParticleFormat::Npy).unwrap().positions,
            want
        );
        let e = read_particles(&npy("<f8", false, "(3, 2)", &f8), ParticleFormat::Npy).unwrap_err();
        assert!(e.contains("(N, 3)"), "{e}");
        let e = read_particles(&npy("<i4", false, "(2, 3)", &f4), ParticleFormat::Npy).unwrap_err();
        assert!(e.contains("dtype is '<i4'"), "{e}");
        let e = read_particles(&npy("<f8", false, "(3, 3)", &f8), ParticleFormat::Npy).unwrap_err();
        assert!(e.contains("truncated") && e.contains("particle 2"), "{e}");
    }
}
