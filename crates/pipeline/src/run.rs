//! The main job, `dynabs run` and `Mission.run` in Python: Algorithm 1 with verified funnels,
//! the strategy and (when unrealizable) the checked counter-strategy, a simulated closed-loop
//! run, the pictures and report.json, all written atomically into the output folder.

use crate::error::Error;
use crate::explain::{self, Unrealizability};
use crate::mission::Mission;
use crate::output::OutDir;
use crate::pictures::{run_svg, write_pictures};
use crate::plan::{open_out, plan, Log, PlanOptions, RUN_OUTPUTS};
use crate::report::{report_json, summary};
use crate::simulate::{Controllers, SimRequest, Start};
use funnels::{Funnel, Unicycle};
use planner::algorithm::{Outcome, Verdict};
use sim::run::{Environment, Reaction};
use std::path::PathBuf;
use std::time::Instant;

/// Start poses sampled for `coverage.start` in report.json.
pub const COVERAGE_SAMPLES: usize = 1000;

/// What the main job is asked to do.
#[derive(Clone, Debug)]
pub struct RunOptions<'p> {
    /// The output folder (None: the mission folder's `out`).
    pub out: Option<PathBuf>,
    /// How Algorithm 1 runs.
    pub plan: PlanOptions<'p>,
    /// Seconds of closed-loop simulation for run.svg.
    pub sim_time: f64,
}

/// A planned mission: the controller library and everything the run wrote about it.
pub struct Plan {
    /// The mission it was planned for.
    pub mission: Mission,
    /// The robot model its funnels were verified for.
    pub robot: Unicycle,
    /// Algorithm 1's outcome: verdict, final abstraction and spec, strategy, funnels.
    pub outcome: Outcome<Funnel>,
    /// The content of report.json.
    pub report: serde_json::Value,
    /// The summary `dynabs run` prints.
    pub summary: String,
    /// The output folder.
    pub out: PathBuf,
}

impl Plan {
    /// Whether every transition the strategy uses has a verified funnel.
    pub fn implementable(&self) -> bool {
        self.outcome.verdict == Verdict::Implementable
    }
}

/// Runs the main job on a loaded mission.
pub fn run(mission: Mission, options: &RunOptions<'_>, log: Log<'_>) -> Result<Plan, Error> {
    let start = Instant::now();
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| mission.dir.join("out"));
    let out = open_out(&mission, &out, RUN_OUTPUTS)?;
    let robot = mission.robot;
    let (outcome, implementer) = plan(&mission, &robot, &out, &options.plan, log)?;
    let why = write_machines(&outcome, &mission, &out, &options.plan)?;
    let request = SimRequest {
        env: Environment::Random {
            seed: 1,
            mean_interval: 20.0,
        },
        reaction: Reaction::AtCompletion,
        seconds: options.sim_time,
        start: Start::Nominal,
    };
    let controllers = Controllers::new(&mission, &outcome, robot)?;
    let run = controllers
        .as_ref()
        .map(|c| c.simulate(request, &mut |_| {}))
        .transpose()?;
    let coverage = controllers
        .as_ref()
        .and_then(|c| c.start_coverage(COVERAGE_SAMPLES, 1));
    drop(controllers);
    let switches = crate::report::SwitchMeasures::of(&mission, &outcome);
    write_pictures(&mission, &outcome, &implementer, &out)?;
    match &run {
        Some(r) => out.write("run.svg", run_svg(&mission, r).as_bytes())?,
        None => out.remove_stale(&["run.svg"]),
    }
    let seconds = start.elapsed().as_secs_f64();
    let report = report_json(
        &outcome,
        &implementer,
        &robot,
        run.as_ref(),
        why.as_ref(),
        &crate::report::CoverageMeasures {
            start: coverage.as_ref(),
            switches: &switches,
            target: mission.coverage.target,
        },
        seconds,
    );
    let text = serde_json::to_string_pretty(&report).expect("a JSON value prints");
    out.write("report.json", text.as_bytes())?;
    let mut summary = summary(
        &mission,
        &outcome,
        run.as_ref(),
        why.as_ref(),
        out.dir(),
        seconds,
    );
    if let Some(c) = &coverage {
        summary.push_str(&format!(
            "start coverage (sampled): {:.2} % of {} poses in the interior of {}, any heading, lie in an initial funnel's inlet\n",
            100.0 * c.fraction,
            c.samples,
            outcome.abstraction.name(c.region)
        ));
    }
    drop(implementer);
    Ok(Plan {
        robot,
        report,
        summary,
        out: out.dir().to_path_buf(),
        outcome,
        mission,
    })
}

/// Writes the final spec, the strategy (JSON and DOT with region names) or, when the outcome
/// is unrealizable, the checked counter-strategy; removes the ones this verdict makes stale.
fn write_machines(
    outcome: &Outcome<Funnel>,
    mission: &Mission,
    out: &OutDir,
    options: &PlanOptions<'_>,
) -> Result<Option<Unrealizability>, Error> {
    let abs = &outcome.abstraction;
    out.write(
        "abstraction.slugsin",
        gr1::write::slugsin(&outcome.spec).as_bytes(),
    )?;
    if let Some(strategy) = &outcome.strategy {
        out.write("strategy.json", strategy.to_json().as_bytes())?;
        let label = |_: usize, s: &[bool]| Some(abs.state_label(&strategy.variables, s));
        let dot = viz::dot::strategy_dot(strategy, &label);
        out.write("strategy.dot", dot.as_bytes())?;
    } else {
        out.remove_stale(&["strategy.json", "strategy.dot"]);
    }
    let why = explain::explain(outcome, abs, &options.synthesis_for(mission))?;
    match why.as_ref().and_then(|w| w.counter.as_ref()) {
        Some(c) => out.write("counterstrategy.json", c.to_json().as_bytes())?,
        None => out.remove_stale(&["counterstrategy.json"]),
    }
    Ok(why)
}
