//! The closed loop of a planned mission: the funnels as atomic controllers, where the robot
//! starts (a nominal pose, a given one, or one drawn in the initial region's interior), and
//! the simulation (`sim`) with the strategy.

use crate::error::Error;
use crate::mission::Mission;
use crate::output::OutDir;
use crate::plan::{plan, Log, PlanOptions};
use abstraction::{ControlledAbstraction, Layout};
use funnels::{Funnel, Unicycle};
use gr1::strategy::Strategy;
use planner::algorithm::{Outcome, Verdict};
use planner::walk::{RegionId, Transition};
use sim::events::Script;
use sim::funnel::FunnelController;
use sim::run::Sample;
use sim::run::{
    covering_initial, simulate_into, AtomicController, Environment, Library, Reaction, Setup,
};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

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

/// Where [`Start::Random`] poses are drawn: the interior of a region, the points at least
/// two minimum turning radii 2 v / ω_max from its boundary (built once, drawn from many times).
pub(crate) struct Interior<'m> {
    allowed: workspace::AllowedSet<'m>,
    margin: f64,
    name: &'m str,
}

impl<'m> Interior<'m> {
    /// The interior of abstraction region `region` of `mission`'s map.
    pub(crate) fn of(
        mission: &'m Mission,
        robot: &Unicycle,
        name: &'m str,
    ) -> Result<Interior<'m>, Error> {
        let m = mission.map.region_index(name).ok_or_else(|| {
            Error::Internal(format!("the initial region `{name}` is not in the map"))
        })?;
        Ok(Interior {
            allowed: mission
                .map
                .allowed(&workspace::RegionSet::from_indices([m])),
            margin: 2.0 * robot.v / robot.omega_max,
            name,
        })
    }

    /// The pose of a seed: (x, y) uniform in the interior, θ uniform.
    pub(crate) fn draw(&self, seed: u64) -> Result<[f64; 3], Error> {
        let mut rng = sim::run::Rng::hashed(seed);
        let mut uniform = move || rng.uniform();
        let p = self
            .allowed
            .sample_interior(self.margin, &mut uniform, 100_000)
            .ok_or_else(|| {
                Error::BadInput(format!(
                    "--start random: region `{}` has no point {:.2} m (two minimum turning radii) from its boundary",
                    self.name, self.margin
                ))
            })?;
        let theta = std::f64::consts::PI * (2.0 * uniform() - 1.0);
        Ok([p[0], p[1], theta])
    }
}

/// The controller library of an implementable outcome as the executor reads it: each funnel
/// (with its coverage funnels) as an atomic controller with the robot and its transition's (possibly
/// conditioned) invariant, where a pose is in abstraction region ids, the strategy and its
/// proposition layout.
pub struct Controllers<'p> {
    mission: &'p Mission,
    outcome: &'p Outcome<Funnel>,
    robot: Unicycle,
    strategy: &'p Strategy,
    layout: Layout,
    funnels: BTreeMap<Transition, FunnelController<'p>>,
    to_abs: Vec<Option<RegionId>>,
}

impl<'p> Controllers<'p> {
    /// The controllers of `outcome` (None when it is not implementable).
    pub fn new(
        mission: &'p Mission,
        outcome: &'p Outcome<Funnel>,
        robot: Unicycle,
    ) -> Result<Option<Controllers<'p>>, Error> {
        let (Verdict::Implementable, Some(strategy)) = (&outcome.verdict, &outcome.strategy) else {
            return Ok(None);
        };
        let abs = &outcome.abstraction;
        let layout = Layout::of(&outcome.spec, abs.regions()).map_err(Error::Internal)?;
        let controller = |t: &Transition, f: &'p Funnel| {
            let allowed = abs
                .effective_invariant(t.pred, t.region, t.action)
                .map(|s| s.iter().copied().collect())
                .unwrap_or_else(|| vec![t.region, t.action]);
            FunnelController::new(f, robot, allowed)
        };
        let funnels = outcome
            .controllers
            .iter()
            .map(|(t, f)| (*t, controller(t, f)))
            .collect();
        let to_abs = mission
            .map
            .regions()
            .iter()
            .map(|r| abs.region_id(&r.name))
            .collect();
        Ok(Some(Controllers {
            mission,
            outcome,
            robot,
            strategy,
            layout,
            funnels,
            to_abs,
        }))
    }

    /// The abstraction region a pose is in.
    pub fn region_at(&self, x: &[f64]) -> Option<RegionId> {
        let m = self.mission.map.region_containing([x[0], x[1]])?;
        self.to_abs[m]
    }

    /// The region's name.
    pub fn name(&self, r: RegionId) -> &'p str {
        self.outcome.abstraction.name(r)
    }

    /// The strategy's proposition layout (sensor order of `Executor::step`).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The executor's setup for this library.
    pub fn setup(&self, reaction: Reaction) -> Setup<'_> {
        Setup {
            spec: &self.outcome.spec,
            strategy: self.strategy,
            layout: self.layout.clone(),
            library: self,
            reaction,
            disturbance: [
                self.robot.disturbance.velocity,
                self.robot.disturbance.turn_rate,
            ],
            region_names: self.outcome.abstraction.regions(),
        }
    }

    /// The share of start poses that the initial funnels' inlets cover (issue 17's measure):
    /// `samples` poses drawn as for [`Start::Random`] — (x, y) uniform in the initial region's
    /// interior, at least two minimum turning radii 2 v / ω_max from its boundary, θ uniform —
    /// each tested exactly ([`covering_initial`]). `None` when the region has no interior.
    pub fn start_coverage(&self, samples: usize, seed: u64) -> Option<Coverage> {
        let region = self.start_region()?;
        let interior = self.interior(Some(region)).ok()?;
        let setup = self.setup(Reaction::AtCompletion);
        let mut covered = 0usize;
        for k in 0..samples as u64 {
            let pose = interior.draw(seed.wrapping_add(k)).ok()?;
            covered += usize::from(covering_initial(&setup, &pose).is_some());
        }
        Some(Coverage {
            region,
            fraction: covered as f64 / samples.max(1) as f64,
            samples,
        })
    }

    /// The region of the strategy's first initial state, where random starts are drawn.
    fn start_region(&self) -> Option<RegionId> {
        let strategy = self.strategy;
        let node = &strategy.nodes[*strategy.initial.first()?];
        self.layout.region_of(&node.state)
    }

    /// The interior random starts are drawn from.
    fn interior(&self, region: Option<RegionId>) -> Result<Interior<'p>, Error> {
        let name = region.map_or("?", |r| self.name(r));
        Interior::of(self.mission, &self.robot, name)
    }

    /// Simulates the closed loop. A start other than the nominal one must lie in the inlet of
    /// an initial funnel of its region, else [`Error::Uncovered`].
    pub fn simulate(
        &self,
        request: SimRequest<'_>,
        sink: &mut dyn FnMut(&sim::run::Sample),
    ) -> Result<sim::run::Run, Error> {
        let x0 = self.start_pose(request.start)?;
        let first = self.first().ok_or_else(|| {
            Error::Internal("an implementable outcome without an initial funnel".into())
        })?;
        let setup = self.setup(request.reaction);
        let (env, seconds, dt) = (request.env, request.seconds, first.trajectory.dt);
        Ok(simulate_into(&setup, x0, env, seconds, dt, 5, sink))
    }

    /// The initial funnel whose nominal start is [`Start::Nominal`].
    fn first(&self) -> Option<&'p Funnel> {
        let mut all = self.outcome.controllers.iter();
        all.find(|(t, _)| t.pred.is_none()).map(|(_, f)| f)
    }

    /// The pose a run starts from: a nominal one, a given one, or one drawn in the region of
    /// the strategy's first initial state. A start other than the nominal one must lie in the
    /// inlet of an initial funnel, else [`Error::Uncovered`].
    pub fn start_pose(&self, start: Start) -> Result<Vec<f64>, Error> {
        let abs = &self.outcome.abstraction;
        let x0 = match start {
            Start::Nominal => {
                let first = self.first().ok_or_else(|| {
                    Error::Internal("an implementable outcome without an initial funnel".into())
                })?;
                return Ok(first.trajectory.states[0].clone());
            }
            Start::Pose(p) => p.to_vec(),
            Start::Random(seed) => self.interior(self.start_region())?.draw(seed)?.to_vec(),
        };
        let covered = covering_initial(&self.setup(Reaction::AtCompletion), &x0);
        if covered.is_none() {
            let here = self.region_at(&x0).map_or("no region", |r| abs.name(r));
            return Err(Error::Uncovered(format!(
                "the start ({:.3}, {:.3}, {:.3}) in {here} is in no inlet of an initial funnel: not covered, nothing simulated (no guarantee holds from there)",
                x0[0], x0[1], x0[2]
            )));
        }
        Ok(x0)
    }
}

impl<'a, 'p: 'a> Library<'a> for Controllers<'p> {
    fn region_at(&self, x: &[f64]) -> Option<RegionId> {
        Controllers::region_at(self, x)
    }

    /// The controller of a transition (else of the same region and target after another
    /// predecessor).
    fn controller(&'a self, t: &Transition) -> Option<&'a dyn AtomicController> {
        let same_target = || {
            let mut all = self.funnels.iter();
            all.find(|(k, _)| k.region == t.region && k.action == t.action)
                .map(|(_, c)| c)
        };
        let c = self.funnels.get(t).or_else(same_target)?;
        Some(c as &dyn AtomicController)
    }
}

/// How much of a start region the initial funnels cover ([`Controllers::start_coverage`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coverage {
    /// The start region.
    pub region: RegionId,
    /// The share of the sampled start poses inside an initial funnel's inlet.
    pub fraction: f64,
    /// How many poses were sampled.
    pub samples: usize,
}

/// Simulates the closed loop of an implementable outcome (`Ok(None)` when it is not); see
/// [`Controllers::simulate`].
pub fn simulate_outcome(
    mission: &Mission,
    outcome: &Outcome<Funnel>,
    robot: &Unicycle,
    request: SimRequest<'_>,
    sink: &mut dyn FnMut(&sim::run::Sample),
) -> Result<Option<sim::run::Run>, Error> {
    let controllers = Controllers::new(mission, outcome, *robot)?;
    controllers.map(|c| c.simulate(request, sink)).transpose()
}

/// `dynabs simulate`: plans the mission (reusing the cached funnels), simulates it, streams
/// the trajectory to `trajectory.csv` in `out` and draws `run.svg`.
pub fn simulate_mission(
    mission: &Mission,
    request: SimRequest<'_>,
    options: &PlanOptions<'_>,
    out: &OutDir,
    log: Log<'_>,
) -> Result<Simulation, Error> {
    let reaction = request.reaction;
    let robot = mission.robot;
    let (outcome, _) = plan(mission, &robot, out, options, log)?;
    let abs = &outcome.abstraction;
    let mut csv = out.stream("trajectory.csv")?;
    let mut header = String::from("t,x,y,theta,node,region");
    for name in sensor_names(mission) {
        let _ = write!(header, ",{name}");
    }
    header.push('\n');
    csv.write(header.as_bytes())?;
    let name = |r: RegionId| abs.name(r).to_string();
    let mut failed = None;
    let mut sink = |s: &Sample| {
        if failed.is_none() {
            failed = csv.write(csv_line(s, &name).as_bytes()).err();
        }
    };
    let run = simulate_outcome(mission, &outcome, &robot, request, &mut sink)?;
    if let Some(e) = failed {
        return Err(e);
    }
    let Some(run) = run else {
        return Err(Error::BadInput(format!(
            "{}: the mission is not implementable ({:?}); run `dynabs run` for the report",
            mission.dir.display(),
            outcome.verdict
        )));
    };
    csv.finish()?;
    let svg = crate::pictures::run_svg(mission, &run);
    out.write("run.svg", svg.as_bytes())?;
    let mut text = String::new();
    run_text(&mut text, &run, abs, reaction, out.dir()).expect("writing to a String");
    Ok(Simulation { run, text })
}

/// A simulated run and what `dynabs simulate` prints about it.
pub struct Simulation {
    /// The run (thinned samples, visits, violations, switches).
    pub run: sim::run::Run,
    /// The summary: start, violations, switches, regions completed, outputs.
    pub text: String,
}

/// The event script at `path`, checked against the mission's sensors.
pub fn load_script(path: &Path, mission: &Mission, max_events: usize) -> Result<Script, Error> {
    let name = path.display().to_string();
    let text = crate::error::read_text(path)?;
    let checked = Script::parse_limited(&name, &text, max_events)
        .and_then(|s| s.check_names(&name, &sensor_names(mission)).map(|()| s));
    checked.map_err(|e| Error::of_input(e.limit, e.to_string()))
}

/// The CSV line of a sample.
fn csv_line(s: &Sample, name: &dyn Fn(RegionId) -> String) -> String {
    let region = s.region.map(name).unwrap_or_default();
    let mut line = format!(
        "{:.3},{:.4},{:.4},{:.4},{},{}",
        s.t, s.x[0], s.x[1], s.x[2], s.node, region
    );
    for &b in &s.sensors {
        let _ = write!(line, ",{}", b as u8);
    }
    line.push('\n');
    line
}

/// What a simulated run saw, as `dynabs simulate` prints it.
fn run_text(
    w: &mut String,
    run: &sim::run::Run,
    abs: &ControlledAbstraction,
    reaction: Reaction,
    out: &Path,
) -> std::fmt::Result {
    const SHOWN_VISITS: usize = 200;
    if let Some(first) = run.samples.first() {
        let x = &first.x;
        writeln!(w, "start: ({:.3}, {:.3}, {:.3})", x[0], x[1], x[2])?;
    }
    writeln!(
        w,
        "simulated {:.0} s: {} monitor violations",
        run.samples.last().map_or(0.0, |s| s.t),
        run.violations.len()
    )?;
    writeln!(
        w,
        "completions sensed from the pose before the controller's end: {}",
        run.sensed
    )?;
    if reaction == Reaction::Immediate {
        writeln!(w,
            "mid-flight switches: {} into a covering funnel (longest wait for an inlet {:.2} s), {} deferred to the active controller's completion (the robot in no inlet of the new funnel)",
            run.switches, run.max_switch_latency, run.deferred
        )?;
    }
    let visits: Vec<&str> = run
        .visits
        .iter()
        .take(SHOWN_VISITS)
        .map(|&r| abs.name(r))
        .collect();
    let more = run.visits_total.saturating_sub(visits.len());
    let tail = if more > 0 {
        format!(" … and {more} more")
    } else {
        String::new()
    };
    writeln!(w, "regions completed: {}{tail}", visits.join(" → "))?;
    for v in run.violations.iter().take(20) {
        writeln!(w, "  {:.2} s {:?}: {}", v.t, v.kind, v.message)?;
    }
    writeln!(
        w,
        "wrote {} and {}",
        out.join("trajectory.csv").display(),
        out.join("run.svg").display()
    )?;
    Ok(())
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
