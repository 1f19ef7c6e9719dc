//! Control-affine robot models: the [`Dynamics`] trait and the [`Unicycle`].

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
/// nominal forward speed v and |ω| ≤ ω_max, and bounded additive disturbances. State
/// (x, y, θ), θ wrapped to (−π, π].
///
/// Nominal paths run at v. With `speed_feedback` = 0 (the paper's robot) the speed is fixed and
/// the feedback turns only: an along-track (timing) error is then never corrected, so a
/// velocity disturbance makes funnels grow along the track. With `speed_feedback` = δ > 0 the
/// feedback may also set the speed within [v − δ, v + δ] (a differential drive commands both),
/// and corrects the along-track error as well ([`Gain`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unicycle {
    /// Nominal forward speed (m/s).
    pub v: f64,
    /// Turn-rate bound (rad/s).
    pub omega_max: f64,
    /// Disturbance bounds the funnels are proved robust to.
    #[serde(default)]
    pub disturbance: Disturbance,
    /// How far the feedback may move the speed from v (m/s, in [0, v)); 0: fixed speed.
    #[serde(default)]
    pub speed_feedback: f64,
}

/// The feedback gain at one time, world frame: the turn rate ω = ω₀ − `turn`·x̃ and the speed
/// v + δv with δv = −`speed`·x̃ (`speed` is zero for a fixed-speed robot).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Gain {
    /// The turn-rate row.
    pub turn: [f64; 3],
    /// The speed row.
    pub speed: [f64; 3],
}

/// The unsaturated command of a [`Gain`]: (δv, ω) for error x̃ about the nominal turn rate ω₀.
fn raw_command(gain: &Gain, w0: f64, e: &[f64; 3]) -> (f64, f64) {
    let dot = |k: &[f64; 3]| k[0] * e[0] + k[1] * e[1] + k[2] * e[2];
    (-dot(&gain.speed), w0 - dot(&gain.turn))
}

/// What the feedback law commands at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Forward speed (m/s).
    pub v: f64,
    /// Turn rate (rad/s).
    pub omega: f64,
    /// An input bound was active (the certificate assumes it never is inside a funnel).
    pub saturated: bool,
}

impl Unicycle {
    /// A unicycle with speed `v` and turn-rate bound `omega_max`, without disturbance and with
    /// a fixed speed.
    pub fn new(v: f64, omega_max: f64) -> Self {
        Unicycle {
            v,
            omega_max,
            disturbance: Disturbance::default(),
            speed_feedback: 0.0,
        }
    }
    /// The same robot with disturbance bounds.
    pub fn with_disturbance(self, disturbance: Disturbance) -> Self {
        Unicycle {
            disturbance,
            ..self
        }
    }
    /// The same robot whose feedback may move the speed by up to `speed_feedback` from v.
    pub fn with_speed_feedback(self, speed_feedback: f64) -> Self {
        Unicycle {
            speed_feedback,
            ..self
        }
    }
    /// Does the feedback set the speed too?
    pub fn has_speed_feedback(&self) -> bool {
        self.speed_feedback > 0.0
    }
    /// The law u = sat(u₀ − K x̃) (both inputs clamped to their bounds) for the error `e` about
    /// a nominal turning at `w0`.
    pub fn command(&self, gain: &Gain, w0: f64, e: &[f64; 3]) -> Control {
        let (dv, omega) = raw_command(gain, w0, e);
        let dv_c = dv.clamp(-self.speed_feedback, self.speed_feedback);
        let omega_c = omega.clamp(-self.omega_max, self.omega_max);
        Control {
            v: self.v + dv_c,
            omega: omega_c,
            saturated: dv_c != dv || omega_c != omega,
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

/// The unicycle as its feedback sees it: inputs (ω, δv), the speed v + δv (the TVLQR of a robot
/// with speed feedback). A nominal's inputs carry ω only (δv = 0 on nominal paths).
#[derive(Debug, Clone, Copy)]
pub struct SpeedTracking(pub Unicycle);

impl Dynamics for SpeedTracking {
    fn state_dim(&self) -> usize {
        3
    }
    fn input_dim(&self) -> usize {
        2
    }
    fn f(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        let v = self.0.v + u.get(1).copied().unwrap_or(0.0);
        DVector::from_vec(vec![v * x[2].cos(), v * x[2].sin(), u[0]])
    }
    /// At the nominal (δv = 0): A as for the fixed-speed unicycle, B = [e_θ | (cos θ, sin θ, 0)].
    fn jacobians(&self, x: &DVector<f64>, u: &DVector<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let (a, _) = self.0.jacobians(x, u);
        let (s, c) = x[2].sin_cos();
        let b = DMatrix::from_row_slice(3, 2, &[0., c, 0., s, 1., 0.]);
        (a, b)
    }
    fn input_bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let (w, d) = (self.0.omega_max, self.0.speed_feedback);
        (
            DVector::from_vec(vec![-w, -d]),
            DVector::from_vec(vec![w, d]),
        )
    }
    fn state_error(&self, x: &DVector<f64>, x0: &DVector<f64>) -> DVector<f64> {
        self.0.state_error(x, x0)
    }
    fn normalize(&self, x: &DVector<f64>) -> DVector<f64> {
        self.0.normalize(x)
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
