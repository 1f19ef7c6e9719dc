//! The reference verdicts of slugs (`shared/corpus/slugs/expected.tsv`) reproduced by the
//! symbolic engine, under both initial-state semantics, with every strategy and
//! counter-strategy verified by the independent explicit-state checker.
//!
//! `corpus_quick` covers the instances slugs solves in ≤ 1 s (debug build friendly);
//! `corpus_slow` (ignored by default; run with `--release -- --ignored`) covers the rest that
//! have a reference verdict.

use gr1::symbolic::{Options, Solver};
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

/// Strategies are explored up to this many states: smaller ones are checked in full, larger
/// ones on this prefix (initial nodes and every move; liveness needs the whole graph).
const CHECK_LIMIT: usize = 20_000;

#[derive(Default)]
struct Tallies {
    complete: usize,
    prefixes: Vec<String>,
}

/// Counts a checked machine as complete or as a prefix; passes the check's verdict on.
fn tally(
    tallies: &mut Tallies,
    file: &str,
    complete: bool,
    verdict: Result<(), gr1::check::CheckFailure>,
) -> Result<(), gr1::check::CheckFailure> {
    verdict?;
    if complete {
        tallies.complete += 1;
    } else {
        tallies.prefixes.push(file.to_string());
    }
    Ok(())
}

fn run(select: impl Fn(&Row) -> bool) {
    let Some(dir) = corpus_dir() else {
        eprintln!("corpus not found next to the repository; set DYNABS_CORPUS to run this test");
        return;
    };
    let mut failures = Vec::new();
    let mut count = 0;
    let mut tallies = Tallies::default();
    for row in rows(&dir).iter().filter(|r| select(r)) {
        count += 1;
        let started = std::time::Instant::now();
        let path = dir.join(&row.file);
        let spec = gr1::parse::parse_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let options = Options {
            semantics: row.semantics,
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
        match solver.strategy_prefix(&spec, CHECK_LIMIT) {
            Ok(Some(s)) => {
                let report = gr1::check::check_prefix(&spec, &s.machine, row.semantics, s.expanded);
                tally(&mut tallies, &row.file, s.complete, report.map(|_| ())).unwrap_or_else(
                    |e| {
                        failures.push(format!(
                            "{} ({:?}): strategy rejected: {e}",
                            row.file, row.semantics
                        ))
                    },
                );
            }
            Ok(None) => {}
            Err(e) => panic!("{}: {e}", row.file),
        }
        match solver.counter_strategy_prefix(&spec, CHECK_LIMIT) {
            Ok(Some(c)) => {
                let report = gr1::check::check_prefix(&spec, &c.machine, row.semantics, c.expanded);
                tally(&mut tallies, &row.file, c.complete, report.map(|_| ())).unwrap_or_else(
                    |e| {
                        failures.push(format!(
                            "{} ({:?}): counter-strategy rejected: {e}",
                            row.file, row.semantics
                        ))
                    },
                );
            }
            Ok(None) => {}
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
        "{count} corpus instances agree with slugs; {} (counter-)strategies checked in full; \
         {} larger than {CHECK_LIMIT} states checked on their first {CHECK_LIMIT} states \
         (moves, not liveness): {}",
        tallies.complete,
        tallies.prefixes.len(),
        tallies.prefixes.join(", ")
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
