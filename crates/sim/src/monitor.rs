//! The runtime monitor: checks, step by step, what the [`Executor`] did against the robot's
//! poses and the spec. It takes no decision and shares none of the executor's logic; it reads
//! the executor's [`StepReport`], its active controller and the pose the step started from.
//!
//! It reports ([`ViolationKind`]):
//! - `LeftFunnel`: the robot outside the slice of the active controller's funnel at the
//!   controller's time;
//! - `NotInInlet`: a controller started (at an outlet or mid-flight) with the robot outside its inlet
//!   (sequential or reactive composition failed);
//! - `OutsideInvariant`: the robot in a region the active transition's invariant does not
//!   allow, or in no region;
//! - `MissedTarget`: a controller ended with the robot outside its target region;
//! - `SafetyViolated`: a strategy move that violates the system's safety ρs;
//! - `NoStrategyMove`, `NoController`: the executor stopped ([`ExecError`]).
//!
//! It also records the regions completed, the completions sensed before a controller's end
//! (checked against the pose, as `MissedTarget`) and the mid-flight switches (taken,
//! deferred, their latency).

use crate::executor::{Event, ExecError, Executor, StepReport};
use crate::rules::sys_allows;
use crate::run::{
    describe, region_name, Library, Run, Setup, Violation, ViolationKind, MAX_KEPT_VISITS,
};
use gr1::spec::Spec;
use gr1::strategy::Strategy;
use planner::walk::{RegionId, Transition};

/// At most this many violations are recorded (before the duplicates are dropped).
const MAX_VIOLATIONS: usize = 1000;

/// Watches an execution (see the module's documentation).
pub struct Monitor<'s, 'a> {
    spec: &'s Spec,
    strategy: &'s Strategy,
    library: &'a dyn Library<'a>,
    names: &'s [String],
    record: Run,
}

impl<'s, 'a> Monitor<'s, 'a> {
    /// A monitor for executions of `setup`.
    pub fn new(setup: &'s Setup<'a>) -> Monitor<'s, 'a> {
        Monitor {
            spec: setup.spec,
            strategy: setup.strategy,
            library: setup.library,
            names: setup.region_names,
            record: Run::default(),
        }
    }

    /// Checks the executor's start (its first controller, the start region).
    pub fn start(&mut self, ex: &Executor<'_, '_>) {
        self.events(ex.report(), &ex.start_pose());
    }

    /// Checks a step: `pose` is the pose the robot handed to [`Executor::step`], `outcome`
    /// what the step returned.
    pub fn step<T>(
        &mut self,
        ex: &Executor<'_, '_>,
        pose: [f64; 3],
        outcome: &Result<T, ExecError>,
    ) {
        let report = ex.report();
        self.events(report, &pose);
        match outcome {
            Err(e) => self.stopped(report.t, e),
            Ok(_) => {
                if let (Some(key), Some(c)) = (ex.transition(), ex.controller()) {
                    self.motion(report.t, &pose, &key, c, report.tau);
                }
            }
        }
    }

    /// Records why the executor stopped.
    pub fn stopped(&mut self, t: f64, e: &ExecError) {
        let kind = match e {
            ExecError::NoController { .. } => ViolationKind::NoController,
            _ => ViolationKind::NoStrategyMove,
        };
        let v = Violation {
            t,
            kind,
            message: e.to_string(),
        };
        // A controller that cannot start is recorded whatever was recorded before.
        match e {
            ExecError::NoAction { .. } | ExecError::NoController { .. } => {
                self.record.violations.push(v)
            }
            _ => self.violation(v.t, v.kind, v.message),
        }
    }

    /// What was found so far.
    pub fn violations(&self) -> &[Violation] {
        &self.record.violations
    }

    /// The regions completed so far (the first [`MAX_KEPT_VISITS`]).
    pub fn visits(&self) -> &[RegionId] {
        &self.record.visits
    }

    /// The findings as a [`Run`] without samples: at most one violation per kind and message
    /// (up to its time), visits, switches.
    pub fn finish(mut self) -> Run {
        dedup(&mut self.record.violations);
        self.record
    }

    /// The findings of an execution that stopped, every recorded violation kept.
    pub(crate) fn finish_stopped(self) -> Run {
        self.record
    }

    fn name(&self, r: Option<RegionId>) -> String {
        region_name(self.names, r)
    }

    fn violation(&mut self, t: f64, kind: ViolationKind, message: String) {
        if self.record.violations.len() < MAX_VIOLATIONS {
            self.record.violations.push(Violation { t, kind, message });
        }
    }

    /// Checks the executor's events of a step taken at `pose`.
    fn events(&mut self, report: &StepReport<'_>, pose: &[f64; 3]) {
        let t = report.t;
        for e in &report.events {
            match *e {
                Event::Completed(key) => {
                    let here = self.library.region_at(pose);
                    if here != Some(key.action) {
                        let message = format!(
                            "{} ended in {}",
                            describe(self.names, &key),
                            self.name(here)
                        );
                        self.violation(t, ViolationKind::MissedTarget, message);
                    }
                }
                Event::Sensed { transition, region } => {
                    self.record.sensed += 1;
                    let here = self.library.region_at(pose);
                    if here != Some(region) {
                        let message = format!(
                            "{} sensed in {} while in {}",
                            describe(self.names, &transition),
                            self.name(Some(region)),
                            self.name(here)
                        );
                        self.violation(t, ViolationKind::MissedTarget, message);
                    }
                }
                Event::Moved { from, to } => {
                    let nodes = &self.strategy.nodes;
                    if !sys_allows(self.spec, &nodes[from].state, &nodes[to].state) {
                        let message = format!("step {from} → {to} violates ρs");
                        self.violation(t, ViolationKind::SafetyViolated, message);
                    }
                }
                Event::Visited(r) => {
                    self.record.visits_total += 1;
                    if self.record.visits.len() < MAX_KEPT_VISITS {
                        self.record.visits.push(r);
                    }
                }
                Event::Started {
                    transition,
                    controller,
                    mid_flight,
                } => {
                    if controller.entry(pose).is_none() {
                        let what = describe(self.names, &transition);
                        let message = if mid_flight {
                            format!("mid-flight switch to {what} outside its inlet")
                        } else {
                            format!("switched to {what} outside its inlet")
                        };
                        self.violation(t, ViolationKind::NotInInlet, message);
                    }
                }
                Event::Switched { latency } => {
                    self.record.switches += 1;
                    self.record.max_switch_latency = self.record.max_switch_latency.max(latency);
                }
                Event::DeferredTaken => self.record.deferred += 1,
                Event::Deferred => {}
            }
        }
    }

    /// Checks the robot at `pose` against the active controller `c` of `key` at its time `tau`.
    fn motion(
        &mut self,
        t: f64,
        pose: &[f64; 3],
        key: &Transition,
        c: &dyn crate::run::AtomicController,
        tau: f64,
    ) {
        if !c.in_funnel(tau, pose) {
            let message = format!(
                "left the funnel of {} at τ = {tau:.2} s",
                describe(self.names, key)
            );
            self.violation(t, ViolationKind::LeftFunnel, message);
        }
        match self.library.region_at(pose) {
            Some(r) if c.allows_region(r) => {}
            other => {
                let message = format!(
                    "in {} during {}",
                    self.name(other),
                    describe(self.names, key)
                );
                self.violation(t, ViolationKind::OutsideInvariant, message);
            }
        }
    }
}

/// Keeps the first violation of each kind per message prefix (a funnel left for a second is
/// one event, not a thousand).
fn dedup(v: &mut Vec<Violation>) {
    let mut seen = std::collections::HashSet::new();
    v.retain(|x| {
        seen.insert((
            x.kind,
            x.message.split(" at ").next().unwrap_or("").to_string(),
        ))
    });
}
