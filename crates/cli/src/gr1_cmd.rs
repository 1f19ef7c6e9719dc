//! `dynabs gr1 SPEC`: the slugs-compatible synthesis front end.

use crate::args;
use crate::exit::CliError;
use clap::{Args, ValueEnum};
use gr1::symbolic::{Options, Solver};
use gr1::InitSemantics;
use pipeline::output::{check_output, write_atomic};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Layouts of `--strategy`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum StrategyFormat {
    /// slugs' JSON layout.
    Json,
    /// slugs' text layout.
    Text,
    /// Graphviz DOT.
    Dot,
}

/// Arguments of `dynabs gr1`.
#[derive(Args, Debug)]
pub struct Gr1Args {
    /// A `.slugsin` or `.structuredslugs` file.
    pub spec: PathBuf,
    /// slugs' `--sysInitRoboticsSemantics`: every initial state allowed by θe ∧ θs must be winning.
    #[arg(long)]
    pub robotics_init: bool,
    /// Write an explicit winning strategy here (when realizable).
    #[arg(long, value_name = "OUT")]
    pub strategy: Option<PathBuf>,
    /// Layout of the strategy file.
    #[arg(long, value_enum, default_value = "json")]
    pub strategy_format: StrategyFormat,
    /// Write an explicit environment strategy here (when unrealizable), as JSON.
    #[arg(long, value_name = "OUT")]
    pub counterstrategy: Option<PathBuf>,
    /// Verify the written strategy (or counter-strategy) with the independent explicit-state
    /// checker (exit code 4 if it fails: that would be a bug).
    #[arg(long)]
    pub check: bool,
    /// Time, node and strategy-size limits (`--max-strategy-states` also bounds `--check`
    /// and `--why`; when exceeded the verdict is printed and no strategy file is written).
    #[command(flatten)]
    pub limits: args::Limits,
    /// Keep the static variable order: no dynamic reordering (sifting) during synthesis.
    #[arg(long)]
    pub no_reorder: bool,
    /// Print timing and BDD statistics to stderr.
    #[arg(long)]
    pub stats: bool,
    /// When unrealizable, explain why on stderr: the losing initial states and a winning play
    /// of the environment (from the counter-strategy).
    #[arg(long)]
    pub why: bool,
}

/// The explanation of an unrealizable spec from its counter-strategy: the losing initial
/// states (up to 5) and a play of the environment's strategy (up to 8 steps, first successors,
/// until a state repeats), each state as the variables that are true.
fn why(counter: &gr1::strategy::CounterStrategy) -> String {
    let show = |n: usize| {
        let on: Vec<&str> = counter
            .variables
            .iter()
            .zip(&counter.nodes[n].state)
            .filter(|(_, &b)| b)
            .map(|(v, _)| v.as_str())
            .collect();
        format!("{{{}}}", on.join(", "))
    };
    let mut out = String::new();
    if counter.initial.is_empty() {
        out.push_str("why: no initial state of the system is winning (no choice satisfies SYS_INIT and can be kept up)\n");
        return out;
    }
    out.push_str(&format!(
        "why: the environment wins from {} initial state(s), e.g.:\n",
        counter.initial.len()
    ));
    for &n in counter.initial.iter().take(5) {
        out.push_str(&format!("  {}\n", show(n)));
    }
    out.push_str("a winning play of the environment (true variables per step):\n");
    let (play, loops) = counter.play(8);
    for n in play {
        out.push_str(&format!("  {}\n", show(n)));
    }
    if loops {
        out.push_str("  … and round again\n");
    }
    out
}

/// How long after `--timeout` the watchdog ends the process when the engine has not stopped by
/// itself (it checks its deadline between BDD operations; one operation cannot be cancelled).
const WATCHDOG_GRACE: Duration = Duration::from_secs(2);

/// Runs `dynabs gr1`.
pub fn run(args: &Gr1Args) -> Result<ExitCode, CliError> {
    let start = Instant::now();
    for out in [&args.strategy, &args.counterstrategy]
        .into_iter()
        .flatten()
    {
        check_output(out, &[&args.spec])?;
    }
    let spec = gr1::parse::parse_file(&args.spec)?;
    let semantics = if args.robotics_init {
        InitSemantics::Robotics
    } else {
        InitSemantics::Default
    };
    args.limits.watch(WATCHDOG_GRACE);
    let options = Options {
        reorder: !args.no_reorder,
        exact_winning_region: false,
        ..args.limits.options(semantics)
    };
    let solver = Solver::new(&spec, &options)?;
    let realizable = solver.realizable();
    if let Some(why) = solver.vacuous_assumptions()? {
        eprintln!(
            "warning: {}: the environment assumptions admit no run ({why}); every guarantee holds vacuously",
            args.spec.display()
        );
    }
    println!("{}", crate::exit::verdict_word(realizable));
    if realizable && (args.strategy.is_some() || args.check) {
        let strategy = solver.strategy(&spec)?.expect("realizable");
        if args.check {
            let report = pipeline::checked(&spec, &strategy, semantics)?;
            eprintln!(
                "check: strategy verified ({} reachable states, {} transitions)",
                report.reachable_nodes, report.edges
            );
        }
        if let Some(path) = &args.strategy {
            let text = match args.strategy_format {
                StrategyFormat::Json => strategy.to_json(),
                StrategyFormat::Text => strategy.to_text(),
                StrategyFormat::Dot => viz::dot::strategy_dot(&strategy, &|_, _| None),
            };
            write_atomic(path, text.as_bytes())?;
            eprintln!(
                "strategy: {} states written to {}",
                strategy.nodes.len(),
                path.display()
            );
        }
    }
    if !realizable && !args.why && args.counterstrategy.is_none() {
        eprintln!(
            "note: --why explains: the losing initial states and a winning play of the environment"
        );
    }
    if !realizable && (args.counterstrategy.is_some() || args.check || args.why) {
        let counter = solver.counter_strategy(&spec)?.expect("unrealizable");
        if args.why {
            eprint!("{}", why(&counter));
        }
        if args.check {
            let report = pipeline::checked(&spec, &counter, semantics)?;
            eprintln!(
                "check: counter-strategy verified ({} reachable states, {} transitions)",
                report.reachable_nodes, report.edges
            );
        }
        if let Some(path) = &args.counterstrategy {
            write_atomic(path, counter.to_json().as_bytes())?;
            eprintln!(
                "counter-strategy: {} states written to {}",
                counter.nodes.len(),
                path.display()
            );
        }
    }
    if args.stats {
        let s = solver.stats();
        eprintln!(
            "stats: vars {} | encode {:.3} s | solve {:.3} s | outer iterations {} | cpre {} | peak nodes {} | reorderings {} ({} undone, {:.3} s) | total {:.3} s",
            spec.variables.len(),
            s.encode_time.as_secs_f64(),
            s.solve_time.as_secs_f64(),
            s.outer_iterations,
            s.cpre_calls,
            s.peak_nodes,
            s.reorderings,
            s.reorderings_undone,
            s.reorder_time.as_secs_f64(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(crate::exit::verdict(realizable))
}
