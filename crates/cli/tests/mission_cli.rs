//! `dynabs compile` and `dynabs synth` on the bundled missions, and on bad mission folders.

use gr1::strategy::Strategy;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dynabs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dynabs-mission-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn synth_three_regions_shows_the_fig1a_controller() {
    let out = tmp("synth3");
    let mission = root().join("examples/three-regions");
    let o = dynabs(&["synth", s(&mission), "--out", s(&out)]);
    assert_eq!(
        o.status.code(),
        Some(10),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "REALIZABLE");
    let json = std::fs::read_to_string(out.join("strategy.json")).unwrap();
    let strategy = Strategy::from_json(&json).unwrap();
    let dot = std::fs::read_to_string(out.join("strategy.dot")).unwrap();
    // the DOT names the regions; find the nodes in r2 heading r2
    let stay: Vec<usize> = dot
        .lines()
        .filter(|l| l.contains("\\nin r2, heading r2\""))
        .map(|l| {
            l.trim()
                .trim_start_matches('n')
                .split(' ')
                .next()
                .unwrap()
                .parse()
                .unwrap()
        })
        .collect();
    assert!(!stay.is_empty(), "{dot}");
    // Fig. 1a: staying in r2 — a self-loop there, and nothing leaves those states
    assert!(
        stay.iter()
            .any(|&i| dot.contains(&format!("n{i} -> n{i};"))),
        "{dot}"
    );
    for &i in &stay {
        assert!(strategy.nodes[i]
            .successors
            .iter()
            .all(|t| stay.contains(t)));
    }
    // the robot waits in r1 while a person is there
    assert!(dot.contains("in r1, heading r1; person"), "{dot}");
    assert!(out.join("spec.slugsin").is_file());
}

#[test]
fn compile_inspection_reads_back_realizable() {
    let out = tmp("compile");
    let mission = root().join("examples/inspection");
    let file = out.join("inspection.slugsin");
    let o = dynabs(&["compile", s(&mission), "-o", s(&file)]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = dynabs(&["gr1", s(&file)]);
    assert_eq!(
        o.status.code(),
        Some(10),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let file = out.join("inspection.structuredslugs");
    let o = dynabs(&[
        "compile",
        s(&mission),
        "-o",
        s(&file),
        "--format",
        "structured",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let spec = gr1::parse::parse_file(&file).unwrap();
    // Eight regions: the binary encoding by default, the four defect sensors and three bits
    // of the region as inputs, three bits of the active controller's target as outputs.
    assert_eq!(spec.inputs().len(), 4 + 3);
    assert_eq!(spec.outputs().len(), 3);
    assert!(spec.variable("robot.region@0.0.7").is_some());
}

/// A copy of the three-region mission with one file edited.
fn broken(name: &str, file: &str, from: &str, to: &str) -> PathBuf {
    let d = tmp(name);
    for f in ["mission.toml", "map.toml", "three-regions.spec"] {
        let mut text =
            std::fs::read_to_string(root().join("examples/three-regions").join(f)).unwrap();
        if f == file {
            assert!(text.contains(from), "{from}");
            text = text.replacen(from, to, 1);
        }
        std::fs::write(d.join(f), text).unwrap();
    }
    d
}

fn bad(args: &[&str]) -> String {
    let o = dynabs(args);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn bad_missions_exit_2_with_file_and_line() {
    let d = broken(
        "region",
        "three-regions.spec",
        "always eventually r2",
        "always eventually r4",
    );
    let e = bad(&["synth", s(&d)]);
    assert!(
        e.contains("three-regions.spec:16:21: unknown name `r4`"),
        "{e}"
    );
    let d = broken(
        "sensor",
        "three-regions.spec",
        "next(r1 and person)",
        "next(r1 and persn)",
    );
    let e = bad(&["compile", s(&d), "-o", s(&d.join("x.slugsin"))]);
    assert!(
        e.contains("three-regions.spec:15:")
            && e.contains("unknown name `persn` (did you mean `person`?)"),
        "{e}"
    );
    let d = broken(
        "syntax",
        "three-regions.spec",
        "always eventually not person",
        "always eventually not (person",
    );
    let e = bad(&["synth", s(&d)]);
    assert!(
        e.contains("three-regions.spec:") && e.contains("unclosed `(`"),
        "{e}"
    );
    let d = broken("speed", "mission.toml", "v = 0.5", "v = 0");
    let e = bad(&["synth", s(&d)]);
    assert!(
        e.contains("mission.toml:11:5: v must be a positive number of m/s, got 0"),
        "{e}"
    );
    let d = broken(
        "omega",
        "mission.toml",
        "omega_max = 1.0",
        "omega_max = -1.0",
    );
    let e = bad(&["synth", s(&d)]);
    assert!(
        e.contains("mission.toml:12:13: omega_max must be a positive"),
        "{e}"
    );
    let d = broken(
        "mapfile",
        "mission.toml",
        "map = \"map.toml\"",
        "map = \"missing.toml\"",
    );
    let e = bad(&["synth", s(&d)]);
    assert!(
        e.contains("mission.toml:4:7: the map file") && e.contains("missing.toml` not found"),
        "{e}"
    );
    let e = bad(&["synth", s(&tmp("empty"))]);
    assert!(e.contains("mission.toml: not found"), "{e}");
}
