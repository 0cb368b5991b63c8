//! Structured inputs read from bytes: texture tables and small scenes, in JSON, with values
//! drawn from tables of ordinary and extreme numbers. An exhausted input reads as zeros
//! (`Unstructured`'s rule), so every byte string is some scene.

use arbitrary::Unstructured;
use serde_json::{json, Map, Value};

use crate::Limits;

/// Texture trees bigger than this, with every reference expanded, are compiled but not
/// evaluated unless [`Limits::known`]: issue 18's shared sub-tree blow-up.
pub const MAX_EXPANDED_NODES: u64 = 2_000;

/// Numbers that break things: zeros, the ends of the range, integers past `u32`/`i64`, the
/// smallest normal and subnormal values.
const EXTREME: [f64; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    1e-300,
    5e-324,
    2.2250738585072014e-308,
    1e-30,
    1e30,
    1e15,
    4294967295.0,
    4294967296.0,
    9.3e18,
    1e300,
    -1e300,
];

fn pick<T: Copy>(u: &mut Unstructured, items: &[T]) -> T {
    *u.choose(items).unwrap_or(&items[0])
}

fn int(u: &mut Unstructured, lo: i64, hi: i64) -> i64 {
    u.int_in_range(lo..=hi).unwrap_or(lo)
}

/// A number: mostly ordinary (small integers, a few decimals), sometimes extreme.
fn num(u: &mut Unstructured) -> f64 {
    match int(u, 0, 9) {
        0..=3 => int(u, -4, 16) as f64,
        4..=6 => int(u, -1000, 1000) as f64 / 100.0,
        7 => pick(u, &EXTREME),
        8 => {
            let x: f64 = u.arbitrary().unwrap_or(0.0);
            if x.is_finite() {
                x
            } else {
                1.0
            }
        }
        _ => 10f64.powi(int(u, -40, 40) as i32),
    }
}

/// A positive number, mostly in range for a parameter. The extremes that make textures NaN
/// (tests/fuzz_regressions.rs in the core: an `fbm` lacunarity or gain whose top octave
/// overflows, a `noise` scale that overflows ordinary points, a subnormal `marble` period)
/// only with [`Limits::known`].
fn pos(u: &mut Unstructured, limits: Limits) -> f64 {
    match int(u, 0, 7) {
        0 if limits.known => num(u),
        0 => num(u).abs().clamp(1e-30, 1e15),
        1 if limits.known => pick(u, &[1e-300, 1e-30, 1e30, 1e300, 5e-324]),
        1 => pick(u, &[1e-30, 1e-6, 1e6, 1e15]),
        _ => int(u, 1, 400) as f64 / 40.0,
    }
}

/// A texture-space coordinate to evaluate at.
pub fn coord(u: &mut Unstructured) -> f64 {
    match int(u, 0, 3) {
        0 => pick(u, &EXTREME),
        _ => int(u, -4000, 4000) as f64 / 64.0,
    }
}

fn vec3(u: &mut Unstructured, f: fn(&mut Unstructured) -> f64) -> Value {
    json!([f(u), f(u), f(u)])
}

fn color(u: &mut Unstructured) -> Value {
    match int(u, 0, 5) {
        0 => json!(pick(u, &["#ff0000", "#00ff7f", "#000000", "#ffffff", "#fff", "red", "#gg0000"])),
        1 => json!([num(u), num(u), num(u)]),
        _ => json!([int(u, 0, 8) as f64 / 8.0, int(u, 0, 8) as f64 / 8.0, int(u, 0, 8) as f64 / 8.0]),
    }
}

fn colors(u: &mut Unstructured) -> Value {
    let n = int(u, 0, 5);
    Value::Array((0..n).map(|_| color(u)).collect())
}

/// A texture slot: a name (of one of `names`, or unknown), an inline node, or a number.
fn slot(u: &mut Unstructured, names: usize, depth: u32, budget: &mut u32, limits: Limits) -> Value {
    match int(u, 0, 4) {
        0 | 1 if names > 0 => json!(format!("t{}", int(u, 0, names as i64))),
        2 => json!(num(u)),
        _ => node(u, names, depth + 1, budget, limits),
    }
}

const KINDS: [&str; 17] = [
    "solid",
    "stripes",
    "checks",
    "rings",
    "onion",
    "marble",
    "granite",
    "cells",
    "ramp",
    "noise",
    "fbm",
    "turbulence",
    "constant",
    "coordinate",
    "mix",
    "layers",
    "transform",
];

/// One node (a table with its `type`) of depth at most 4 and at most `budget` nodes in all.
fn node(u: &mut Unstructured, names: usize, depth: u32, budget: &mut u32, limits: Limits) -> Value {
    let pos = |u: &mut Unstructured| pos(u, limits);
    *budget = budget.saturating_sub(1);
    let leaf = depth >= 4 || *budget == 0;
    let kind = if leaf { pick(u, &KINDS[..14]) } else { pick(u, &KINDS) };
    let mut m = Map::new();
    m.insert("type".into(), json!(kind));
    let set = |m: &mut Map<String, Value>, k: &str, v: Value| {
        m.insert(k.to_string(), v);
    };
    // Each parameter present or not by one byte, so that mutation can toggle it.
    let has = |u: &mut Unstructured| u.ratio(2, 3).unwrap_or(false);
    let axis = |u: &mut Unstructured, m: &mut Map<String, Value>| match int(u, 0, 3) {
        0 => {}
        1 => {
            m.insert("direction".into(), vec3(u, num));
        }
        _ => {
            m.insert("axis".into(), json!(pick(u, &["f", "h", "c", "x"])));
        }
    };
    let scale = |u: &mut Unstructured| {
        if u.ratio(1, 3).unwrap_or(false) {
            json!([pos(u), pos(u), pos(u)])
        } else {
            json!(pos(u))
        }
    };
    match kind {
        "solid" => {
            if has(u) {
                set(&mut m, "color", color(u));
            }
        }
        "stripes" | "rings" | "onion" | "marble" => {
            if kind != "onion" {
                axis(u, &mut m);
            }
            if has(u) {
                set(&mut m, "period", json!(pos(u)));
            }
            if has(u) {
                set(&mut m, "colors", colors(u));
            }
            if kind != "marble" && has(u) {
                set(&mut m, "width", json!(pos(u) / 8.0));
            }
            if kind == "rings" || kind == "marble" {
                if has(u) {
                    set(&mut m, "amount", json!(pos(u)));
                }
                if has(u) {
                    set(&mut m, "scale", scale(u));
                }
                if has(u) {
                    set(&mut m, "octaves", json!(int(u, 0, 17)));
                }
            }
        }
        "checks" => {
            if has(u) {
                set(&mut m, "size", json!(pos(u)));
            }
            if has(u) {
                set(&mut m, "colors", json!([color(u), color(u)]));
            }
            if has(u) {
                set(&mut m, "width", json!(pos(u) / 8.0));
            }
        }
        "granite" => {
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
            if has(u) {
                set(&mut m, "octaves", json!(int(u, 1, 16)));
            }
            let n = int(u, 1, 4);
            if has(u) {
                set(&mut m, "colors", Value::Array((0..n).map(|_| color(u)).collect()));
            }
            if has(u) {
                let mut t: Vec<f64> = (1..n).map(|_| num(u) / 8.0).collect();
                if u.ratio(3, 4).unwrap_or(false) {
                    t.sort_by(f64::total_cmp);
                }
                set(&mut m, "thresholds", json!(t));
            }
            if has(u) {
                set(&mut m, "width", json!(pos(u) / 8.0));
            }
        }
        "cells" => {
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
            if has(u) {
                set(&mut m, "jitter", json!(int(u, 0, 4) as f64 / 4.0));
            }
            if has(u) {
                set(&mut m, "output", json!(pick(u, &["id", "f1", "f2", "f2_minus_f1"])));
            }
            if has(u) {
                set(&mut m, "colors", colors(u));
            }
            if has(u) {
                set(&mut m, "mortar", json!(pos(u) / 8.0));
            }
            if has(u) {
                set(&mut m, "mortar_color", color(u));
            }
            if has(u) {
                set(&mut m, "width", json!(pos(u) / 8.0));
            }
            if has(u) {
                set(&mut m, "seed", json!(pick(u, &[0u64, 1, 7, 4294967295, 4294967296])));
            }
        }
        "ramp" => {
            if has(u) {
                set(&mut m, "input", slot(u, names, depth, budget, limits));
            }
            let n = int(u, 0, 4);
            let mut t = 0.0;
            let stops: Vec<Value> = (0..n)
                .map(|_| {
                    t += int(u, -1, 4) as f64 / 4.0;
                    json!([t, color(u)])
                })
                .collect();
            set(&mut m, "stops", Value::Array(stops));
        }
        "noise" => {
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
        }
        "fbm" | "turbulence" => {
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
            if has(u) {
                set(&mut m, "octaves", json!(int(u, 1, 16)));
            }
            if has(u) {
                set(&mut m, "lacunarity", json!(pos(u)));
            }
            if has(u) {
                set(&mut m, "gain", json!(pos(u)));
            }
        }
        "constant" => {
            if has(u) {
                set(&mut m, "value", json!(num(u)));
            }
        }
        "coordinate" => {
            axis(u, &mut m);
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
        }
        "mix" => {
            set(&mut m, "a", slot(u, names, depth, budget, limits));
            set(&mut m, "b", slot(u, names, depth, budget, limits));
            if has(u) {
                set(&mut m, "by", slot(u, names, depth, budget, limits));
            }
        }
        "layers" => {
            let n = int(u, 0, 3);
            let stack: Vec<Value> = (0..n)
                .map(|_| {
                    let mut l = Map::new();
                    l.insert("texture".into(), slot(u, names, depth, budget, limits));
                    if u.ratio(1, 2).unwrap_or(false) {
                        l.insert("opacity".into(), slot(u, names, depth, budget, limits));
                    }
                    Value::Object(l)
                })
                .collect();
            set(&mut m, "stack", Value::Array(stack));
        }
        _ => {
            // transform
            set(&mut m, "texture", slot(u, names, depth, budget, limits));
            if has(u) {
                set(&mut m, "scale", scale(u));
            }
            if has(u) {
                set(&mut m, "rotation", vec3(u, num));
            }
            if has(u) {
                set(&mut m, "offset", vec3(u, num));
            }
        }
    }
    Value::Object(m)
}

/// A `textures` table of one to five named trees `t0`, `t1`, … that may refer to each other
/// (cycles included), and a surface colour slot.
pub fn textures(u: &mut Unstructured, limits: Limits) -> (Map<String, Value>, Value) {
    let names = int(u, 1, 5) as usize;
    let mut table = Map::new();
    for i in 0..names {
        let mut budget = if limits.known { 40 } else { 10 };
        table.insert(format!("t{i}"), node(u, names, 0, &mut budget, limits));
    }
    let mut budget = 4;
    let surface = slot(u, names, 2, &mut budget, limits);
    (table, surface)
}

/// How many nodes the trees of `table` have with every reference expanded (saturating; a
/// cycle counts as one node, since compiling refuses it).
#[must_use]
pub fn expanded_size(table: &Map<String, Value>) -> u64 {
    fn size(v: &Value, table: &Map<String, Value>, stack: &mut Vec<String>) -> u64 {
        match v {
            Value::String(name) => match table.get(name) {
                Some(def) if !stack.contains(name) && stack.len() < 64 => {
                    stack.push(name.clone());
                    let n = size(def, table, stack);
                    stack.pop();
                    n
                }
                _ => 1,
            },
            Value::Object(m) => {
                1 + m
                    .iter()
                    .filter(|(k, _)| *k != "type")
                    .map(|(_, v)| size(v, table, stack))
                    .fold(0, u64::saturating_add)
            }
            Value::Array(a) => a.iter().map(|v| size(v, table, stack)).fold(0, u64::saturating_add),
            _ => 0,
        }
    }
    let mut stack = Vec::new();
    table.keys().map(|k| size(&Value::String(k.clone()), table, &mut stack)).fold(0, u64::saturating_add)
}

/// A scale for a scene's lengths: 10^k, mostly near 1, within 1e-30 … 1e30 (the range issue 18's
/// numeric-range rule is tested over); up to 1e307 with [`Limits::known`].
fn magnitude(u: &mut Unstructured, limits: Limits) -> f64 {
    let exps: &[i32] = if limits.moderate {
        &[0, 0, 0, -6, -3, 3, 6]
    } else if limits.known {
        &[0, 0, 0, -30, -12, 3, 12, 30, 100, 154, 160, 300, 307]
    } else {
        &[0, 0, 0, 0, -30, -12, -6, -3, 3, 6, 12, 20, 30]
    };
    10f64.powi(pick(u, exps))
}

/// A number for a key's length fields, at scale `s`; subnormal ones only with
/// [`Limits::known`] (a subnormal radius far from the origin panics in the camera).
fn length(u: &mut Unstructured, s: f64, limits: Limits) -> f64 {
    match int(u, 0, 7) {
        0 if limits.known => pick(u, &[1e-300, 5e-324, 1e-12, 1e12]) * s.min(1.0),
        0 => pick(u, &[1e-12, 1e-6, 1e6, 1e12]) * s,
        1 => pick(u, &[0.0, -1.0]),
        _ => int(u, 1, 64) as f64 / 16.0 * s,
    }
}

/// `fhc` expressions: affine, not affine, time-dependent, and (with [`Limits::known`]) ones
/// that give NaN or infinity on part of the surface.
fn fhc_expr(u: &mut Unstructured, limits: Limits) -> &'static str {
    const ORDINARY: [&str; 10] =
        ["x", "y", "z", "y - R", "2*x + 0.5*z", "sin(3*x)", "x*1e10", "floor(y)", "t + z", "x^3"];
    const NAN: [&str; 5] = ["sqrt(y)", "y/0", "ln(0)", "asin(2*y)", "1e308*x*1e308"];
    if limits.known && u.ratio(1, 4).unwrap_or(false) {
        pick(u, &NAN)
    } else {
        pick(u, &ORDINARY)
    }
}

/// A small scene: one to three keys at one magnitude, a camera sometimes, lights sometimes,
/// textures and a surface sometimes, and a tiny image for either renderer.
pub fn scene(u: &mut Unstructured, limits: Limits) -> Value {
    let s = magnitude(u, limits);
    // Far from the origin: in units of `s` (the camera panics where a key's position is some
    // 1e24 times its radius; `known` only), or absolute with `known`.
    let far = if u.ratio(1, 4).unwrap_or(false) { pick(u, &[2045.0, 2049.0, 1e6, 1e15, 1e16]) } else { 0.0 };
    let far = if limits.known {
        far
    } else if limits.moderate {
        0.0
    } else {
        far * s
    };
    let cap = |x: f64| if limits.known { x } else { x.clamp(-1e32, 1e32) };
    let s = if limits.moderate { s.clamp(1e-6, 1e6) } else { s };
    let mut doc = Map::new();
    if u.ratio(1, 3).unwrap_or(false) {
        doc.insert("magic".into(), json!(pick(u, &[0.5, 0.1, 1.0, 1e-6, 10.0, 0.999, 1e-300])));
    }
    let kernels = ["wyvill", "blinn", "metaball", "soft", "povray"];
    if u.ratio(1, 3).unwrap_or(false) {
        doc.insert("kernel".into(), json!(pick(u, &kernels)));
    }
    if u.ratio(1, 4).unwrap_or(false) {
        doc.insert("texture_space".into(), json!(pick(u, &["keys", "world", "centroid"])));
    }
    let n = int(u, 1, 3);
    let keys: Vec<Value> = (0..n)
        .map(|_| {
            let mut k = Map::new();
            let p = [0, 1, 2].map(|_| cap(far + int(u, -8, 8) as f64 / 4.0 * s));
            k.insert("position".into(), json!(p));
            k.insert("radius".into(), json!(cap(length(u, s, limits))));
            if u.ratio(1, 3).unwrap_or(false) {
                // ±1e30 with large axes makes the polygonizer's bound search take minutes before
                // it refuses (tests/fuzz_regressions.rs in the core): only with `known`.
                let n = if limits.known { 8 } else { 6 };
                k.insert(
                    "strength".into(),
                    json!(pick(u, &[1.0, -1.0, 0.5, 2.0, 0.0, 1e-300, 1e30, -1e30][..n])),
                );
            }
            if u.ratio(1, 3).unwrap_or(false) {
                k.insert("rotation".into(), vec3(u, num));
            }
            if u.ratio(1, 3).unwrap_or(false) {
                let spread: &[f64] = if limits.moderate {
                    &[1.0, 1.0, 1e-3, 1e3]
                } else {
                    &[1.0, 1.0, 1e-6, 1e6, 1e30, 1e300]
                };
                let a = [0, 1, 2].map(|_| cap(length(u, 1.0, limits) * pick(u, spread)));
                k.insert("axes".into(), json!(a));
            }
            if u.ratio(1, 4).unwrap_or(false) {
                k.insert("shape".into(), json!("segment"));
                k.insert("length".into(), json!(cap(length(u, s, limits))));
            }
            if u.ratio(1, 4).unwrap_or(false) {
                k.insert("kernel".into(), json!(pick(u, &kernels)));
            }
            if u.ratio(1, 3).unwrap_or(false) {
                k.insert(
                    "fhc".into(),
                    json!([fhc_expr(u, limits), fhc_expr(u, limits), fhc_expr(u, limits)]),
                );
            }
            Value::Object(k)
        })
        .collect();
    doc.insert("key".into(), Value::Array(keys));
    // A camera of its own (the smoke run frames the surface instead: a camera inside a large
    // surface makes the polygonizer take seconds to refuse, tests/fuzz_regressions.rs).
    if !limits.moderate && u.ratio(1, 3).unwrap_or(false) {
        let mut c = Map::new();
        let p = [0, 1, 2].map(|_| cap(int(u, -8, 8) as f64 * s));
        c.insert("position".into(), json!(p));
        if u.ratio(1, 2).unwrap_or(false) {
            let l = [0, 1, 2].map(|_| cap(int(u, -2, 2) as f64 * s));
            c.insert("look_at".into(), json!(l));
        }
        if u.ratio(1, 3).unwrap_or(false) {
            c.insert("up".into(), json!([int(u, -1, 1), int(u, -1, 1), int(u, -1, 1)]));
        }
        if u.ratio(1, 3).unwrap_or(false) {
            c.insert("projection".into(), json!("orthographic"));
            c.insert("height".into(), json!(cap(length(u, s, limits))));
        } else if u.ratio(1, 2).unwrap_or(false) {
            c.insert("fov".into(), json!(pick(u, &[35.0, 1e-6, 179.9, 180.0, 90.0, 1.0])));
        }
        doc.insert("camera".into(), Value::Object(c));
    }
    if u.ratio(1, 4).unwrap_or(false) {
        let n = int(u, 0, 2);
        let lights: Vec<Value> = (0..n)
            .map(|_| {
                if u.ratio(1, 2).unwrap_or(false) {
                    json!({"type": "point", "position": [cap(num(u) * s), cap(num(u) * s), cap(num(u) * s)], "intensity": num(u)})
                } else {
                    json!({"direction": vec3(u, num), "color": color(u)})
                }
            })
            .collect();
        doc.insert("light".into(), Value::Array(lights));
    }
    let renderer = if u.ratio(1, 2).unwrap_or(false) { "raytrace" } else { "raster" };
    let mut surface = Map::new();
    if u.ratio(1, 2).unwrap_or(false) {
        let (table, color) = textures(u, limits);
        let small = limits.known || expanded_size(&table) <= MAX_EXPANDED_NODES / 10;
        if small {
            doc.insert("textures".into(), Value::Object(table));
            surface.insert("color".into(), color);
            if u.ratio(1, 3).unwrap_or(false) {
                surface.insert("bump".into(), json!({"texture": "t0", "strength": num(u)}));
            }
        }
    }
    if u.ratio(1, 4).unwrap_or(false) {
        surface.insert("blend".into(), json!(pick(u, &["coordinates", "colours"])));
    }
    if renderer == "raster" && u.ratio(1, 4).unwrap_or(false) {
        surface.insert("texture_at".into(), json!(pick(u, &["pixel", "vertex"])));
    }
    if !surface.is_empty() {
        doc.insert("surface".into(), Value::Object(surface));
    }
    let mut r = Map::new();
    r.insert("width".into(), json!(int(u, 1, 8)));
    r.insert("height".into(), json!(int(u, 1, 6)));
    r.insert("samples".into(), json!(pick(u, &[1, 1, 4])));
    r.insert("renderer".into(), json!(renderer));
    if renderer == "raytrace" {
        if u.ratio(1, 3).unwrap_or(false) {
            r.insert("shadows".into(), json!(true));
        }
        if u.ratio(1, 4).unwrap_or(false) {
            r.insert("aa_threshold".into(), json!(pick(u, &[0.0, 0.1, 1e30])));
        }
    } else if u.ratio(1, 5).unwrap_or(false) {
        r.insert("cell".into(), json!(cap(length(u, s, limits))));
    }
    if u.ratio(1, 4).unwrap_or(false) {
        r.insert("texture_filter".into(), json!(pick(u, &["box", "none"])));
    }
    doc.insert("render".into(), Value::Object(r));
    Value::Object(doc)
}
