//! `dynabs verify OUT_DIR`: re-checks the controller library of a `dynabs run` without
//! trusting anything in it — the strategy against the adapted spec (the independent checker),
//! a funnel for every transition the strategy uses, every funnel's proof and Monte Carlo
//! figures, the composition of consecutive funnels (`planner::library`). Exit code 0 when
//! everything holds, 1 with one line per failure, 2 when the folder cannot be read.

use crate::exit::CliError;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dynabs verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// The output folder of `dynabs run` (funnels.json, abstraction.slugsin, strategy.json).
    pub out: PathBuf,
}

/// Runs `dynabs verify` (`pipeline::verify`).
pub fn run(args: &VerifyArgs) -> Result<ExitCode, CliError> {
    let v = pipeline::verify::verify(&args.out)?;
    if v.failures.is_empty() {
        println!("verified: {}", v.summary);
        return Ok(ExitCode::SUCCESS);
    }
    for f in &v.failures {
        println!("FAILED {f}");
    }
    println!("{} failures", v.failures.len());
    Ok(ExitCode::from(1))
}
