//! Nominal trajectories on a uniform time grid, and TVLQR along them.

use crate::dynamics::Dynamics;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A nominal trajectory: states x₀(t_i) at t_i = i·dt (i = 0..=N) and the inputs u₀, constant
/// on each cell [t_i, t_{i+1}). The states are an exact solution of the dynamics for these
/// inputs (integrated with [`Dynamics::step`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Grid step (s).
    pub dt: f64,
    /// N + 1 states.
    pub states: Vec<Vec<f64>>,
    /// N inputs.
    pub inputs: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Integrate `inputs` (one per cell) from `x0`.
    pub fn from_inputs<D: Dynamics + ?Sized>(
        dynamics: &D,
        x0: &[f64],
        inputs: Vec<Vec<f64>>,
        dt: f64,
    ) -> Self {
        let mut states = vec![dynamics.normalize(&DVector::from_column_slice(x0))];
        for u in &inputs {
            let x = dynamics.step(states.last().unwrap(), &DVector::from_column_slice(u), dt);
            states.push(x);
        }
        Trajectory {
            dt,
            states: states.iter().map(|x| x.iter().copied().collect()).collect(),
            inputs,
        }
    }

    /// A unicycle-style trajectory from piecewise-constant inputs `(duration, u)`: the grid
    /// step is the largest ≤ `dt_max` that divides the total duration; each cell's input is
    /// the average of u over the cell.
    pub fn from_segments<D: Dynamics + ?Sized>(
        dynamics: &D,
        x0: &[f64],
        segments: &[(f64, Vec<f64>)],
        dt_max: f64,
    ) -> Self {
        let total: f64 = segments.iter().map(|s| s.0).sum();
        let n = ((total / dt_max).ceil() as usize).max(1);
        let dt = total / n as f64;
        let m = dynamics.input_dim();
        let mut inputs = vec![vec![0.0; m]; n];
        let mut t0 = 0.0;
        for (d, u) in segments {
            let t1 = t0 + d;
            let i0 = ((t0 / dt).floor() as usize).min(n - 1);
            let i1 = ((t1 / dt).ceil() as usize).min(n);
            for (i, cell) in inputs.iter_mut().enumerate().take(i1).skip(i0) {
                let a = (i as f64 * dt).max(t0);
                let b = ((i + 1) as f64 * dt).min(t1);
                if b > a {
                    for j in 0..m {
                        cell[j] += u[j] * (b - a) / dt;
                    }
                }
            }
            t0 = t1;
        }
        Self::from_inputs(dynamics, x0, inputs, dt)
    }

    /// Number of cells N.
    pub fn len(&self) -> usize {
        self.inputs.len()
    }
    /// True when the trajectory has no cells.
    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }
    /// Duration N·dt.
    pub fn duration(&self) -> f64 {
        self.dt * self.len() as f64
    }
    /// x₀(t_i).
    pub fn state(&self, i: usize) -> DVector<f64> {
        DVector::from_column_slice(&self.states[i])
    }
    /// u₀ on cell i (the last cell's input for i = N).
    pub fn input(&self, i: usize) -> DVector<f64> {
        DVector::from_column_slice(&self.inputs[i.min(self.len() - 1)])
    }
}

/// Time-varying LQR along a trajectory: S(t_i) and K(t_i) = R⁻¹BᵀS(t_i) at every grid point,
/// from the backward Riccati equation −Ṡ = Q − SBR⁻¹BᵀS + SA + AᵀS, S(T) = Q_f, integrated
/// with RK4 on the grid (A, B at cell midpoints from the exact nominal). The feedback law is
/// u = u₀(t) − K(t) x̃.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tvlqr {
    /// S(t_i), i = 0..=N.
    pub s: Vec<DMatrix<f64>>,
    /// K(t_i), i = 0..=N.
    pub k: Vec<DMatrix<f64>>,
}

/// The Riccati right-hand side F(S) = Q − SBR⁻¹BᵀS + SA + AᵀS (so that Ṡ = −F(S)).
pub fn riccati_rhs(
    s: &DMatrix<f64>,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    rinv: &DMatrix<f64>,
) -> DMatrix<f64> {
    let sb = s * b;
    q - &sb * rinv * sb.transpose() + s * a + a.transpose() * s
}

impl Tvlqr {
    /// Solve the Riccati equation backward along `traj`.
    pub fn solve<D: Dynamics + ?Sized>(
        dynamics: &D,
        traj: &Trajectory,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        qf: &DMatrix<f64>,
    ) -> Self {
        let n = traj.len();
        let rinv = r.clone().try_inverse().expect("R must be invertible");
        let dt = traj.dt;
        let mut s = vec![qf.clone(); n + 1];
        for i in (0..n).rev() {
            let u = traj.input(i);
            let xa = traj.state(i);
            let xb = traj.state(i + 1);
            let xm = dynamics.normalize(&(&xa + dynamics.state_error(&xb, &xa) * 0.5));
            let (a1, b1) = dynamics.jacobians(&xb, &u);
            let (am, bm) = dynamics.jacobians(&xm, &u);
            let (a0, b0) = dynamics.jacobians(&xa, &u);
            let s1 = &s[i + 1];
            let k1 = riccati_rhs(s1, &a1, &b1, q, &rinv);
            let k2 = riccati_rhs(&(s1 + &k1 * (dt / 2.0)), &am, &bm, q, &rinv);
            let k3 = riccati_rhs(&(s1 + &k2 * (dt / 2.0)), &am, &bm, q, &rinv);
            let k4 = riccati_rhs(&(s1 + &k3 * dt), &a0, &b0, q, &rinv);
            let si = s1 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
            s[i] = (&si + si.transpose()) * 0.5;
        }
        let k = (0..=n)
            .map(|i| {
                let (_, b) = dynamics.jacobians(&traj.state(i), &traj.input(i));
                &rinv * b.transpose() * &s[i]
            })
            .collect();
        Tvlqr { s, k }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::LinearSystem;

    #[test]
    fn riccati_converges_to_care_for_double_integrator() {
        // ẍ = u, Q = I, R = 1: the CARE solution is [[√3, 1], [1, √3]].
        let sys = LinearSystem {
            a: DMatrix::from_row_slice(2, 2, &[0., 1., 0., 0.]),
            b: DMatrix::from_row_slice(2, 1, &[0., 1.]),
        };
        let traj = Trajectory::from_inputs(&sys, &[0.0, 0.0], vec![vec![0.0]; 2000], 0.01);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        let l = Tvlqr::solve(&sys, &traj, &q, &r, &q);
        let s0 = &l.s[0];
        let r3 = 3f64.sqrt();
        assert!((s0[(0, 0)] - r3).abs() < 1e-6 && (s0[(0, 1)] - 1.0).abs() < 1e-6);
        assert!((s0[(1, 1)] - r3).abs() < 1e-6);
    }
}
