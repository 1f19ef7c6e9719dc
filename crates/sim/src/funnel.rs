//! Verified funnels as atomic controllers of the executor: the command is the robot's speed
//! and the saturated TVLQR law ω = sat(u₀(t) − K(t)(x − x₀(t))) (K by the body-frame
//! interpolation of the proof, [`Funnel::gain_at`]). A funnel tree
//! (`funnels::tree`) is one controller: on entry it takes the branch whose start contract (or
//! else entry window) contains the robot's state ([`Funnel::tree_entry`]) and follows it.

use crate::run::AtomicController;
use funnels::{Dynamics, Funnel, Unicycle};
use nalgebra::DVector;
use planner::walk::RegionId;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A funnel (or funnel tree) with the robot it was verified for and its invariant
/// (abstraction region ids).
pub struct FunnelController<'a> {
    /// The verified funnel (the first branch of a tree).
    pub funnel: &'a Funnel,
    /// The robot model.
    pub robot: Unicycle,
    /// The regions the transition's invariant allows.
    pub allowed: Vec<RegionId>,
    /// The member followed since the last entry (0: `funnel` itself).
    branch: AtomicUsize,
}

impl<'a> FunnelController<'a> {
    /// A controller for `funnel` (and its tree branches).
    pub fn new(funnel: &'a Funnel, robot: Unicycle, allowed: Vec<RegionId>) -> Self {
        FunnelController {
            funnel,
            robot,
            allowed,
            branch: AtomicUsize::new(0),
        }
    }

    /// The member ([`Funnel::members`]: the funnel, its tree branches, its coverage funnels)
    /// entered last.
    pub fn active_branch(&self) -> usize {
        self.branch.load(Ordering::Relaxed)
    }

    /// The member followed at controller time `t` and its own time there: the member entered
    /// last, and past its end the members its joins hand over to ([`Funnel::locate`]).
    fn at(&self, t: f64) -> (&'a Funnel, f64) {
        let f = self.funnel;
        f.locate(self.active_branch(), t)
            .and_then(|(m, t)| Some((f.member(m)?, t)))
            .unwrap_or((f, t))
    }
}

impl AtomicController for FunnelController<'_> {
    /// To the end of the funnel from the start of the member entered last, through its joins.
    fn duration(&self) -> f64 {
        let f = self.funnel;
        f.time_to_end(self.active_branch(), 0)
            .unwrap_or_else(|| f.trajectory.duration())
    }

    fn command(&self, t: f64, x: &[f64]) -> [f64; 2] {
        let (f, t) = self.at(t);
        let traj = &f.trajectory;
        let i = ((t / traj.dt + 1e-6).floor().max(0.0) as usize).min(traj.len().saturating_sub(1));
        let tau = (t - i as f64 * traj.dt).clamp(0.0, traj.dt);
        let u0 = traj.input(i);
        let x0 = self.robot.step(&traj.state(i), &u0, tau);
        let k = f.gain_at(i, tau);
        let e = self.robot.state_error(&DVector::from_column_slice(x), &x0);
        let u = self.robot.command(&k, u0[0], &[e[0], e[1], e[2]]);
        [u.v, u.omega]
    }

    fn in_funnel(&self, t: f64, x: &[f64]) -> bool {
        let (f, t) = self.at(t);
        let traj = &f.trajectory;
        let i = ((t / traj.dt).round().max(0.0) as usize).min(traj.len());
        f.slice_at(i).contains(x)
    }

    fn entry(&self, x: &[f64]) -> Option<f64> {
        let (b, i, _) = self.funnel.tree_entry(x)?;
        self.branch.store(b, Ordering::Relaxed);
        let f = self.funnel.member(b)?;
        Some(i as f64 * f.trajectory.dt)
    }

    fn allows_region(&self, r: RegionId) -> bool {
        self.allowed.contains(&r)
    }
}
