//! The `dynabs gr1` command line: verdict line, SYNTCOMP exit codes, errors naming file and
//! line, strategy files in slugs' layout.

use std::path::PathBuf;
use std::process::{Command, Output};

fn dynabs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dynabs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const ARBITER: &str =
    "[INPUT]\nreq\n[OUTPUT]\ngrant\n[SYS_TRANS]\n| ! req grant'\n[SYS_LIVENESS]\n| ! req grant\n";
const UNREAL: &str = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ x' y'\n[SYS_LIVENESS]\n^ x y\n";

#[test]
fn realizable_spec_prints_verdict_and_exits_10() {
    let spec = temp_file("arbiter.slugsin", ARBITER);
    let out = dynabs(&["gr1", spec.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(10));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().next(),
        Some("REALIZABLE")
    );
}

#[test]
fn unrealizable_spec_exits_20_and_writes_a_checked_counterstrategy() {
    let spec = temp_file("unreal.slugsin", UNREAL);
    let counter = spec.with_extension("counter.json");
    let out = dynabs(&[
        "gr1",
        spec.to_str().unwrap(),
        "--counterstrategy",
        counter.to_str().unwrap(),
        "--check",
    ]);
    assert_eq!(
        out.status.code(),
        Some(20),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().next(),
        Some("UNREALIZABLE")
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("counter-strategy verified"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(counter).unwrap()).unwrap();
    assert!(!json["nodes"].as_object().unwrap().is_empty());
}

#[test]
fn why_names_the_losing_initial_states_and_a_play() {
    let spec = temp_file("unreal_why.slugsin", UNREAL);
    let out = dynabs(&["gr1", spec.to_str().unwrap(), "--why"]);
    assert_eq!(out.status.code(), Some(20));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("why: the environment wins from"), "{err}");
    assert!(err.contains("a winning play of the environment"), "{err}");
    let plain = dynabs(&["gr1", spec.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&plain.stderr).contains("--why explains"));
}

#[test]
fn strategy_is_written_in_slugs_json_layout_and_checks() {
    let spec = temp_file("arbiter2.slugsin", ARBITER);
    let strat = spec.with_extension("json");
    let out = dynabs(&[
        "gr1",
        spec.to_str().unwrap(),
        "--strategy",
        strat.to_str().unwrap(),
        "--check",
    ]);
    assert_eq!(out.status.code(), Some(10));
    let text = std::fs::read_to_string(&strat).unwrap();
    let s = gr1::strategy::Strategy::from_json(&text).unwrap();
    assert_eq!(s.variables, ["req", "grant"]);
    let parsed = gr1::parse::slugsin::parse_str("arbiter", ARBITER).unwrap();
    gr1::check::check(&parsed, &s, gr1::InitSemantics::Default).unwrap();
    for format in ["text", "dot"] {
        let out = dynabs(&[
            "gr1",
            spec.to_str().unwrap(),
            "--strategy",
            strat.to_str().unwrap(),
            "--strategy-format",
            format,
        ]);
        assert_eq!(out.status.code(), Some(10));
    }
    assert!(std::fs::read_to_string(&strat)
        .unwrap()
        .starts_with("digraph"));
}

#[test]
fn bad_input_names_file_and_line_and_exits_2() {
    let spec = temp_file(
        "bad.slugsin",
        "[INPUT]\nx\n[OUTPUT]\ny\n[ENV_TRANS]\n& x y'\n",
    );
    let out = dynabs(&["gr1", spec.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.slugsin:6:"), "{err}");
    assert!(err.contains("primed output"), "{err}");
    assert!(out.stdout.is_empty());
    let missing = dynabs(&["gr1", "/nonexistent/spec.slugsin"]);
    assert_eq!(missing.status.code(), Some(2));
    let usage = dynabs(&["gr1"]);
    assert_eq!(usage.status.code(), Some(2));
}

/// `--timeout` holds even inside one long BDD operation (AMBA-8 spends minutes in a single
/// relational product): the watchdog ends the run with exit code 3 shortly after the limit.
#[test]
fn timeout_ends_a_long_bdd_operation() {
    let corpus = std::env::var("DYNABS_CORPUS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/corpus/slugs")
        });
    let spec = corpus.join("amba/amba_8.slugsin");
    if !spec.exists() {
        eprintln!("corpus not found next to the repository; set DYNABS_CORPUS to run this test");
        return;
    }
    let t0 = std::time::Instant::now();
    let out = dynabs(&["gr1", spec.to_str().unwrap(), "--timeout", "1"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("time limit"));
    assert!(t0.elapsed().as_secs_f64() < 20.0, "{:?}", t0.elapsed());
}
