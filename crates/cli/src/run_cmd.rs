//! `dynabs run MISSION_DIR`: the main job (`pipeline::run`) — adaptive synthesis, verified
//! funnels, a simulated closed-loop run, the report and the pictures.

use crate::args::Limits;
use crate::exit::CliError;
use clap::Args;
use pipeline::Mission;
use pipeline::{Cache, PlanOptions, RunOptions};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dynabs run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// A mission folder (mission.toml, map, spec).
    pub mission: PathBuf,
    /// Output folder (default: MISSION_DIR/out).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Ignore funnels cached by an earlier run (new ones are still saved).
    #[arg(long)]
    pub no_cache: bool,
    /// The shared funnel cache folder (default `$XDG_CACHE_HOME/dynabs`, else
    /// `~/.cache/dynabs`).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Seconds of closed-loop simulation for run.svg.
    #[arg(long, default_value_t = 120.0, value_parser = crate::args::seconds)]
    pub sim_time: f64,
    /// The largest `--sim-time` accepted (exit code 3 beyond it).
    #[arg(long, value_name = "SECONDS", default_value_t = crate::simulate_cmd::DEFAULT_MAX_SECONDS, value_parser = crate::args::positive_seconds)]
    pub max_seconds: f64,
    /// Time, node and strategy-size limits.
    #[command(flatten)]
    pub limits: Limits,
}

/// The options of Algorithm 1 from the command line: limits, cache, a progress bar on a
/// terminal.
pub fn plan_options<'p>(
    limits: &Limits,
    no_cache: bool,
    cache: Option<&'p std::path::Path>,
) -> PlanOptions<'p> {
    PlanOptions {
        synthesis: limits.options(gr1::InitSemantics::Default),
        cache: Cache {
            reuse: !no_cache,
            folder: cache,
        },
        progress: std::io::stderr()
            .is_terminal()
            .then_some(progress_bar as fn(usize, usize)),
    }
}

/// Prints a message of the pipeline on stderr.
pub fn log(message: &str) {
    eprintln!("{message}");
}

/// A progress bar on stderr (a terminal): funnels settled out of the batch.
fn progress_bar(done: usize, total: usize) {
    let width = 30;
    let filled = (done * width).checked_div(total).unwrap_or(width);
    let end = if done >= total { "\n" } else { "" };
    eprint!(
        "\rfunnels [{}{}] {done}/{total}{end}",
        "#".repeat(filled),
        ".".repeat(width - filled)
    );
}

/// Runs `dynabs run`.
pub fn run(args: &RunArgs) -> Result<ExitCode, CliError> {
    crate::simulate_cmd::check_seconds("--sim-time", args.sim_time, args.max_seconds)?;
    let mission = Mission::load(&args.mission)?;
    let options = RunOptions {
        out: args.out.clone(),
        plan: plan_options(&args.limits, args.no_cache, args.cache.as_deref()),
        sim_time: args.sim_time,
    };
    args.limits.watch(std::time::Duration::from_secs(2));
    let plan = pipeline::run::run(mission, &options, &log)?;
    print!("{}", plan.summary);
    Ok(ExitCode::from(u8::from(!plan.implementable())))
}
