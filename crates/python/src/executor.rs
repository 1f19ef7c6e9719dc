//! `Executor`: the controller of a planned mission, stepped by a robot's control loop. One
//! self-referential cell (`ouroboros`) holds an `Arc` of the plan, the plan's `Controllers`
//! (which borrow it), their `Setup` and the `sim::executor::Executor` (which borrow those).

use crate::{to_py, AssumptionViolated, BadInputError, InternalError};
use abstraction::RegionId;
use ouroboros::self_referencing;
use pipeline::simulate::{Controllers, Start};
use pyo3::prelude::*;
use sim::executor::{ExecError, Executor as Machine};
use sim::run::{Reaction, Setup};
use std::collections::HashMap;
use std::sync::Arc;

#[self_referencing]
struct Session {
    plan: Arc<pipeline::Plan>,
    #[borrows(plan)]
    #[covariant]
    controllers: Controllers<'this>,
    #[borrows(controllers)]
    #[not_covariant]
    setup: Setup<'this>,
    #[borrows(setup)]
    #[not_covariant]
    machine: Machine<'this, 'this>,
}

/// The controllers of an implementable plan.
fn controllers(plan: &pipeline::Plan) -> Result<Controllers<'_>, pipeline::Error> {
    Controllers::new(&plan.mission, &plan.outcome, plan.robot)?.ok_or_else(|| {
        pipeline::Error::BadInput(
            "the mission is not implementable: there is no controller to execute".into(),
        )
    })
}

/// The controller of a planned mission, for a robot's control loop: `step(pose, sensors, dt)`
/// returns the command (v, omega) to apply until the next step. The sensors are read at every
/// step (a mid-flight switch happens where the library composes it reactively, else at the
/// completion); completions are sensed from the pose and the active controller's clock.
#[pyclass(module = "dynabs", unsendable)]
pub struct Executor {
    session: Session,
    sensors: Vec<String>,
    period: f64,
}

impl Executor {
    /// An executor of `plan` from `start` (None: the nominal start of an initial funnel).
    pub fn new(plan: Arc<pipeline::Plan>, start: Option<[f64; 3]>) -> PyResult<Executor> {
        let start = start.map_or(Start::Nominal, Start::Pose);
        let x0 = controllers(&plan)
            .and_then(|c| c.start_pose(start))
            .map_err(to_py)?;
        let x0 = [x0[0], x0[1], x0[2]];
        let session = SessionTryBuilder {
            plan,
            controllers_builder: |plan: &Arc<pipeline::Plan>| controllers(plan),
            setup_builder: |c: &Controllers<'_>| Ok(c.setup(Reaction::Immediate)),
            machine_builder: |setup: &Setup<'_>| {
                Machine::new(setup, x0).map_err(|e| pipeline::Error::Internal(e.to_string()))
            },
        }
        .try_build()
        .map_err(to_py)?;
        let sensors =
            session.with_setup(|s| s.layout.sensors.iter().map(|(n, _)| n.clone()).collect());
        Ok(Executor {
            session,
            sensors,
            period: 0.0,
        })
    }

    /// The sensor values in the strategy's order; a name the mission does not have is an
    /// error, a sensor not given keeps the value last read.
    fn sensor_bits(&self, given: &HashMap<String, bool>) -> PyResult<Vec<bool>> {
        if let Some(bad) = given.keys().find(|k| !self.sensors.contains(k)) {
            return Err(BadInputError::new_err(format!(
                "sensor `{bad}`: the mission has no such sensor (it has: {})",
                self.sensors.join(", ")
            )));
        }
        let last = self.session.with_machine(|m| m.sensors().to_vec());
        Ok(self
            .sensors
            .iter()
            .zip(last)
            .map(|(name, was)| given.get(name).copied().unwrap_or(was))
            .collect())
    }

    fn name(&self, r: RegionId) -> String {
        self.session.borrow_controllers().name(r).to_string()
    }
}

#[pymethods]
impl Executor {
    /// step(pose, sensors, dt) -> (v, omega): the command until the next step, from the robot's
    /// pose (x, y, theta), its sensor values (name -> bool) and the time until the next step
    /// (s). `period` tells how long the command holds (at most dt: a step is cut at the active
    /// controller's end or at the time a mid-flight switch waits for).
    fn step(
        &mut self,
        pose: (f64, f64, f64),
        sensors: HashMap<String, bool>,
        dt: f64,
    ) -> PyResult<(f64, f64)> {
        let pose = [pose.0, pose.1, pose.2];
        if !(dt.is_finite() && dt > 0.0 && dt <= 10.0) {
            return Err(BadInputError::new_err(format!(
                "dt {dt}: expected seconds in (0, 10]"
            )));
        }
        if pose.iter().any(|p| !p.is_finite()) {
            return Err(BadInputError::new_err(format!(
                "pose {pose:?}: expected finite numbers"
            )));
        }
        let bits = self.sensor_bits(&sensors)?;
        let command = self
            .session
            .with_machine_mut(|m| m.step(pose, &bits, dt))
            .map_err(|e| match e {
                ExecError::NoSuccessor { .. } => AssumptionViolated::new_err(e.to_string()),
                _ => InternalError::new_err(e.to_string()),
            })?;
        self.period = command.dt;
        Ok((command.v, command.omega))
    }

    /// The region the robot was sensed in at the last step, by name (None outside every
    /// region).
    #[getter]
    fn region(&self) -> Option<String> {
        let r = self.session.with_machine(|m| m.region())?;
        Some(self.name(r))
    }

    /// The active transition (predecessor or None, region, target), by names.
    #[getter]
    fn transition(&self) -> Option<(Option<String>, String, String)> {
        let t = self.session.with_machine(|m| m.transition())?;
        Some((
            t.pred.map(|p| self.name(p)),
            self.name(t.region),
            self.name(t.action),
        ))
    }

    /// The start pose (x, y, theta) the executor expects: the given start, or the nominal start
    /// of an initial funnel.
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.session.with_machine(|m| m.start_pose());
        (p[0], p[1], p[2])
    }

    /// How long the last command holds (s).
    #[getter]
    fn period(&self) -> f64 {
        self.period
    }

    /// The executor's clock (s).
    #[getter]
    fn time(&self) -> f64 {
        self.session.with_machine(|m| m.time())
    }

    /// The mission's sensor names, in the strategy's order.
    #[getter]
    fn sensors(&self) -> Vec<String> {
        self.sensors.clone()
    }
}
