//! Entry windows: sequential composition (Definition 4) for a robot whose forward speed is
//! fixed.
//!
//! With v constant, the along-track error of a time-indexed funnel cannot be corrected: it
//! neither grows nor shrinks, so an outlet can never fit in a successor's slice at t = 0 once
//! funnels are chained (the inlet of the successor is no longer than its own outlet). What the
//! robot *can* choose is when its clock starts: a funnel whose nominal path begins with a
//! straight pre-roll of length 2L through the contract's center lets the executor start the
//! controller at the grid time whose nominal point matches the robot's along-track position.
//!
//! For a contract ellipsoid E = {c + Σ^{1/2} z : |z| ≤ 1} (Σ = ρ_E S_E⁻¹) and the direction of
//! travel d = (cos θ_c, sin θ_c, 0), every x ∈ E is x = c + s d + w with s = dᵀ(x − c),
//! |s| ≤ L_E = √(dᵀΣd), and w ∈ M·B where M = (I − d dᵀ)Σ^{1/2}. On the pre-roll the nominal is
//! x₀(t_i) = c + (v t_i − L) d with heading θ_c; starting at the index i = round((s + L)/(v dt))
//! leaves the error w − vη d, |η| ≤ dt/2, so x is in slice i whenever
//!
//!   ρ(t_i) ≥ ( ‖S_i^{1/2} M‖₂ + (v dt / 2) ‖S_i^{1/2} d‖ )²        (triangle inequality)
//!
//! and L ≥ L_E + v dt keeps every matched index inside the window. [`EntryWindow::need`] is the
//! right-hand side; checking it at every grid point of the window proves E ⊆ ⋃_i slice_i.

use crate::funnel::Ellipsoid;
use nalgebra::{DMatrix, DVector};

/// The pre-roll geometry of a contract: where the nominal path starts and how far the clock may
/// be advanced on entry.
#[derive(Debug, Clone, PartialEq)]
pub struct EntryWindow {
    /// Unit direction of travel in state space, d = (cos θ_c, sin θ_c, 0).
    pub d: DVector<f64>,
    /// Half-length L of the pre-roll (m): the nominal starts at c − L d.
    pub half_length: f64,
    /// M = (I − d dᵀ)Σ^{1/2}: the contract seen across the direction of travel.
    pub cross: DMatrix<f64>,
    /// The contract's center c.
    pub center: Vec<f64>,
}

impl EntryWindow {
    /// The window of `contract` (center heading = direction of travel) for grid step `dt` and
    /// speed `v`.
    pub fn new(contract: &Ellipsoid, v: f64, dt: f64) -> Option<Self> {
        let th = *contract.center.get(2)?;
        let d = DVector::from_vec(vec![th.cos(), th.sin(), 0.0]);
        let sigma = contract.s.clone().try_inverse()? * contract.rho;
        let root = sqrt_psd(&sigma);
        let along = (d.transpose() * &sigma * &d)[(0, 0)].max(0.0).sqrt();
        let proj = DMatrix::identity(3, 3) - &d * d.transpose();
        Some(EntryWindow {
            half_length: along + 1.5 * v * dt,
            cross: proj * root,
            d,
            center: contract.center.clone(),
        })
    }

    /// Start pose of the nominal path: c − L d.
    pub fn start_pose(&self) -> [f64; 3] {
        let c = &self.center;
        let l = self.half_length;
        [c[0] - l * self.d[0], c[1] - l * self.d[1], c[2]]
    }

    /// Pose at the end of the pre-roll, c + L d: where the planned part of the path begins.
    pub fn end_pose(&self) -> [f64; 3] {
        let c = &self.center;
        let l = self.half_length;
        [c[0] + l * self.d[0], c[1] + l * self.d[1], c[2]]
    }

    /// Duration of the straight pre-roll (s) at speed `v`.
    pub fn duration(&self, v: f64) -> f64 {
        2.0 * self.half_length / v
    }

    /// Grid indices i = 0..=steps at which the executor may start (all on the straight part).
    pub fn steps(&self, v: f64, dt: f64) -> usize {
        ((self.duration(v) / dt).floor() as usize).saturating_sub(1)
    }

    /// The smallest ρ(t_i) that covers the contract's points matched to a slice of shape `s`
    /// on the pre-roll: (‖S^{1/2}M‖₂ + (v dt/2)‖S^{1/2}d‖)².
    pub fn need(&self, s: &DMatrix<f64>, v: f64, dt: f64) -> f64 {
        let m = &self.cross;
        let spread = (m.transpose() * s * m)
            .symmetric_eigenvalues()
            .max()
            .max(0.0)
            .sqrt();
        let slip = 0.5 * v * dt * (self.d.transpose() * s * &self.d)[(0, 0)].max(0.0).sqrt();
        (spread + slip).powi(2)
    }
}

/// The symmetric square root of a positive semidefinite matrix.
fn sqrt_psd(a: &DMatrix<f64>) -> DMatrix<f64> {
    let e = a.clone().symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::funnel::Rng;

    /// Sampled points of a contract, matched to the pre-roll index by their along-track
    /// position, lie in slices of level `need` — the bound holds point by point.
    #[test]
    fn need_covers_sampled_contract_points() {
        let s_c = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.2, 1.0, 3.0, -0.3, 0.2, -0.3, 2.0]);
        let contract = Ellipsoid {
            center: vec![1.0, -2.0, 0.7],
            s: s_c,
            rho: 0.05,
            angles: vec![2],
        };
        let (v, dt) = (0.5, 0.01);
        let w = EntryWindow::new(&contract, v, dt).unwrap();
        let s_i = DMatrix::from_row_slice(3, 3, &[9.0, 2.0, 0.0, 2.0, 5.0, 1.0, 0.0, 1.0, 3.0]);
        let need = w.need(&s_i, v, dt);
        let p0 = w.start_pose();
        let steps = w.steps(v, dt);
        let mut rng = Rng::new(7);
        let mut worst: f64 = 0.0;
        for _ in 0..5000 {
            let x = contract.from_unit(&rng.in_ball(3));
            let s_along = (x[0] - p0[0]) * w.d[0] + (x[1] - p0[1]) * w.d[1];
            let i = (s_along / (v * dt)).round() as usize;
            assert!(
                i <= steps,
                "matched index {i} outside the window 0..={steps}"
            );
            let t = i as f64 * dt;
            let x0 = [p0[0] + v * t * w.d[0], p0[1] + v * t * w.d[1], p0[2]];
            let e = DVector::from_vec(vec![x[0] - x0[0], x[1] - x0[1], x[2] - x0[2]]);
            worst = worst.max((e.transpose() * &s_i * &e)[(0, 0)]);
        }
        assert!(
            worst <= need,
            "sampled level {worst} above the bound {need}"
        );
        // The bound is not loose by much: the cross-section's extreme points are reached.
        assert!(
            worst > 0.8 * need,
            "bound {need} far above the sampled {worst}"
        );
    }
}
