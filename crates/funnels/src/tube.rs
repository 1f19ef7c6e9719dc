//! Inner tubes and bridges: what reactive composition (Definition 4.2) is built from.
//!
//! A funnel's certified slices {x̃ᵀS(t)x̃ ≤ ρ(t)} are as large as the certificate allows
//! (the backward pass maximizes ρ). A robot that entered the funnel through its start contract
//! E (sequential composition, see [`crate::entry`]) is in a much smaller set: the *inner
//! tube* {x̃ᵀS(t)x̃ ≤ min(ρ(t), ρ_in(t))}, where ρ_in is certified forward from the entry window
//! along the same trajectory and the same TVLQR law (the forward pass of problem (5)): both
//! sets are forward invariant, so is their intersection. Entry: the executor starts the clock
//! at the window index i₀ of lowest V/ρ; with c = max_i need_i/ρ(t_i) over the window
//! ([`EntryWindow::need`]) every contract point has V_{i₀}(x) ≤ c ρ(t_{i₀}), so ρ_in ≥ c ρ on
//! the window covers every entry. ρ_in is only claimed while it stays below the saturation and
//! angle caps (where the unsaturated certificate applies): up to [`Tube::valid_until`].
//!
//! A *bridge* is an ordinary verified funnel (built by [`FunnelBuilder::build_to`]) whose start
//! contract is a tube slice ([`Tube::slice`]) at a grid time of the funnel it leaves: its entry
//! window covers the slice, so a robot that follows the funnel up to that grid time can switch
//! to the bridge there.

use crate::builder::{Funnel, FunnelBuilder};
use crate::dynamics::Dynamics;
use crate::entry::EntryWindow;
use crate::funnel::{Ellipsoid, McReport, Rng, SdpStats, UnicycleLoop};
use crate::pass::Pass;
use crate::proof::IntervalCertificate;
use nalgebra::DVector;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The inner tube of a funnel: ρ_in at its own knots (linear between them), certified
/// forward from the entry window in continuous time ([`crate::pass`]), and its own Monte Carlo
/// check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tube {
    /// Grid indices of the tube's knots (the funnel's).
    #[serde(default)]
    pub knots: Vec<usize>,
    /// ρ_in at the knots.
    pub rho: Vec<f64>,
    /// One certificate per knot interval ([`crate::proof`]).
    #[serde(default)]
    pub certificates: Vec<IntervalCertificate>,
    /// The tube is claimed at grid indices `0..valid_until` (ρ_in below the saturation and
    /// angle caps there).
    pub valid_until: usize,
    /// SDPs of the forward pass.
    pub sdp_count: usize,
    /// Monte Carlo: samples of the start contract entered by the executor's rule, each checked
    /// against min(ρ, ρ_in) at every grid time before `valid_until`.
    pub mc: McReport,
}

impl Tube {
    /// The level of the tube at grid index `i` of `funnel` (None past [`Tube::valid_until`]):
    /// min(ρ(t_i), ρ_in(t_i)).
    pub fn level(&self, funnel: &Funnel, i: usize) -> Option<f64> {
        if i >= self.valid_until || self.rho.len() != self.knots.len() || self.knots.is_empty() {
            return None;
        }
        let rin = self.rin(i);
        Some(rin.min(funnel.rho_at(i)))
    }

    /// ρ_in at grid index `i` (linear between the tube's knots).
    fn rin(&self, i: usize) -> f64 {
        let k = self.knots.partition_point(|&j| j <= i);
        if k == 0 {
            self.rho[0]
        } else if k >= self.knots.len() {
            self.rho[self.rho.len() - 1]
        } else {
            let (a, b) = (self.knots[k - 1], self.knots[k]);
            let s = (i - a) as f64 / (b - a) as f64;
            self.rho[k - 1] * (1.0 - s) + self.rho[k] * s
        }
    }

    /// The tube's slice at grid index `i`: where a robot that entered `funnel` through its
    /// start contract is at time t_i (the start contract of a bridge leaving there).
    pub fn slice(&self, funnel: &Funnel, i: usize) -> Option<Ellipsoid> {
        let rho = self.level(funnel, i)?;
        let mut e = funnel.slice_at(i);
        e.rho = rho;
        Some(e)
    }
}

impl FunnelBuilder<'_> {
    /// The inner tube of `funnel` (see the module documentation): forward certification of
    /// ρ_in from c·ρ on the entry window, raised until the window is covered, claimed up to
    /// the first grid point where ρ_in exceeds the saturation or angle cap; then a Monte Carlo
    /// check with the builder's sample count. Err when the funnel has no start contract, the
    /// forward pass fails, or a sample escapes the tube (a bug).
    pub fn inner_tube(&self, funnel: &Funnel) -> Result<Tube, String> {
        let robot = self.robot();
        let contract = funnel
            .inlet_contract
            .as_ref()
            .ok_or("the funnel has no start contract")?;
        let traj = &funnel.trajectory;
        let (v, dt) = (robot.v, traj.dt);
        let window = EntryWindow::new(contract, v, dt).ok_or("degenerate start contract")?;
        let last = funnel.entry_steps.min(traj.len());
        let c = (0..=last)
            .map(|i| window.need(&funnel.s[i], v, dt) / funnel.rho_at(i))
            .fold(0.0, f64::max);
        if !(c.is_finite() && c <= 1.0) {
            return Err(format!(
                "the entry window does not cover the start contract (need/ρ = {c:.3})"
            ));
        }
        let frame = funnel
            .lyapunov(robot)
            .ok_or("inner tube: a singular cost-to-go S")?;
        let knots: Vec<usize> = funnel.knots.iter().map(|k| k.index).collect();
        let mut pass = Pass {
            lyapunov: &frame,
            knots: &knots,
            caps: &[],
            floor: &[],
            rel_tol: self.settings().rho_tol,
            stats: SdpStats::default(),
        };
        let want = |i: usize| c * funnel.rho_at(i);
        let mut start = (0..=last).map(want).fold(0.0, f64::max);
        let mut tube = None;
        for _ in 0..4 {
            let cert = pass.forward(start).map_err(|e| {
                format!(
                    "inner tube: knot {} (t = {:.2} s): {}",
                    e.knot, e.t, e.reason
                )
            })?;
            let t = Tube {
                knots: knots.clone(),
                rho: cert.rho,
                certificates: cert.certificates,
                valid_until: traj.len() + 1,
                sdp_count: 0,
                mc: McReport::default(),
            };
            let short = (0..=last)
                .map(|i| (i, want(i), t.level(funnel, i).unwrap_or(0.0)))
                .max_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)))
                .expect("the window has index 0");
            if short.1 <= short.2 {
                tube = Some(t);
                break;
            }
            start *= 1.02 * short.1 / short.2;
        }
        let mut tube =
            tube.ok_or("inner tube: the forward pass does not cover the entry window")?;
        tube.sdp_count = pass.stats.count;
        // Claimed while ρ_in is below the caps the certificate needs (the funnel's own ρ is).
        let ma = self.settings().max_angle;
        tube.valid_until = (0..=traj.len())
            .find(|&i| {
                let ang = funnel.s[i]
                    .clone()
                    .try_inverse()
                    .map_or(0.0, |inv| ma * ma / inv[(2, 2)]);
                tube.rin(i) > frame.saturation_cap(i).min(ang)
            })
            .unwrap_or(traj.len() + 1);
        if tube.valid_until <= last {
            return Err("inner tube: ρ_in saturates the input inside the entry window".into());
        }
        tube.mc = self.tube_monte_carlo(funnel, &tube, self.settings().mc_samples, 0);
        if tube.mc.escapes > 0 {
            return Err(format!(
                "inner tube: Monte Carlo check failed (a bug): {:?}",
                tube.mc
            ));
        }
        Ok(tube)
    }
}

impl FunnelBuilder<'_> {
    /// The Monte Carlo check of `tube` (part of [`FunnelBuilder::inner_tube`]): `samples`
    /// points of the funnel's start contract (seeded from the builder's seed plus `salt`),
    /// entered by the executor's rule ([`Funnel::entry_index`]), simulated in closed loop; an
    /// escape is a grid time before [`Tube::valid_until`] with V > min(ρ, ρ_in).
    pub fn tube_monte_carlo(&self, f: &Funnel, tube: &Tube, samples: usize, salt: u64) -> McReport {
        match &f.inlet_contract {
            Some(c) => tube_monte_carlo(self, f, tube, c, samples, self.settings().seed ^ salt),
            None => McReport::default(),
        }
    }
}

/// See [`FunnelBuilder::tube_monte_carlo`].
fn tube_monte_carlo(
    b: &FunnelBuilder<'_>,
    f: &Funnel,
    tube: &Tube,
    contract: &Ellipsoid,
    samples: usize,
    seed: u64,
) -> McReport {
    let robot = b.robot();
    let traj = &f.trajectory;
    let closed_loop = UnicycleLoop::new(robot, traj, &f.gains, &f.s);
    let levels: Vec<Option<f64>> = (0..=traj.len()).map(|i| tube.level(f, i)).collect();
    let one =
        |k: usize| {
            let mut rng = Rng::new(seed ^ (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
            let x = robot.normalize(&DVector::from_vec(contract.from_unit(&rng.in_ball(3))));
            let mut rep = McReport {
                samples: 1,
                ..Default::default()
            };
            let xs: Vec<f64> = x.iter().copied().collect();
            let Some(i0) = f.entry_index(&xs) else {
                rep.escapes = 1;
                return rep;
            };
            let mut esc = false;
            let w = crate::builder::disturbance(robot, &closed_loop, k, &mut rng);
            let mut inside = false;
            let (_, sat) =
                closed_loop.simulate_disturbed(i0, [x[0], x[1], x[2]], w, |i, x, saturated| {
                    match levels[i] {
                        Some(rho) => {
                            let l = closed_loop.value(i, x) / rho;
                            rep.max_level = rep.max_level.max(l);
                            esc |= l > 1.0 + 1e-6 || (saturated && inside);
                            inside = l <= 1.0;
                            true
                        }
                        None => false,
                    }
                });
            rep.saturated_steps = sat;
            rep.escapes = esc as usize;
            rep
        };
    (0..samples)
        .into_par_iter()
        .map(one)
        .reduce(McReport::default, McReport::merge)
}
