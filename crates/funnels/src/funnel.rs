//! Funnels V(t, x̃) = x̃ᵀS(t)x̃ ≤ ρ(t) (paper Sec. IV-A, after Tobenkin et al. [20]):
//! certification of ρ(t) by SOS programs at the time knots, ellipsoids, Monte Carlo checks.

use crate::dynamics::{Dynamics, Gain};
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// An ellipsoid {x : (x ⊖ c)ᵀ S (x ⊖ c) ≤ ρ}, where ⊖ wraps the coordinates listed in
/// `angles` to (−π, π].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ellipsoid {
    /// Center c.
    pub center: Vec<f64>,
    /// Shape S (symmetric positive definite).
    pub s: DMatrix<f64>,
    /// Level ρ.
    pub rho: f64,
    /// Indices of angle coordinates.
    pub angles: Vec<usize>,
}

impl Ellipsoid {
    /// Equal up to a relative 1e-9 in every number (a JSON round trip may move the last bit).
    pub fn approx_eq(&self, other: &Ellipsoid) -> bool {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
        self.angles == other.angles
            && close(self.rho, other.rho)
            && self.center.len() == other.center.len()
            && self
                .center
                .iter()
                .zip(&other.center)
                .all(|(x, y)| close(*x, *y))
            && self.s.shape() == other.s.shape()
            && self
                .s
                .iter()
                .zip(other.s.iter())
                .all(|(x, y)| close(*x, *y))
    }

    /// x ⊖ c.
    pub fn error(&self, x: &[f64]) -> DVector<f64> {
        let mut e = DVector::from_iterator(x.len(), x.iter().zip(&self.center).map(|(a, b)| a - b));
        for &i in &self.angles {
            e[i] = crate::dynamics::wrap_angle(e[i]);
        }
        e
    }
    /// (x ⊖ c)ᵀS(x ⊖ c) / ρ (≤ 1 inside).
    pub fn level(&self, x: &[f64]) -> f64 {
        let e = self.error(x);
        (e.transpose() * &self.s * &e)[(0, 0)] / self.rho
    }
    /// Is x in the (closed) ellipsoid?
    pub fn contains(&self, x: &[f64]) -> bool {
        self.level(x) <= 1.0
    }
    /// Volume (for n = 3: m²·rad for the unicycle).
    pub fn volume(&self) -> f64 {
        let n = self.center.len();
        let unit_ball = PI.powf(n as f64 / 2.0) / gamma_half(n + 2);
        unit_ball * self.rho.powf(n as f64 / 2.0) / self.s.determinant().sqrt()
    }
    /// The projection on the first two coordinates, as a workspace ellipse.
    pub fn xy_projection(&self) -> Option<workspace::Ellipse> {
        let inv = self.s.clone().try_inverse()?;
        let sig = [
            [self.rho * inv[(0, 0)], self.rho * inv[(0, 1)]],
            [self.rho * inv[(1, 0)], self.rho * inv[(1, 1)]],
        ];
        workspace::Ellipse::from_inverse([self.center[0], self.center[1]], sig).ok()
    }
    /// A point of the ellipsoid from a point `z` of the unit ball: c + √ρ S^{-1/2} z.
    pub fn from_unit(&self, z: &[f64]) -> Vec<f64> {
        let t = inv_sqrt(&self.s) * self.rho.sqrt();
        let d = t * DVector::from_column_slice(z);
        self.center
            .iter()
            .zip(d.iter())
            .map(|(c, d)| c + d)
            .collect()
    }

    /// Exact containment `inner ⊆ self` (composition, Definition 4), by the S-lemma:
    /// inner = {x̂ᵀA₁x̂ ≤ 0}, outer = {x̂ᵀA₂x̂ ≤ 0} in homogeneous coordinates x̂ = (x, 1);
    /// since inner has an interior point, inner ⊆ outer ⇔ ∃τ ≥ 0: τA₁ − A₂ ⪰ 0. The function
    /// τ ↦ λ_min(τA₁ − A₂) is concave; it is maximized by golden-section search.
    /// Angle coordinates: the inner center is taken relative to the outer one, wrapped (exact
    /// as long as both ellipsoids are narrower than π in their angles).
    pub fn contains_ellipsoid(&self, inner: &Ellipsoid) -> bool {
        self.containment_margin(inner) >= -1e-9
    }

    /// max_τ≥0 λ_min(τA₁ − A₂), normalized (≥ 0 iff contained).
    pub fn containment_margin(&self, inner: &Ellipsoid) -> f64 {
        let n = self.center.len();
        let d = self.error(&inner.center); // inner center relative to outer
        let hom = |p: &DMatrix<f64>, c: &DVector<f64>| {
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n)).copy_from(p);
            let pc = p * c;
            for i in 0..n {
                a[(i, n)] = -pc[i];
                a[(n, i)] = -pc[i];
            }
            a[(n, n)] = (c.transpose() * &pc)[(0, 0)] - 1.0;
            a
        };
        let p1 = &inner.s / inner.rho;
        let p2 = &self.s / self.rho;
        let a1 = hom(&p1, &d);
        let a2 = hom(&p2, &DVector::zeros(n));
        let f = |lt: f64| {
            let tau = lt.exp();
            (&a1 * tau - &a2).symmetric_eigenvalues().min() / (1.0 + tau)
        };
        let (mut lo, mut hi) = (-30.0f64, 30.0f64);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let mut x1 = hi - g * (hi - lo);
        let mut x2 = lo + g * (hi - lo);
        let (mut f1, mut f2) = (f(x1), f(x2));
        for _ in 0..70 {
            if f1 < f2 {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = f(x2);
            } else {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = f(x1);
            }
        }
        f1.max(f2)
    }

    /// The smallest ρ such that `inner ⊆ {(x ⊖ c)ᵀS(x ⊖ c) ≤ ρ}` (bisection on the exact test).
    pub fn required_level(
        center: &[f64],
        s: &DMatrix<f64>,
        angles: &[usize],
        inner: &Ellipsoid,
    ) -> f64 {
        let mk = |rho: f64| Ellipsoid {
            center: center.to_vec(),
            s: s.clone(),
            rho,
            angles: angles.to_vec(),
        };
        let mut hi = 1.0;
        while !mk(hi).contains_ellipsoid(inner) {
            hi *= 2.0;
            if hi > 1e12 {
                return f64::INFINITY;
            }
        }
        let mut lo = 0.0;
        for _ in 0..45 {
            let mid = 0.5 * (lo + hi);
            if mk(mid).contains_ellipsoid(inner) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }
}

fn gamma_half(k: usize) -> f64 {
    // Γ(k/2)
    if k == 2 {
        1.0
    } else if k == 1 {
        PI.sqrt()
    } else {
        (k as f64 / 2.0 - 1.0) * gamma_half(k - 2)
    }
}

/// S^{-1/2} of a symmetric positive-definite matrix.
pub fn inv_sqrt(s: &DMatrix<f64>) -> DMatrix<f64> {
    let e = s.clone().symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.max(1e-300).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

/// One time slice of a funnel: the ellipsoid {x̃ᵀS x̃ ≤ ρ} about x₀ at time t.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Slice {
    /// Time (s).
    pub t: f64,
    /// Grid index of the knot.
    pub index: usize,
    /// Nominal state.
    pub x0: Vec<f64>,
    /// S(t).
    pub s: DMatrix<f64>,
    /// ρ(t).
    pub rho: f64,
}

/// Counters of the SOS programs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SdpStats {
    /// Number of SDPs solved.
    pub count: usize,
    /// Total solver time (s).
    pub time: f64,
    /// Gram matrix size.
    pub gram: usize,
}

/// Why ρ(t) could not be certified.
#[derive(Debug, Clone, PartialEq)]
pub struct CertError {
    /// The knot (index into the knot list) where it failed.
    pub knot: usize,
    /// Its time.
    pub t: f64,
    /// Explanation.
    pub reason: String,
}

/// Result of the Monte Carlo cross-check of a funnel.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct McReport {
    /// Initial states sampled uniformly in the inlet.
    pub samples: usize,
    /// Samples whose closed-loop trajectory left the funnel (V > ρ at some grid time).
    pub escapes: usize,
    /// Samples whose position left the allowed set.
    pub left_allowed: usize,
    /// Samples that did not end in the target region.
    pub missed_target: usize,
    /// Grid steps at which the input bound was active.
    pub saturated_steps: usize,
    /// max over samples and grid times of V / ρ.
    pub max_level: f64,
}

impl McReport {
    /// No escapes of any kind.
    pub fn passed(&self) -> bool {
        self.escapes == 0 && self.left_allowed == 0 && self.missed_target == 0
    }

    /// The report of two disjoint batches of samples together.
    pub fn merge(self, other: McReport) -> McReport {
        McReport {
            samples: self.samples + other.samples,
            escapes: self.escapes + other.escapes,
            left_allowed: self.left_allowed + other.left_allowed,
            missed_target: self.missed_target + other.missed_target,
            saturated_steps: self.saturated_steps + other.saturated_steps,
            max_level: self.max_level.max(other.max_level),
        }
    }
}

/// A small deterministic generator (SplitMix64) for reproducible sampling.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// Seeded generator.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
    /// Uniform in the unit ball of dimension n.
    pub fn in_ball(&mut self, n: usize) -> Vec<f64> {
        let g: Vec<f64> = (0..n).map(|_| self.normal()).collect();
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        let r = self.uniform().powf(1.0 / n as f64);
        g.iter().map(|x| x * r / norm).collect()
    }
}

/// The closed loop u = sat(u₀(t) − K(t)x̃) of a funnel on the unicycle, in fixed-size
/// arithmetic (a thousand closed loops per funnel in the Monte Carlo checks): RK4 with the
/// nominal states and the gains evaluated once at the stage times of every cell (the cell's
/// gain turned with the nominal, [`crate::proof::turn_gain`]), and an additive
/// disturbance held constant over each cell.
pub struct UnicycleLoop {
    robot: crate::dynamics::Unicycle,
    dt: f64,
    /// Per cell: u₀.
    u0: Vec<f64>,
    /// Per cell: nominal state at τ = 0, dt/2, dt.
    x0: Vec<[[f64; 3]; 3]>,
    /// Per cell: gains at τ = 0, dt/2, dt.
    k: Vec<[Gain; 3]>,
    /// Per grid point: nominal state and S.
    nominal: Vec<[f64; 3]>,
    s: Vec<[[f64; 3]; 3]>,
}

impl UnicycleLoop {
    /// The closed loop of `traj` with TVLQR `gains` (turn-rate row, and the speed row with speed
    /// feedback) and cost-to-go `s` (one per grid point).
    pub fn new(
        robot: &crate::dynamics::Unicycle,
        traj: &Trajectory,
        gains: &[DMatrix<f64>],
        s: &[DMatrix<f64>],
    ) -> Self {
        let dt = traj.dt;
        let arr = |x: &DVector<f64>| [x[0], x[1], x[2]];
        let mut x0 = Vec::with_capacity(traj.len());
        let mut k = Vec::with_capacity(traj.len());
        let mut u0 = Vec::with_capacity(traj.len());
        #[allow(clippy::needless_range_loop)] // i indexes the trajectory and the gains alike
        for i in 0..traj.len() {
            let (xa, u) = (traj.state(i), traj.input(i));
            let mid = robot.step(&xa, &u, dt / 2.0);
            x0.push([arr(&xa), arr(&mid), arr(&traj.state(i + 1))]);
            let at = |tau: f64| crate::proof::turn_gain(&gains[i], u[0], tau);
            k.push([at(0.0), at(dt / 2.0), at(dt)]);
            u0.push(u[0]);
        }
        let m3 = |m: &DMatrix<f64>| {
            [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ]
        };
        UnicycleLoop {
            robot: *robot,
            dt,
            u0,
            x0,
            k,
            nominal: traj.states.iter().map(|x| [x[0], x[1], x[2]]).collect(),
            s: s.iter().map(m3).collect(),
        }
    }

    /// x ⊖ x₀ (the angle wrapped).
    fn error(x: &[f64; 3], x0: &[f64; 3]) -> [f64; 3] {
        [
            x[0] - x0[0],
            x[1] - x0[1],
            crate::dynamics::wrap_angle(x[2] - x0[2]),
        ]
    }

    /// V(t_i, x) = (x ⊖ x₀(t_i))ᵀ S(t_i) (x ⊖ x₀(t_i)).
    pub fn value(&self, i: usize, x: &[f64; 3]) -> f64 {
        let e = Self::error(x, &self.nominal[i]);
        let s = &self.s[i];
        (0..3)
            .map(|a| (0..3).map(|b| e[a] * s[a][b] * e[b]).sum::<f64>())
            .sum()
    }

    /// RK4 from `x_init` at grid index `start` without disturbance; `visit(i, x, saturated)` at
    /// every grid time (`saturated`: the input bound was active on the step that led there;
    /// stop early when it returns false); the final state and the number of saturated steps.
    pub fn simulate(
        &self,
        start: usize,
        x_init: [f64; 3],
        visit: impl FnMut(usize, &[f64; 3], bool) -> bool,
    ) -> ([f64; 3], usize) {
        self.simulate_disturbed(start, x_init, |_, _| [0.0; 3], visit)
    }

    /// The gradient of V at grid time i (for adversarial disturbances).
    pub fn gradient(&self, i: usize, x: &[f64; 3]) -> [f64; 3] {
        let e = Self::error(x, &self.nominal[i]);
        let s = &self.s[i];
        let g = |a: usize| 2.0 * (0..3).map(|b| s[a][b] * e[b]).sum::<f64>();
        [g(0), g(1), g(2)]
    }

    /// As [`UnicycleLoop::simulate`], with the disturbance `w(i, x)` = (w_x, w_y, w_ω) drawn
    /// at every grid time and held over the cell.
    pub fn simulate_disturbed(
        &self,
        start: usize,
        x_init: [f64; 3],
        mut w: impl FnMut(usize, &[f64; 3]) -> [f64; 3],
        mut visit: impl FnMut(usize, &[f64; 3], bool) -> bool,
    ) -> ([f64; 3], usize) {
        let dt = self.dt;
        let n = self.u0.len();
        let mut x = x_init;
        let mut sat = 0;
        let mut last_sat = false;
        for i in start..n {
            if !visit(i, &x, last_sat) {
                return (x, sat);
            }
            let d = w(i, &x);
            let mut saturated = false;
            let mut f = |stage: usize, x: &[f64; 3]| {
                let e = Self::error(x, &self.x0[i][stage]);
                let u = self.robot.command(&self.k[i][stage], self.u0[i], &e);
                saturated |= u.saturated;
                let (s, c) = x[2].sin_cos();
                [u.v * c + d[0], u.v * s + d[1], u.omega + d[2]]
            };
            let add = |a: &[f64; 3], b: &[f64; 3], h: f64| {
                [a[0] + b[0] * h, a[1] + b[1] * h, a[2] + b[2] * h]
            };
            let k1 = f(0, &x);
            let xa = add(&x, &k1, dt / 2.0);
            let k2 = f(1, &xa);
            let xb = add(&x, &k2, dt / 2.0);
            let k3 = f(1, &xb);
            let xc = add(&x, &k3, dt);
            let k4 = f(2, &xc);
            for j in 0..3 {
                x[j] += (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) * (dt / 6.0);
            }
            x[2] = crate::dynamics::wrap_angle(x[2]);
            sat += saturated as usize;
            last_sat = saturated;
        }
        visit(n, &x, last_sat);
        (x, sat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ball_volume() {
        let e = Ellipsoid {
            center: vec![0.0; 3],
            s: DMatrix::identity(3, 3),
            rho: 4.0,
            angles: vec![],
        };
        assert!((e.volume() - 4.0 / 3.0 * PI * 8.0).abs() < 1e-9);
    }
}
