//! `dynabs bench` on a tiny corpus: verdicts checked against `expected.tsv`, bench.csv and
//! bench.svg written, a wrong reference verdict reported loudly with a non-zero exit.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ARBITER: &str =
    "[INPUT]\nreq\n[OUTPUT]\ngrant\n[SYS_TRANS]\n| ! req grant'\n[SYS_LIVENESS]\n| ! req grant\n";
const UNREAL: &str = "[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n! ^ x' y'\n[SYS_LIVENESS]\n^ x y\n";

/// A corpus with genbuf/genbuf_1 (realizable) and genbuf/genbuf_2 (unrealizable), the
/// latter's reference verdict as given.
fn corpus(name: &str, second_expected: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dynabs-bench-{}-{name}", std::process::id()));
    std::fs::create_dir_all(dir.join("genbuf")).unwrap();
    std::fs::write(dir.join("genbuf/genbuf_1.slugsin"), ARBITER).unwrap();
    std::fs::write(dir.join("genbuf/genbuf_2.slugsin"), UNREAL).unwrap();
    std::fs::write(
        dir.join("expected.tsv"),
        format!(
            "file\tsemantics\tverdict\tslugs_wall_s\n\
             genbuf/genbuf_1.slugsin\tdefault\tREALIZABLE\t0.50\n\
             genbuf/genbuf_2.slugsin\tdefault\t{second_expected}\t0.25\n\
             amba/amba_9.slugsin\tdefault\tREALIZABLE\t1.00\n"
        ),
    )
    .unwrap();
    dir
}

fn bench(corpus: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynabs"))
        .args([
            "bench",
            "--families",
            "genbuf",
            "--runs",
            "1",
            "--timeout",
            "30",
        ])
        .arg("--corpus")
        .arg(corpus)
        .arg("--out")
        .arg(out)
        .output()
        .expect("the binary runs")
}

#[test]
fn bench_writes_csv_and_svg_with_checked_verdicts() {
    let dir = corpus("ok", "UNREALIZABLE");
    let out = dir.join("out");
    let run = bench(&dir, &out);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // Header + the two genbuf rows; the amba row is another family.
    assert_eq!(lines.len(), 3, "{csv}");
    assert!(
        lines[0].starts_with("family,file,semantics,n,expected,verdict,runs,unfinished,median_s")
    );
    let fields: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(
        &fields[..8],
        [
            "genbuf",
            "genbuf/genbuf_1.slugsin",
            "default",
            "1",
            "REALIZABLE",
            "REALIZABLE",
            "1",
            "0"
        ]
    );
    let median: f64 = fields[8].parse().unwrap();
    let ratio: f64 = fields[13].parse().unwrap();
    assert!(
        median > 0.0 && (ratio - median / 0.5).abs() < 1e-3,
        "{}",
        lines[1]
    );
    assert!(
        fields[11].parse::<u64>().unwrap() > 0,
        "peak nodes: {}",
        lines[1]
    );
    assert!(
        lines[2].contains(",UNREALIZABLE,UNREALIZABLE,1,0,"),
        "{}",
        lines[2]
    );
    let svg = std::fs::read_to_string(out.join("bench.svg")).unwrap();
    assert!(
        svg.starts_with("<svg")
            && svg.contains("genbuf (dynabs)")
            && svg.contains("genbuf (slugs)")
    );
}

#[test]
fn a_wrong_reference_verdict_fails_loudly() {
    let dir = corpus("mismatch", "REALIZABLE");
    let run = bench(&dir, &dir.join("out"));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(4), "{stderr}");
    assert!(
        stderr.contains("VERDICT MISMATCH: genbuf/genbuf_2.slugsin"),
        "{stderr}"
    );
    // The files are still written, with the verdict dynabs found.
    let csv = std::fs::read_to_string(dir.join("out/bench.csv")).unwrap();
    assert!(
        csv.contains("genbuf/genbuf_2.slugsin,default,2,REALIZABLE,UNREALIZABLE"),
        "{csv}"
    );
}

#[test]
fn the_grid_family_runs_each_encoding_and_refuses_an_unknown_one() {
    let out = std::env::temp_dir().join(format!("dynabs-bench-{}-grid", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = |encodings: &str| {
        Command::new(env!("CARGO_BIN_EXE_dynabs"))
            .args([
                "bench",
                "--families",
                "grid",
                "--grid-sizes",
                "3",
                "--runs",
                "1",
            ])
            .args(["--grid-encodings", encodings, "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run("one-hot,binary");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    for family in [
        "grid-one-hot,grid/3x3-one-hot",
        "grid-binary,grid/3x3-binary",
    ] {
        assert!(
            csv.contains(&format!("{family},default,9,-,REALIZABLE")),
            "{csv}"
        );
    }
    let o = run("unary");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown encoding `unary`"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}
