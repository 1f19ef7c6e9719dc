//! Control-affine robot models: the [`Dynamics`] trait and the [`Unicycle`].

use crate::poly::Poly;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Wrap an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = (a + PI).rem_euclid(2.0 * PI) - PI;
    if r <= -PI {
        r += 2.0 * PI;
    }
    r
}

/// The polynomial (Taylor) form of the error dynamics about a nominal point (x₀, u₀):
/// for every x̃ with |x̃_j| ≤ `state_box[j]` and ũ with |ũ_j| ≤ `input_box[j]`,
/// |f_i(x₀+x̃, u₀+ũ) − f_i(x₀, u₀) − p_i(x̃, ũ)| ≤ `remainder[i]`.
/// The polynomials are in n + m variables (x̃ first, then ũ).
#[derive(Debug, Clone)]
pub struct TaylorForm {
    /// p_i(x̃, ũ), one per state.
    pub polys: Vec<Poly>,
    /// A bound on the Taylor remainder of each state's derivative over the box.
    pub remainder: Vec<f64>,
}

/// A continuous-time system ẋ = f(x, u) with box input bounds.
pub trait Dynamics: Sync {
    /// n.
    fn state_dim(&self) -> usize;
    /// m.
    fn input_dim(&self) -> usize;
    /// f(x, u).
    fn f(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64>;
    /// (∂f/∂x, ∂f/∂u) at (x, u).
    fn jacobians(&self, x: &DVector<f64>, u: &DVector<f64>) -> (DMatrix<f64>, DMatrix<f64>);
    /// (lower, upper) input bounds.
    fn input_bounds(&self) -> (DVector<f64>, DVector<f64>);
    /// Polynomial Taylor form of the error dynamics about (x₀, u₀), valid on the given box.
    fn taylor(
        &self,
        x0: &DVector<f64>,
        u0: &DVector<f64>,
        state_box: &[f64],
        input_box: &[f64],
    ) -> TaylorForm;
    /// x − x₀ with angles wrapped to (−π, π].
    fn state_error(&self, x: &DVector<f64>, x0: &DVector<f64>) -> DVector<f64> {
        x - x0
    }
    /// Canonical form of a state (angles wrapped).
    fn normalize(&self, x: &DVector<f64>) -> DVector<f64> {
        x.clone()
    }
    /// One step of length `dt` with a constant input (RK4 by default).
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, dt: f64) -> DVector<f64> {
        let k1 = self.f(x, u);
        let k2 = self.f(&(x + &k1 * (dt / 2.0)), u);
        let k3 = self.f(&(x + &k2 * (dt / 2.0)), u);
        let k4 = self.f(&(x + &k3 * dt), u);
        self.normalize(&(x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)))
    }
}

/// Bounds on additive disturbances of the unicycle: x' = v cos θ + w_x, y' = v sin θ + w_y,
/// θ' = ω + w_ω with ‖(w_x, w_y)‖ ≤ `velocity` (m/s; a disc, so the bound is the same in every
/// frame: a box |w_x|, |w_y| ≤ d lies in the disc of radius √2·d) and |w_ω| ≤ `turn_rate`
/// (rad/s). Certificates hold for every disturbance within these bounds ([`crate::proof`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Bound on the norm of the planar velocity disturbance (m/s).
    pub velocity: f64,
    /// Bound on the turn-rate disturbance (rad/s).
    pub turn_rate: f64,
}

impl Disturbance {
    /// No disturbance.
    pub fn is_zero(&self) -> bool {
        self.velocity == 0.0 && self.turn_rate == 0.0
    }
}

/// The kinematic unicycle of the paper (Sec. V): x' = v cos θ, y' = v sin θ, θ' = ω with
/// constant forward speed v and |ω| ≤ ω_max, and bounded additive disturbances. State
/// (x, y, θ), θ wrapped to (−π, π].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unicycle {
    /// Forward speed (m/s).
    pub v: f64,
    /// Turn-rate bound (rad/s).
    pub omega_max: f64,
    /// Disturbance bounds the funnels are proved robust to.
    #[serde(default)]
    pub disturbance: Disturbance,
}

impl Unicycle {
    /// A unicycle with speed `v` and turn-rate bound `omega_max`, without disturbance.
    pub fn new(v: f64, omega_max: f64) -> Self {
        Unicycle {
            v,
            omega_max,
            disturbance: Disturbance::default(),
        }
    }
    /// The same robot with disturbance bounds.
    pub fn with_disturbance(self, disturbance: Disturbance) -> Self {
        Unicycle {
            disturbance,
            ..self
        }
    }
    /// Minimum turning radius v / ω_max.
    pub fn min_radius(&self) -> f64 {
        self.v / self.omega_max
    }
}

impl Dynamics for Unicycle {
    fn state_dim(&self) -> usize {
        3
    }
    fn input_dim(&self) -> usize {
        1
    }
    fn f(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![self.v * x[2].cos(), self.v * x[2].sin(), u[0]])
    }
    fn jacobians(&self, x: &DVector<f64>, _u: &DVector<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let (s, c) = x[2].sin_cos();
        let a =
            DMatrix::from_row_slice(3, 3, &[0., 0., -self.v * s, 0., 0., self.v * c, 0., 0., 0.]);
        let b = DMatrix::from_row_slice(3, 1, &[0., 0., 1.]);
        (a, b)
    }
    fn input_bounds(&self) -> (DVector<f64>, DVector<f64>) {
        (
            DVector::from_element(1, -self.omega_max),
            DVector::from_element(1, self.omega_max),
        )
    }
    /// cos(θ₀+θ̃) − cos θ₀ = cos θ₀ (cos θ̃ − 1) − sin θ₀ sin θ̃, with the cubic Taylor
    /// polynomials sin θ̃ ≈ θ̃ − θ̃³/6 (remainder ≤ |θ̃|⁵/120) and cos θ̃ − 1 ≈ −θ̃²/2
    /// (remainder ≤ θ̃⁴/24), valid for every θ̃ (Lagrange remainder, |sin|, |cos| ≤ 1).
    fn taylor(
        &self,
        x0: &DVector<f64>,
        _u0: &DVector<f64>,
        state_box: &[f64],
        _input_box: &[f64],
    ) -> TaylorForm {
        let nv = 4;
        let th = Poly::var(nv, 2);
        let w = Poly::var(nv, 3);
        let sin_p = th.add(&th.pow(3).scale(-1.0 / 6.0));
        let cosm1_p = th.pow(2).scale(-0.5);
        let (s0, c0) = x0[2].sin_cos();
        let p1 = cosm1_p.scale(self.v * c0).add(&sin_p.scale(-self.v * s0));
        let p2 = cosm1_p.scale(self.v * s0).add(&sin_p.scale(self.v * c0));
        let tm = state_box[2];
        let rc = tm.powi(4) / 24.0;
        let rs = tm.powi(5) / 120.0;
        let r1 = self.v * (c0.abs() * rc + s0.abs() * rs);
        let r2 = self.v * (s0.abs() * rc + c0.abs() * rs);
        TaylorForm {
            polys: vec![p1, p2, w],
            remainder: vec![r1, r2, 0.0],
        }
    }
    fn state_error(&self, x: &DVector<f64>, x0: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0] - x0[0], x[1] - x0[1], wrap_angle(x[2] - x0[2])])
    }
    fn normalize(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![x[0], x[1], wrap_angle(x[2])])
    }
    /// Exact integration for a constant turn rate.
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>, dt: f64) -> DVector<f64> {
        let w = u[0];
        let th = x[2];
        let (dx, dy) = if (w * dt).abs() < 1e-9 {
            (self.v * dt * th.cos(), self.v * dt * th.sin())
        } else {
            let r = self.v / w;
            (
                r * ((th + w * dt).sin() - th.sin()),
                -r * ((th + w * dt).cos() - th.cos()),
            )
        };
        DVector::from_vec(vec![x[0] + dx, x[1] + dy, wrap_angle(th + w * dt)])
    }
}

/// A linear system ẋ = A x + B u with no input bounds (for tests with known answers).
#[derive(Debug, Clone)]
pub struct LinearSystem {
    /// A.
    pub a: DMatrix<f64>,
    /// B.
    pub b: DMatrix<f64>,
}

impl Dynamics for LinearSystem {
    fn state_dim(&self) -> usize {
        self.a.nrows()
    }
    fn input_dim(&self) -> usize {
        self.b.ncols()
    }
    fn f(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.a * x + &self.b * u
    }
    fn jacobians(&self, _x: &DVector<f64>, _u: &DVector<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        (self.a.clone(), self.b.clone())
    }
    fn input_bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let m = self.input_dim();
        (
            DVector::from_element(m, f64::NEG_INFINITY),
            DVector::from_element(m, f64::INFINITY),
        )
    }
    fn taylor(
        &self,
        _x0: &DVector<f64>,
        _u0: &DVector<f64>,
        _state_box: &[f64],
        _input_box: &[f64],
    ) -> TaylorForm {
        let (n, m) = (self.state_dim(), self.input_dim());
        let polys = (0..n)
            .map(|i| {
                let mut row: Vec<f64> = self.a.row(i).iter().copied().collect();
                row.extend(self.b.row(i).iter().copied());
                Poly::linear(&row)
            })
            .collect();
        let _ = m;
        TaylorForm {
            polys,
            remainder: vec![0.0; n],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn unicycle_taylor_bound_holds() {
        let u = Unicycle::new(1.0, 1.0);
        let x0 = DVector::from_vec(vec![0.0, 0.0, 0.7]);
        let u0 = DVector::from_vec(vec![0.3]);
        let tf = u.taylor(&x0, &u0, &[1.0, 1.0, 1.2], &[1.0]);
        for k in 0..=100 {
            let th = -1.2 + 2.4 * k as f64 / 100.0;
            let x = DVector::from_vec(vec![0.1, -0.2, 0.7 + th]);
            let d = u.f(&x, &u0) - u.f(&x0, &u0);
            for i in 0..2 {
                let p = tf.polys[i].eval(&[0.1, -0.2, th, 0.0]);
                assert!((d[i] - p).abs() <= tf.remainder[i] + 1e-14);
            }
        }
    }

    #[test]
    fn exact_step_matches_rk4() {
        let u = Unicycle::new(1.0, 1.0);
        let x = DVector::from_vec(vec![0.0, 0.0, 3.0]);
        let w = DVector::from_vec(vec![0.8]);
        let a = u.step(&x, &w, 0.5);
        let mut b = x.clone();
        for _ in 0..100 {
            let k1 = u.f(&b, &w);
            let k2 = u.f(&(&b + &k1 * 0.0025), &w);
            let k3 = u.f(&(&b + &k2 * 0.0025), &w);
            let k4 = u.f(&(&b + &k3 * 0.005), &w);
            b += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (0.005 / 6.0);
        }
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        assert!((a[2] - wrap_angle(b[2])).abs() < 1e-9);
    }
}
