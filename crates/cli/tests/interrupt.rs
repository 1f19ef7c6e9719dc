//! Killing `dynabs run`. SIGKILL once the first funnel is proved: the funnel journal keeps it
//! (every line complete but a possibly torn last one) and the next run reuses it. SIGINT in
//! the middle of a run over the complete outputs of an earlier one: every file of the output
//! folder is then absent or complete (JSON parses, SVGs end with `</svg>`, …), never
//! truncated, no temporary file is left behind, and the funnel cache stays readable.

#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SIGINT: i32 = 2;
const SIGKILL: i32 = 9;

extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// The files `dynabs run` writes on three-regions.
const OUTPUTS: [&str; 9] = [
    "funnels.json",
    "funnels.journal",
    "abstraction.slugsin",
    "strategy.json",
    "strategy.dot",
    "map.svg",
    "funnels.svg",
    "run.svg",
    "report.json",
];

/// The shared funnel cache of the runs into `out`: a folder beside it.
fn cache_of(out: &Path) -> PathBuf {
    out.with_extension("cache")
}

/// The journal files of that cache.
fn journals(out: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(cache_of(out).join("funnels"))
        .map(|rd| rd.flatten().map(|e| e.path()).collect())
        .unwrap_or_default()
}

fn start_run(out: &Path) -> Child {
    let mission = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
    Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .arg("run")
        .arg(&mission)
        .arg("--out")
        .arg(out)
        .arg("--cache")
        .arg(cache_of(out))
        .args(["--sim-time", "5"])
        .env("OPENBLAS_NUM_THREADS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("dynabs starts")
}

/// Modification times of the folder's entries (names starting with `.` included).
fn entries(out: &Path) -> Vec<(String, std::time::SystemTime)> {
    let Ok(rd) = std::fs::read_dir(out) else {
        return Vec::new();
    };
    rd.flatten()
        .filter(|e| e.file_name() != ".dynabs.lock")
        .filter_map(|e| {
            let t = e.metadata().ok()?.modified().ok()?;
            Some((e.file_name().to_string_lossy().into_owned(), t))
        })
        .collect()
}

/// Waits until the run starts writing into `out` (a temporary file appears, or a file
/// changes from `before`), then sends SIGINT; returns the exit status.
fn interrupt_when_writing(out: &Path, before: &[(String, std::time::SystemTime)]) -> String {
    let mut child = start_run(out);
    let deadline = Instant::now() + Duration::from_secs(240);
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            panic!("the run ended before it was interrupted: {status}");
        }
        let now = entries(out);
        if now
            .iter()
            .any(|e| e.0.starts_with('.') || !before.contains(e))
        {
            break;
        }
        assert!(Instant::now() < deadline, "no output after 240 s");
        std::thread::sleep(Duration::from_millis(2));
    }
    // Directly rather than through `kill -INT` (a fork and an exec later).
    // SAFETY: kill(2) on our own child, which has not been waited for yet.
    let sent = unsafe { kill(child.id() as i32, SIGINT) };
    assert_eq!(sent, 0, "kill failed");
    let output = child.wait_with_output().expect("wait");
    let code = output.status.code();
    // Killed by the signal, or exited with 130 (128 + SIGINT) once the current write was done.
    assert!(
        code.is_none() || code == Some(130),
        "exit {:?}: {}",
        code,
        String::from_utf8_lossy(&output.stderr)
    );
    format!("{:?}", output.status)
}

/// Every entry of `out` is one of the run's outputs and complete; returns the ones present.
fn check_complete(out: &Path) -> Vec<String> {
    let mut present = Vec::new();
    for (name, _) in entries(out) {
        let path = out.join(&name);
        assert!(
            OUTPUTS.contains(&name.as_str()),
            "unexpected file {name} (a temporary file left behind?)"
        );
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let ok = match name.rsplit('.').next() {
            Some("json") => serde_json::from_str::<serde_json::Value>(&text).is_ok(),
            Some("svg") => text.trim_end().ends_with("</svg>"),
            Some("dot") => text.trim_end().ends_with('}'),
            Some("slugsin") => gr1::parse::slugsin::parse_str(&name, &text).is_ok(),
            Some("journal") => text
                .lines()
                .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok()),
            _ => false,
        };
        assert!(ok, "{name} is truncated ({} bytes)", text.len());
        present.push(name);
    }
    present.sort();
    present
}

fn check_cache(out: &Path) {
    let text = std::fs::read_to_string(out.join("funnels.json")).expect("funnels.json");
    let cache: serde_json::Value = serde_json::from_str(&text).expect("the cache parses");
    assert!(cache["fingerprint"].is_string(), "no fingerprint");
    assert!(
        !cache["funnels"].as_array().expect("funnels").is_empty(),
        "an empty cache"
    );
}

/// Waits until the shared journal holds a proved funnel (a record of tens of kB, where a
/// failure takes a few hundred bytes), then SIGKILLs the run.
fn kill_after_first_funnel(out: &Path) {
    let mut child = start_run(out);
    let deadline = Instant::now() + Duration::from_secs(300);
    let size = || -> u64 {
        journals(out)
            .iter()
            .filter_map(|p| std::fs::metadata(p).ok())
            .map(|m| m.len())
            .sum()
    };
    while size() < 20_000 {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the run ended first"
        );
        assert!(Instant::now() < deadline, "no funnel after 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: kill(2) on our own child, which has not been waited for yet.
    assert_eq!(
        unsafe { kill(child.id() as i32, SIGKILL) },
        0,
        "kill failed"
    );
    child.wait().expect("wait");
}

#[test]
fn killed_runs_keep_their_funnels_and_never_leave_torn_files() {
    let out = std::env::temp_dir().join(format!("dynabs-interrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);

    let _ = std::fs::remove_dir_all(cache_of(&out));
    // 1. A fresh folder, SIGKILL once a funnel is proved: the shared journal keeps it.
    kill_after_first_funnel(&out);
    assert_eq!(
        journals(&out).len(),
        1,
        "one journal, named by the fingerprint"
    );

    // 2. Completed by a second run, which reuses that funnel (re-validated).
    let done = start_run(&out).wait_with_output().expect("wait");
    let log = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(0), "{log}");
    let first = log
        .lines()
        .find(|l| l.starts_with("iteration 1:"))
        .expect("iteration 1");
    assert!(
        !first.contains("from the cache 0 "),
        "the journal's funnel was not reused: {log}"
    );
    let mut all: Vec<String> = OUTPUTS.iter().map(|s| s.to_string()).collect();
    all.retain(|f| f != "funnels.journal");
    all.sort();
    assert_eq!(
        check_complete(&out),
        all,
        "the journal is removed at the end"
    );

    // 3. Over those complete outputs: interrupted as it writes again, every file is still
    //    there and complete (the previous version or the new one), the cache readable.
    let before = entries(&out);
    let status = interrupt_when_writing(&out, &before);
    eprintln!("complete folder: {status}");
    let present = check_complete(&out);
    assert!(
        all.iter().all(|f| present.contains(f)),
        "{status}: {present:?}"
    );
    check_cache(&out);

    std::fs::remove_dir_all(&out).unwrap();
    let _ = std::fs::remove_dir_all(cache_of(&out));
}
