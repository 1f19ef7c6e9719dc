//! Verified funnels as atomic controllers of the executor: the saturated TVLQR law
//! u = sat(u₀(t) − K(t)(x − x₀(t))) integrated with RK4 on the unicycle.

use crate::run::AtomicController;
use funnels::{Dynamics, Funnel, Unicycle};
use nalgebra::DVector;
use planner::walk::RegionId;

/// A funnel with the robot it was verified for and its invariant (abstraction region ids).
pub struct FunnelController<'a> {
    /// The verified funnel.
    pub funnel: &'a Funnel,
    /// The robot model.
    pub robot: Unicycle,
    /// The regions the transition's invariant allows.
    pub allowed: Vec<RegionId>,
}

impl FunnelController<'_> {
    fn index(&self, t: f64) -> usize {
        let traj = &self.funnel.trajectory;
        ((t / traj.dt + 1e-6).floor().max(0.0) as usize).min(traj.len().saturating_sub(1))
    }
}

impl AtomicController for FunnelController<'_> {
    fn duration(&self) -> f64 {
        self.funnel.trajectory.duration()
    }

    fn step(&self, t: f64, x: &[f64], dt: f64) -> Vec<f64> {
        let f = self.funnel;
        let traj = &f.trajectory;
        let i = self.index(t);
        let tau = (t - i as f64 * traj.dt).clamp(0.0, traj.dt);
        let u0 = traj.input(i);
        let x0 = self.robot.step(&traj.state(i), &u0, tau);
        let s = tau / traj.dt;
        let k = &f.gains[i] * (1.0 - s) + &f.gains[(i + 1).min(f.gains.len() - 1)] * s;
        let xv = DVector::from_column_slice(x);
        let mut u = &u0 - k * self.robot.state_error(&xv, &x0);
        let (lo, hi) = self.robot.input_bounds();
        for j in 0..u.len() {
            u[j] = u[j].clamp(lo[j], hi[j]);
        }
        self.robot.step(&xv, &u, dt).iter().copied().collect()
    }

    fn in_funnel(&self, t: f64, x: &[f64]) -> bool {
        let traj = &self.funnel.trajectory;
        let i = ((t / traj.dt).round().max(0.0) as usize).min(traj.len());
        self.funnel.slice_at(i).contains(x)
    }

    fn entry(&self, x: &[f64]) -> Option<f64> {
        let f = self.funnel;
        f.takeover_index(x).map(|i| i as f64 * f.trajectory.dt)
    }

    fn allows_region(&self, r: RegionId) -> bool {
        self.allowed.contains(&r)
    }
}
