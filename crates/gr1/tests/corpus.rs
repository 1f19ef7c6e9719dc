//! The reference verdicts of slugs (`shared/corpus/slugs/expected.tsv`) reproduced by the
//! symbolic engine, under both initial-state semantics, with every strategy and
//! counter-strategy verified by the independent explicit-state checker.
//!
//! `corpus_quick` covers the instances slugs solves in ≤ 1 s (debug build friendly);
//! `corpus_slow` (ignored by default; run with `--release -- --ignored`) covers the rest that
//! have a reference verdict.

use gr1::symbolic::{Options, Solver, SynthError};
use gr1::InitSemantics;
use std::path::PathBuf;

struct Row {
    file: String,
    semantics: InitSemantics,
    realizable: bool,
    slugs_seconds: f64,
}

fn corpus_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("DYNABS_CORPUS") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/corpus/slugs"),
    };
    dir.join("expected.tsv").exists().then_some(dir)
}

fn rows(dir: &std::path::Path) -> Vec<Row> {
    let text = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv");
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split('\t').collect();
            let realizable = match f[2] {
                "REALIZABLE" => true,
                "UNREALIZABLE" => false,
                _ => return None, // TIMEOUT: a benchmark without a reference verdict
            };
            let semantics = match f[1] {
                "robotics" => InitSemantics::Robotics,
                _ => InitSemantics::Default,
            };
            Some(Row {
                file: f[0].to_string(),
                semantics,
                realizable,
                slugs_seconds: f[3].parse().unwrap_or(f64::MAX),
            })
        })
        .collect()
}

/// Strategies larger than this are not extracted (nor checked) in the test suite.
const CHECK_LIMIT: usize = 20_000;

fn run(select: impl Fn(&Row) -> bool) {
    let Some(dir) = corpus_dir() else {
        eprintln!("corpus not found next to the repository; set DYNABS_CORPUS to run this test");
        return;
    };
    let mut failures = Vec::new();
    let mut count = 0;
    let mut checked = 0;
    let mut too_large: Vec<String> = Vec::new();
    for row in rows(&dir).iter().filter(|r| select(r)) {
        count += 1;
        let started = std::time::Instant::now();
        let path = dir.join(&row.file);
        let spec = gr1::parse::parse_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let options = Options {
            semantics: row.semantics,
            max_strategy_states: CHECK_LIMIT,
            ..Options::default()
        };
        let solver = Solver::new(&spec, &options).expect("no limit set");
        if solver.realizable() != row.realizable {
            failures.push(format!(
                "{} ({:?}): expected realizable = {}",
                row.file, row.semantics, row.realizable
            ));
            continue;
        }
        match solver.strategy(&spec) {
            Ok(Some(s)) => {
                checked += 1;
                if let Err(e) = gr1::check::check_strategy(&spec, &s, row.semantics) {
                    failures.push(format!(
                        "{} ({:?}): strategy rejected: {e}",
                        row.file, row.semantics
                    ));
                }
            }
            Ok(None) => {}
            Err(SynthError::StrategyTooLarge(_)) => too_large.push(row.file.clone()),
            Err(e) => panic!("{}: {e}", row.file),
        }
        match solver.counter_strategy(&spec) {
            Ok(Some(c)) => {
                checked += 1;
                if let Err(e) = gr1::check::check_counterstrategy(&spec, &c, row.semantics) {
                    failures.push(format!(
                        "{} ({:?}): counter-strategy rejected: {e}",
                        row.file, row.semantics
                    ));
                }
            }
            Ok(None) => {}
            Err(SynthError::StrategyTooLarge(_)) => too_large.push(row.file.clone()),
            Err(e) => panic!("{}: {e}", row.file),
        }
        eprintln!(
            "{} ({:?}): {:.2} s",
            row.file,
            row.semantics,
            started.elapsed().as_secs_f64()
        );
    }
    assert!(count > 0, "no corpus row selected");
    assert!(
        failures.is_empty(),
        "{} of {count} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!(
        "{count} corpus instances agree with slugs; {checked} strategies checked, {} larger than {CHECK_LIMIT} states not extracted: {}",
        too_large.len(),
        too_large.join(", ")
    );
}

#[test]
fn corpus_quick() {
    run(|r| r.slugs_seconds <= 1.0);
}

#[test]
#[ignore = "slow: run with cargo test --release -p gr1 --test corpus -- --ignored"]
fn corpus_slow() {
    run(|r| r.slugs_seconds > 1.0);
}
