//! The benchmark of `dynabs bench`: the GR(1) engine on benchmark families of the slugs
//! corpus, against the verdicts and reference times of its `expected.tsv`, and the high-level
//! synthesis of generated n × n grid missions (the `grid` family, [`crate::grid`]).
//!
//! Every run is a child process of this same binary (`dynabs gr1 FILE --stats --timeout S`, or
//! `dynabs synth MISSION_DIR --timeout S` for a grid), killed if it outlives the timeout by a
//! grace period: one BDD operation cannot be interrupted from inside, and a fresh process per
//! run keeps runs independent. The wall time is measured around the child; the peak BDD node
//! count comes from the `--stats` line of `gr1`.
//!
//! Writes `bench.csv` (one row per instance and semantics) and `bench.svg` (median time vs n
//! per family — the number of regions for grids —, log scale, slugs' reference times dashed),
//! both atomically. A verdict that differs from `expected.tsv` is printed loudly and makes the
//! command fail (exit code 4).

use crate::error::{Error, REALIZABLE, UNREALIZABLE};
use crate::output::OutDir;
use crate::plan::Log;
use abstraction::Encoding;
use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use viz::plot::{LinePlot, Series};

/// What `dynabs bench` runs.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// The slugs corpus (a folder with `expected.tsv` and one folder per family).
    pub corpus: PathBuf,
    /// Families to run (a family matches the corpus folders whose name starts with it).
    pub families: Vec<String>,
    /// Only instances whose file name contains one of these strings.
    pub only: Vec<String>,
    /// Runs per instance (the median is reported).
    pub runs: usize,
    /// Seconds per run; an instance that times out is not run again.
    pub timeout: f64,
    /// The sides n of the n × n missions of the `grid` family ([`crate::grid`]), run with
    /// `dynabs synth`.
    pub grid_sizes: Vec<usize>,
    /// The encodings each grid mission is run with (one family per encoding,
    /// `grid-one-hot`, `grid-binary`, …).
    pub grid_encodings: Vec<Encoding>,
}

/// The family of generated grid missions.
pub const GRID: &str = "grid";

/// One line of `expected.tsv`, or one generated grid mission.
struct Instance {
    family: String,
    file: String,
    /// The child's arguments: `gr1 SPEC --stats` (or `synth MISSION_DIR --out DIR`), without
    /// the timeout.
    args: Vec<std::ffi::OsString>,
    robotics: bool,
    n: Option<u32>,
    expected: String,
    slugs_seconds: Option<f64>,
}

/// What the runs of one instance gave.
struct Outcome {
    /// The verdict of the runs that gave one (`INCONSISTENT` if they differ), else why the
    /// runs gave none (`TIMEOUT`, `NODE_LIMIT`, `ERROR`).
    verdict: String,
    /// Wall time of every run; infinite for a run without a verdict (so the median of
    /// [30 s, 33 s, timeout] is 33 s).
    times: Vec<f64>,
    /// Runs that gave no verdict.
    unfinished: usize,
    peak_nodes: Option<u64>,
    /// What a run that failed printed.
    error: Option<String>,
}

/// An instance with its outcome, median time and ratio to slugs.
struct Row<'a> {
    inst: &'a Instance,
    outcome: Outcome,
    median: Option<f64>,
    ratio: Option<f64>,
}

/// Extra wall time a child gets beyond `--timeout` before it is killed.
const GRACE: Duration = Duration::from_secs(5);

/// Runs the benchmark: every instance `runs` times as a child process `exe gr1 FILE --stats
/// --timeout S` (`exe`: the dynabs binary), the table line by line through `say`, notes and
/// verdict mismatches through `log`; writes bench.csv and bench.svg into `out`. A verdict that
/// differs from `expected.tsv` is [`Error::Internal`].
pub fn run(
    args: &BenchOptions,
    exe: &Path,
    out: &OutDir,
    say: Log<'_>,
    log: Log<'_>,
) -> Result<(), Error> {
    let corpus_families: Vec<String> = args
        .families
        .iter()
        .filter(|f| *f != GRID)
        .cloned()
        .collect();
    let mut instances = match corpus_families.is_empty() {
        true => Vec::new(),
        false => read_instances(&args.corpus, &corpus_families, &args.only)?,
    };
    if args.families.iter().any(|f| f == GRID) {
        instances.extend(grid_instances(
            &out.path(GRID),
            &args.grid_sizes,
            &args.grid_encodings,
        )?);
    }
    if instances.is_empty() {
        return Err(Error::BadInput(format!(
            "{}: no instance of the families {} in expected.tsv",
            args.corpus.display(),
            args.families.join(",")
        )));
    }
    say(&format!(
        "{:<58} {:>9} {:>12} {:>9} {:>11} {:>9} {:>8}",
        "instance", "semantics", "verdict", "median s", "peak nodes", "slugs s", "ratio"
    ));
    let mut rows = Vec::new();
    let mut mismatches = Vec::new();
    for inst in &instances {
        let outcome = run_instance(exe, inst, args.runs, args.timeout)?;
        if let Some(e) = &outcome.error {
            log(&format!("{}: {e}", inst.file));
        }
        let median = median(&outcome.times);
        let ratio = match (median, inst.slugs_seconds) {
            (Some(m), Some(s)) if s > 0.0 => Some(m / s),
            _ => None,
        };
        let semantics = if inst.robotics { "robotics" } else { "default" };
        say(&format!(
            "{:<58} {:>9} {:>12} {:>9} {:>11} {:>9} {:>8}",
            inst.file,
            semantics,
            outcome.verdict,
            opt(median, 3),
            outcome
                .peak_nodes
                .map_or_else(|| "-".to_string(), |p| p.to_string()),
            slugs_column(inst),
            opt(ratio, 3),
        ));
        let reference = inst.expected == "REALIZABLE" || inst.expected == "UNREALIZABLE";
        let ours = outcome.verdict == "REALIZABLE" || outcome.verdict == "UNREALIZABLE";
        if reference && ours && outcome.verdict != inst.expected {
            log(&format!(
                "!!! VERDICT MISMATCH: {} ({semantics}): dynabs says {}, expected.tsv says {}",
                inst.file, outcome.verdict, inst.expected
            ));
            mismatches.push(format!("{} ({semantics})", inst.file));
        }
        if outcome.verdict == "ERROR" || outcome.verdict == "INCONSISTENT" {
            log(&format!(
                "!!! {} ({semantics}): the child run {}",
                inst.file,
                if outcome.verdict == "ERROR" {
                    "failed"
                } else {
                    "gave different verdicts in different runs"
                }
            ));
            mismatches.push(format!("{} ({semantics}): {}", inst.file, outcome.verdict));
        }
        if outcome.unfinished > 0 && outcome.unfinished < outcome.times.len() {
            log(&format!(
                "note: {} ({semantics}): {} of {} runs gave no verdict within the limits",
                inst.file,
                outcome.unfinished,
                outcome.times.len()
            ));
        }
        rows.push(Row {
            inst,
            outcome,
            median,
            ratio,
        });
    }
    let mut csv = String::from(
        "family,file,semantics,n,expected,verdict,runs,unfinished,median_s,min_s,max_s,peak_nodes,slugs_s,ratio\n",
    );
    for row in &rows {
        let (inst, o, median, ratio) = (row.inst, &row.outcome, &row.median, &row.ratio);
        let finite = || o.times.iter().copied().filter(|t| t.is_finite());
        let min = finite().reduce(f64::min);
        let max = finite().reduce(f64::max);
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            inst.family,
            inst.file,
            if inst.robotics { "robotics" } else { "default" },
            inst.n.map_or_else(String::new, |n| n.to_string()),
            inst.expected,
            o.verdict,
            o.times.len(),
            o.unfinished,
            csv_num(*median),
            csv_num(min),
            csv_num(max),
            o.peak_nodes.map_or_else(String::new, |p| p.to_string()),
            csv_num(inst.slugs_seconds),
            csv_num(*ratio),
        );
    }
    let (csv_path, svg_path) = (out.path("bench.csv"), out.path("bench.svg"));
    out.write("bench.csv", csv.as_bytes())?;
    out.write("bench.svg", plot(&rows, args.timeout).as_bytes())?;
    say(&format!(
        "wrote {} and {}",
        csv_path.display(),
        svg_path.display()
    ));
    if !mismatches.is_empty() {
        return Err(Error::Internal(format!(
            "{} verdict(s) differ from expected.tsv: {}",
            mismatches.len(),
            mismatches.join(", ")
        )));
    }
    Ok(())
}

/// The rows of `expected.tsv` in the chosen families, sorted by family, n and file.
fn read_instances(
    corpus: &Path,
    families: &[String],
    only: &[String],
) -> Result<Vec<Instance>, Error> {
    let path = corpus.join("expected.tsv");
    let text = crate::error::read_text(&path)?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 4 {
            return Err(Error::BadInput(format!(
                "{}:{}: expected 4 tab-separated fields (file, semantics, verdict, seconds)",
                path.display(),
                k + 1
            )));
        }
        let folder = f[0].split('/').next().unwrap_or("");
        let Some(family) = families.iter().find(|fam| folder.starts_with(fam.as_str())) else {
            continue;
        };
        if !only.is_empty() && !only.iter().any(|p| f[0].contains(p.as_str())) {
            continue;
        }
        let expected = f[2].to_string();
        // A reference that timed out is a lower bound, not a time.
        let slugs_seconds = (expected != "TIMEOUT").then(|| f[3].parse().ok()).flatten();
        let mut child_args = vec!["gr1".into(), corpus.join(f[0]).into(), "--stats".into()];
        if f[1] == "robotics" {
            child_args.push("--robotics-init".into());
        }
        out.push(Instance {
            family: family.clone(),
            file: f[0].to_string(),
            args: child_args,
            robotics: f[1] == "robotics",
            n: size_parameter(f[0]),
            expected,
            slugs_seconds,
        });
    }
    out.sort_by(|a, b| {
        (&a.family, a.n, &a.file, a.robotics).cmp(&(&b.family, b.n, &b.file, b.robotics))
    });
    Ok(out)
}

/// The grid missions of sides `sizes` in each of `encodings`, written into `dir`
/// (`NxN-ENCODING/`), each run by `dynabs synth` into its own `out` folder; n is the number
/// of regions, the family `grid-ENCODING`.
fn grid_instances(
    dir: &Path,
    sizes: &[usize],
    encodings: &[Encoding],
) -> Result<Vec<Instance>, Error> {
    let mut out = Vec::new();
    for &encoding in encodings {
        for &n in sizes {
            let name = format!("{n}x{n}-{}", encoding.name());
            let mission = dir.join(&name);
            crate::grid::write(&mission, n, encoding)?;
            out.push(Instance {
                family: format!("{GRID}-{}", encoding.name()),
                file: format!("{GRID}/{name}"),
                args: vec![
                    "synth".into(),
                    mission.clone().into(),
                    "--out".into(),
                    mission.join("out").into(),
                ],
                robotics: false,
                n: u32::try_from(n * n).ok(),
                expected: "-".into(),
                slugs_seconds: None,
            });
        }
    }
    Ok(out)
}

/// The first number in the file name (`amba_5` → 5, `genbuf_16` → 16, `..._n6c1_14_by_5` → 6).
fn size_parameter(file: &str) -> Option<u32> {
    let stem = Path::new(file).file_stem()?.to_str()?;
    let digits: String = stem
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok()
}

/// `runs` runs of one instance (only one when the first gives no verdict).
fn run_instance(exe: &Path, inst: &Instance, runs: usize, timeout: f64) -> Result<Outcome, Error> {
    let mut times = Vec::new();
    let mut error = None;
    let mut peak_nodes = None;
    let mut decided: Vec<String> = Vec::new();
    let mut last = String::new();
    for run in 0..runs {
        let mut cmd = Command::new(exe);
        cmd.args(&inst.args)
            .arg("--timeout")
            .arg(timeout.to_string());
        let start = Instant::now();
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::Internal(format!("cannot run {}: {e}", exe.display())))?;
        // Read stderr on a thread so a chatty child cannot block on a full pipe.
        let mut stderr = child.stderr.take().expect("piped");
        let reader = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        let limit = Duration::from_secs_f64(timeout) + GRACE;
        let status = loop {
            if let Some(status) = child
                .try_wait()
                .map_err(|e| Error::Internal(format!("waiting for a child run: {e}")))?
            {
                break Some(status);
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let elapsed = start.elapsed().as_secs_f64();
        let err = reader.join().unwrap_or_default();
        if let Some(p) = peak_from_stats(&err) {
            peak_nodes = Some(peak_nodes.map_or(p, |q: u64| q.max(p)));
        }
        let code = status.and_then(|s| s.code());
        let verdict = match code {
            Some(c) if c == i32::from(REALIZABLE) => "REALIZABLE".to_string(),
            Some(c) if c == i32::from(UNREALIZABLE) => "UNREALIZABLE".to_string(),
            Some(3) if err.contains("node limit") => "NODE_LIMIT".to_string(),
            Some(3) | None => "TIMEOUT".to_string(),
            _ => {
                error = Some(err.trim().to_string());
                "ERROR".to_string()
            }
        };
        if verdict == "REALIZABLE" || verdict == "UNREALIZABLE" {
            times.push(elapsed);
            decided.push(verdict);
        } else {
            times.push(f64::INFINITY);
            last = verdict;
            if run == 0 {
                break;
            }
        }
    }
    let unfinished = times.len() - decided.len();
    decided.dedup();
    let verdict = match decided.len() {
        0 => last,
        1 => decided.remove(0),
        _ => "INCONSISTENT".to_string(),
    };
    Ok(Outcome {
        verdict,
        times,
        unfinished,
        peak_nodes,
        error,
    })
}

/// `peak nodes N` of a `--stats` line.
fn peak_from_stats(stderr: &str) -> Option<u64> {
    let rest = stderr.split("peak nodes ").nth(1)?;
    rest.split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

/// The median, `None` when it is not finite (most runs gave no verdict) or there are none.
fn median(times: &[f64]) -> Option<f64> {
    if times.is_empty() {
        return None;
    }
    let mut t = times.to_vec();
    t.sort_by(f64::total_cmp);
    let k = t.len() / 2;
    let m = if t.len() % 2 == 1 {
        t[k]
    } else {
        (t[k - 1] + t[k]) / 2.0
    };
    m.is_finite().then_some(m)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}

fn csv_num(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v:.4}"))
}

fn slugs_column(inst: &Instance) -> String {
    match inst.slugs_seconds {
        Some(s) => format!("{s:.2}"),
        // No reference run (a generated grid).
        None if inst.family.starts_with(GRID) => "-".to_string(),
        None => "timeout".to_string(),
    }
}

/// Median time vs n, one solid curve per family (default semantics, solved instances) and
/// slugs' reference times dashed.
fn plot(rows: &[Row], timeout: f64) -> String {
    const COLOURS: [&str; 6] = [
        "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
    ];
    let mut families: Vec<&str> = rows.iter().map(|r| r.inst.family.as_str()).collect();
    families.dedup();
    let mut series = Vec::new();
    for (k, fam) in families.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let of = |pick: &dyn Fn(&Row) -> Option<f64>| {
            rows.iter()
                .filter(|r| r.inst.family == *fam && !r.inst.robotics)
                .filter_map(|r| Some([f64::from(r.inst.n?), pick(r)?]))
                .collect::<Vec<_>>()
        };
        series.push(Series::new(
            &format!("{fam} (dynabs)"),
            colour,
            of(&|r| r.median),
        ));
        series.push(
            Series::new(
                &format!("{fam} (slugs)"),
                colour,
                of(&|r| r.inst.slugs_seconds),
            )
            .dashed(),
        );
    }
    LinePlot {
        title: format!("GR(1) realizability: median wall time vs n (timeout {timeout} s)"),
        x_label: "n (masters, senders, ...; regions of a grid)".into(),
        y_label: "seconds".into(),
        log_y: true,
        series,
    }
    .to_svg(720.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_parameters_and_stats() {
        assert_eq!(size_parameter("amba/amba_12.slugsin"), Some(12));
        assert_eq!(
            size_parameter("cinderella_stepmother/cinderella_stepmother_n6c1_14_by_5.slugsin"),
            Some(6)
        );
        assert_eq!(size_parameter("x/none.slugsin"), None);
        assert_eq!(
            peak_from_stats("stats: vars 3 | cpre 4 | peak nodes 1234 | reorderings 0"),
            Some(1234)
        );
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0]), Some(2.5));
        assert_eq!(median(&[30.0, f64::INFINITY, 33.0]), Some(33.0));
        assert_eq!(median(&[30.0, f64::INFINITY, f64::INFINITY]), None);
    }
}
