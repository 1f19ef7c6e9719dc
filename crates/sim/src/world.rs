//! The simulated environment: the sensor values handed to the executor at every step, from a
//! script or a random process, both within the assumptions ρe.

use crate::executor::{Executor, StepReport};
use crate::rules::env_allows;
use crate::run::{Environment, Layout, Rng, Setup};
use gr1::spec::Spec;

/// The sensors' side of a simulation.
pub(crate) struct World<'e, 's> {
    env: Environment<'e>,
    spec: &'s Spec,
    layout: &'s Layout,
    rng: Rng,
    /// The executor's time of the last step that read the sensors.
    last_decision: f64,
    /// A change the strategy has not read yet (a deferred switch: random environments).
    held: Option<Vec<bool>>,
}

impl<'e, 's> World<'e, 's> {
    /// The environment `env` of `setup`, and the disturbance's generator (one of its own, so
    /// the events of a seed do not depend on the disturbance).
    pub(crate) fn new(env: Environment<'e>, setup: &'s Setup<'_>) -> (Self, Rng) {
        let rng = match env {
            Environment::Random { seed, .. } => Rng::new(seed),
            Environment::Script(_) => Rng::new(1),
        };
        let disturbance = rng.split();
        let world = World {
            env,
            spec: setup.spec,
            layout: &setup.layout,
            rng,
            last_decision: 0.0,
            held: None,
        };
        (world, disturbance)
    }

    /// The sensor values for the executor's next step (`dt`: the simulation's step). A change
    /// happens only when the executor reads the sensors, and only one the assumptions allow.
    pub(crate) fn sense(&mut self, ex: &Executor<'_, '_>, pose: &[f64; 3], dt: f64) -> Vec<bool> {
        let decision = ex.reads_sensors(pose);
        let mut sensors = ex.sensors().to_vec();
        if decision {
            sensors = match self.env {
                Environment::Script(_) => self.scripted(ex, pose, sensors),
                Environment::Random { mean_interval, .. } => {
                    self.random(ex, pose, sensors, dt, mean_interval)
                }
            };
            self.last_decision = ex.time();
        }
        sensors
    }

    /// Keeps the values `offered` for the next step if the executor deferred them.
    pub(crate) fn observe(&mut self, report: &StepReport<'_>, offered: Vec<bool>) {
        if matches!(self.env, Environment::Random { .. }) && report.deferred() {
            self.held = Some(offered);
        }
    }

    fn allows(&self, ex: &Executor<'_, '_>, pose: &[f64; 3], cand: &[bool]) -> bool {
        env_allows(self.spec, ex.state(), &ex.inputs_for(pose, cand))
    }

    /// A scripted value takes effect as soon as the assumptions allow it (a defect at T2 is
    /// seen when the robot is near T2): until then it is held back.
    fn scripted(&self, ex: &Executor<'_, '_>, pose: &[f64; 3], sensors: Vec<bool>) -> Vec<bool> {
        let Environment::Script(script) = self.env else {
            unreachable!("a scripted environment")
        };
        let mut wanted = sensors.clone();
        for (k, (name, _)) in self.layout.sensors.iter().enumerate() {
            if let Some(v) = script.value_at(name, ex.time()) {
                wanted[k] = v;
            }
        }
        if wanted != sensors && self.allows(ex, pose, &wanted) {
            wanted
        } else {
            sensors
        }
    }

    /// A change not read yet stands while the assumptions allow it; a new one comes since the
    /// last decision point at the given mean rate, uniformly among the allowed values, and at
    /// once when the values in force are no longer allowed (the robot left the only regions
    /// where a sensor may be on: "no person outside r1").
    fn random(
        &mut self,
        ex: &Executor<'_, '_>,
        pose: &[f64; 3],
        mut sensors: Vec<bool>,
        dt: f64,
        mean_interval: f64,
    ) -> Vec<bool> {
        if let Some(h) = self.held.take() {
            if self.allows(ex, pose, &h) {
                sensors = h;
            }
        }
        let waited = (ex.time() - self.last_decision).max(dt);
        let p = 1.0 - (-waited / mean_interval.max(dt)).exp();
        let n = self.layout.sensors.len();
        let forced = !self.allows(ex, pose, &sensors);
        if n > 0 && (forced || self.rng.uniform() < p) {
            let options: Vec<Vec<bool>> = (0..1u64 << n.min(16))
                .map(|bits| (0..n).map(|k| bits >> k & 1 == 1).collect::<Vec<bool>>())
                .filter(|cand| self.allows(ex, pose, cand))
                .collect();
            if !options.is_empty() {
                sensors = options[(self.rng.next() % options.len() as u64) as usize].clone();
            }
        }
        sensors
    }
}
