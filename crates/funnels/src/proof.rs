//! Continuous-time, robust funnel certificates for the unicycle.
//!
//! **The funnel.** V(t, x̃) = ξᵀS_b(t)ξ ≤ ρ(t) in the nominal's body frame
//! (ξ = R̂(θ₀(t))ᵀx̃, R̂ the rotation about the z axis by the nominal heading). Between two
//! knots t_k < t_{k+1} (an *interval*, s = (t − t_k)/h ∈ [0, 1]):
//! - S_b(s) = (1−s)S_k + s S_{k+1} (S_k the TVLQR cost-to-go at the knot, in the body frame) and
//!   ρ(s) = (1−s)ρ_k + s ρ_{k+1}: both linear, so V and ρ are continuous across knots;
//! - the law is ω = ω₀ − K_kξ, and with speed feedback v + δv, δv = −K^v_kξ, with one
//!   body-frame gain per interval (in the world frame it turns with the nominal:
//!   [`crate::Funnel::gain_at`]); without speed feedback K^v = 0;
//! - the nominal turn rate ω₀ = u₀ is constant (knots sit wherever u₀ changes), so the error
//!   dynamics are autonomous in the body frame:
//!   ė_x = (v + δv) cos θ̃ − v + ω₀e_y + w_x, ė_y = (v + δv) sin θ̃ − ω₀e_x + w_y,
//!   θ̃̇ = −K_kξ + w_ω, with ‖(w_x, w_y)‖ ≤ d_v, |w_ω| ≤ d_ω ([`Disturbance`]).
//!
//! **What is proved, for every t of every interval (not only at knots):** V̇ ≤ ρ̇ on {V = ρ(t)}
//! for every disturbance within the bound. In z with ξ = Tz, T = √ρ_k S_k^{-1/2}, the condition
//! reads Π(s, z) ≥ 0 on {C(s, z) = 0}, with Π = −(V̇_p + δ̄ − ρ̇)/ρ_k (V̇_p: the cubic Taylor forms
//! of sin and cos, δ̄: a bound over the whole interval of the Taylor remainders and the worst
//! disturbance, [`Lyapunov::constants`]) and C = zᵀTᵀS_b(s)Tz/ρ_k − ρ(s)/ρ_k. Both are *affine in
//! s* (S_b and ρ are linear, K, K^v, ω₀ and Ṡ_b constant), so Π(s) = (1−s)Π₀ + sΠ₁ and
//! C(s) = (1−s)C₀ + sC₁. One SOS program ([`crate::sos::shared_multiplier_bound`]) finds γ,
//! Q₀, Q₁ ⪰ 0 and one multiplier λ with Π_a − γ + λC_a = mᵀQ_am + r_a (a = 0, 1; r_a the
//! solver's residual). On {C(s) = 0}: Π(s) = γ + (1−s)mᵀQ₀m + s mᵀQ₁m + (1−s)r₀ + s r₁, and with
//! |z| ≤ ζ there,
//!
//!   Π ≥ γ + min(λ_min(Q₀), λ_min(Q₁), 0)(1 + ζ² + ζ⁴) − max_a Σ_α |r_a,α| ζ^{|α|} =: γ_valid,
//!
//! recomputed from the funnel's own numbers ([`Lyapunov::check`]); γ_valid ≥ 0 proves the
//! interval. The slice at any s lies in the union of the two end slices ((1−s)(V_k − ρ_k) +
//! s(V_{k+1} − ρ_{k+1}) ≤ 0 forces one of the two to be ≤ 0), which bounds δ̄ and both inputs:
//! no saturation of the turn rate or the speed anywhere on the interval
//! ([`Lyapunov::saturation_cap`], [`Lyapunov::saturates`]). Floating-point rounding
//! is not bounded rigorously (a relative safety margin of 1e-9 is kept).

use crate::dynamics::{Disturbance, Gain, Unicycle};
use crate::funnel::SdpStats;
use crate::poly::{monomials_up_to, Quartic3};
use crate::sos::{shared_multiplier_bound, AmGm};
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, Matrix2, Matrix3, RowVector3};
use serde::{Deserialize, Serialize};

/// The SOS certificate of one knot interval (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalCertificate {
    /// The solver's γ.
    pub gamma: f64,
    /// Q₀ and Q₁ (10 × 10 each, row-major, basis `monomials_up_to(3, 2)`).
    pub grams: Vec<Vec<f64>>,
    /// The shared multiplier λ (basis `monomials_up_to(3, 2)`).
    pub multiplier: Vec<f64>,
    /// (μ, ν) of the disturbance's AM–GM terms at each end (e_x, e_y, θ̃ components with a
    /// non-zero bound, in that order).
    #[serde(default)]
    pub amgm: Vec<Vec<(f64, f64)>>,
}

/// The rotation R̂(θ) about the z axis (x̃ = R̂ ξ).
pub fn rot(theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn m3(m: &DMatrix<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[(i, j)])
}

fn dm(m: &Matrix3<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(3, 3, |i, j| m[(i, j)])
}

/// The knots of a nominal: every `step` grid points, and every grid point where u₀ changes (an
/// interval needs a constant ω₀); the last is N.
pub fn knots_of(traj: &Trajectory, step: usize) -> Vec<usize> {
    let n = traj.len();
    let step = step.max(1);
    let mut k = vec![0];
    let mut last = 0;
    for i in 1..n {
        let change = (traj.inputs[i][0] - traj.inputs[i - 1][0]).abs() > 1e-12;
        if change || i - last >= step {
            // a regular knot close before a change is dropped in favour of the change
            k.push(i);
            last = i;
        }
    }
    k.push(n);
    k
}

/// The Lyapunov function and law of a funnel from the TVLQR cost-to-go at its knots: S at every
/// grid point (world frame, the body-frame linear interpolation) and K at every grid point
/// (world frame, the body-frame gain of the interval at its start, turned with the nominal).
/// `r` weighs the turn rate; `r_speed` (Some with speed feedback) the speed: K is then 2 × 3,
/// its second row the speed gain K^v = R_v⁻¹ (S_b)₁ (B's speed column is the body x axis).
pub fn lyapunov_data(
    traj: &Trajectory,
    knots: &[usize],
    riccati_s: &[DMatrix<f64>],
    r: f64,
    r_speed: Option<f64>,
) -> (Vec<DMatrix<f64>>, Vec<DMatrix<f64>>) {
    let n = traj.len();
    let th = |i: usize| traj.states[i][2];
    let body = |i: usize| {
        let q = rot(th(i));
        let m = q.transpose() * m3(&riccati_s[i]) * q;
        (m + m.transpose()) * 0.5
    };
    let mut s = vec![DMatrix::zeros(3, 3); n + 1];
    let rows = 1 + r_speed.is_some() as usize;
    let mut k = vec![DMatrix::zeros(rows, 3); n + 1];
    for w in knots.windows(2) {
        let (i0, i1) = (w[0], w[1]);
        let (sa, sb) = (body(i0), body(i1));
        let mut kb = vec![RowVector3::new(sa[(2, 0)], sa[(2, 1)], sa[(2, 2)]) / r];
        if let Some(rv) = r_speed {
            kb.push(RowVector3::new(sa[(0, 0)], sa[(0, 1)], sa[(0, 2)]) / rv);
        }
        for i in i0..=i1 {
            let f = (i - i0) as f64 / (i1 - i0) as f64;
            let q = rot(th(i));
            s[i] = dm(&(q * (sa * (1.0 - f) + sb * f) * q.transpose()));
            if i < i1 || i == n {
                k[i] = DMatrix::from_fn(rows, 3, |a, j| (kb[a] * q.transpose())[j]);
            }
        }
    }
    (s, k)
}

/// The body-frame data of a funnel: S_b at every grid point, the body-frame gains of every
/// cell, ω₀ of every cell.
pub struct Lyapunov {
    v: f64,
    omega_max: f64,
    speed_feedback: f64,
    dt: f64,
    disturbance: Disturbance,
    s: Vec<Matrix3<f64>>,
    s_inv: Vec<Matrix3<f64>>,
    k: Vec<RowVector3<f64>>,
    /// The speed gain K^v (zero without speed feedback).
    kv: Vec<RowVector3<f64>>,
    w0: Vec<f64>,
}

/// Bounds over an interval that do not depend on the certificate.
#[derive(Debug, Clone, Copy)]
pub struct Constants {
    /// δ̄: the Taylor remainders' share of V̇ (a bound).
    pub delta: f64,
    /// max |K ξ| over the interval's slices.
    pub input: f64,
    /// max |K^v ξ| over the interval's slices (the speed change).
    pub speed: f64,
}

impl Lyapunov {
    /// From a nominal with world-frame S and K at its grid points (None: a singular S, or K not
    /// 1 × 3 (turn rate) or 2 × 3 (turn rate, speed)).
    pub fn new(
        robot: &Unicycle,
        traj: &Trajectory,
        s: &[DMatrix<f64>],
        k: &[DMatrix<f64>],
    ) -> Option<Self> {
        let th = |i: usize| traj.states[i][2];
        let sb: Vec<Matrix3<f64>> = s
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let q = rot(th(i));
                let m = q.transpose() * m3(s) * q;
                (m + m.transpose()) * 0.5
            })
            .collect();
        let s_inv = sb
            .iter()
            .map(|m| m.try_inverse())
            .collect::<Option<Vec<_>>>()?;
        if k.iter()
            .any(|k| k.ncols() != 3 || !(1..=2).contains(&k.nrows()))
        {
            return None;
        }
        let body = |row: usize| {
            k.iter()
                .enumerate()
                .map(|(i, k)| {
                    if row < k.nrows() {
                        RowVector3::new(k[(row, 0)], k[(row, 1)], k[(row, 2)]) * rot(th(i))
                    } else {
                        RowVector3::zeros()
                    }
                })
                .collect()
        };
        Some(Lyapunov {
            v: robot.v,
            omega_max: robot.omega_max,
            speed_feedback: robot.speed_feedback,
            dt: traj.dt,
            disturbance: robot.disturbance,
            s: sb,
            s_inv,
            k: body(0),
            kv: body(1),
            w0: traj.inputs.iter().map(|u| u[0]).collect(),
        })
    }

    /// Is [i0, i1] an interval the proof applies to: one ω₀ and one body-frame gain on its
    /// cells, S_b linear in between (to 1e-9 relative)?
    pub fn is_interval(&self, i0: usize, i1: usize) -> bool {
        if !(i0 < i1 && i1 < self.s.len()) {
            return false;
        }
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-9 * (1.0 + scale);
        let kscale = self.k[i0].amax();
        let vscale = self.kv[i0].amax();
        let sscale = self.s[i0].amax().max(self.s[i1].amax());
        (i0..i1).all(|i| {
            let f = (i - i0) as f64 / (i1 - i0) as f64;
            let lin = self.s[i0] * (1.0 - f) + self.s[i1] * f;
            close(self.w0[i], self.w0[i0], 0.0)
                && (0..3).all(|j| close(self.k[i][j], self.k[i0][j], kscale))
                && (0..3).all(|j| close(self.kv[i][j], self.kv[i0][j], vscale))
                && lin
                    .iter()
                    .zip(self.s[i].iter())
                    .all(|(a, b)| close(*a, *b, sscale))
        })
    }

    /// δ̄ and the input bound over the interval [i0, i1] with end levels ρ: the slices lie in the
    /// union of the end slices E_a = {ξᵀS_aξ ≤ ρ_a}, so |(S(s)ξ)_j| ≤ g_j =
    /// max_{a,b} √(ρ_a(S_bS_a⁻¹S_b)_jj), |θ̃| ≤ max_a √(ρ_a(S_a⁻¹)₃₃) and
    /// |Kξ| ≤ max_a √(ρ_a K S_a⁻¹ Kᵀ) (and |δv| = |K^vξ| alike, ≤ δ_m).
    /// δ̄ = 2(g₁·(v + δ_m)θ̃⁴/24 + g₂·(v|θ̃|⁵/120 + δ_m|θ̃|³/6)): the Lagrange remainders of cos
    /// (Taylor to θ̃²) times the speed v + δv, of sin (to θ̃³) times v, and δv(sin θ̃ − θ̃), whose
    /// cubic term the polynomial leaves out to stay quartic. The disturbance is not in δ̄: its share
    /// 2ξᵀS(s)w = (1−s)·2ξᵀS_kw + s·2ξᵀS_{k+1}w is bounded at each end, component by
    /// component of w (the velocity disc lies in the box |w_x|, |w_y| ≤ d_v in the body frame),
    /// by 2|a_j|d_j ≤ μ_j a_j² + ν_j d_j² with μ_jν_j ≥ 1 chosen by the SOS program
    /// ([`crate::sos::AmGm`]): a quadratic form that is small where V̇ decreases weakly.
    pub fn constants(&self, i0: usize, i1: usize, rho: [f64; 2]) -> Constants {
        let ends = [i0, i1];
        let (k, kv) = (self.k[i0], self.kv[i0]);
        let (mut g, mut th, mut input, mut speed) = ([0.0f64; 3], 0.0f64, 0.0f64, 0.0f64);
        for (ai, &a) in ends.iter().enumerate() {
            let ra = rho[ai].max(0.0);
            let reach = |k: &RowVector3<f64>| {
                (ra * (k * self.s_inv[a] * k.transpose())[(0, 0)])
                    .max(0.0)
                    .sqrt()
            };
            th = th.max((ra * self.s_inv[a][(2, 2)]).max(0.0).sqrt());
            input = input.max(reach(&k));
            speed = speed.max(reach(&kv));
            for &b in &ends {
                let m = self.s[b] * self.s_inv[a] * self.s[b];
                for (j, gj) in g.iter_mut().enumerate() {
                    *gj = gj.max((ra * m[(j, j)]).max(0.0).sqrt());
                }
            }
        }
        let v = self.v;
        let delta = 2.0
            * (g[0] * (v + speed) * th.powi(4) / 24.0
                + g[1] * (v * th.powi(5) / 120.0 + speed * th.powi(3) / 6.0));
        Constants {
            delta,
            input,
            speed,
        }
    }

    /// Does an input leave its bound somewhere on the interval: |u₀| + max |Kξ| > ω_max, or
    /// max |K^vξ| > the speed feedback's range (a relative slack of 1e-12)?
    pub fn saturates(&self, i0: usize, i1: usize, rho: [f64; 2]) -> bool {
        let c = self.constants(i0, i1, rho);
        self.w0[i0].abs() + c.input > self.omega_max * (1.0 + 1e-12)
            || c.speed > self.speed_feedback * (1.0 + 1e-12)
    }

    /// The largest ρ at grid point a that keeps both inputs unsaturated on the cells next to it
    /// (with the gains of each of those cells).
    pub fn saturation_cap(&self, a: usize) -> f64 {
        let mut cap = f64::INFINITY;
        for j in [a.wrapping_sub(1), a] {
            if j >= self.w0.len() {
                continue;
            }
            let room = self.omega_max - self.w0[j].abs();
            if room <= 0.0 {
                return 0.0;
            }
            for (k, room) in [(self.k[j], room), (self.kv[j], self.speed_feedback)] {
                let kk = (k * self.s_inv[a] * k.transpose())[(0, 0)];
                if kk > 0.0 {
                    cap = cap.min(room * room / kk);
                }
            }
        }
        cap
    }

    /// V̇_p in z (ξ = T z): 2ξᵀS(F_p(ξ) − B Kξ) + ξᵀṠξ with the cubic Taylor drift F_p, δv =
    /// −K^vξ in it: ė_x ≈ δv − (v + δv)θ̃²/2 + ω₀e_y, ė_y ≈ (v + δv)θ̃ − vθ̃³/6 − ω₀e_x.
    fn vdot(
        &self,
        t: &Matrix3<f64>,
        s: &Matrix3<f64>,
        gains: [&RowVector3<f64>; 2],
        sdot: &Matrix3<f64>,
        w0: f64,
    ) -> Quartic3 {
        let [k, kv] = gains;
        let v = self.v;
        let lin = |r: RowVector3<f64>| Quartic3::linear([r[0], r[1], r[2]]);
        let l: Vec<Quartic3> = (0..3).map(|j| lin(t.row(j).into_owned())).collect();
        let st = s * t;
        let a: Vec<Quartic3> = (0..3).map(|j| lin(st.row(j).into_owned())).collect();
        let kappa = lin(k * t);
        let dv = lin(kv * t).scale(-1.0);
        let th2 = l[2].mul(&l[2]);
        let th3 = th2.mul(&l[2]);
        let f1 = l[1]
            .scale(w0)
            .add(&th2.scale(-v / 2.0))
            .add(&dv)
            .add(&dv.mul(&th2).scale(-0.5));
        let f2 = l[2]
            .scale(v)
            .add(&l[0].scale(-w0))
            .add(&th3.scale(-v / 6.0))
            .add(&dv.mul(&l[2]));
        let f3 = kappa.scale(-1.0);
        let p = a[0]
            .mul(&f1)
            .add(&a[1].mul(&f2))
            .add(&a[2].mul(&f3))
            .scale(2.0);
        p.add(&quadratic_form(&(t.transpose() * sdot * t)))
    }

    /// The disturbance's AM–GM terms at both ends of [i0, i1] in the frame T (normalized by
    /// 1/ρ_k like Π): u = (S_a T z)_j² / ρ_k, c = d_j² / ρ_k.
    fn amgm(&self, i0: usize, i1: usize, t: &Matrix3<f64>, rho0: f64) -> [Vec<AmGm>; 2] {
        let d = self.disturbance;
        let bounds = [d.velocity, d.velocity, d.turn_rate];
        [i0, i1].map(|g| {
            let st = self.s[g] * t;
            (0..3)
                .filter(|&j| bounds[j] > 0.0)
                .map(|j| {
                    let r = st.row(j);
                    let l = Quartic3::linear([r[0], r[1], r[2]]);
                    AmGm {
                        u: l.mul(&l).scale(1.0 / rho0),
                        c: bounds[j] * bounds[j] / rho0,
                    }
                })
                .collect()
        })
    }

    /// Π₀, Π₁, C₀, C₁ of the interval [i0, i1] with end levels ρ (module docs; Π without the
    /// disturbance's AM–GM terms, which are returned apart), and ζ².
    #[allow(clippy::type_complexity)]
    pub fn interval_polys(
        &self,
        i0: usize,
        i1: usize,
        rho: [f64; 2],
    ) -> Option<([Quartic3; 2], [Quartic3; 2], [Vec<AmGm>; 2], f64)> {
        if !(rho[0] > 0.0 && rho[1] > 0.0) {
            return None;
        }
        let h = (i1 - i0) as f64 * self.dt;
        let (sl, sr) = (self.s[i0], self.s[i1]);
        let t = inv_sqrt3(&sl) * rho[0].sqrt();
        let sdot = (sr - sl) / h;
        let rdot = (rho[1] - rho[0]) / h;
        let c = self.constants(i0, i1, rho);
        let (k, kv, w0) = (self.k[i0], self.kv[i0], self.w0[i0]);
        let pi = |s: &Matrix3<f64>| {
            self.vdot(&t, s, [&k, &kv], &sdot, w0)
                .add(&Quartic3::constant(c.delta - rdot))
                .scale(-1.0 / rho[0])
        };
        let m1 = t.transpose() * sr * t / rho[0];
        let c0 = quadratic_form(&Matrix3::identity()).add(&Quartic3::constant(-1.0));
        let c1 = quadratic_form(&m1).add(&Quartic3::constant(-rho[1] / rho[0]));
        let lmin = m1.symmetric_eigenvalues().min();
        if lmin.is_nan() || lmin <= 0.0 {
            return None;
        }
        let zeta2 = (rho[1] / rho[0]).max(1.0) / lmin.min(1.0);
        let amgm = self.amgm(i0, i1, &t, rho[0]);
        Some(([pi(&sl), pi(&sr)], [c0, c1], amgm, zeta2))
    }

    /// γ_valid of the interval [i0, i1] with end levels ρ from a certificate (≥ 0: proved);
    /// −∞ for a malformed certificate.
    pub fn check(&self, i0: usize, i1: usize, rho: [f64; 2], cert: &IntervalCertificate) -> f64 {
        let Some((pis, cs, amgm, zeta2)) = self.interval_polys(i0, i1, rho) else {
            return f64::NEG_INFINITY;
        };
        let ok = cert.grams.len() == 2
            && cert.amgm.len() == 2
            && (0..2).all(|a| cert.amgm[a].len() == amgm[a].len())
            && cert
                .amgm
                .iter()
                .flatten()
                .all(|&(m, n)| m > 0.0 && m.is_finite() && n.is_finite())
            && cert.grams.iter().all(|g| g.len() == 100)
            && cert.multiplier.len() == 10
            && cert.gamma.is_finite()
            && cert
                .grams
                .iter()
                .flatten()
                .chain(&cert.multiplier)
                .all(|x| x.is_finite());
        if !ok {
            return f64::NEG_INFINITY;
        }
        let basis = monomials_up_to(3, 2);
        let mut lam = Quartic3::zero();
        for (m, c) in basis.iter().zip(&cert.multiplier) {
            lam.0[Quartic3::index_of(m).expect("degree 2")] += c;
        }
        let zeta = zeta2.sqrt();
        let (mut gram_min, mut res): (f64, f64) = (0.0, 0.0);
        for a in 0..2 {
            let q = DMatrix::from_row_slice(10, 10, &cert.grams[a]);
            let q = (&q + q.transpose()) * 0.5;
            let mut form = Quartic3::zero();
            for i in 0..10 {
                for j in 0..10 {
                    let m: Vec<u8> = basis[i].iter().zip(&basis[j]).map(|(x, y)| x + y).collect();
                    form.0[Quartic3::index_of(&m).expect("degree 4")] += q[(i, j)];
                }
            }
            // P_a = Π_a − Σ(μu + νc), with ν raised to 1/μ where the solver left μν < 1.
            let mut p = pis[a];
            for (t, &(mu, nu)) in amgm[a].iter().zip(&cert.amgm[a]) {
                p = p
                    .add(&t.u.scale(-mu))
                    .add(&Quartic3::constant(-t.c * nu.max(1.0 / mu)));
            }
            let r = p
                .add(&Quartic3::constant(-cert.gamma))
                .add(&lam.mul(&cs[a]))
                .add(&form.scale(-1.0));
            res = res.max(r.abs_bound(zeta));
            gram_min = gram_min.min(q.symmetric_eigenvalues().min());
        }
        let valid = cert.gamma + gram_min * (1.0 + zeta2 + zeta2 * zeta2) - res;
        valid - 1e-9 * (1.0 + cert.gamma.abs() + res)
    }

    /// Prove the interval [i0, i1] with end levels ρ: one SOS program; γ_valid (−∞ when the
    /// solver fails) and the certificate.
    pub fn prove(
        &self,
        i0: usize,
        i1: usize,
        rho: [f64; 2],
        stats: &mut SdpStats,
    ) -> (f64, Option<IntervalCertificate>) {
        let Some((pis, cs, amgm, _)) = self.interval_polys(i0, i1, rho) else {
            return (f64::NEG_INFINITY, None);
        };
        let sol = shared_multiplier_bound(&pis, &cs, &amgm, 1e3);
        stats.count += 1;
        stats.gram = 10;
        let Some(sol) = sol else {
            return (f64::NEG_INFINITY, None);
        };
        stats.time += sol.solve_time;
        let cert = IntervalCertificate {
            gamma: sol.gamma,
            grams: sol
                .grams
                .iter()
                .map(|g| g.transpose().iter().copied().collect())
                .collect(),
            multiplier: sol.multiplier,
            amgm: sol.amgm,
        };
        (self.check(i0, i1, rho, &cert), Some(cert))
    }

    /// The grid step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

/// zᵀMz as a polynomial.
fn quadratic_form(m: &Matrix3<f64>) -> Quartic3 {
    let mut p = Quartic3::zero();
    for a in 0..3 {
        for b in 0..3 {
            let mut e = [0u8; 3];
            e[a] += 1;
            e[b] += 1;
            p.0[Quartic3::index_of(&e).expect("degree 2")] += m[(a, b)];
        }
    }
    p
}

/// S^{-1/2} of a symmetric positive-definite 3 × 3 matrix.
fn inv_sqrt3(s: &Matrix3<f64>) -> Matrix3<f64> {
    let e = s.symmetric_eigen();
    let d = Matrix3::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.max(1e-300).sqrt()));
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// The level at which the slice {x̃ᵀSx̃ ≤ ρ} must fit in the allowed set so that every slice of
/// the adjacent cells does: within a cell the nominal moves by ≤ v·dt and the body frame turns
/// by ≤ |u₀|·dt, so a point of the slice moves by ≤ r = v·dt + |u₀|·dt·R_xy (R_xy the largest
/// xy semi-axis); the slices of a cell lie in the union of its two end slices (S_b and ρ are
/// linear); and an ellipse grown by r lies in the same ellipse scaled by 1 + r/b (b its
/// smallest semi-axis): the level ρ(1 + r/b)².
pub fn swept_level(s: &DMatrix<f64>, rho: f64, v_dt: f64, turn_dt: f64) -> Option<f64> {
    let inv = s.clone().try_inverse()?;
    let xy = Matrix2::new(inv[(0, 0)], inv[(0, 1)], inv[(1, 0)], inv[(1, 1)]);
    let e = xy.symmetric_eigenvalues();
    let (lmin, lmax) = (e.min(), e.max());
    if lmin.is_nan() || lmin <= 0.0 || rho.is_nan() || rho <= 0.0 {
        return None;
    }
    let big = (rho * lmax).sqrt();
    let small = (rho * lmin).sqrt();
    let k = 1.0 + (v_dt + turn_dt * big) / small;
    Some(rho * k * k)
}

/// The world-frame gain K (1 × 3: the turn rate; 2 × 3: and the speed) at the start of a cell,
/// turned with the nominal over τ of that cell: K R̂(u₀τ)ᵀ (the body-frame gain stays
/// constant, [`Lyapunov`]); a missing speed row is zero.
pub fn turn_gain(k: &DMatrix<f64>, w0: f64, tau: f64) -> Gain {
    let q = rot(w0 * tau).transpose();
    let row = |r: usize| {
        if r < k.nrows() {
            let t = RowVector3::new(k[(r, 0)], k[(r, 1)], k[(r, 2)]) * q;
            [t[0], t[1], t[2]]
        } else {
            [0.0; 3]
        }
    };
    Gain {
        turn: row(0),
        speed: row(1),
    }
}
