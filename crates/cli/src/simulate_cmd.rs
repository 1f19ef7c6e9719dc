//! `dynabs simulate MISSION_DIR [--events EVENTS.toml] [--seconds S] [--seed N]`: executes the
//! mission's controller (from `dynabs run`'s funnel cache, computed if missing) on the
//! continuous unicycle and reports what the runtime monitor saw.

use crate::args::{self, Limits};
use crate::exit::CliError;
use crate::run_cmd::{log, plan_options};
use clap::Args;
use pipeline::plan::{mission_inputs, RUN_OUTPUTS};
use pipeline::simulate::{load_script, simulate_mission, SimRequest, Start};
use pipeline::Mission;
use sim::events::DEFAULT_MAX_EVENTS;
use sim::run::{Environment, Reaction};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The default limit on simulated seconds: one simulated day.
pub const DEFAULT_MAX_SECONDS: f64 = 86_400.0;

/// Arguments of `dynabs simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// A mission folder.
    pub mission: PathBuf,
    /// An event script (sensor values from given times on); random events that respect the
    /// assumptions when absent.
    #[arg(long)]
    pub events: Option<PathBuf>,
    /// Simulated seconds.
    #[arg(long, default_value_t = 600.0, value_parser = args::positive_seconds)]
    pub seconds: f64,
    /// The largest `--seconds` accepted (exit code 3 beyond it). The trajectory is streamed to
    /// trajectory.csv, so memory does not grow with the simulated time; the run's time does.
    #[arg(long, value_name = "SECONDS", default_value_t = DEFAULT_MAX_SECONDS, value_parser = args::positive_seconds)]
    pub max_seconds: f64,
    /// The most events an event script may have (exit code 3 beyond it).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_EVENTS, value_parser = args::positive_count)]
    pub max_events: usize,
    /// Seed of the random events (and of `--start random`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Where the robot starts: `X,Y,THETA` (m, m, rad), or `random` (uniform in the initial
    /// region's interior, at least two minimum turning radii from its boundary, any heading).
    /// Default: the nominal start of an initial funnel. A start in no inlet of an initial
    /// funnel is stated and exits with 5 (not a violation: no guarantee holds there).
    #[arg(long, value_name = "X,Y,THETA|random", value_parser = parse_start)]
    pub start: Option<Start>,
    /// Mean time between random sensor changes (s).
    #[arg(long, default_value_t = 30.0, value_parser = args::positive_seconds)]
    pub mean_interval: f64,
    /// Output folder (default: MISSION_DIR/out).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// When sensor changes reach the controller: `at-completion` (at completions, sensed from
    /// the pose where the next controller holds the robot or at the active controller's end:
    /// controllers change only where the next one's inlet holds the robot) or `immediate` (mid-flight switches, reactive composition by coverage:
    /// at once where the robot's state lies in an inlet of the new transition's funnel or of
    /// its coverage funnels, else as soon as it does, at the latest at the completion).
    #[arg(long, value_enum, default_value_t = React::Immediate)]
    pub react: React,
    /// The shared funnel cache folder (default `$XDG_CACHE_HOME/dynabs`, else
    /// `~/.cache/dynabs`).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Limits of the synthesis and funnels when the controller is not cached yet.
    #[command(flatten)]
    pub limits: Limits,
}

/// `--react`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum React {
    /// When the active controller completes.
    AtCompletion,
    /// At every step.
    Immediate,
}

/// `--start`: `X,Y,THETA` or `random` (drawn from `--seed` later: the seed here is a
/// placeholder the command replaces).
fn parse_start(s: &str) -> Result<Start, String> {
    if s.trim() == "random" {
        return Ok(Start::Random(0));
    }
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [x, y, theta] = parts[..] else {
        return Err("expected X,Y,THETA (three numbers) or `random`".into());
    };
    let number = |p: &str| match p.parse::<f64>() {
        Ok(v) if v.is_finite() && v.abs() <= 1e9 => Ok(v),
        _ => Err(format!("`{p}` is not a finite number of at most 1e9")),
    };
    Ok(Start::Pose([number(x)?, number(y)?, number(theta)?]))
}

/// Refuses a simulated time beyond `--max-seconds` (before any work).
pub fn check_seconds(flag: &str, seconds: f64, max: f64) -> Result<(), CliError> {
    if seconds > max {
        return Err(CliError::Limit(format!(
            "{flag} {seconds} is beyond the limit of {max} s (raise --max-seconds)"
        )));
    }
    Ok(())
}

/// Runs `dynabs simulate`.
pub fn run(args: &SimulateArgs) -> Result<ExitCode, CliError> {
    check_seconds("--seconds", args.seconds, args.max_seconds)?;
    let mission = Mission::load(&args.mission)?;
    let script = match &args.events {
        Some(path) => Some(load_script(path, &mission, args.max_events)?),
        None => None,
    };
    let out = args.out.clone().unwrap_or_else(|| mission.dir.join("out"));
    let mut inputs: Vec<PathBuf> = mission_inputs(&mission).to_vec();
    inputs.extend(args.events.clone());
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let mut names = RUN_OUTPUTS.to_vec();
    names.push("trajectory.csv");
    let out = pipeline::output::OutDir::open(&out, &inputs, &names)?;
    args.limits.watch(std::time::Duration::from_secs(2));
    let env = match &script {
        Some(s) => Environment::Script(s),
        None => Environment::Random {
            seed: args.seed,
            mean_interval: args.mean_interval,
        },
    };
    let reaction = match args.react {
        React::AtCompletion => Reaction::AtCompletion,
        React::Immediate => Reaction::Immediate,
    };
    let start = match args.start {
        None => Start::Nominal,
        Some(Start::Random(_)) => Start::Random(args.seed),
        Some(other) => other,
    };
    let request = SimRequest {
        env,
        reaction,
        seconds: args.seconds,
        start,
    };
    let options = plan_options(&args.limits, false, args.cache.as_deref());
    let sim = simulate_mission(&mission, request, &options, &out, &log)?;
    print!("{}", sim.text);
    Ok(ExitCode::from(u8::from(!sim.run.violations.is_empty())))
}
