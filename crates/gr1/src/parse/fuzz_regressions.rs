//! Inputs the fuzz targets of `fuzz/` found (see the README's "Fuzzing"), kept as regression
//! tests: each parses (or fails) as it should, and a parsed spec written back by
//! [`crate::write`] reads again into the same inputs, outputs and text.

use super::{slugsin, structured};
use crate::spec::Spec;

fn names(spec: &Spec, ids: Vec<usize>) -> Vec<String> {
    ids.into_iter()
        .map(|v| spec.variables[v].name.clone())
        .collect()
}

/// Writing `spec` in the layout of `write` and reading it with `read` keeps the inputs, the
/// outputs and every clause's value (on 64 pseudo-random assignments, by variable name); the
/// text is stable from the second writing on.
fn assert_round_trip(
    spec: &Spec,
    write: fn(&Spec) -> String,
    read: fn(&str, &str) -> Result<Spec, crate::ParseError>,
) {
    let text = write(spec);
    let again = read("written", &text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(names(spec, spec.inputs()), names(&again, again.inputs()));
    assert_eq!(names(spec, spec.outputs()), names(&again, again.outputs()));
    let bit = |s: &Spec, v: usize, primed: bool, k: u64| {
        let mut h = k.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ u64::from(primed);
        for b in s.variables[v].name.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        (h >> 29) & 1 == 1
    };
    for section in crate::spec::Section::ALL {
        let (xs, ys) = (spec.section(section), again.section(section));
        assert_eq!(xs.len(), ys.len(), "{section:?}");
        for (x, y) in xs.iter().zip(ys) {
            for k in 0..64 {
                let a = crate::spec::eval(&spec.exprs, x.root, |v, p| bit(spec, v, p, k));
                let b = crate::spec::eval(&again.exprs, y.root, |v, p| bit(&again, v, p, k));
                assert_eq!(a, b, "{section:?}, assignment {k}\n{text}");
            }
        }
    }
    let text2 = write(&again);
    let third = read("written again", &text2).unwrap();
    assert_eq!(write(&third), text2);
}

/// slugsin: names that `.slugsin` allows but the structured format does not (found by the
/// `slugsin` target: the structured round trip was attempted on them).
#[test]
fn slugsin_names_without_a_structured_form() {
    let text = "[INPUT]\nx_INIT]\n0]\ny\n[ENV_INIT]\n0\n";
    let spec = slugsin::parse_str("crash.slugsin", text).unwrap();
    let valid: Vec<bool> = spec
        .variables
        .iter()
        .map(|v| structured::is_valid_name(&v.name))
        .collect();
    assert_eq!(valid, [false, false, true]);
    assert_round_trip(&spec, crate::write::slugsin, slugsin::parse_str);
    // the structured parser rejects such a declaration with its location
    let e = structured::parse_str("s", "[INPUT]\nx_INIT]\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "s:2:1: `x_INIT]` is not a valid variable name (a letter or `_`, then letters, digits, `_`, `@` or `.`; not TRUE/FALSE)"
    );
}

/// slugsin: `[INPUT]` after `[OUTPUT]` interleaves the variables; the writers list inputs,
/// then outputs, which renumbers them but keeps the spec (found by the `slugsin` target).
#[test]
fn alternating_declaration_sections() {
    let text = "[INPUT]\na\n[OUTPUT]\nb\n[INPUT]\nc\n[SYS_TRANS]\n| b' & a c'\n";
    let spec = slugsin::parse_str("crash.slugsin", text).unwrap();
    assert_eq!(names(&spec, spec.inputs()), ["a", "c"]);
    assert_eq!(names(&spec, spec.outputs()), ["b"]);
    assert_round_trip(&spec, crate::write::slugsin, slugsin::parse_str);
    assert_round_trip(&spec, crate::write::structured, structured::parse_str);
    let written = crate::write::slugsin(&spec);
    assert!(
        written.starts_with("[INPUT]\na\nc\n\n[OUTPUT]\nb\n"),
        "{written}"
    );
}

/// structuredslugs: integers, `->` and `<->` over shared subformulas. The Polish lines spell
/// `a -> b` as `| ! a b` and `a <-> b` as `! ^ a b`; the round trip keeps the meaning (found by
/// the `structuredslugs` target, whose comparison had not allowed for that spelling).
#[test]
fn integers_and_implications_round_trip() {
    let text = "[INPUT]\nin1\nin2\n\n[OUTPUT]\nlevel: 3...107\nout\n\n[SYS_TRANS]\n\
                (in1 & in2 & out) -> (level' = level+1)\n\
                (in1 & !in2 & out) -> (level'+1 = level)\n\
                (!in1 & !in2 & !out) -> (level' = level)\n\
                (in1 <-> out') <-> (level' >= 10)\n";
    let spec = structured::parse_str("crash.structuredslugs", text).unwrap();
    assert_eq!(names(&spec, spec.outputs()).len(), 8); // 7 bits of level, then out
    assert_round_trip(&spec, crate::write::slugsin, slugsin::parse_str);
    assert_round_trip(&spec, crate::write::structured, structured::parse_str);
}
