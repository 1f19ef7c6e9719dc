//! `dynabs bench`: the GR(1) engine on benchmark families of the slugs corpus
//! (`pipeline::bench`), each run a child process of this same binary.

use crate::exit::CliError;
use crate::run_cmd::log;
use clap::Args;
use pipeline::bench::BenchOptions;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dynabs bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The slugs corpus (a folder with `expected.tsv` and one folder per family).
    #[arg(long, value_name = "DIR", default_value = "../shared/corpus/slugs")]
    pub corpus: PathBuf,
    /// Families to run (a family matches the corpus folders whose name starts with it; `grid`:
    /// generated n × n grid missions through `dynabs synth`).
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
    /// The sides n of the `grid` family's n × n missions (written into OUT/grid/NxN).
    #[arg(long, value_delimiter = ',', default_value = "3,4,5,6,7,10", value_parser = crate::args::positive_count)]
    pub grid_sizes: Vec<usize>,
    /// The region encodings the `grid` family runs each mission with (`one-hot`, `binary`,
    /// `auto`; one curve each).
    #[arg(long, value_delimiter = ',', default_value = "one-hot,binary", value_parser = encoding)]
    pub grid_encodings: Vec<abstraction::Encoding>,
    /// Where `bench.csv` and `bench.svg` go.
    #[arg(long, value_name = "DIR", default_value = "bench")]
    pub out: PathBuf,
}

/// Runs `dynabs bench`.
pub fn run(args: &BenchArgs) -> Result<ExitCode, CliError> {
    let out = pipeline::output::OutDir::open(&args.out, &[], &["bench.csv", "bench.svg"])?;
    let exe = std::env::current_exe()
        .map_err(|e| CliError::Internal(format!("cannot find the dynabs binary: {e}")))?;
    let options = BenchOptions {
        corpus: args.corpus.clone(),
        families: args.families.clone(),
        only: args.only.clone(),
        runs: args.runs,
        timeout: args.timeout,
        grid_sizes: args.grid_sizes.clone(),
        grid_encodings: args.grid_encodings.clone(),
    };
    pipeline::bench::run(&options, &exe, &out, &|line| println!("{line}"), &log)?;
    Ok(ExitCode::SUCCESS)
}

/// `one-hot`, `binary` or `auto`.
fn encoding(s: &str) -> Result<abstraction::Encoding, String> {
    abstraction::Encoding::from_name(s)
        .ok_or_else(|| format!("unknown encoding `{s}` (one-hot, binary or auto)"))
}
