//! `dynabs simulate MISSION_DIR [--events EVENTS.toml] [--seconds S] [--seed N]`: executes the
//! mission's controller (from `dynabs run`'s funnel cache, computed if missing) on the
//! continuous unicycle and reports what the runtime monitor saw.

use crate::exit::CliError;
use crate::output::write_atomic;
use crate::run_cmd::{plan, robot_of, run_svg, simulate_outcome};
use abstraction::Mission;
use clap::Args;
use sim::events::Script;
use sim::run::{Environment, Reaction};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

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
    #[arg(long, default_value_t = 600.0)]
    pub seconds: f64,
    /// Seed of the random events.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Mean time between random sensor changes (s).
    #[arg(long, default_value_t = 30.0)]
    pub mean_interval: f64,
    /// Output folder (default: MISSION_DIR/out).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// When sensor changes reach the controller: `at-completion` (when the active atomic
    /// controller reaches its target: switches happen at outlets, where sequential composition
    /// is verified) or `immediate` (mid-flight switches through verified bridges, reactive
    /// composition: at the next bridge time, at most 2 s later; where no bridge exists the
    /// switch waits for the completion).
    #[arg(long, value_enum, default_value_t = React::AtCompletion)]
    pub react: React,
}

/// `--react`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum React {
    /// When the active controller completes.
    AtCompletion,
    /// At every step.
    Immediate,
}

/// Runs `dynabs simulate`.
pub fn run(args: &SimulateArgs) -> Result<ExitCode, CliError> {
    let mission = Mission::load(&args.mission).map_err(|e| CliError::BadInput(e.to_string()))?;
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(CliError::BadInput(format!(
            "--seconds must be a positive number, got {}",
            args.seconds
        )));
    }
    if !(args.mean_interval.is_finite() && args.mean_interval > 0.0) {
        return Err(CliError::BadInput(format!(
            "--mean-interval must be a positive number, got {}",
            args.mean_interval
        )));
    }
    let script = match &args.events {
        Some(path) => {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(path)
                .map_err(|e| CliError::BadInput(format!("{name}: cannot read the file: {e}")))?;
            let script =
                Script::parse(&name, &text).map_err(|e| CliError::BadInput(e.to_string()))?;
            script
                .check_names(&name, &sensor_names(&mission))
                .map_err(|e| CliError::BadInput(e.to_string()))?;
            Some(script)
        }
        None => None,
    };
    let out = args.out.clone().unwrap_or_else(|| mission.dir.join("out"));
    let robot = robot_of(&mission);
    let (outcome, _) = plan(&mission, &robot, &out, false)?;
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
    let Some(run) = simulate_outcome(&mission, &outcome, &robot, env, reaction, args.seconds)?
    else {
        return Err(CliError::BadInput(format!(
            "{}: the mission is not implementable ({:?}); run `dynabs run` for the report",
            mission.dir.display(),
            outcome.verdict
        )));
    };
    let abs = &outcome.abstraction;
    let mut csv = String::from("t,x,y,theta,node,region");
    for name in sensor_names(&mission) {
        let _ = write!(csv, ",{name}");
    }
    csv.push('\n');
    for s in &run.samples {
        let region = s
            .region
            .map(|r| abs.name(r).to_string())
            .unwrap_or_default();
        let _ = write!(
            csv,
            "{:.3},{:.4},{:.4},{:.4},{},{}",
            s.t, s.x[0], s.x[1], s.x[2], s.node, region
        );
        for &b in &s.sensors {
            let _ = write!(csv, ",{}", b as u8);
        }
        csv.push('\n');
    }
    write_atomic(&out.join("trajectory.csv"), csv.as_bytes())?;
    write_atomic(&out.join("run.svg"), run_svg(&mission, &run).as_bytes())?;
    let visits: Vec<&str> = run.visits.iter().map(|&r| abs.name(r)).collect();
    println!(
        "simulated {:.0} s: {} monitor violations",
        run.samples.last().map_or(0.0, |s| s.t),
        run.violations.len()
    );
    if reaction == Reaction::Immediate {
        println!(
            "mid-flight switches: {} through bridges (longest wait for a bridge {:.2} s), {} deferred to the active controller's completion (no bridge ahead)",
            run.switches, run.max_switch_latency, run.deferred
        );
    }
    println!("regions completed: {}", visits.join(" → "));
    for v in run.violations.iter().take(20) {
        println!("  {:.2} s {:?}: {}", v.t, v.kind, v.message);
    }
    println!(
        "wrote {} and {}",
        out.join("trajectory.csv").display(),
        out.join("run.svg").display()
    );
    Ok(ExitCode::from(if run.violations.is_empty() {
        0
    } else {
        1
    }))
}

/// The Boolean sensor propositions of a mission (integer sensors by their bits).
fn sensor_names(mission: &Mission) -> Vec<String> {
    mission
        .spec
        .sensors
        .iter()
        .flat_map(|d| d.variable_names())
        .collect()
}
