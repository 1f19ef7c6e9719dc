//! `dynabs bench`: the GR(1) engine on benchmark families of the slugs corpus, against the
//! verdicts and reference times of its `expected.tsv`.
//!
//! Every run is a child process (`dynabs gr1 FILE --stats --timeout S`, this same binary),
//! killed if it outlives the timeout by a grace period: one BDD operation cannot be
//! interrupted from inside, and a fresh process per run keeps runs independent. The wall time
//! is measured around the child; the peak BDD node count comes from its `--stats` line.
//!
//! Writes `bench.csv` (one row per instance and semantics) and `bench.svg` (median time vs n
//! per family, log scale, slugs' reference times dashed), both atomically. A verdict that
//! differs from `expected.tsv` is printed loudly and makes the command fail (exit code 4).

use crate::exit::{CliError, REALIZABLE, UNREALIZABLE};
use clap::Args;
use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};
use viz::plot::{LinePlot, Series};

/// Arguments of `dynabs bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The slugs corpus (a folder with `expected.tsv` and one folder per family).
    #[arg(long, value_name = "DIR", default_value = "../shared/corpus/slugs")]
    pub corpus: PathBuf,
    /// Families to run (a family matches the corpus folders whose name starts with it).
    #[arg(long, value_delimiter = ',', default_value = "amba,genbuf,cinderella")]
    pub families: Vec<String>,
    /// Only instances whose file name contains one of these strings.
    #[arg(long, value_delimiter = ',', value_name = "PATTERN")]
    pub only: Vec<String>,
    /// Runs per instance (the median is reported).
    #[arg(long, default_value_t = 3, value_parser = crate::args::positive_count)]
    pub runs: usize,
    /// Seconds per run; an instance that times out is not run again.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0, value_parser = crate::args::positive_seconds)]
    pub timeout: f64,
    /// Where `bench.csv` and `bench.svg` go.
    #[arg(long, value_name = "DIR", default_value = "bench")]
    pub out: PathBuf,
}

/// One line of `expected.tsv`.
struct Instance {
    family: String,
    file: String,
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

/// Runs `dynabs bench`.
pub fn run(args: &BenchArgs) -> Result<ExitCode, CliError> {
    let out = crate::output::OutDir::open(&args.out, &[], &["bench.csv", "bench.svg"])?;
    let instances = read_instances(&args.corpus, &args.families, &args.only)?;
    if instances.is_empty() {
        return Err(CliError::BadInput(format!(
            "{}: no instance of the families {} in expected.tsv",
            args.corpus.display(),
            args.families.join(",")
        )));
    }
    let exe = std::env::current_exe()
        .map_err(|e| CliError::Internal(format!("cannot find the dynabs binary: {e}")))?;
    println!(
        "{:<58} {:>9} {:>12} {:>9} {:>11} {:>9} {:>8}",
        "instance", "semantics", "verdict", "median s", "peak nodes", "slugs s", "ratio"
    );
    let mut rows = Vec::new();
    let mut mismatches = Vec::new();
    for inst in &instances {
        let outcome = run_instance(&exe, &args.corpus, inst, args.runs, args.timeout)?;
        let median = median(&outcome.times);
        let ratio = match (median, inst.slugs_seconds) {
            (Some(m), Some(s)) if s > 0.0 => Some(m / s),
            _ => None,
        };
        let semantics = if inst.robotics { "robotics" } else { "default" };
        println!(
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
        );
        let reference = inst.expected == "REALIZABLE" || inst.expected == "UNREALIZABLE";
        let ours = outcome.verdict == "REALIZABLE" || outcome.verdict == "UNREALIZABLE";
        if reference && ours && outcome.verdict != inst.expected {
            eprintln!(
                "!!! VERDICT MISMATCH: {} ({semantics}): dynabs says {}, expected.tsv says {}",
                inst.file, outcome.verdict, inst.expected
            );
            mismatches.push(format!("{} ({semantics})", inst.file));
        }
        if outcome.verdict == "ERROR" || outcome.verdict == "INCONSISTENT" {
            eprintln!(
                "!!! {} ({semantics}): dynabs gr1 {}",
                inst.file,
                if outcome.verdict == "ERROR" {
                    "failed"
                } else {
                    "gave different verdicts in different runs"
                }
            );
            mismatches.push(format!("{} ({semantics}): {}", inst.file, outcome.verdict));
        }
        if outcome.unfinished > 0 && outcome.unfinished < outcome.times.len() {
            eprintln!(
                "note: {} ({semantics}): {} of {} runs gave no verdict within the limits",
                inst.file,
                outcome.unfinished,
                outcome.times.len()
            );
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
    println!("wrote {} and {}", csv_path.display(), svg_path.display());
    if !mismatches.is_empty() {
        return Err(CliError::Internal(format!(
            "{} verdict(s) differ from expected.tsv: {}",
            mismatches.len(),
            mismatches.join(", ")
        )));
    }
    Ok(ExitCode::SUCCESS)
}

/// The rows of `expected.tsv` in the chosen families, sorted by family, n and file.
fn read_instances(
    corpus: &Path,
    families: &[String],
    only: &[String],
) -> Result<Vec<Instance>, CliError> {
    let path = corpus.join("expected.tsv");
    let text = crate::exit::read_text(&path)?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 4 {
            return Err(CliError::BadInput(format!(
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
        out.push(Instance {
            family: family.clone(),
            file: f[0].to_string(),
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
fn run_instance(
    exe: &Path,
    corpus: &Path,
    inst: &Instance,
    runs: usize,
    timeout: f64,
) -> Result<Outcome, CliError> {
    let spec = corpus.join(&inst.file);
    let mut times = Vec::new();
    let mut peak_nodes = None;
    let mut decided: Vec<String> = Vec::new();
    let mut last = String::new();
    for run in 0..runs {
        let mut cmd = Command::new(exe);
        cmd.arg("gr1")
            .arg(&spec)
            .arg("--stats")
            .arg("--timeout")
            .arg(timeout.to_string());
        if inst.robotics {
            cmd.arg("--robotics-init");
        }
        let start = Instant::now();
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| CliError::Internal(format!("cannot run {}: {e}", exe.display())))?;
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
                .map_err(|e| CliError::Internal(format!("waiting for dynabs gr1: {e}")))?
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
                eprintln!("{}: {}", inst.file, err.trim());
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
        x_label: "n (masters, senders, ...)".into(),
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
