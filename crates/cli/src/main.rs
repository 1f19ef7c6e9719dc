//! `dynabs`: mission in, verified controller out. A thin binary: argument parsing, exit codes
//! and files; every algorithm lives in a library crate.

mod args;
mod bench_cmd;
mod compile_cmd;
mod exit;
mod funnels_cmd;
mod gr1_cmd;
mod run_cmd;
mod simulate_cmd;
mod synth_cmd;
mod verify_cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Correct-by-construction robot controllers that the robot's dynamics can carry out.
#[derive(Parser)]
#[command(name = "dynabs", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The largest input file read (spec, map, mission, event script, controller library), in
    /// MiB (exit code 3 beyond it).
    #[arg(long, global = true, value_name = "MIB", default_value_t = files::DEFAULT_MAX_BYTES >> 20, value_parser = args::megabytes)]
    max_input_mb: u64,
}

#[derive(Subcommand)]
enum Command {
    /// One funnel for one transition, for debugging (FROM:TO, optionally after a
    /// predecessor); prints its figures and writes an SVG over the map (exit code 0 when
    /// verified, 1 when no funnel was found, 2 for bad input).
    Funnels(funnels_cmd::FunnelsArgs),
    /// The GR(1) engine alone, slugs-compatible: prints REALIZABLE or UNREALIZABLE
    /// (exit code 10 or 20; 2 for bad input, 3 for a resource limit).
    Gr1(gr1_cmd::Gr1Args),
    /// The main job: adaptive synthesis (Algorithm 1) with verified funnels, a simulated run,
    /// report.json and pictures in MISSION_DIR/out (exit code 0 when implementable, 1 when
    /// not, 2 for bad input, 3 for a resource limit).
    Run(run_cmd::RunArgs),
    /// Closed-loop simulation of a mission's controller with scripted or random environment
    /// events; writes trajectory.csv and run.svg (exit code 0 when the monitor saw no
    /// violation, 1 otherwise).
    Simulate(simulate_cmd::SimulateArgs),
    /// The mission and its abstraction as one GR(1) spec (.slugsin, or --format structured).
    Compile(compile_cmd::CompileArgs),
    /// The high-level synthesis alone on the topology graph: REALIZABLE or UNREALIZABLE (exit
    /// code 10 or 20; 2 for bad input), strategy JSON + DOT with region names, checked.
    Synth(synth_cmd::SynthArgs),
    /// The GR(1) engine on the AMBA, GenBuf and cinderella families of the slugs corpus:
    /// verdicts checked against expected.tsv, median times, peak BDD nodes, slugs' times;
    /// writes bench.csv and bench.svg (exit code 4 on a verdict mismatch).
    Bench(bench_cmd::BenchArgs),
    /// Re-checks the controller library of a `dynabs run` output folder without trusting it:
    /// the strategy against the adapted spec, a funnel per used transition, every funnel's
    /// continuous-time proof and Monte Carlo figures, the composition of consecutive funnels
    /// (exit code 0 when everything holds, 1 with one line per failure, 2 for bad input).
    Verify(verify_cmd::VerifyArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    files::set_max_bytes(cli.max_input_mb << 20);
    let result = match cli.command {
        Command::Gr1(args) => gr1_cmd::run(&args),
        Command::Run(args) => run_cmd::run(&args),
        Command::Funnels(args) => funnels_cmd::run(&args),
        Command::Simulate(args) => simulate_cmd::run(&args),
        Command::Compile(args) => compile_cmd::run(&args),
        Command::Synth(args) => synth_cmd::run(&args),
        Command::Bench(args) => bench_cmd::run(&args),
        Command::Verify(args) => verify_cmd::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(e @ exit::CliError::Uncovered(_)) => {
            println!("{e}");
            exit::code_of(&e)
        }
        Err(e) => {
            eprintln!("error: {e}");
            exit::code_of(&e)
        }
    }
}
