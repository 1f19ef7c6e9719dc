//! `dynabs run MISSION_DIR`: Algorithm 1 end to end — adaptive synthesis, verified funnels,
//! a simulated closed-loop run, the report and the pictures.

use crate::args::Limits;
use crate::exit::CliError;
use crate::explain;
use crate::funnel_file;
use crate::journal::{self, Journal};
use crate::output::OutDir;
use abstraction::{ControlledAbstraction, Mission};
use clap::Args;
use funnels::{Funnel, FunnelBuilder, Settings as FunnelSettings};
use planner::algorithm::{run as algorithm1, Outcome, Propositions, Settings, Verdict};
use planner::funnel_impl::FunnelImplementer;
use planner::walk::{RegionId, Switch, UsedTransition};
use serde_json::json;
use sim::funnel::FunnelController;
use sim::run::{
    covering_initial, simulate_into, AtomicController, Environment, Layout, Reaction, Setup,
};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use viz::svg::{Canvas, Style};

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

/// Every file `dynabs run` writes into its output folder.
pub const RUN_OUTPUTS: &[&str] = &[
    "funnels.json",
    "funnels.journal",
    "abstraction.slugsin",
    "strategy.json",
    "strategy.dot",
    "counterstrategy.json",
    "map.svg",
    "funnels.svg",
    "run.svg",
    "report.json",
];

/// The files a mission is read from: no output may replace one of them.
pub fn mission_inputs(mission: &Mission) -> [PathBuf; 3] {
    [
        mission.dir.join("mission.toml"),
        mission.map_file.clone(),
        mission.spec_file.clone(),
    ]
}

/// Opens (creates and locks) the output folder of a command on `mission` that writes `names`.
pub fn open_out(mission: &Mission, out: &Path, names: &[&str]) -> Result<OutDir, CliError> {
    let inputs = mission_inputs(mission);
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    OutDir::open(out, &inputs, names)
}

fn propositions(
    spec: &gr1::Spec,
    abs: &ControlledAbstraction,
) -> Result<(Propositions, Layout), String> {
    let order = spec.state_order();
    let index = |name: &str| order.iter().position(|&v| spec.variables[v].name == name);
    let completion: Vec<usize> = abs
        .regions()
        .iter()
        .map(|r| {
            index(r)
                .ok_or_else(|| format!("the encoded spec has no completion proposition for `{r}`"))
        })
        .collect::<Result<_, _>>()?;
    let activation: Vec<Option<usize>> = abs
        .regions()
        .iter()
        .map(|r| index(&abstraction::activation_name(r)))
        .collect();
    let num_inputs = spec.inputs().len();
    let sensors: Vec<(String, usize)> = (0..num_inputs)
        .filter(|k| !completion.contains(k))
        .map(|k| (spec.variables[order[k]].name.clone(), k))
        .collect();
    let layout = Layout {
        completion: completion.clone(),
        activation: activation.clone(),
        sensors,
        num_inputs,
    };
    let props = Propositions {
        region_of: Box::new(move |s: &[bool]| completion.iter().position(|&k| s[k])),
        action_of: Box::new(move |s: &[bool]| {
            activation.iter().position(|k| k.is_some_and(|k| s[k]))
        }),
    };
    Ok((props, layout))
}

/// Runs Algorithm 1 on a mission, reusing the funnels cached in `out` unless `no_cache`
/// (re-validated, see `FunnelImplementer::preload`), saving each new one at once in the
/// journal, and writing the controller library back to the cache at the end.
pub fn plan<'m>(
    mission: &'m Mission,
    robot: &funnels::Unicycle,
    out: &OutDir,
    cache: Cache<'_>,
    limits: &Limits,
) -> Result<(Outcome<Funnel>, FunnelImplementer<'m>), CliError> {
    let builder = FunnelBuilder::new(&mission.map, robot, FunnelSettings::default());
    let mut implementer =
        FunnelImplementer::new(builder, &mission.map, mission.abstraction.regions())
            .map_err(CliError::BadInput)?;
    if std::io::stderr().is_terminal() {
        implementer.on_progress(progress_bar);
    }
    let cache_path = out.path("funnels.json");
    let fingerprint = implementer.fingerprint();
    let local = out.path("funnels.journal");
    let shared =
        journal::cache_folder(cache.folder).map(|d| journal::shared_path(&d, &fingerprint));
    if cache.reuse {
        let journals: Vec<&Path> = std::iter::once(local.as_path())
            .chain(shared.as_deref())
            .collect();
        let (memo, warnings) =
            funnel_file::load_memo(&cache_path, &journals, &fingerprint, &mission.abstraction);
        for w in warnings {
            eprintln!("warning: {w}");
        }
        if !memo.attempts.is_empty() || !memo.minimal.is_empty() {
            eprintln!(
                "cache: {} funnel attempts and {} minimal funnels (re-validating)",
                memo.attempts.len(),
                memo.minimal.len(),
            );
        }
        for w in implementer.preload(memo) {
            eprintln!("warning: {}: {w}; recomputing", cache_path.display());
        }
    }
    let journal = open_journal(shared.as_deref(), &local, &fingerprint, mission);
    if let Some(j) = &journal {
        let recorder = j.clone();
        implementer.on_record(move |r| recorder.record(r));
    }
    let encode = |abs: &ControlledAbstraction| -> Result<(gr1::Spec, Propositions), String> {
        let spec = mission.encode(abs).map_err(|e| e.to_string())?;
        let (props, _) = propositions(&spec, abs)?;
        Ok((spec, props))
    };
    let settings = Settings {
        synthesis: limits.options(mission.init),
        ..Settings::default()
    };
    let outcome = algorithm1(
        mission.abstraction.clone(),
        &encode,
        &mut implementer,
        &settings,
        &mut |i, it| {
            eprintln!(
            "iteration {}: synthesis {:.3} s, {} strategy states, {} transitions, funnels computed {} / from the cache {} / reused {}, P_fail {}, adaptations {}",
            i + 1,
            it.synthesis_time.as_secs_f64(),
            it.strategy_states,
            it.transitions,
            it.funnels_computed,
            it.funnels_cached,
            it.funnels_reused,
            it.p_fail.len(),
            it.adaptations.len()
        );
            for a in &it.adaptations {
                eprintln!("  adapted: {a}");
            }
        },
    )?;
    if !outcome.bridges.is_empty() {
        // A takeover is the new transition's own funnel (no bridge was built).
        let (mut built, mut takeovers, mut sdps, mut missing) = (0, 0, 0, 0);
        for (s, b) in &outcome.bridges {
            let own = outcome.controllers.get(&s.target());
            for (_, f) in &b.bridges {
                if Some(f) == own {
                    takeovers += 1;
                } else {
                    built += 1;
                    sdps += f.sdp_count;
                }
            }
            missing += b.missing.len();
        }
        let without = outcome
            .bridges
            .values()
            .filter(|b| b.bridges.is_empty())
            .count();
        eprintln!(
            "reactive composition: {} mid-flight switches; {built} bridges built ({sdps} SDPs), {takeovers} takeovers by the new transition's funnel, {missing} bridge times without either; {without} switches without any bridge; {:.1} s",
            outcome.bridges.len(),
            outcome.bridge_time.as_secs_f64()
        );
        let abs = &outcome.abstraction;
        for (s, b) in outcome.bridges.iter().filter(|(_, b)| b.bridges.is_empty()) {
            let f = &s.from;
            eprintln!(
                "  not reactively composable (waits for the completion): ({}, {}, a_{}) → a_{}: {}",
                f.pred.map_or("-", |p| abs.name(p)),
                abs.name(f.region),
                abs.name(f.action),
                abs.name(s.to),
                b.missing
                    .first()
                    .map_or("no bridge time while the robot is in the region", |m| &m.1)
            );
        }
    }
    // The controller library, and the memo that is the cache of the next run.
    let record = funnel_file::StoredMission {
        map: mission.map.to_toml_string(),
        robot: *robot,
        settings: FunnelSettings::default(),
        regions: outcome.abstraction.regions().to_vec(),
        init: match mission.init {
            gr1::spec::InitSemantics::Default => "default",
            gr1::spec::InitSemantics::Robotics => "robotics",
        }
        .to_string(),
    };
    let text = funnel_file::to_json(
        &implementer.fingerprint(),
        record,
        &outcome.abstraction,
        &outcome.controllers,
        implementer.memo(),
    );
    out.write("funnels.json", text.as_bytes())?;
    if let Some(j) = journal {
        j.finish();
    }
    // A journal a killed run left in the output folder: replayed above, in funnels.json now.
    let _ = std::fs::remove_file(&local);
    Ok((outcome, implementer))
}

/// Whether and where a run reuses cached funnels.
#[derive(Clone, Copy, Debug)]
pub struct Cache<'p> {
    /// Reuse cached funnels (re-validated); new ones are saved either way.
    pub reuse: bool,
    /// `--cache DIR`.
    pub folder: Option<&'p Path>,
}

/// The journal new funnels go to: the shared one, or (without a cache folder, or when it
/// cannot be written) one in the output folder.
fn open_journal<'m>(
    shared: Option<&Path>,
    local: &Path,
    fingerprint: &str,
    mission: &'m Mission,
) -> Option<std::sync::Arc<Journal<'m>>> {
    let abs = &mission.abstraction;
    let opened = match shared.map(|p| (p, Journal::open(p, fingerprint, abs, false))) {
        Some((_, Ok(j))) => Ok(j),
        Some((p, Err(e))) => {
            eprintln!(
                "warning: {}: the shared funnel cache cannot be written ({e}); using {}",
                p.display(),
                local.display()
            );
            Journal::open(local, fingerprint, abs, true)
        }
        None => Journal::open(local, fingerprint, abs, true),
    };
    match opened {
        Ok(j) => Some(std::sync::Arc::new(j)),
        Err(e) => {
            eprintln!(
                "warning: {}: cannot open the funnel journal ({e}); funnels are saved only when the run ends",
                local.display()
            );
            None
        }
    }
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

/// The robot model of a mission.
pub fn robot_of(mission: &Mission) -> funnels::Unicycle {
    let r = &mission.robot;
    funnels::Unicycle::new(r.v, r.omega_max).with_disturbance(funnels::Disturbance {
        velocity: r.disturbance_velocity,
        turn_rate: r.disturbance_turn_rate,
    })
}

/// Runs `dynabs run`.
pub fn run(args: &RunArgs) -> Result<ExitCode, CliError> {
    let start = Instant::now();
    crate::simulate_cmd::check_seconds("--sim-time", args.sim_time, args.max_seconds)?;
    let mission = Mission::load(&args.mission)?;
    let out = args.out.clone().unwrap_or_else(|| mission.dir.join("out"));
    let out = open_out(&mission, &out, RUN_OUTPUTS)?;
    args.limits.watch(std::time::Duration::from_secs(2));
    let robot = robot_of(&mission);
    let cache = Cache {
        reuse: !args.no_cache,
        folder: args.cache.as_deref(),
    };
    let (outcome, implementer) = plan(&mission, &robot, &out, cache, &args.limits)?;
    let abs = &outcome.abstraction;
    out.write(
        "abstraction.slugsin",
        gr1::write::slugsin(&outcome.spec).as_bytes(),
    )?;
    if let Some(strategy) = &outcome.strategy {
        out.write("strategy.json", strategy.to_json().as_bytes())?;
        let label = |_: usize, s: &[bool]| Some(abs.state_label(&strategy.variables, s));
        out.write(
            "strategy.dot",
            viz::dot::strategy_dot(strategy, &label).as_bytes(),
        )?;
    } else {
        out.remove_stale(&["strategy.json", "strategy.dot"]);
    }
    let why = explain::explain(&outcome, abs, &args.limits.options(mission.init))?;
    match why.as_ref().and_then(|w| w.counter.as_ref()) {
        Some(c) => out.write("counterstrategy.json", c.to_json().as_bytes())?,
        None => out.remove_stale(&["counterstrategy.json"]),
    }
    let env = Environment::Random {
        seed: 1,
        mean_interval: 20.0,
    };
    let request = SimRequest {
        env,
        reaction: Reaction::AtCompletion,
        seconds: args.sim_time,
        start: Start::Nominal,
    };
    let run = simulate_outcome(&mission, &outcome, &robot, request, &mut |_| {})?;
    write_pictures(&mission, &outcome, &implementer, &out)?;
    if let Some(r) = &run {
        out.write("run.svg", run_svg(&mission, r).as_bytes())?;
    } else {
        out.remove_stale(&["run.svg"]);
    }
    let report = report_json(
        &outcome,
        &implementer,
        &robot,
        run.as_ref(),
        why.as_ref(),
        start.elapsed().as_secs_f64(),
    );
    out.write(
        "report.json",
        serde_json::to_string_pretty(&report)
            .expect("json")
            .as_bytes(),
    )?;
    print_summary(&mission, &outcome, run.as_ref(), why.as_ref(), out.dir());
    Ok(ExitCode::from(match outcome.verdict {
        Verdict::Implementable => 0,
        Verdict::Unrealizable | Verdict::Stuck => 1,
    }))
}

fn controller_for<'a>(
    outcome: &'a Outcome<Funnel>,
    robot: &funnels::Unicycle,
) -> BTreeMap<UsedTransition, FunnelController<'a>> {
    let abs = &outcome.abstraction;
    outcome
        .controllers
        .iter()
        .map(|(t, f)| {
            let allowed = abs
                .effective_invariant(t.pred, t.region, t.action)
                .map(|s| s.iter().copied().collect())
                .unwrap_or_else(|| vec![t.region, t.action]);
            (*t, FunnelController::new(f, *robot, allowed))
        })
        .collect()
}

/// Where a simulated run starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// The nominal start of an initial funnel.
    Nominal,
    /// This pose (x, y, θ).
    Pose([f64; 3]),
    /// A pose drawn from this seed: (x, y) uniform in the initial region's interior (at least
    /// two minimum turning radii 2 v / ω_max from its boundary), θ uniform.
    Random(u64),
}

/// What to simulate.
pub struct SimRequest<'e> {
    /// The sensors' environment.
    pub env: Environment<'e>,
    /// When sensor changes reach the strategy.
    pub reaction: Reaction,
    /// Simulated seconds.
    pub seconds: f64,
    /// Where the robot starts.
    pub start: Start,
}

/// A pose for [`Start::Random`]: in the region of the strategy's first initial state.
fn random_start(
    mission: &Mission,
    robot: &funnels::Unicycle,
    region: Option<RegionId>,
    abs: &ControlledAbstraction,
    seed: u64,
) -> Result<[f64; 3], CliError> {
    let name = region.map(|r| abs.name(r)).unwrap_or("?");
    let m = mission.map.region_index(name).ok_or_else(|| {
        CliError::Internal(format!("the initial region `{name}` is not in the map"))
    })?;
    let mut rng = sim::run::Rng::new(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut uniform = move || rng.uniform();
    let margin = 2.0 * robot.v / robot.omega_max;
    let allowed = mission
        .map
        .allowed(&workspace::RegionSet::from_indices([m]));
    let p = allowed
        .sample_interior(margin, &mut uniform, 100_000)
        .ok_or_else(|| {
            CliError::BadInput(format!(
                "--start random: region `{name}` has no point {margin:.2} m (two minimum turning radii) from its boundary"
            ))
        })?;
    let theta = std::f64::consts::PI * (2.0 * uniform() - 1.0);
    Ok([p[0], p[1], theta])
}

/// Simulates the closed loop of an implementable outcome (`Ok(None)` when it is not). A start
/// other than the nominal one must lie in the inlet of an initial funnel of its region, else
/// [`CliError::Uncovered`].
pub fn simulate_outcome(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    robot: &funnels::Unicycle,
    request: SimRequest<'_>,
    sink: &mut dyn FnMut(&sim::run::Sample),
) -> Result<Option<sim::run::Run>, CliError> {
    let SimRequest {
        env,
        reaction,
        seconds,
        start,
    } = request;
    let (Verdict::Implementable, Some(strategy)) = (&outcome.verdict, &outcome.strategy) else {
        return Ok(None);
    };
    let abs = &outcome.abstraction;
    let (_, layout) = propositions(&outcome.spec, abs).map_err(CliError::Internal)?;
    let controllers = controller_for(outcome, robot);
    // Where a continuous state is, in abstraction region ids.
    let to_abs: Vec<Option<RegionId>> = mission
        .map
        .regions()
        .iter()
        .map(|r| abs.region_id(&r.name))
        .collect();
    let region_at = |x: &[f64]| {
        mission
            .map
            .region_containing([x[0], x[1]])
            .and_then(|m| to_abs[m])
    };
    let controller = |t: &UsedTransition| -> Option<&dyn AtomicController> {
        controllers
            .get(t)
            .or_else(|| {
                controllers
                    .iter()
                    .find(|(k, _)| k.region == t.region && k.action == t.action)
                    .map(|(_, c)| c)
            })
            .map(|c| c as &dyn AtomicController)
    };
    // The bridges, as controllers with the invariant of the transition that takes over.
    let bridges: BTreeMap<Switch, Vec<(f64, FunnelController<'_>)>> = outcome
        .bridges
        .iter()
        .map(|(s, b)| {
            let target = s.target();
            let allowed = abs
                .effective_invariant(target.pred, target.region, target.action)
                .map(|set| set.iter().copied().collect())
                .unwrap_or_else(|| vec![target.region, target.action]);
            let list = b
                .bridges
                .iter()
                .map(|(t, f)| (*t, FunnelController::new(f, *robot, allowed.clone())))
                .collect();
            (*s, list)
        })
        .collect();
    let bridge = |s: &Switch, tau: f64| -> Option<(f64, &dyn AtomicController)> {
        bridges
            .get(s)?
            .iter()
            .find(|(t, _)| *t >= tau)
            .map(|(t, c)| (*t, c as &dyn AtomicController))
    };
    let Some((_, first)) = outcome.controllers.iter().find(|(t, _)| t.pred.is_none()) else {
        return Ok(None);
    };
    let initial_region = strategy
        .initial
        .first()
        .and_then(|&n| layout.region_of(&strategy.nodes[n].state));
    let x0 = match start {
        Start::Nominal => first.trajectory.states[0].clone(),
        Start::Pose(p) => p.to_vec(),
        Start::Random(seed) => random_start(mission, robot, initial_region, abs, seed)?.to_vec(),
    };
    let setup = Setup {
        spec: &outcome.spec,
        strategy,
        layout,
        region_at: &region_at,
        controller: &controller,
        bridge: &bridge,
        reaction,
        disturbance: [robot.disturbance.velocity, robot.disturbance.turn_rate],
        region_names: abs.regions(),
    };
    if start != Start::Nominal && covering_initial(&setup, &x0).is_none() {
        let here = region_at(&x0).map_or("no region", |r| abs.name(r));
        return Err(CliError::Uncovered(format!(
            "the start ({:.3}, {:.3}, {:.3}) in {here} is in no inlet of an initial funnel: not covered, nothing simulated (no guarantee holds from there)",
            x0[0], x0[1], x0[2]
        )));
    }
    let dt = first.trajectory.dt;
    Ok(Some(simulate_into(&setup, x0, env, seconds, dt, 5, sink)))
}

fn write_pictures(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    implementer: &FunnelImplementer<'_>,
    out: &OutDir,
) -> Result<(), CliError> {
    let map = &mission.map;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    out.write("map.svg", canvas.finish().as_bytes())?;
    // funnels.svg: every funnel's slices; adapted invariants highlighted (the paper's Fig. 5).
    let abs = &outcome.abstraction;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    for (_, set) in abs.conditioned_invariants() {
        for &r in set.iter() {
            if let Some(m) = map.region_index(abs.name(r)) {
                canvas.polygon(&map.regions()[m].polygon, &Style::filled("#fdae6b", 0.35));
            }
        }
    }
    for (t, f) in &outcome.controllers {
        let adapted = abs
            .conditioned_invariant(t.pred, t.region, t.action)
            .is_some();
        let colour = if adapted { "#d62728" } else { "#2171b5" };
        // A funnel tree: every branch.
        for branch in f.tree() {
            draw_funnel(&mut canvas, branch, colour);
        }
    }
    // Where the failed transitions had to start (their start contracts), in red.
    for t in implementer.failures.keys() {
        if let Some(e) = implementer
            .start_contract(t)
            .and_then(|c| c.xy_projection())
        {
            canvas.ellipse(e.center(), e.matrix(), &Style::filled("#d62728", 0.8));
            let c = e.center();
            canvas.text(
                [c[0] + 0.1, c[1] + 0.1],
                &format!("✗ {}", abs.name(t.action)),
                9.0,
                "#d62728",
            );
        }
    }
    canvas.caption(
        0,
        &format!(
            "{} funnels (red: adapted invariant); adapted invariants shaded; ✗: start of a failed transition, by its target",
            outcome.controllers.len()
        ),
    );
    out.write("funnels.svg", canvas.finish().as_bytes())?;
    Ok(())
}

/// A funnel over the map: a dozen slices' xy-projections and the nominal path.
pub fn draw_funnel(canvas: &mut Canvas, f: &Funnel, colour: &str) {
    let step = (f.trajectory.len() / 12).max(1);
    for i in (0..=f.trajectory.len()).step_by(step) {
        if let Some(e) = f.slice_at(i).xy_projection() {
            canvas.ellipse(e.center(), e.matrix(), &Style::filled(colour, 0.12));
        }
    }
    // About 200 points per path (the grid has one every 10 ms), and always the end.
    let states = &f.trajectory.states;
    let every = (states.len() / 200).max(1);
    let path: Vec<[f64; 2]> = states
        .iter()
        .step_by(every)
        .chain(states.last())
        .map(|s| [s[0], s[1]])
        .collect();
    canvas.polyline(&path, &Style::stroke(colour, 1.2));
}

/// run.svg: the simulated execution, red while some sensor is true (the paper's Fig. 6).
pub fn run_svg(mission: &Mission, run: &sim::run::Run) -> String {
    let map = &mission.map;
    let mut canvas = Canvas::new(map, 800.0);
    canvas.map(map);
    let mut segment: Vec<[f64; 2]> = Vec::new();
    let mut alarmed = false;
    for s in &run.samples {
        let now = s.sensors.iter().any(|&b| b);
        if now != alarmed && !segment.is_empty() {
            let colour = if alarmed { "#d62728" } else { "#08519c" };
            segment.push([s.x[0], s.x[1]]);
            canvas.polyline(&segment, &Style::stroke(colour, 2.0));
            segment = vec![[s.x[0], s.x[1]]];
        }
        alarmed = now;
        segment.push([s.x[0], s.x[1]]);
    }
    if segment.len() > 1 {
        canvas.polyline(
            &segment,
            &Style::stroke(if alarmed { "#d62728" } else { "#08519c" }, 2.0),
        );
    }
    if let Some(s) = run.samples.first() {
        canvas.dot([s.x[0], s.x[1]], 4.0, "#000");
    }
    canvas.caption(
        0,
        &format!(
            "simulated {:.0} s; red: a sensor is true; {} monitor violations",
            run.samples.last().map_or(0.0, |s| s.t),
            run.violations.len()
        ),
    );
    canvas.finish()
}

/// The funnel trees of an outcome, (trees, branches in all): among the transitions' funnels,
/// and among the bridges.
fn funnel_trees(outcome: &Outcome<Funnel>) -> ((usize, usize), (usize, usize)) {
    let bridges = outcome
        .bridges
        .values()
        .flat_map(|b| b.bridges.iter().map(|(_, f)| f));
    (
        planner::funnel_impl::tree_counts(outcome.controllers.values()),
        planner::funnel_impl::tree_counts(bridges),
    )
}

fn report_json(
    outcome: &Outcome<Funnel>,
    implementer: &FunnelImplementer<'_>,
    robot: &funnels::Unicycle,
    run: Option<&sim::run::Run>,
    why: Option<&explain::Unrealizability>,
    total: f64,
) -> serde_json::Value {
    let abs = &outcome.abstraction;
    let name = |r: RegionId| abs.name(r).to_string();
    let triple = |t: &UsedTransition| json!({ "pred": t.pred.map(name), "region": name(t.region), "action": name(t.action) });
    // Funnel trees (funnels::tree): a single funnel has no branches.
    let tree_branches = |f: &Funnel| f.tree().count() * usize::from(!f.branches.is_empty());
    let ((trees, branches), (bridge_trees, bridge_branches)) = funnel_trees(outcome);
    let trees_json = json!({
        "transitions": trees,
        "branches": branches,
        "bridges": bridge_trees,
        "bridge_branches": bridge_branches,
    });
    json!({
        "robot": {
            "v": robot.v,
            "omega_max": robot.omega_max,
            "disturbance": { "velocity": robot.disturbance.velocity, "turn_rate": robot.disturbance.turn_rate },
        },
        "realizable": outcome.verdict != Verdict::Unrealizable,
        "implementable": outcome.verdict == Verdict::Implementable,
        "realizability_calls": outcome.realizability_calls,
        "memory_propositions": abs.memories().iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
        "iterations": outcome.iterations.iter().map(|it| json!({
            "p_fail": it.p_fail.iter().map(triple).collect::<Vec<_>>(),
            "adaptations": it.adaptations.iter().map(|a| a.to_string()).collect::<Vec<_>>(),
            "synthesis_time_s": it.synthesis_time.as_secs_f64(),
            "funnels_computed": it.funnels_computed,
            "funnels_reused": it.funnels_reused,
            "strategy_states": it.strategy_states,
            "memory_propositions": it.memory_propositions,
        })).collect::<Vec<_>>(),
        "funnels": outcome.controllers.iter().map(|(t, f)| json!({
            "transition": triple(t),
            // Built (proved by construction) or re-proved in this run; this run's Monte Carlo.
            "verified": f.mc.passed(),
            "proof": "continuous",
            "proof_intervals": f.tree().map(|b| b.certificates.len()).sum::<usize>(),
            "sdp_count": f.sdp_count,
            "mc_samples": f.mc.samples,
            "mc_escapes": f.mc.escapes,
            "inlet_volume": f.inlet_volume(),
            "duration_s": f.trajectory.duration(),
            "tree_branches": tree_branches(f),
        })).collect::<Vec<_>>(),
        "funnel_trees": trees_json,
        "failures": implementer.failures.iter().map(|(t, why)| json!({ "transition": triple(t), "reason": why })).collect::<Vec<_>>(),
        "funnels_from_cache": implementer.cache_hits,
        "reactive_composition": outcome.bridges.iter().map(|(s, b)| json!({
            "active": triple(&s.from),
            "switch_to": name(s.to),
            "bridges_at_s": b.bridges.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
            "takeovers_at_s": b.bridges.iter().filter(|(_, f)| outcome.controllers.get(&s.target()) == Some(f)).map(|(t, _)| *t).collect::<Vec<_>>(),
            "bridge_sdp_count": b.bridges.iter().filter(|(_, f)| outcome.controllers.get(&s.target()) != Some(f)).map(|(_, f)| f.sdp_count).sum::<usize>(),
            "bridge_mc_samples": b.bridges.iter().map(|(_, f)| f.mc.samples).sum::<usize>(),
            "bridge_mc_escapes": b.bridges.iter().map(|(_, f)| f.mc.escapes).sum::<usize>(),
            "missing": b.missing.iter().map(|(t, why)| json!({ "at_s": t, "reason": why })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "bridge_time_s": outcome.bridge_time.as_secs_f64(),
        "unrealizable": why.map(|w| json!({
            "after_iteration": w.after_iteration,
            "adaptations": w.adaptations,
            "counterstrategy_states": w.counter.as_ref().map(|c| c.nodes.len()),
            "first_moves": w.first_moves,
        })),
        "simulation": run.map(|r| json!({
            "seconds": r.samples.last().map_or(0.0, |s| s.t),
            "visits": r.visits.iter().map(|&v| name(v)).collect::<Vec<_>>(),
            "violations": r.violations.iter().map(|v| format!("{:.2} s {:?}: {}", v.t, v.kind, v.message)).collect::<Vec<_>>(),
            "mid_flight_switches": r.switches,
            "deferred_switches": r.deferred,
        })),
        "time_s": {
            "total": total,
            "synthesis": outcome.synthesis_time.as_secs_f64(),
            "funnels": outcome.funnel_time.as_secs_f64(),
        },
    })
}

fn print_summary(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    run: Option<&sim::run::Run>,
    why: Option<&explain::Unrealizability>,
    out: &Path,
) {
    println!("mission {}: {:?}", mission.name, outcome.verdict);
    if let Some(w) = why {
        match w.after_iteration {
            Some(i) => println!(
                "unrealizable after the adaptations of iteration {i}:\n  {}",
                w.adaptations.join("\n  ")
            ),
            None => println!("the original specification is unrealizable"),
        }
        match &w.counter {
            Some(c) if c.nodes.is_empty() => {
                println!("the environment wins at once: no initial state of the robot is winning")
            }
            Some(c) => println!(
                "the environment wins ({} counter-strategy states, checked), e.g.:\n  {}",
                c.nodes.len(),
                w.first_moves.join("\n  → ")
            ),
            None => println!("(the counter-strategy is too large to extract)"),
        }
    }
    println!("realizability calls: {}", outcome.realizability_calls);
    println!("\n  memory propositions | synthesis time (s)");
    for it in &outcome.iterations {
        println!(
            "  {:>19} | {:.3}",
            it.memory_propositions,
            it.synthesis_time.as_secs_f64()
        );
    }
    let escapes: usize = outcome
        .controllers
        .values()
        .flat_map(|f| f.tree())
        .map(|f| f.mc.escapes)
        .sum();
    println!(
        "\nfunnels: {} verified, {} Monte Carlo escapes",
        outcome.controllers.len(),
        escapes
    );
    let ((trees, branches), (bridge_trees, bridge_branches)) = funnel_trees(outcome);
    if trees + bridge_trees > 0 {
        println!(
            "funnel trees: {trees} transitions ({branches} branches), {bridge_trees} bridges ({bridge_branches} branches)"
        );
    }
    if let Some(r) = run {
        println!(
            "simulation: {:.0} s, {} regions visited, {} monitor violations",
            r.samples.last().map_or(0.0, |s| s.t),
            r.visits.len(),
            r.violations.len()
        );
    }
    println!(
        "time: {:.1} s total ({:.1} s synthesis, {:.1} s funnels)",
        outcome.synthesis_time.as_secs_f64() + outcome.funnel_time.as_secs_f64(),
        outcome.synthesis_time.as_secs_f64(),
        outcome.funnel_time.as_secs_f64()
    );
    let mut files = vec![
        "report.json",
        "funnels.json",
        "abstraction.slugsin",
        "map.svg",
        "funnels.svg",
    ];
    if outcome.strategy.is_some() {
        files.extend(["strategy.json", "strategy.dot"]);
    }
    if why.is_some_and(|w| w.counter.is_some()) {
        files.push("counterstrategy.json");
    }
    if run.is_some() {
        files.push("run.svg");
    }
    println!("outputs in {}: {}", out.display(), files.join(" "));
}
