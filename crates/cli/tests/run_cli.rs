//! `dynabs run` end to end on the paper's Fig. 1 mission: the stay-in-r2 controller cannot be
//! built, Algorithm 1 adapts the abstraction and ends implementable with verified funnels; a
//! second run reuses the cached funnels.

use std::path::PathBuf;
use std::process::Command;

fn run(out: &std::path::Path) -> serde_json::Value {
    run_logged(out, &out.with_extension("cache")).0
}

/// The report and the progress log on stderr.
fn run_logged(out: &std::path::Path, cache: &std::path::Path) -> (serde_json::Value, String) {
    let mission = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
    let status = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args([
            "run",
            mission.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--sim-time",
            "60",
            "--cache",
            cache.to_str().unwrap(),
        ])
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .expect("runs");
    assert_eq!(
        status.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let report = std::fs::read_to_string(out.join("report.json")).unwrap();
    (
        serde_json::from_str(&report).unwrap(),
        String::from_utf8_lossy(&status.stderr).into_owned(),
    )
}

#[test]
fn three_regions_is_adapted_until_implementable() {
    let out = std::env::temp_dir().join(format!("dynabs-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let report = run(&out);
    assert_eq!(report["implementable"], true);
    assert!(
        report["realizability_calls"].as_u64().unwrap() >= 2,
        "{report}"
    );
    assert!(!report["memory_propositions"].as_array().unwrap().is_empty());
    let first = &report["iterations"][0];
    assert!(
        first["p_fail"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["region"] == "r2" && t["action"] == "r2"),
        "the first strategy's stay in r2 must fail: {first}"
    );
    for f in report["funnels"].as_array().unwrap() {
        assert_eq!(f["verified"], true, "{f}");
        assert_eq!(f["mc_escapes"], 0, "{f}");
        assert!(f["mc_samples"].as_u64().unwrap() >= 1000);
    }
    assert!(
        report["simulation"]["violations"]
            .as_array()
            .unwrap()
            .is_empty(),
        "{report}"
    );
    // The sampled share of r1's interior (any heading) that the initial funnels cover.
    let start = &report["coverage"]["start"]["r1"];
    assert_eq!(start["samples"], 1000, "{report}");
    let fraction = start["fraction"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&fraction), "{start}");
    // Coverage funnels grown toward mission.toml's default target of 0.9 (measured 0.898).
    assert!(start["coverage_funnels"].as_u64().unwrap() > 0, "{start}");
    assert!(fraction >= 0.8, "{start}");
    for file in [
        "strategy.json",
        "strategy.dot",
        "funnels.json",
        "abstraction.slugsin",
        "map.svg",
        "funnels.svg",
        "run.svg",
    ] {
        assert!(out.join(file).exists(), "{file} missing");
    }
    let cache = out.with_extension("cache");
    let (again, log) = run_logged(&out, &cache);
    assert_eq!(again["implementable"], true);
    assert!(again["funnels_from_cache"].as_u64().unwrap() > 0, "{again}");
    // Everything came from the cache: nothing is reported as computed.
    for line in log.lines().filter(|l| l.starts_with("iteration ")) {
        assert!(line.contains("funnels computed 0 "), "{line}");
    }
    assert!(
        !out.join("funnels.journal").exists(),
        "the journal outlived the run"
    );
    // Another output folder, the same shared cache: nothing is computed either.
    let elsewhere = out.with_extension("elsewhere");
    let (third, log) = run_logged(&elsewhere, &cache);
    assert_eq!(third["implementable"], true);
    for line in log.lines().filter(|l| l.starts_with("iteration ")) {
        assert!(line.contains("funnels computed 0 "), "{line}");
    }
    // A start 0.15 m from r1's west wall, facing it, is in no inlet (no funnel can turn away
    // in time, so none certifies it): exit 5.
    let pose = [0.15, 1.5, 0.0];
    let mission = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
    let o = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args([
            "simulate",
            mission.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--cache", cache.to_str().unwrap(), "--seconds", "5"])
        .arg(format!(
            "--start={},{},{}",
            pose[0],
            pose[1],
            pose[2] + std::f64::consts::PI
        ))
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(5), "{stdout}{stderr}");
    assert!(stdout.contains("not covered"), "{stdout}");
    assert!(!out.join("trajectory.csv").exists(), "nothing simulated");
    for dir in [&out, &elsewhere, &cache] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A robot that cannot turn (ω_max = 0.05 rad/s: a 10 m radius on a 3 m map): every
/// transition fails, the adaptations remove them, the adapted spec is unrealizable; the report
/// names the adaptations that made it so and a checked counter-strategy is written.
#[test]
fn an_unrealizable_adaptation_is_explained() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
    let dir = std::env::temp_dir().join(format!("dynabs-unrealizable-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["map.toml", "three-regions.spec"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let mission = std::fs::read_to_string(src.join("mission.toml")).unwrap();
    let stiff: String = mission
        .lines()
        .map(|l| {
            if l.starts_with("omega_max") {
                "omega_max = 0.05".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("mission.toml"), stiff).unwrap();
    let cache = dir.join("cache");
    let out = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args([
            "run",
            dir.to_str().unwrap(),
            "--cache",
            cache.to_str().unwrap(),
        ])
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("unrealizable after the adaptations of iteration 1"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/report.json")).unwrap())
            .unwrap();
    assert_eq!(report["realizable"], false);
    let why = &report["unrealizable"];
    assert_eq!(why["after_iteration"], 1, "{why}");
    assert!(!why["adaptations"].as_array().unwrap().is_empty(), "{why}");
    let counter = std::fs::read_to_string(dir.join("out/counterstrategy.json")).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&counter).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}
