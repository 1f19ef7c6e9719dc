//! The executor: the strategy and the controller library as a feedback law, the part a real
//! robot runs.
//!
//! At every [`Executor::step`] the robot hands in its pose, its sensor values and the period it
//! plans to wait; the executor senses the region from the pose, decides the strategy's moves
//! and returns the saturated [`Command`] (v, ω) to apply until the next step. It never
//! integrates the plant: the robot (or the simulator's [`crate::plant`]) does.
//!
//! What the executor guarantees, given a library of verified controllers:
//! - completions are sensed from the pose: the strategy's completion input becomes π_ℓ when
//!   the robot is sensed in a region ℓ other than the strategy's, which the active
//!   transition's invariant allows (its target r_k, or a region a relaxed invariant lets it
//!   cross), and the controller of the strategy's next transition out of ℓ has the robot's
//!   state in an inlet; else the active controller goes on, and π_k becomes true at the
//!   latest when κ_jk has run to its end (its outlet lies in r_k, in the next controller's
//!   inlet: sequential composition). So every strategy state a pose-sensed completion reaches
//!   has a controller holding the robot (an abstract run in which the robot stayed in π_j a
//!   little longer is one the invariant allows). A self-loop controller restarts when it ends;
//! - the strategy moves at every completion and at every change of the sensors it reads
//!   ([`Reaction`]), to the successor whose inputs are the sensed ones;
//! - a move that keeps the action keeps the active controller; one at a completion starts the
//!   controller of the new transition (sequential composition, Definition 4.1); a mid-flight
//!   switch (the action changes, no completion) happens only where the robot's state lies in
//!   an inlet of the new transition's controller — a slice of one of its members, coverage
//!   funnels included (reactive composition, Definition 4.2, made dense by coverage,
//!   `funnels::cover`): until then the strategy does not read the change, the active
//!   controller goes on, and the test is made again at every step up to the completion;
//! - the command is the active controller's law at its own time τ, saturated by the
//!   controller, and its period never runs past the controller's end.
//!
//! The executor does not check that any of this worked (that the robot stayed in its funnel,
//! in the invariant, reached the target): that is the [`crate::monitor`]'s job.

use crate::run::{covering_initial, describe, region_name, AtomicController, Reaction, Setup};
use planner::walk::{RegionId, Transition};

/// The shortest period of a command (s): a controller's end is never overshot by more.
const TIME_EPS: f64 = 1e-9;

/// The command to apply until the next step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Forward speed (m/s).
    pub v: f64,
    /// Turn rate (rad/s), within the robot's bound.
    pub omega: f64,
    /// How long to apply it (s): the period asked for, cut at the active controller's end.
    /// The executor's clock advances by it;
    /// the next step is expected that much later.
    pub dt: f64,
}

/// Why the executor cannot go on (it has stopped: every later step returns the same error).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExecError {
    /// No initial strategy node for the region the robot starts in.
    #[error("no initial strategy state for the start region {name}")]
    NoInitialState {
        /// The region the start pose is in.
        region: Option<RegionId>,
        /// Its name.
        name: String,
    },
    /// A strategy node without a completed region or without an action.
    #[error("strategy node {node} names no region or no action")]
    NoAction {
        /// The node.
        node: usize,
    },
    /// The library has no controller for a transition the strategy takes.
    #[error("no controller for {described}")]
    NoController {
        /// The transition.
        transition: Transition,
        /// It, with region names.
        described: String,
    },
    /// The strategy has no successor for the sensed inputs (the assumptions were violated).
    #[error("strategy node {node} has no successor for the sensed inputs")]
    NoSuccessor {
        /// The node.
        node: usize,
    },
}

/// What the executor did at one step, in the order it happened.
#[derive(Clone, Copy)]
pub enum Event<'a> {
    /// The active controller ran to its end: its target's completion was sensed.
    Completed(Transition),
    /// The robot was sensed in `region` (allowed by the active transition's invariant) before
    /// the active controller's end, in an inlet of the next transition's controller: that
    /// region's completion was sensed.
    Sensed {
        /// The active transition.
        transition: Transition,
        /// The region completed.
        region: RegionId,
    },
    /// The strategy moved between these nodes.
    Moved {
        /// The node before.
        from: usize,
        /// The node after.
        to: usize,
    },
    /// The move completed this region.
    Visited(RegionId),
    /// A controller took over from the robot's pose.
    Started {
        /// The transition it implements.
        transition: Transition,
        /// The controller.
        controller: &'a dyn AtomicController,
        /// Whether it took over mid-flight (a switch; not a start at an outlet or at a
        /// completion sensed from the pose).
        mid_flight: bool,
    },
    /// A mid-flight switch into the new transition's controller, this long (s) after the
    /// change was first sensed.
    Switched {
        /// The wait.
        latency: f64,
    },
    /// A sensor change asks for a mid-flight switch that cannot happen now: the strategy has
    /// not read it (it waits until the robot is in an inlet of the new transition's
    /// controller, or for the completion).
    Deferred,
    /// A switch that had waited was taken at the active controller's completion.
    DeferredTaken,
}

/// One step's events.
#[derive(Clone, Default)]
pub struct StepReport<'a> {
    /// The executor's time at the step (s).
    pub t: f64,
    /// What happened, in order.
    pub events: Vec<Event<'a>>,
    /// The active controller's time after the step's decisions, at which the command was
    /// computed (s).
    pub tau: f64,
}

impl StepReport<'_> {
    /// Whether a change the strategy did not read was deferred at this step.
    pub fn deferred(&self) -> bool {
        self.events.iter().any(|e| matches!(e, Event::Deferred))
    }
}

/// The controller the executor follows.
#[derive(Clone, Copy)]
struct Active<'a> {
    key: Transition,
    controller: &'a dyn AtomicController,
    /// The executor's time at which this controller's time was 0.
    started: f64,
}

/// What to do about a strategy move.
enum Go<'a> {
    /// Take it; a mid-flight switch into this controller, whose inlet holds the robot at this
    /// controller time.
    Now(Option<(&'a dyn AtomicController, f64)>),
    /// Defer it: the robot is in no inlet of the new transition's controller.
    Wait,
}

/// Executes a strategy with a controller library (see the module's documentation).
pub struct Executor<'s, 'a> {
    setup: &'s Setup<'a>,
    start_pose: [f64; 3],
    pose: [f64; 3],
    node: usize,
    /// The sensor values the strategy has read (in `setup.layout.sensors` order).
    sensors: Vec<bool>,
    /// The region completed before the current one.
    pred: Option<RegionId>,
    active: Option<Active<'a>>,
    /// The executor's clock: the time of the next step.
    t: f64,
    /// The sensed region.
    region: Option<RegionId>,
    /// Since when a mid-flight switch has been waiting.
    waiting_since: Option<f64>,
    report: StepReport<'a>,
    halted: Option<ExecError>,
}

impl<'s, 'a> Executor<'s, 'a> {
    /// An executor at time 0 for a robot at `pose`: the initial strategy node whose controller
    /// has `pose` in its inlet ([`covering_initial`]), else an initial node of the region
    /// `pose` is in, and that node's controller. Its [`Executor::report`] then holds the
    /// controller's start and the visit of the start region.
    pub fn new(setup: &'s Setup<'a>, pose: [f64; 3]) -> Result<Executor<'s, 'a>, ExecError> {
        let strategy = setup.strategy;
        let region = setup.library.region_at(&pose);
        let in_region = strategy.initial.iter().copied().find(|&n| {
            region.is_some() && setup.layout.region_of(&strategy.nodes[n].state) == region
        });
        let Some(node) = covering_initial(setup, &pose).or(in_region) else {
            return Err(ExecError::NoInitialState {
                region,
                name: region_name(setup.region_names, region),
            });
        };
        let state = &strategy.nodes[node].state;
        let sensors = setup
            .layout
            .sensors
            .iter()
            .map(|&(_, k)| state[k])
            .collect();
        let mut ex = Executor {
            setup,
            start_pose: pose,
            pose,
            node,
            sensors,
            pred: None,
            active: None,
            t: 0.0,
            region,
            waiting_since: None,
            report: StepReport::default(),
            halted: None,
        };
        ex.activate(&pose)?;
        let start = setup
            .layout
            .region_of(state)
            .expect("an initial node of a region");
        ex.report.events.push(Event::Visited(start));
        Ok(ex)
    }

    /// One step at the executor's time ([`Executor::time`]): `pose` is the robot's pose,
    /// `sensors` its sensor values (in `setup.layout.sensors` order; read at every step with
    /// [`Reaction::Immediate`], at completions only with [`Reaction::AtCompletion`]), `dt` the
    /// period until the next step. Returns the command for that period (its `dt` may be
    /// shorter) and advances the clock by it; [`Executor::report`] tells what happened.
    pub fn step(
        &mut self,
        pose: [f64; 3],
        sensors: &[bool],
        dt: f64,
    ) -> Result<Command, ExecError> {
        if let Some(e) = &self.halted {
            return Err(e.clone());
        }
        self.report.t = self.t;
        self.report.events.clear();
        self.pose = pose;
        self.region = self.setup.library.region_at(&pose);
        let decided = self.decide(&pose, sensors);
        if let Err(e) = &decided {
            self.halted = Some(e.clone());
        }
        decided.map(|()| self.command(&pose, dt))
    }

    /// The executor's time: that of the next step (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The region the robot was sensed in at the last step (at the start, before the first).
    pub fn region(&self) -> Option<RegionId> {
        self.region
    }

    /// The active transition (pred, region, action); `None` once the executor has stopped
    /// at a completion without a next controller.
    pub fn transition(&self) -> Option<Transition> {
        self.active.map(|a| a.key)
    }

    /// The active controller.
    pub fn controller(&self) -> Option<&'a dyn AtomicController> {
        self.active.map(|a| a.controller)
    }

    /// The active controller's time at the executor's time (s).
    pub fn controller_time(&self) -> Option<f64> {
        self.active.map(|a| self.t - a.started)
    }

    /// The strategy node.
    pub fn node(&self) -> usize {
        self.node
    }

    /// The strategy node's state.
    pub fn state(&self) -> &[bool] {
        &self.setup.strategy.nodes[self.node].state
    }

    /// The sensor values the strategy has read.
    pub fn sensors(&self) -> &[bool] {
        &self.sensors
    }

    /// The pose the executor started from.
    pub fn start_pose(&self) -> [f64; 3] {
        self.start_pose
    }

    /// The pose of the last step (the start pose before the first).
    pub fn pose(&self) -> [f64; 3] {
        self.pose
    }

    /// What the last step (or the start) did.
    pub fn report(&self) -> &StepReport<'a> {
        &self.report
    }

    /// The completion the next step senses: the active controller's target, once it has run
    /// to its end.
    pub fn pending_completion(&self) -> Option<RegionId> {
        let a = self.active.as_ref()?;
        (self.t - a.started >= a.controller.duration()).then_some(a.key.action)
    }

    /// The region a completion may be sensed in at a step at `pose`: the one the robot is in,
    /// if it is not the strategy's and the active transition's invariant allows it (the
    /// completion happens if the next controller's inlet holds the robot).
    pub fn sensing(&self, pose: &[f64; 3]) -> Option<RegionId> {
        self.sensing_in(self.setup.library.region_at(pose))
    }

    /// [`Executor::sensing`] for a robot in region `here`.
    fn sensing_in(&self, here: Option<RegionId>) -> Option<RegionId> {
        let (a, here) = (self.active.as_ref()?, here?);
        let current = self.setup.layout.region_of(self.state());
        (current != Some(here) && a.controller.allows_region(here)).then_some(here)
    }

    /// Whether the next step, at `pose`, may read the sensors: at a completion (pending, or
    /// sensed from the pose), and at every step with [`Reaction::Immediate`].
    pub fn reads_sensors(&self, pose: &[f64; 3]) -> bool {
        self.reads_now() || self.sensing(pose).is_some()
    }

    /// Whether the next step reads the sensors whatever the pose.
    fn reads_now(&self) -> bool {
        self.pending_completion().is_some() || self.setup.reaction == Reaction::Immediate
    }

    /// The strategy inputs under which the next step, at `pose`, reads sensor values
    /// `sensors`: with the pending completion if any, else, when sensors are read only at
    /// completions, with the completion that may be sensed ([`Executor::sensing`]).
    pub fn inputs_for(&self, pose: &[f64; 3], sensors: &[bool]) -> Vec<bool> {
        let sensed = match self.setup.reaction {
            Reaction::AtCompletion => self.sensing(pose),
            Reaction::Immediate => None,
        };
        self.inputs_with(sensors, self.pending_completion().or(sensed))
    }

    /// The current inputs with sensor values `sensors` and, if given, the completion of
    /// `region`.
    fn inputs_with(&self, sensors: &[bool], region: Option<RegionId>) -> Vec<bool> {
        let layout = &self.setup.layout;
        let mut next = self.state()[..layout.num_inputs].to_vec();
        for (k, &(_, idx)) in layout.sensors.iter().enumerate() {
            next[idx] = sensors[k];
        }
        if let Some(c) = region {
            layout.set_region(&mut next, c);
        }
        next
    }

    /// The step's decisions: the completion, the strategy's move, the controller.
    fn decide(&mut self, pose: &[f64; 3], sensors: &[bool]) -> Result<(), ExecError> {
        let completed = self.pending_completion();
        if completed.is_some() {
            let a = self.active.as_ref().expect("a controller completed");
            self.report.events.push(Event::Completed(a.key));
        } else if let Some((region, m, into)) = self.sensed_completion(pose, sensors)? {
            let transition = self.active.as_ref().expect("a controller is active").key;
            self.report
                .events
                .push(Event::Sensed { transition, region });
            return self.take(m, sensors.to_vec(), Some(region), Some(into), pose);
        }
        let read = if self.reads_now() {
            sensors.to_vec()
        } else {
            self.sensors.clone()
        };
        if read == self.sensors && completed.is_none() {
            // A change that was waiting and is gone again needs no switch.
            self.waiting_since = None;
            return Ok(());
        }
        let m = self.successor(&read)?;
        match self.go(m, completed, pose) {
            Go::Wait => {
                self.waiting_since.get_or_insert(self.t);
                self.report.events.push(Event::Deferred);
                Ok(())
            }
            Go::Now(into) => self.take(m, read, completed, into, pose),
        }
    }

    /// A completion sensed from the pose before the active controller's end: the region the
    /// robot is in, if it is not the strategy's, the active invariant allows it, and the
    /// controller of the strategy's next transition out of it (the sensors read as at any
    /// completion) has the robot in an inlet; with that successor and controller.
    #[allow(clippy::type_complexity)]
    fn sensed_completion(
        &self,
        pose: &[f64; 3],
        sensors: &[bool],
    ) -> Result<Option<(RegionId, usize, (&'a dyn AtomicController, f64))>, ExecError> {
        let layout = &self.setup.layout;
        // The step has sensed the region of `pose` already.
        let Some(here) = self.sensing_in(self.region) else {
            return Ok(None);
        };
        let current = layout.region_of(self.state());
        let inputs = self.inputs_with(sensors, Some(here));
        // No successor: the assumptions do not allow that completion with these sensors.
        let Ok(m) = self.successor_for(&inputs) else {
            return Ok(None);
        };
        let Some(action) = layout.action_of(&self.setup.strategy.nodes[m].state) else {
            return Err(ExecError::NoAction { node: m });
        };
        let key = Transition {
            pred: current,
            region: here,
            action,
        };
        Ok(self
            .setup
            .library
            .controller(&key)
            .and_then(|c| Some((here, m, (c, c.entry(pose)?)))))
    }

    /// The successor of the current node for sensor values `read`.
    fn successor(&self, read: &[bool]) -> Result<usize, ExecError> {
        self.successor_for(&self.inputs_with(read, self.pending_completion()))
    }

    /// The successor of the current node whose inputs are `inputs`.
    fn successor_for(&self, inputs: &[bool]) -> Result<usize, ExecError> {
        let strategy = self.setup.strategy;
        let ni = self.setup.layout.num_inputs;
        strategy.nodes[self.node]
            .successors
            .iter()
            .copied()
            .find(|&m| strategy.nodes[m].state[..ni] == inputs[..])
            .ok_or(ExecError::NoSuccessor { node: self.node })
    }

    /// Whether the move to `m` can be taken now: a mid-flight switch only where the new
    /// transition's controller has the robot at `pose` in an inlet.
    fn go(&self, m: usize, completed: Option<RegionId>, pose: &[f64; 3]) -> Go<'a> {
        let a = self.active.as_ref().expect("a controller is active");
        let to = self
            .setup
            .layout
            .action_of(&self.setup.strategy.nodes[m].state);
        let (None, Some(to)) = (completed, to.filter(|&to| to != a.key.action)) else {
            return Go::Now(None);
        };
        let target = Transition {
            action: to,
            ..a.key
        };
        match self.setup.library.controller(&target) {
            Some(c) => c
                .entry(pose)
                .map_or(Go::Wait, |tau| Go::Now(Some((c, tau)))),
            None => Go::Wait,
        }
    }

    /// Moves the strategy to `m` and starts the controller it needs (`into`, at its entry
    /// time, for a mid-flight switch or a completion sensed before the active controller's
    /// end, else the new transition's own).
    fn take(
        &mut self,
        m: usize,
        read: Vec<bool>,
        completed: Option<RegionId>,
        into: Option<(&'a dyn AtomicController, f64)>,
        pose: &[f64; 3],
    ) -> Result<(), ExecError> {
        let setup = self.setup;
        let layout = &setup.layout;
        let new_state = &setup.strategy.nodes[m].state;
        let old_region = layout.region_of(self.state());
        let new_region = layout.region_of(new_state);
        let to = layout.action_of(new_state);
        self.report.events.push(Event::Moved {
            from: self.node,
            to: m,
        });
        if new_region != old_region {
            self.pred = old_region;
            if let Some(r) = new_region {
                self.report.events.push(Event::Visited(r));
            }
        }
        self.node = m;
        self.sensors = read;
        if completed.is_some() {
            self.active = None;
            if self.waiting_since.take().is_some() {
                self.report.events.push(Event::DeferredTaken);
            }
        }
        if completed.is_none() && into.is_none() {
            // The change no longer needs a switch.
            self.waiting_since = None;
        }
        match (into, new_region, to) {
            (Some((c, entry)), Some(region), Some(action)) => {
                let key = Transition {
                    pred: self.pred,
                    region,
                    action,
                };
                self.start(key, c, completed.is_none(), entry);
                if completed.is_none() {
                    let latency = self.t - self.waiting_since.take().unwrap_or(self.t);
                    self.report.events.push(Event::Switched { latency });
                }
                Ok(())
            }
            _ => self.activate(pose),
        }
    }

    /// Starts (or keeps) the controller of the current node.
    fn activate(&mut self, pose: &[f64; 3]) -> Result<(), ExecError> {
        let setup = self.setup;
        let layout = &setup.layout;
        let s = &setup.strategy.nodes[self.node].state;
        let (Some(region), Some(action)) = (layout.region_of(s), layout.action_of(s)) else {
            return Err(ExecError::NoAction { node: self.node });
        };
        let key = Transition {
            pred: self.pred,
            region,
            action,
        };
        if self
            .active
            .is_some_and(|a| a.key.region == region && a.key.action == action)
        {
            return Ok(());
        }
        let Some(c) = self.setup.library.controller(&key) else {
            return Err(ExecError::NoController {
                transition: key,
                described: describe(self.setup.region_names, &key),
            });
        };
        self.start(key, c, false, c.entry(pose).unwrap_or(0.0));
        Ok(())
    }

    /// Hands the robot to `c` at controller time `entry` (where its inlet holds the robot; 0
    /// outside every inlet).
    fn start(
        &mut self,
        key: Transition,
        c: &'a dyn AtomicController,
        mid_flight: bool,
        entry: f64,
    ) {
        self.active = Some(Active {
            key,
            controller: c,
            started: self.t - entry,
        });
        self.report.events.push(Event::Started {
            transition: key,
            controller: c,
            mid_flight,
        });
    }

    /// The active controller's command for the step, and the clock's advance.
    fn command(&mut self, pose: &[f64; 3], dt: f64) -> Command {
        let a = self.active.as_ref().expect("a controller is active");
        let tau = self.t - a.started;
        let [v, omega] = a.controller.command(tau, pose);
        let h = dt.min((a.controller.duration() - tau).max(TIME_EPS));
        self.report.tau = tau;
        self.t += h;
        Command { v, omega, dt: h }
    }
}
