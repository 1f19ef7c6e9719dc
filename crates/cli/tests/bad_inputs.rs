//! Every entry of `tests/bad_inputs/` gets the exit code and the message (naming file, line and
//! column) listed in its `expected.tsv` — and never a panic, nor an output file for bad input.
//!
//! `expected.tsv` has the columns `path`, `exit`, `message fragment` and an optional
//! `command`: `gr1` (the default for files: `dynabs gr1 FILE`), `compile` (the default for
//! mission folders: `dynabs compile DIR -o OUT`), `synth` or `run` (`--out OUT`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Every file below `dir`, recursively.
fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn every_bad_input_gets_its_exit_code_and_message() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs");
    let table = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv");
    let scratch = std::env::temp_dir().join(format!("dynabs-bad-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch folder");
    let mut failures = Vec::new();
    let (mut files, mut missions) = (0, 0);
    for (n, line) in table.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split('\t').collect();
        assert!(
            (3..=4).contains(&cols.len()),
            "expected.tsv:{}: 3 or 4 columns",
            n + 1
        );
        let (file, fragment) = (cols[0], cols[2]);
        let code: i32 = cols[1].parse().expect("exit code");
        let path = dir.join(file);
        assert!(path.exists(), "expected.tsv:{}: no {file}", n + 1);
        let is_dir = path.is_dir();
        let command = cols
            .get(3)
            .copied()
            .unwrap_or(if is_dir { "compile" } else { "gr1" });
        let out_path = scratch.join(format!("case{n}"));
        let _ = std::fs::remove_dir_all(&out_path);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_dynabs"));
        cmd.arg(command).arg(&path);
        match command {
            "gr1" => {}
            "compile" => {
                cmd.arg("-o").arg(&out_path);
            }
            "synth" | "run" => {
                cmd.arg("--out").arg(&out_path);
            }
            other => panic!("expected.tsv:{}: unknown command `{other}`", n + 1),
        }
        if is_dir {
            missions += 1;
        } else {
            files += 1;
        }
        let out = cmd.output().expect("runs");
        let all = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if out.status.code() != Some(code) || !all.contains(fragment) {
            failures.push(format!(
                "{file} ({command}): exit {:?} (want {code}), output: {}",
                out.status.code(),
                all.chars().take(300).collect::<String>()
            ));
        }
        if code == 2 {
            if !out.stdout.is_empty() {
                failures.push(format!("{file}: printed a verdict for bad input"));
            }
            let written = files_below(&out_path);
            if out_path.is_file() || !written.is_empty() {
                failures.push(format!("{file}: wrote output for bad input: {written:?}"));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(files >= 20, "only {files} bad specification files listed");
    assert!(missions >= 40, "only {missions} mission folders listed");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// No file or folder of `tests/bad_inputs/` is left out of `expected.tsv`.
#[test]
fn every_bad_input_is_listed() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs");
    let table = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv");
    let listed: std::collections::HashSet<&str> = table
        .lines()
        .skip(1)
        .filter_map(|l| l.split('\t').next())
        .collect();
    let mut missing = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "expected.tsv" || name == "missions" {
            continue;
        }
        if !listed.contains(name.as_str()) {
            missing.push(name);
        }
    }
    for e in std::fs::read_dir(dir.join("missions")).unwrap().flatten() {
        let name = format!("missions/{}", e.file_name().to_string_lossy());
        if !listed.contains(name.as_str()) {
            missing.push(name);
        }
    }
    assert!(missing.is_empty(), "not in expected.tsv: {missing:?}");
}
