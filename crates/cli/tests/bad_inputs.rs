//! Every file of `tests/bad_inputs/` gets the exit code and the message (naming file, line and
//! column) listed in its `expected.tsv` — and never a panic.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn every_bad_input_gets_its_exit_code_and_message() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs");
    let table = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv");
    let mut failures = Vec::new();
    let mut count = 0;
    for line in table.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let cols: Vec<&str> = line.splitn(3, '\t').collect();
        let (file, code, fragment) = (cols[0], cols[1].parse::<i32>().unwrap(), cols[2]);
        let path = dir.join(file);
        let out = Command::new(env!("CARGO_BIN_EXE_dynabs"))
            .arg("gr1")
            .arg(&path)
            .output()
            .expect("runs");
        count += 1;
        let all = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if out.status.code() != Some(code) || !all.contains(fragment) {
            failures.push(format!(
                "{file}: exit {:?} (want {code}), output: {}",
                out.status.code(),
                all.chars().take(300).collect::<String>()
            ));
        }
        if code == 2 && !out.stdout.is_empty() {
            failures.push(format!("{file}: printed a verdict for bad input"));
        }
    }
    assert!(count >= 20, "only {count} bad inputs listed");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
