//! The paper's inspection task end to end (release only: minutes of funnels): `dynabs run`
//! ends implementable after adapting the abstraction, every funnel verified with zero Monte
//! Carlo escapes; a second run takes everything from the cache; `dynabs simulate` with no
//! defect patrols T1..T4, and with a defect at T2 goes there and stays in T2's neighbourhood,
//! and with random sensor changes (ten seeds × 600 s), the monitor seeing no violation — both
//! when changes are read at completions and when they switch controllers mid-flight into
//! covering funnels (reactive composition by coverage, `--react immediate`), some switches
//! taking place.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dynabs(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args(args)
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.code().is_some(),
        "killed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap(), text)
}

fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

/// The regions completed, from `dynabs simulate`'s "regions completed: a → b → …" line.
fn visits(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("regions completed: "))
        .expect("a visits line")
        .split(" → ")
        .map(str::to_string)
        .collect()
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only (minutes of funnels and simulations)"
)]
fn inspection_is_implementable_and_simulates_both_scripts() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mission = root.join("examples/inspection");
    let out = std::env::temp_dir().join(format!("dynabs-inspection-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let (m, o) = (mission.to_str().unwrap(), out.to_str().unwrap());
    let (code, _) = dynabs(&["run", m, "--out", o]);
    assert_eq!(code, 0);
    let r = report(&out);
    assert_eq!(r["implementable"], true, "{r}");
    assert!(r["realizability_calls"].as_u64().unwrap() >= 2);
    assert!(!r["memory_propositions"].as_array().unwrap().is_empty());
    for f in r["funnels"].as_array().unwrap() {
        assert_eq!(
            (f["verified"].clone(), f["mc_escapes"].clone()),
            (true.into(), 0.into())
        );
    }
    // The second run computes nothing.
    let (code, _) = dynabs(&["run", m, "--out", o]);
    assert_eq!(code, 0);
    let again = report(&out);
    // Re-validation only (each cached funnel re-proved and its Monte Carlo run again), no
    // SDP: far below the minutes of the first run.
    let funnel_time = again["time_s"]["funnels"].as_f64().unwrap();
    assert!(funnel_time < 60.0, "{again}");
    assert!(again["funnels_from_cache"].as_u64().unwrap() > 0, "{again}");
    assert_eq!(again["funnels"], r["funnels"]);

    let script = |name: &str| mission.join(name).to_str().unwrap().to_string();
    let none = script("events-none.toml");
    let (code, stdout) = dynabs(&[
        "simulate",
        m,
        "--out",
        o,
        "--events",
        &none,
        "--seconds",
        "600",
        "--react",
        "at-completion",
    ]);
    assert_eq!(code, 0, "{stdout}");
    let seen = visits(&stdout);
    for t in ["target1", "target2", "target3", "target4"] {
        assert!(seen.iter().any(|v| v == t), "{t} never visited: {seen:?}");
    }
    let defect2 = script("events-defect2.toml");
    let (code, stdout) = dynabs(&[
        "simulate",
        m,
        "--out",
        o,
        "--events",
        &defect2,
        "--seconds",
        "600",
        "--react",
        "at-completion",
    ]);
    assert_eq!(code, 0, "{stdout}");
    let seen = visits(&stdout);
    let first_t2 = seen
        .iter()
        .position(|v| v == "target2")
        .expect("T2 visited");
    let after = &seen[first_t2..];
    assert!(
        after.iter().filter(|v| *v == "target2").count() >= 3,
        "{seen:?}"
    );
    assert!(
        after
            .iter()
            .all(|v| ["r12", "target2", "r23"].contains(&v.as_str())),
        "left T2's neighbourhood: {seen:?}"
    );
    // Random sensor changes that respect the assumptions, read when a controller completes:
    // ten seeds × 600 s, no violation.
    for seed in 1..=10 {
        let seed = seed.to_string();
        let (code, stdout) = dynabs(&[
            "simulate",
            m,
            "--out",
            o,
            "--seed",
            &seed,
            "--seconds",
            "600",
            "--react",
            "at-completion",
        ]);
        assert_eq!(code, 0, "seed {seed}: {stdout}");
        assert!(
            stdout.contains("simulated 600 s: 0 monitor violations"),
            "seed {seed}: {stdout}"
        );
    }
    // Reactive composition by coverage: every mid-flight switch of the strategy measured, the
    // ones below the target handled (out of a stay: by the executor), the failed ones waiting
    // for the completion in the specification; mid-flight switches into covering funnels,
    // ten seeds × 600 s, no violation, and some switches do happen.
    let listed = r["coverage"]["switches"].as_array().unwrap();
    let waits = |s: &serde_json::Value| {
        s["handled_by"]
            .as_str()
            .is_some_and(|h| h.starts_with("specification"))
    };
    let (waiting, allowed): (Vec<_>, Vec<_>) = listed.iter().partition(|s| waits(s));
    assert!(
        !allowed.is_empty() && !waiting.is_empty(),
        "{}",
        r["coverage"]
    );
    for s in allowed {
        let f = s["fraction"].as_f64().unwrap_or(0.0);
        assert_eq!(s["handled_by"].is_null(), f >= 0.9, "{s}");
        assert!(s["samples"].as_u64().unwrap() > 0, "{s}");
        // Below the target only out of a stay, or where the specification needs the switch.
        let stay = s["from"]["action"] == s["from"]["region"];
        let needed = s["handled_by"]
            .as_str()
            .is_some_and(|h| h.contains("the specification needs"));
        assert!(
            stay || needed || f >= 0.9,
            "a moving switch below the target: {s}"
        );
    }
    let mut switches = 0;
    for seed in 1..=10 {
        let seed = seed.to_string();
        let (code, stdout) = dynabs(&[
            "simulate",
            m,
            "--out",
            o,
            "--react",
            "immediate",
            "--seed",
            &seed,
            "--seconds",
            "600",
        ]);
        assert_eq!(code, 0, "seed {seed}: {stdout}");
        assert!(
            stdout.contains("simulated 600 s: 0 monitor violations"),
            "seed {seed}: {stdout}"
        );
        // "mid-flight switches: N into a covering funnel (…), K deferred to …": switches
        // asked for, taken at an inlet or at the completion.
        let line = stdout
            .lines()
            .find_map(|l| l.strip_prefix("mid-flight switches: "))
            .unwrap_or_else(|| panic!("seed {seed}: no switch count: {stdout}"));
        let counts: Vec<usize> = line
            .split([' ', '('])
            .filter_map(|w| w.parse().ok())
            .collect();
        switches += counts.first().unwrap_or(&0) + counts.last().unwrap_or(&0);
    }
    assert!(switches > 0, "no mid-flight switch in ten runs");
    std::fs::remove_dir_all(&out).ok();
}
