//! Unit tests and property tests of `fhc` expressions: values, precedence, every error class
//! with its column, folding, affine analysis, and inputs that must never panic.

use std::f64::consts::{E, PI};

use proptest::prelude::*;

use super::ops::{BinOp, UnOp};
use super::vm::Op;
use super::*;

fn parse(src: &str) -> Expr {
    Expr::parse(src, &[]).unwrap_or_else(|e| panic!("{src:?}: {e}"))
}

fn ev(src: &str, p: [f64; 3]) -> f64 {
    parse(src).eval(p)
}

fn err(src: &str) -> ExprError {
    err_with(src, &[])
}

fn err_with(src: &str, constants: &[(&str, f64)]) -> ExprError {
    match Expr::parse(src, constants) {
        Ok(e) => panic!("{src:?} should not parse, got {e:?}"),
        Err(e) => e,
    }
}

/// Asserts the error's column, underline length and a message substring.
fn check_err(src: &str, column: usize, len: usize, needle: &str) {
    let e = err(src);
    assert_eq!((e.column, e.len), (column, len), "{src:?}: {e}");
    assert!(e.message.contains(needle), "{src:?}: {:?} lacks {needle:?}", e.message);
}

const P: [f64; 3] = [3.0, -2.0, 0.5];

#[test]
fn precedence_and_associativity() {
    let table: &[(&str, f64)] = &[
        ("1 + 2 * 3", 7.0),
        ("(1 + 2) * 3", 9.0),
        ("10 - 4 - 3", 3.0),
        ("64 / 4 / 2", 8.0),
        ("2 ^ 3 ^ 2", 512.0),
        ("(2 ^ 3) ^ 2", 64.0),
        ("-2 ^ 2", -4.0),
        ("(-2) ^ 2", 4.0),
        ("2 ^ -1", 0.5),
        ("-x ^ 2", -9.0),
        ("1 + 2 * 3 ^ 2", 19.0),
        ("7 % 4 * 2", 6.0),
        ("2 * 7 % 4", 2.0),
        ("-5 % 3", 1.0),
        ("5 % -3", -1.0),
        ("-5 % -3", -2.0),
        ("5.5 % 2", 1.5),
        ("--x", 3.0),
        ("-+-x", 3.0),
        ("+x", 3.0),
        ("x - -y", 1.0),
        ("x * -y", 6.0),
        ("-x * y", 6.0),
        ("2 * -3 ^ 2", -18.0),
        ("x - y - z", 4.5),
        ("x / y / z", -3.0),
        ("1e-3 * 1000", 1.0),
        (".5 + .5", 1.0),
        ("2.5E+4", 25000.0),
        ("1.", 1.0),
        ("3e2", 300.0),
        (" \t( x )\n", 3.0),
        ("pi", PI),
        ("tau / 2", PI),
        ("e", E),
        ("ln(e)", 1.0),
        ("x*y*z", -3.0),
        ("((((x))))", 3.0),
        ("-(x + y)", -1.0),
        ("x^2^0.5", 3.0_f64.powf(2.0_f64.powf(0.5))),
    ];
    for &(src, want) in table {
        let got = ev(src, P);
        assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{src}: {got} != {want}");
    }
}

type Unary = fn(f64) -> f64;
type Binary = fn(f64, f64) -> f64;

#[test]
fn functions_match_std() {
    let inputs = [-2.5, -1.0, -0.3, 0.0, 0.4, 1.0, 2.5, 7.25];
    let unary: &[(&str, Unary)] = &[
        ("sin", f64::sin),
        ("cos", f64::cos),
        ("tan", f64::tan),
        ("asin", f64::asin),
        ("acos", f64::acos),
        ("atan", f64::atan),
        ("sinh", f64::sinh),
        ("cosh", f64::cosh),
        ("tanh", f64::tanh),
        ("exp", f64::exp),
        ("ln", f64::ln),
        ("log", f64::ln),
        ("log2", f64::log2),
        ("log10", f64::log10),
        ("sqrt", f64::sqrt),
        ("cbrt", f64::cbrt),
        ("abs", f64::abs),
        ("sign", |v| if v == 0.0 { 0.0 } else { v.signum() }),
        ("floor", f64::floor),
        ("ceil", f64::ceil),
        ("round", f64::round),
        ("fract", |v| v - v.floor()),
    ];
    for &(name, f) in unary {
        let e = parse(&format!("{name}(x)"));
        for &v in &inputs {
            let (got, want) = (e.eval([v, 0.0, 0.0]), f(v));
            assert!(got.to_bits() == want.to_bits(), "{name}({v}): {got} != {want}");
            // The folded constant agrees with the evaluated one.
            let folded = ev(&format!("{name}({v})"), [0.0; 3]);
            assert!(folded.to_bits() == want.to_bits(), "folded {name}({v})");
        }
    }
    let binary: &[(&str, Binary)] = &[
        ("atan2", f64::atan2),
        ("pow", f64::powf),
        ("min", f64::min),
        ("max", f64::max),
        ("mod", |a, b| a - b * (a / b).floor()),
        ("step", |e, v| if v < e { 0.0 } else { 1.0 }),
        ("hypot", f64::hypot),
    ];
    for &(name, f) in binary {
        let e = parse(&format!("{name}(x, y)"));
        for &a in &inputs {
            for &b in &inputs {
                let (got, want) = (e.eval([a, b, 0.0]), f(a, b));
                let same = got.to_bits() == want.to_bits()
                    || (got.is_nan() && want.is_nan())
                    || (got - want).abs() <= 1e-12;
                assert!(same, "{name}({a}, {b}): {got} != {want}");
            }
        }
    }
    let clamp = parse("clamp(x, y, z)");
    assert_eq!(clamp.eval([5.0, 0.0, 1.0]), 1.0);
    assert_eq!(clamp.eval([-5.0, 0.0, 1.0]), 0.0);
    assert_eq!(clamp.eval([0.25, 0.0, 1.0]), 0.25);
    // lo > hi must not panic (f64::clamp would).
    assert_eq!(clamp.eval([0.5, 1.0, 0.0]), 0.0);
    let mix = parse("mix(x, y, z)");
    assert_eq!(mix.eval([2.0, 6.0, 0.25]), 3.0);
    assert_eq!(mix.eval([2.0, 6.0, 0.0]), 2.0);
    assert_eq!(mix.eval([2.0, 6.0, 1.0]), 6.0);
    let ss = parse("smoothstep(0, 2, x)");
    assert_eq!(ss.eval([-1.0, 0.0, 0.0]), 0.0);
    assert_eq!(ss.eval([1.0, 0.0, 0.0]), 0.5);
    assert_eq!(ss.eval([3.0, 0.0, 0.0]), 1.0);
    assert_eq!(ss.eval([0.5, 0.0, 0.0]), 0.25 * 0.25 * 2.5);
    assert_eq!(ev("min(3, x, -1, y)", P), -2.0);
    assert_eq!(ev("max(z, x, y)", P), 3.0);
    assert_eq!(ev("x ^ 2", [-1.5, 0.0, 0.0]), 2.25);
    assert!(ev("sqrt(-1)", P).is_nan());
    assert_eq!(ev("1 / 0", P), f64::INFINITY);
    assert_eq!(ev("sign(0)", P), 0.0);
}

#[test]
fn error_classes() {
    // (source, column, len, message substring)
    let table: &[(&str, usize, usize, &str)] = &[
        ("", 1, 1, "expected an expression, e.g. `x` or `y - 1.5`"),
        ("   ", 1, 1, "expected an expression"),
        ("x # y", 3, 1, "unexpected character `#`"),
        ("x + é", 5, 1, "unexpected character `é`"),
        ("x = 1", 3, 1, "step(edge, x)"),
        ("sn", 1, 2, "unknown name `sn`; did you mean `sin`?"),
        ("2 * X", 5, 1, "did you mean `x`?"),
        ("foo + 1", 1, 3, "variables x, y, z, the constants pi, tau, e"),
        ("sine(x)", 1, 4, "unknown function `sine`; did you mean `sin`?"),
        ("wobble(x)", 1, 6, "Available functions: sin, cos"),
        ("x + sin", 5, 3, "`sin` is a function; call it with parentheses"),
        ("x(2)", 1, 1, "`x` is a variable, not a function"),
        ("pi(2)", 1, 2, "`pi` is a constant, not a function"),
        ("atan2(x)", 1, 8, "`atan2` takes 2 arguments"),
        ("sin(x, y)", 1, 9, "`sin` takes 1 argument, as in `sin(x)`, but 2 were given"),
        ("1 + sin()", 5, 5, "but none were given"),
        ("clamp(x, 1)", 1, 11, "takes 3 arguments"),
        ("min(x)", 1, 6, "at least 2 arguments"),
        ("(x + 1", 1, 1, "unclosed `(`"),
        ("2*(x + (y - 1)", 3, 1, "unclosed `(`"),
        ("sin(x", 4, 1, "unclosed `(`"),
        ("x + 1)", 6, 1, "unmatched `)`"),
        ("(x 1)", 4, 1, "expected an operator or `)` to close the `(` at column 1"),
        ("sin(x y)", 7, 1, "expected `,`, `)` or an operator"),
        ("()", 2, 1, "empty parentheses"),
        ("x y", 3, 1, "expected an operator or end of expression, found `y`"),
        ("x, y", 2, 1, "expected an operator or end of expression"),
        ("1.2.3", 1, 5, "invalid number `1.2.3`"),
        ("2x", 1, 2, "write `2*x`"),
        ("x + 1e", 5, 2, "invalid number `1e`"),
        ("1e+", 1, 2, "invalid number"),
        (". + x", 1, 1, "invalid number `.`"),
        ("1e999", 1, 5, "too large"),
        ("x +", 3, 1, "missing operand after `+`"),
        ("* y", 1, 1, "missing operand"),
        ("x * / y", 5, 1, "missing operand after `*`"),
        ("sin(x,)", 7, 1, "missing operand after `,`"),
        ("x ** 2", 4, 1, "use `^` for powers"),
        ("x ^", 3, 1, "missing operand after `^`"),
        ("(", 1, 1, "missing operand after `(`"),
        // Columns count chars, not bytes.
        ("ééé", 1, 1, "unexpected character"),
        ("é + q", 1, 1, "unexpected character"),
        ("\u{2212}x", 1, 1, "ASCII minus"),
        ("x + 1 + qq", 9, 2, "unknown name `qq`"),
    ];
    for &(src, column, len, needle) in table {
        check_err(src, column, len, needle);
    }
    // Non-ASCII before the error shifts the column by chars.
    let e = err_with("R·x", &[("R", 1.0)]);
    assert_eq!(e.column, 2);
    // Display includes the column.
    assert_eq!(err("x +").to_string(), format!("{} (at column 3 of the expression)", err("x +").message));
}

#[test]
fn unknown_names_suggest_caller_constants() {
    let e = err_with("2 * Rr", &[("R", 1.5)]);
    assert!(e.message.contains("did you mean `R`?"), "{e}");
    assert!(e.message.contains("pi, tau, e, R"), "{e}");
    let e = err("q");
    assert!(!e.message.contains("did you mean"), "{e}");
    assert_eq!(Expr::parse("y - R", &[("R", 1.5)]).unwrap().eval(P), -3.5);
}

#[test]
fn caller_constants_must_not_shadow() {
    for bad in ["x", "pi", "e", "sin", "2a", "", "a b"] {
        let e = err_with("1", &[(bad, 1.0)]);
        assert_eq!((e.column, e.len), (1, 1), "{bad:?}");
        assert!(e.message.contains("constant"), "{bad:?}: {e}");
    }
    let e = err_with("1", &[("R", 1.0), ("R", 2.0)]);
    assert!(e.message.contains("twice"), "{e}");
    // Case-sensitive: `PI` and `X` are fine names.
    let e = Expr::parse("PI + X", &[("PI", 1.0), ("X", 2.0)]).unwrap();
    assert_eq!(e.eval(P), 3.0);
}

#[test]
fn limits_are_errors_not_overflows() {
    let ok = format!("{}x{}", "(".repeat(MAX_EXPR_DEPTH), ")".repeat(MAX_EXPR_DEPTH));
    assert_eq!(ev(&ok, P), 3.0);
    let deep = format!("{}x{}", "(".repeat(MAX_EXPR_DEPTH + 1), ")".repeat(MAX_EXPR_DEPTH + 1));
    check_err(&deep, MAX_EXPR_DEPTH + 1, 1, "nested too deeply");
    let calls = format!("{}x{}", "sin(".repeat(300), ")".repeat(300));
    assert!(err(&calls).message.contains("nested too deeply"));
    let powers = format!("{}x", "x^".repeat(2000));
    assert!(err(&powers).message.contains("nested too deeply"));
    let long = format!("{}x", "x+".repeat(5000));
    check_err(&long, MAX_EXPR_CHARS + 1, 1, "too long");
    // Long but flat inputs are fine and evaluate without deep recursion.
    let sum = format!("{}x", "x+".repeat(4999));
    assert_eq!(ev(&sum, P), 15000.0);
    assert_eq!(parse(&sum).as_affine().unwrap().coeffs, [5000.0, 0.0, 0.0]);
    let signs = format!("{}x", "-".repeat(9998));
    assert_eq!(ev(&signs, P), 3.0);
    let prod = format!("{}1", "sin(x)*".repeat(1400));
    assert!(ev(&prod, P).is_finite());
    // Worst-case stack use at the nesting limit still fits.
    let wide = format!("{}x{}", "x*y + x*y*clamp(x*y, x*y, x*y + x*y*".repeat(255), ")".repeat(255));
    let wide = parse(&wide);
    assert!(wide.max_stack > 256 && wide.max_stack <= STACK_LIMIT);
    assert!(wide.eval(P).is_finite());
}

#[test]
fn affine_detection() {
    let affine: &[(&str, [f64; 3], f64)] = &[
        ("2*(x - 1) + y/4", [2.0, 0.25, 0.0], -2.0),
        ("2*(x - 1) + y/4 + pi", [2.0, 0.25, 0.0], -2.0 + PI),
        ("-(z)", [0.0, 0.0, -1.0], 0.0),
        ("x*2*3", [6.0, 0.0, 0.0], 0.0),
        ("(x+y)*0.5", [0.5, 0.5, 0.0], 0.0),
        ("sin(0)*x", [0.0, 0.0, 0.0], 0.0),
        ("sin(pi/2)*x", [1.0, 0.0, 0.0], 0.0),
        ("x", [1.0, 0.0, 0.0], 0.0),
        ("y - 1.5", [0.0, 1.0, 0.0], -1.5),
        ("3", [0.0, 0.0, 0.0], 3.0),
        ("x^1", [1.0, 0.0, 0.0], 0.0),
        ("pow(y, 1)", [0.0, 1.0, 0.0], 0.0),
        ("z^0 + x", [1.0, 0.0, 0.0], 1.0),
        ("(x - x)*y + z", [0.0, 0.0, 1.0], 0.0),
        ("x / (2 + 2)", [0.25, 0.0, 0.0], 0.0),
        ("mix(x, y, 0.25)", [0.75, 0.25, 0.0], 0.0),
        ("-(-(x)) - 2*-y", [1.0, 2.0, 0.0], 0.0),
        ("x*cos(0) + z*2^3", [1.0, 0.0, 8.0], 0.0),
        ("+x - 0", [1.0, 0.0, 0.0], 0.0),
        ("1*z + sqrt(4)", [0.0, 0.0, 1.0], 2.0),
    ];
    for &(src, coeffs, offset) in affine {
        let a = parse(src).as_affine();
        assert_eq!(a, Some(Affine { coeffs, offset }), "{src}");
        let a = a.unwrap();
        for p in [P, [0.0; 3], [-1.25, 4.0, 9.5]] {
            let (want, got) = (ev(src, p), a.eval(p));
            assert!((want - got).abs() < 1e-12, "{src} at {p:?}: {want} vs {got}");
        }
    }
    for src in [
        "x*y",
        "sin(x)",
        "x^2",
        "1/x",
        "abs(x)",
        "x % 2",
        "x^y",
        "exp(x)",
        "min(x, 1)",
        "x/0",
        "x*1e308*10",
        "sqrt(-1)",
        "sqrt(-1)*x",
        "mix(x, y, z)",
        "(x+1)^2 - x^2",
        "clamp(x, 0, 1)",
        "step(0, x)",
        "2^x",
    ] {
        assert_eq!(parse(src).as_affine(), None, "{src}");
    }
}

#[test]
fn uses_reports_mentioned_variables() {
    let table: &[(&str, [bool; 3])] = &[
        ("1 + pi", [false; 3]),
        ("x", [true, false, false]),
        ("y - 1.5", [false, true, false]),
        ("2*x + sin(z)", [true, false, true]),
        ("x*y*z", [true; 3]),
        ("z^0", [false, false, true]),
    ];
    for &(src, uses) in table {
        assert_eq!(parse(src).uses(), uses, "{src}");
    }
}

#[test]
fn constants_used_are_the_mentioned_names() {
    let constants = [("R", 1.5), ("t", 0.25)];
    let table: &[(&str, &[&str])] = &[
        ("x + y*z", &[]),
        ("sin(x) + min(y, 2)", &[]),
        ("y - R", &["R"]),
        ("2*pi*t + R*t - t", &["pi", "t", "R"]),
        // Before folding, like `uses`: the term vanishes but `t` is mentioned.
        ("x + 0*t", &["t"]),
        ("e^tau", &["e", "tau"]),
    ];
    for &(src, want) in table {
        let e = Expr::parse(src, &constants).unwrap();
        assert_eq!(e.constants_used(), want, "{src}");
        for name in ["R", "t", "pi", "x", "sin", "q"] {
            assert_eq!(e.uses_constant(name), want.contains(&name), "{src}: {name}");
        }
    }
    let a = Expr::parse("R + t", &constants).unwrap();
    let b = Expr::parse("pi + R", &[("R", 2.0)]).unwrap();
    assert_eq!(Expr::blend(&a, &b, 0.5).constants_used(), ["R", "t", "pi"]);
    assert_eq!(Expr::blend(&b, &b, 0.5).constants_used(), ["pi", "R"]);
}

#[test]
fn every_function_folds_as_it_evaluates_and_is_documented() {
    let doc = super::ops::functions_doc!();
    let inputs = [-2.5, -0.0, 0.0, 0.4, 1.0, 7.25, 1e300];
    for &(name, func, sig) in super::ops::FUNCTIONS {
        assert!(doc.contains(&format!("| `{sig}` |")), "{name} is not documented");
        assert!(sig.starts_with(&format!("{name}(")), "{name}: signature {sig}");
        let arity = match func {
            super::ops::Func::Un(_) => 1,
            super::ops::Func::Bin(_) | super::ops::Func::Many(_) => 2,
            super::ops::Func::Ter(_) => 3,
        };
        let e = parse(&format!("{name}({})", ["x", "y", "z"][..arity].join(", ")));
        for &a in &inputs {
            for &b in &inputs {
                let p = [a, b, 0.5];
                let args: Vec<String> = p[..arity].iter().map(|v| format!("({v:?})")).collect();
                let folded = ev(&format!("{name}({})", args.join(", ")), [0.0; 3]);
                let got = e.eval(p);
                let same = got.to_bits() == folded.to_bits() || (got.is_nan() && folded.is_nan());
                assert!(same, "{name}{p:?}: evaluated {got}, folded {folded}");
            }
        }
    }
}

#[test]
fn folding_shrinks_code() {
    // sin(pi/2) folds to 1 and `1*x` to `x`.
    assert_eq!(parse("sin(pi/2)*x").code, vec![Op::Var(0)]);
    assert_eq!(parse("2*(3+4)*x").code, vec![Op::Var(0), Op::CBin(BinOp::Mul, 14.0)]);
    assert_eq!(parse("sqrt(16) + cos(0)").code, vec![Op::Const(5.0)]);
    assert_eq!(parse("--x").code, vec![Op::Var(0)]);
    assert_eq!(parse("x^2").code, vec![Op::Var(0), Op::Un(UnOp::Square)]);
    let a = parse("2*(x-1)+y/4").as_affine().unwrap();
    assert_eq!(a.coeffs, [2.0, 0.25, 0.0]);
    assert_eq!(a.offset, -2.0);
    assert_eq!(parse("x + y").max_stack, 1);
}

#[test]
fn source_and_display() {
    let e = parse(" 2*x + sin(z) ");
    assert_eq!(e.source(), " 2*x + sin(z) ");
    assert_eq!(e.to_string(), " 2*x + sin(z) ");
    assert_eq!(e, e.clone());
}

fn check_no_panic(src: &str) -> Result<(), TestCaseError> {
    let n = src.chars().count();
    match Expr::parse(src, &[("R", 1.5)]) {
        Ok(e) => {
            for p in [[0.0; 3], P, [1e300, -1e-300, f64::NAN], [f64::INFINITY; 3]] {
                let _ = e.eval(p);
            }
            if let Some(a) = e.as_affine() {
                prop_assert!(a.coeffs.iter().all(|c| c.is_finite()) && a.offset.is_finite());
            }
        }
        Err(e) => {
            prop_assert!(e.len >= 1);
            prop_assert!(e.column >= 1 && e.column <= n + 1, "{e:?} for {n} chars");
            prop_assert!(!e.message.is_empty());
        }
    }
    Ok(())
}

fn token() -> impl Strategy<Value = String> {
    let fixed = prop::sample::select(vec![
        "x",
        "y",
        "z",
        "pi",
        "tau",
        "e",
        "R",
        "sin",
        "atan2",
        "clamp",
        "min",
        "mix",
        "pow",
        "smoothstep",
        "sqrt",
        "q",
        "(",
        "(",
        ")",
        ")",
        ",",
        "+",
        "-",
        "*",
        "/",
        "%",
        "^",
        "0",
        "1",
        "2.5",
        ".5",
        "1e-3",
        "1e308",
        "1e",
        ".",
        "é",
        "**",
        " ",
    ])
    .prop_map(str::to_owned);
    prop_oneof![
        4 => fixed,
        1 => any::<f64>().prop_map(|v| format!("{v}")),
        1 => any::<char>().prop_map(String::from),
    ]
}

/// Strings built from affine pieces with small constants.
fn affine_src() -> impl Strategy<Value = String> {
    let c = prop::sample::select(vec!["0.5", "1", "2", "3", "-2", "pi"]);
    let leaf = prop_oneof![
        prop::sample::select(vec!["x", "y", "z"]).prop_map(str::to_owned),
        c.clone().prop_map(|s| format!("({s})")),
    ];
    leaf.prop_recursive(4, 32, 2, move |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} + {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} - {b})")),
            (inner.clone(), c.clone()).prop_map(|(a, k)| format!("({a}) * {k}")),
            (c.clone(), inner.clone()).prop_map(|(k, a)| format!("{k} * ({a})")),
            (inner.clone(), c.clone()).prop_map(|(a, k)| format!("({a}) / ({k})")),
            inner.clone().prop_map(|a| format!("-({a})")),
        ]
    })
}

/// The identifier scan the scene reader used before [`Expr::uses_constant`], kept as an
/// independent reference for it.
fn mentions(src: &str, name: &str) -> bool {
    let mut rest = src;
    while let Some(i) = rest.find(|c: char| c.is_ascii_alphabetic() || c == '_') {
        let tail = &rest[i..];
        let end = tail.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(tail.len());
        let after_digit = rest[..i].ends_with(|c: char| c.is_ascii_digit() || c == '.');
        if !after_digit && &tail[..end] == name {
            return true;
        }
        rest = &tail[end..];
    }
    false
}

/// Tokens around the name `t`: near misses, numbers with exponents, calls.
fn t_token() -> impl Strategy<Value = String> {
    prop::sample::select(vec![
        "t", "t", "t", "x", "R", "tt", "t_", "_t", "t2", "et", "e", "1e5", "2.5", "1.", ".5", "sin", "min",
        "(", ")", ",", "+", "-", "*", "^", " ",
    ])
    .prop_map(str::to_owned)
}

proptest! {
    #[test]
    fn uses_constant_agrees_with_the_identifier_scan(toks in prop::collection::vec(t_token(), 1..12)) {
        for src in [toks.concat(), toks.join(" ")] {
            if let Ok(e) = Expr::parse(&src, &[("R", 1.5), ("t", 0.0)]) {
                prop_assert_eq!(e.uses_constant("t"), mentions(&src, "t"), "{}", src);
            }
        }
    }

    #[test]
    fn arbitrary_strings_never_panic(src in "\\PC{0,40}") {
        check_no_panic(&src)?;
    }

    #[test]
    fn any_unicode_never_panics(src in any::<String>()) {
        check_no_panic(&src)?;
    }

    #[test]
    fn token_soup_never_panics(toks in prop::collection::vec(token(), 0..40)) {
        check_no_panic(&toks.concat())?;
        check_no_panic(&toks.join(" "))?;
    }

    #[test]
    fn affine_matches_eval(src in affine_src(), p in prop::array::uniform3(-10.0f64..10.0)) {
        let e = Expr::parse(&src, &[]).unwrap();
        let a = e.as_affine();
        prop_assert!(a.is_some(), "{} not affine", src);
        let (want, got) = (e.eval(p), a.unwrap().eval(p));
        prop_assert!((want - got).abs() <= 1e-7 * (1.0 + want.abs()), "{}: {} vs {}", src, want, got);
    }
}
