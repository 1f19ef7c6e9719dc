//! Re-checking a funnel from its own numbers, trusting nothing stored with it (a funnel read
//! from a cache, a library file or `dynabs verify`): [`Funnel::prove`].
//!
//! What is checked, for the funnel and each branch of its tree:
//! - shape: grid, gains, S and knots consistent and finite; every S positive definite;
//! - the nominal is a solution of the unicycle for its inputs (to 1e-9 m / rad per cell), and
//!   |u₀| < ω_max;
//! - every knot interval's continuous-time decrease condition, robust to the robot's
//!   disturbance bound, from the stored SOS certificates ([`crate::proof`]; no SDP is solved),
//!   with one turn rate, one body-frame gain and a linear S on the interval;
//! - no input saturation on any slice of any interval;
//! - every slice, swept over its cells ([`crate::proof::swept_level`]), inside the allowed
//!   regions minus obstacles; the outlet inside the target;
//! - the entry window covers the start contract (sequential composition, [`crate::entry`]).
//!
//! The Monte Carlo figures stored with a funnel are not trusted either: callers re-run the
//! check ([`Funnel::monte_carlo`]).

use crate::builder::{rho_interp, Funnel};
use crate::dynamics::{Dynamics, Unicycle};
use crate::entry::EntryWindow;
use crate::proof::swept_level;
use nalgebra::DMatrix;
use workspace::{AllowedSet, Map, RegionSet};

/// Version of the funnel file format and of the proof; part of every cache fingerprint.
pub const FORMAT_VERSION: u32 = 5;

/// Is the slice {x̃ᵀSx̃ ≤ ρ} about `x0`, swept over its cells (`sweep` = (v·dt, |u₀|·dt)),
/// inside `set`?
pub fn slice_fits(
    set: &AllowedSet<'_>,
    x0: &[f64],
    s: &DMatrix<f64>,
    rho: f64,
    sweep: (f64, f64),
) -> bool {
    let Some(level) = swept_level(s, rho, sweep.0, sweep.1) else {
        return false;
    };
    let Some(inv) = s.clone().try_inverse() else {
        return false;
    };
    let sig = [
        [level * inv[(0, 0)], level * inv[(0, 1)]],
        [level * inv[(1, 0)], level * inv[(1, 1)]],
    ];
    workspace::Ellipse::from_inverse([x0[0], x0[1]], sig)
        .map(|e| set.contains_ellipse(&e))
        .unwrap_or(false)
}

/// The sweep of grid point i: (v·dt, max |u₀|·dt over the cells next to it).
pub fn sweep_at(robot: &Unicycle, traj: &crate::trajectory::Trajectory, i: usize) -> (f64, f64) {
    let n = traj.len();
    let w = [i.wrapping_sub(1), i]
        .iter()
        .filter(|&&j| j < n)
        .map(|&j| traj.inputs[j][0].abs())
        .fold(0.0, f64::max);
    (robot.v * traj.dt, w * traj.dt)
}

/// What a successful re-check covered.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ProofReport {
    /// Grid cells proved (all branches).
    pub cells: usize,
    /// Knot intervals proved (all branches).
    pub intervals: usize,
}

impl Funnel {
    /// Re-check the funnel (its tree branches and its coverage funnels, with their joins,
    /// [`crate::cover`]) on `map` for `robot` from its own numbers (module docs). Err names the
    /// first thing that fails.
    pub fn prove(&self, map: &Map, robot: &Unicycle) -> Result<ProofReport, String> {
        let mut total = ProofReport::default();
        for (b, f) in self.members().enumerate() {
            let r = f
                .prove_one(map, robot)
                .map_err(|e| self.member_error(b, e))?;
            total.cells += r.cells;
            total.intervals += r.intervals;
        }
        self.check_joins()?;
        Ok(total)
    }

    /// `e`, prefixed by the member it concerns when the funnel has more than one.
    pub fn member_error(&self, m: usize, e: String) -> String {
        let branches = self.branches.len();
        match m {
            0 if branches == 0 && self.cover.is_empty() => e,
            m if m <= branches => format!("branch {m}: {e}"),
            m => format!("coverage funnel {}: {e}", m - branches),
        }
    }

    fn prove_one(&self, map: &Map, robot: &Unicycle) -> Result<ProofReport, String> {
        self.check_shape(robot)?;
        self.check_nominal(robot)?;
        let n = self.trajectory.len();
        let lyap = self.lyapunov(robot).ok_or("a cost-to-go S is singular")?;
        if self.certificates.len() + 1 != self.knots.len() {
            return Err("not one certificate per knot interval".into());
        }
        for (w, cert) in self.knots.windows(2).zip(&self.certificates) {
            let (i0, i1) = (w[0].index, w[1].index);
            let at = |i: usize| format!("t = {:.2} s", i as f64 * self.trajectory.dt);
            if !lyap.is_interval(i0, i1) {
                return Err(format!(
                    "the interval at {} has no single turn rate, gain or linear S",
                    at(i0)
                ));
            }
            let rho = [w[0].rho, w[1].rho];
            let margin = lyap.check(i0, i1, rho, cert);
            if margin.is_nan() || margin < 0.0 {
                return Err(format!(
                    "the decrease condition is not proved on the interval at {}",
                    at(i0)
                ));
            }
            if lyap.saturates(i0, i1, rho) {
                return Err(format!("the input saturates on the interval at {}", at(i0)));
            }
        }
        self.check_geometry(map, robot)?;
        self.check_window(robot)?;
        Ok(ProofReport {
            cells: n,
            intervals: self.certificates.len(),
        })
    }

    fn check_shape(&self, robot: &Unicycle) -> Result<(), String> {
        let traj = &self.trajectory;
        let n = traj.len();
        if n == 0
            || traj.states.len() != n + 1
            || self.gains.len() != n + 1
            || self.s.len() != n + 1
        {
            return Err("inconsistent grid sizes".into());
        }
        if !(traj.dt > 0.0 && traj.dt.is_finite()) {
            return Err("a non-positive grid step".into());
        }
        let finite = |m: &DMatrix<f64>| m.iter().all(|x| x.is_finite());
        // One gain row per input the feedback sets: the turn rate, and the speed.
        let rows = 1 + robot.has_speed_feedback() as usize;
        let shapes = traj
            .states
            .iter()
            .all(|x| x.len() == 3 && x.iter().all(|v| v.is_finite()))
            && traj.inputs.iter().all(|u| u.len() == 1 && u[0].is_finite())
            && self
                .gains
                .iter()
                .all(|k| k.shape() == (rows, 3) && finite(k))
            && self.s.iter().all(|s| s.shape() == (3, 3) && finite(s));
        if !shapes {
            return Err("malformed numbers in the nominal, the gains or S".into());
        }
        let k = &self.knots;
        let ordered = !k.is_empty()
            && k[0].index == 0
            && k[k.len() - 1].index == n
            && k.windows(2).all(|w| w[0].index < w[1].index)
            && k.iter().all(|s| s.rho > 0.0 && s.rho.is_finite());
        if !ordered {
            return Err("malformed knots".into());
        }
        if self.entry_steps > n {
            return Err("the entry window is longer than the funnel".into());
        }
        Ok(())
    }

    fn check_nominal(&self, robot: &Unicycle) -> Result<(), String> {
        let traj = &self.trajectory;
        for i in 0..traj.len() {
            let u = traj.input(i);
            if u[0].abs() >= robot.omega_max {
                return Err(format!(
                    "the nominal input saturates at t = {:.2} s",
                    i as f64 * traj.dt
                ));
            }
            let next = robot.step(&traj.state(i), &u, traj.dt);
            let e = robot.state_error(&next, &traj.state(i + 1));
            if e.amax() > 1e-9 {
                return Err(format!(
                    "the nominal is not a solution of the dynamics at t = {:.2} s",
                    i as f64 * traj.dt
                ));
            }
        }
        Ok(())
    }

    fn check_geometry(&self, map: &Map, robot: &Unicycle) -> Result<(), String> {
        if self
            .allowed
            .iter()
            .chain([&self.target])
            .any(|&r| r >= map.regions().len())
        {
            return Err("an unknown region".into());
        }
        let set = map.allowed(&RegionSet::from_indices(self.allowed.iter().copied()));
        let traj = &self.trajectory;
        for i in 0..=traj.len() {
            let sweep = sweep_at(robot, traj, i);
            if !slice_fits(&set, &traj.states[i], &self.s[i], self.rho_at(i), sweep) {
                return Err(format!(
                    "the slice at t = {:.2} s leaves the allowed regions",
                    i as f64 * traj.dt
                ));
            }
        }
        let tset = map.allowed(&RegionSet::from_indices([self.target]));
        let n = traj.len();
        if !slice_fits(
            &tset,
            &traj.states[n],
            &self.s[n],
            self.rho_at(n),
            (0.0, 0.0),
        ) {
            return Err("the outlet is not inside the target".into());
        }
        Ok(())
    }

    fn check_window(&self, robot: &Unicycle) -> Result<(), String> {
        let Some(contract) = &self.inlet_contract else {
            return Ok(());
        };
        let traj = &self.trajectory;
        let window =
            EntryWindow::new(contract, robot.v, traj.dt).ok_or("a degenerate start contract")?;
        let last = window.steps(robot.v, traj.dt).min(traj.len());
        if last != self.entry_steps {
            return Err("the entry window does not match the start contract".into());
        }
        for i in 0..=last {
            if window.need(&self.s[i], robot.v, traj.dt) > rho_interp(&self.knots, i) {
                return Err(format!(
                    "the entry window does not cover the start contract at t = {:.2} s",
                    i as f64 * traj.dt
                ));
            }
        }
        Ok(())
    }
}
