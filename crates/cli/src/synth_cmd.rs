//! `dynabs synth MISSION_DIR`: the high-level synthesis alone, on the initial abstraction (the
//! topology graph): verdict, strategy (JSON + DOT with region names), independent check.

use crate::args::Limits;
use crate::exit::CliError;
use clap::Args;
use gr1::symbolic::Solver;
use pipeline::plan::open_out;
use pipeline::Mission;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `dynabs synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// A mission folder (mission.toml, map, spec).
    pub mission: PathBuf,
    /// Output folder for spec.slugsin, strategy.json and strategy.dot (counterstrategy.json
    /// when unrealizable); default MISSION_DIR/out/synth.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Time, node and strategy-size limits.
    #[command(flatten)]
    pub limits: Limits,
}

/// Every file `dynabs synth` writes.
const OUTPUTS: &[&str] = &[
    "spec.slugsin",
    "strategy.json",
    "strategy.dot",
    "counterstrategy.json",
];

/// Runs `dynabs synth`.
pub fn run(args: &SynthArgs) -> Result<ExitCode, CliError> {
    let mission = Mission::load(&args.mission)?;
    let abs = &mission.abstraction;
    let spec = mission.encode(abs)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| mission.dir.join("out").join("synth"));
    let out = open_out(&mission, &out, OUTPUTS)?;
    args.limits.watch(std::time::Duration::from_secs(2));
    out.write("spec.slugsin", gr1::write::slugsin(&spec).as_bytes())?;
    let options = args.limits.options(mission.init);
    let solver = Solver::new(&spec, &options)?;
    let realizable = solver.realizable();
    println!("{}", crate::exit::verdict_word(realizable));
    if realizable {
        let strategy = solver.strategy(&spec)?.expect("realizable");
        let report = pipeline::checked(&spec, &strategy, mission.init)?;
        out.write("strategy.json", strategy.to_json().as_bytes())?;
        let label = |_: usize, s: &[bool]| Some(abs.state_label(&strategy.variables, s));
        let dot = viz::dot::strategy_dot(&strategy, &label);
        out.write("strategy.dot", dot.as_bytes())?;
        out.remove_stale(&["counterstrategy.json"]);
        eprintln!(
            "strategy: {} states ({} reachable, {} transitions, checked) written to {}",
            strategy.nodes.len(),
            report.reachable_nodes,
            report.edges,
            out.dir().display()
        );
    } else {
        let counter = solver.counter_strategy(&spec)?.expect("unrealizable");
        pipeline::checked(&spec, &counter, mission.init)?;
        out.write("counterstrategy.json", counter.to_json().as_bytes())?;
        out.remove_stale(&["strategy.json", "strategy.dot"]);
        eprintln!(
            "counter-strategy: {} states (checked) written to {}",
            counter.nodes.len(),
            out.dir().display()
        );
    }
    Ok(crate::exit::verdict(realizable))
}
