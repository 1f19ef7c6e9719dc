//! Outputs, limits and options under hostile use: symlinks and FIFOs as outputs, long names,
//! stale temporaries and stale results, an input named as output, numeric options no value of
//! which panics, bounded runs by default, and an output folder one run at a time.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn dynabs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args(args)
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .expect("dynabs runs")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dynabs-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A realizable spec: b follows a.
fn small_spec(dir: &Path) -> PathBuf {
    let p = dir.join("small.slugsin");
    std::fs::write(&p, "[INPUT]\na\n[OUTPUT]\nb\n[SYS_TRANS]\n| ! a' b'\n").unwrap();
    p
}

/// A realizable spec with 20 free input bits: its explicit strategy has more than a million
/// states.
fn wide_spec(dir: &Path) -> PathBuf {
    let p = dir.join("wide.slugsin");
    let inputs: String = (0..20).map(|k| format!("i{k}\n")).collect();
    std::fs::write(&p, format!("[INPUT]\n{inputs}[OUTPUT]\nb\n")).unwrap();
    p
}

/// A copy of the three-regions mission.
fn mission(dir: &Path) -> PathBuf {
    let from = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/three-regions");
    let to = dir.join("mission");
    std::fs::create_dir_all(&to).unwrap();
    for f in ["mission.toml", "map.toml", "three-regions.spec"] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
    to
}

#[cfg(unix)]
#[test]
fn outputs_follow_links_fill_fifos_and_fit_long_names() {
    use std::os::unix::fs::FileTypeExt;
    let dir = scratch("links");
    let spec = small_spec(&dir);
    std::fs::write(dir.join("real.json"), "{}").unwrap();
    std::os::unix::fs::symlink("real.json", dir.join("link.json")).unwrap();
    let o = dynabs(&["gr1", s(&spec), "--strategy", s(&dir.join("link.json"))]);
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    let link = std::fs::symlink_metadata(dir.join("link.json")).unwrap();
    assert!(link.file_type().is_symlink(), "the link stays a link");
    let text = std::fs::read_to_string(dir.join("real.json")).unwrap();
    assert!(text.contains("\"variables\""), "{text}");
    // A FIFO is written into, not replaced.
    let fifo = dir.join("fifo");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        let o = dynabs(&["gr1", s(&spec), "--strategy", s(&fifo)]);
        assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
        assert!(reader.join().unwrap().contains("\"variables\""));
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    }
    // A legal 250-character name: the temporary name stays short.
    let long = dir.join(format!("{}.json", "n".repeat(245)));
    let o = dynabs(&["gr1", s(&spec), "--strategy", s(&long)]);
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    assert!(long.is_file());
    // /dev/null stays a device.
    let o = dynabs(&["gr1", s(&spec), "--strategy", "/dev/null"]);
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn temporaries_of_killed_runs_are_removed() {
    let dir = scratch("stale");
    let spec = small_spec(&dir);
    // PIDs above the kernel's maximum (2^22) are never alive.
    for name in [".funnels.json.tmp99999999", ".dynabs-99999999-3.tmp"] {
        std::fs::write(dir.join(name), "torn").unwrap();
    }
    let o = dynabs(&["gr1", s(&spec), "--strategy", s(&dir.join("s.json"))]);
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["s.json", "small.slugsin"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_input_is_never_an_output_and_outputs_are_checked_first() {
    let dir = scratch("inputs");
    let m = mission(&dir);
    let before = std::fs::read(m.join("mission.toml")).unwrap();
    let o = dynabs(&["compile", s(&m), "-o", s(&m.join("mission.toml"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is an input of this run"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(m.join("mission.toml")).unwrap(), before);
    let spec = wide_spec(&dir);
    let o = dynabs(&["gr1", s(&spec), "--strategy", s(&spec)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // The output folder does not exist: refused before synthesis (no verdict printed).
    let o = dynabs(&["gr1", s(&spec), "--strategy", s(&dir.join("none/x.json"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_numeric_option_value_panics() {
    let dir = scratch("numbers");
    let spec = small_spec(&dir);
    let m = mission(&dir);
    let (spec, m) = (s(&spec), s(&m));
    let cases: Vec<Vec<&str>> = vec![
        vec!["gr1", spec, "--timeout", "1e300"],
        vec!["gr1", spec, "--timeout", "1e19"],
        vec!["gr1", spec, "--timeout", "NaN"],
        vec!["gr1", spec, "--timeout=-1"],
        vec!["gr1", spec, "--max-nodes", "2147483648"],
        vec!["gr1", spec, "--max-nodes", "99999999999999999999999"],
        vec!["gr1", spec, "--max-strategy-states", "0"],
        vec!["--max-input-mb", "0", "gr1", spec],
        vec!["bench", "--timeout", "1e19"],
        vec!["bench", "--runs", "0"],
        vec!["simulate", m, "--seconds", "inf"],
        vec!["simulate", m, "--mean-interval", "0"],
        vec!["run", m, "--sim-time=-1"],
        vec!["run", m, "--timeout", "1e300"],
        vec!["synth", m, "--max-nodes", "1"],
    ];
    for args in cases {
        let o = dynabs(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("invalid value"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn runs_are_bounded_by_default() {
    let dir = scratch("bounded");
    let wide = wide_spec(&dir);
    // An explicit strategy: a default limit on its states.
    let o = dynabs(&["gr1", s(&wide), "--strategy", s(&dir.join("w.json"))]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--max-strategy-states"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("w.json").exists());
    // Input size: a file over the limit, and a device.
    std::fs::write(dir.join("big.slugsin"), vec![b' '; 3 << 20]).unwrap();
    let o = dynabs(&["--max-input-mb", "2", "gr1", s(&dir.join("big.slugsin"))]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-input-mb"), "{}", stderr(&o));
    #[cfg(unix)]
    {
        let o = dynabs(&["gr1", "/dev/zero"]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("character device"), "{}", stderr(&o));
    }
    // Simulated time and events: checked before any work.
    let m = mission(&dir);
    let o = dynabs(&["simulate", s(&m), "--seconds", "1e6"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-seconds"), "{}", stderr(&o));
    let o = dynabs(&["run", s(&m), "--sim-time", "1e6"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-seconds"), "{}", stderr(&o));
    let events: String = (0..11)
        .map(|k| format!("[[event]]\nt = {k}\nset = {{ person = true }}\n"))
        .collect();
    std::fs::write(dir.join("events.toml"), events).unwrap();
    let ev = dir.join("events.toml");
    let o = dynabs(&["simulate", s(&m), "--events", s(&ev), "--max-events", "10"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-events"), "{}", stderr(&o));
    // An event script's errors name their line.
    std::fs::write(
        &ev,
        "[[event]]\nt = 1\nset = { person = true }\n\n[[event]]\nt = 2\nset = { ghost = true }\n",
    )
    .unwrap();
    let o = dynabs(&["simulate", s(&m), "--events", s(&ev)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("events.toml:7: unknown sensor `ghost`"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn synth_removes_the_outputs_a_new_verdict_makes_stale() {
    let dir = scratch("verdicts");
    let m = mission(&dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("counterstrategy.json"), "{}").unwrap();
    let o = dynabs(&["synth", s(&m), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    assert!(out.join("strategy.json").is_file());
    assert!(
        !out.join("counterstrategy.json").exists(),
        "stale counter-strategy kept"
    );
    // Now the robot may never head for r2: unrealizable.
    let spec = m.join("three-regions.spec");
    let text = std::fs::read_to_string(&spec).unwrap();
    std::fs::write(&spec, format!("{text}  always not heading(r2)\n")).unwrap();
    let o = dynabs(&["synth", s(&m), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(20), "{}", stderr(&o));
    assert!(out.join("counterstrategy.json").is_file());
    for stale in ["strategy.json", "strategy.dot"] {
        assert!(!out.join(stale).exists(), "stale {stale} kept");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_second_run_into_a_locked_folder_waits() {
    let dir = scratch("lock");
    let m = mission(&dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".dynabs.lock"))
        .unwrap();
    lock.lock().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args(["synth", s(&m), "--out", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "it must wait for the lock"
    );
    assert!(
        !out.join("strategy.json").exists(),
        "nothing written while locked"
    );
    drop(lock);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(10), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("waiting: another dynabs run"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("strategy.json").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}
