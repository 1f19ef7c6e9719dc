//! Funnels V(t, x̃) = x̃ᵀS(t)x̃ ≤ ρ(t) (paper Sec. IV-A, after Tobenkin et al. [20]):
//! certification of ρ(t) by SOS programs at the time knots, ellipsoids, Monte Carlo checks.

use crate::dynamics::Dynamics;
use crate::poly::Poly;
use crate::sos::sphere_lower_bound;
use crate::trajectory::{Trajectory, Tvlqr};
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

/// What is needed to certify ρ along one trajectory.
pub struct Certifier<'a, D: Dynamics + ?Sized> {
    /// The model.
    pub dynamics: &'a D,
    /// Nominal.
    pub traj: &'a Trajectory,
    /// TVLQR.
    pub lqr: &'a Tvlqr,
    /// LQR state weight (for Ṡ).
    pub q: &'a DMatrix<f64>,
    /// LQR input weight (for Ṡ).
    pub r: &'a DMatrix<f64>,
    /// SDP counters.
    pub stats: SdpStats,
}

impl<D: Dynamics + ?Sized> Certifier<'_, D> {
    /// An upper bound c on V̇ over the level set {V = ρ} at grid point i (eq. for the funnel
    /// condition V̇ ≤ ρ̇): one SOS program. With x̃ = √ρ S^{-1/2} z (so {V = ρ} is the unit
    /// sphere), V̇ = 2x̃ᵀS(p(x̃, −Kx̃) + e) + x̃ᵀṠx̃ with p the Taylor polynomial and |e_j| ≤ r_j
    /// (Taylor remainder over the box containing the ellipsoid); 2x̃ᵀSe ≤ 2Σ_j √(ρS_jj) r_j =: δ.
    /// The SOS program gives γ with −(V̇_p + δ)/ρ ≥ γ on the sphere, so V̇ ≤ −ργ =: c.
    /// Returns +∞ when not certified.
    pub fn rate_bound(&mut self, i: usize, rho: f64) -> f64 {
        let n = self.dynamics.state_dim();
        let m = self.dynamics.input_dim();
        let s = &self.lqr.s[i];
        let k = &self.lqr.k[i];
        let sdot = self.lqr.s_dot(self.dynamics, self.traj, i, self.q, self.r);
        let sinv = match s.clone().try_inverse() {
            Some(x) => x,
            None => return f64::INFINITY,
        };
        let t = inv_sqrt(s) * rho.sqrt();
        let state_box: Vec<f64> = (0..n).map(|j| (rho * sinv[(j, j)]).sqrt()).collect();
        let ksk = k * &sinv * k.transpose();
        let input_box: Vec<f64> = (0..m).map(|j| (rho * ksk[(j, j)]).sqrt()).collect();
        let x0 = self.traj.state(i);
        let u0 = self.traj.input(i);
        let tf = self.dynamics.taylor(&x0, &u0, &state_box, &input_box);
        let xs: Vec<Poly> = (0..n)
            .map(|a| Poly::linear(&t.row(a).iter().copied().collect::<Vec<_>>()))
            .collect();
        let kt = -(k * &t);
        let mut args = xs.clone();
        for a in 0..m {
            args.push(Poly::linear(&kt.row(a).iter().copied().collect::<Vec<_>>()));
        }
        let mut vdot = Poly::zero(n);
        for a in 0..n {
            let fa = tf.polys[a].compose(&args);
            let mut sx = Poly::zero(n);
            for b in 0..n {
                sx = sx.add(&xs[b].scale(s[(a, b)]));
                vdot = vdot.add(&xs[a].mul(&xs[b]).scale(sdot[(a, b)]));
            }
            vdot = vdot.add(&sx.mul(&fa).scale(2.0));
        }
        let delta: f64 = (0..n)
            .map(|j| 2.0 * (rho * s[(j, j)]).sqrt() * tf.remainder[j])
            .sum();
        let p = vdot.add(&Poly::constant(n, delta)).scale(-1.0 / rho);
        let b = sphere_lower_bound(&p, 1e3);
        self.stats.count += 1;
        self.stats.time += b.solve_time;
        self.stats.gram = b.gram_size;
        if b.gamma.is_finite() {
            -rho * b.gamma
        } else {
            f64::INFINITY
        }
    }

    /// The largest ρ at grid point i such that the input u₀ − Kx̃ stays within the bounds on
    /// the whole ellipsoid: max over {x̃ᵀSx̃ ≤ ρ} of |K_j x̃| = √(ρ K_j S⁻¹ K_jᵀ).
    pub fn saturation_cap(&self, i: usize) -> f64 {
        let (lo, hi) = self.dynamics.input_bounds();
        let s = &self.lqr.s[i];
        let k = &self.lqr.k[i];
        let sinv = match s.clone().try_inverse() {
            Some(x) => x,
            None => return 0.0,
        };
        let ksk = k * sinv * k.transpose();
        let mut cap = f64::INFINITY;
        // both adjacent cells' inputs (u₀ jumps at cell boundaries)
        for cell in [i.saturating_sub(1), i.min(self.traj.len() - 1)] {
            let u0 = self.traj.input(cell);
            for j in 0..u0.len() {
                let margin = (hi[j] - u0[j]).min(u0[j] - lo[j]);
                if margin <= 0.0 {
                    return 0.0;
                }
                if ksk[(j, j)] > 0.0 {
                    cap = cap.min(margin * margin / ksk[(j, j)]);
                }
            }
        }
        cap
    }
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

/// Backward pass (the maximal funnel): given per-grid-point caps on ρ (geometry, saturation)
/// and the terminal level ρ_N, find at each knot, from the last to the first, the largest ρ_k
/// such that with ρ linear on [t_k, t_{k+1}] (ρ̇ = (ρ_{k+1} − ρ_k)/h):
/// - V̇ ≤ ρ̇ on {V = ρ_k} at t_k and on {V = ρ_{k+1}} at t_{k+1} (both ends; SOS),
/// - ρ(t_i) ≤ cap_i at every grid point of the interval.
///
/// Returns ρ at the knots.
pub fn certify_backward<D: Dynamics + ?Sized>(
    cert: &mut Certifier<'_, D>,
    knots: &[usize],
    caps: &[f64],
    rho_end: f64,
    rel_tol: f64,
) -> Result<Vec<f64>, CertError> {
    let nk = knots.len();
    let dt = cert.traj.dt;
    let mut rho = vec![0.0; nk];
    rho[nk - 1] = rho_end;
    let mut c_next = cert.rate_bound(knots[nk - 1], rho_end);
    for k in (0..nk - 1).rev() {
        let (i0, i1) = (knots[k], knots[k + 1]);
        let h = (i1 - i0) as f64 * dt;
        let fail = |reason: String| CertError {
            knot: k,
            t: i0 as f64 * dt,
            reason,
        };
        let interval_up = |r1: f64, c_next: f64| {
            let mut up = r1 - h * c_next;
            for (j, &cap) in caps.iter().enumerate().take(i1).skip(i0) {
                let s = (j - i0) as f64 / (i1 - i0) as f64;
                up = up.min((cap - s * r1) / (1.0 - s));
            }
            up
        };
        let mut up = interval_up(rho[k + 1], c_next);
        // Backtrack: a smaller ρ_{k+1} keeps interval k+1 valid if its left end re-certifies
        // (its right end and its caps only get easier).
        let mut trial = rho[k + 1];
        let mut tries = 0;
        while !(up > 1e-12 * rho[k + 1] && c_next.is_finite()) && tries < 8 {
            tries += 1;
            trial *= 0.5;
            let c = cert.rate_bound(i1, trial);
            let ok_next = if k + 2 < nk {
                let h1 = (knots[k + 2] - i1) as f64 * dt;
                c <= (rho[k + 2] - trial) / h1
            } else {
                true
            };
            if ok_next && c.is_finite() {
                rho[k + 1] = trial;
                c_next = c;
                up = interval_up(trial, c_next);
            }
        }
        let r1 = rho[k + 1];
        if !c_next.is_finite() {
            return Err(fail(format!(
                "no SOS certificate at t = {:.3} s",
                i1 as f64 * dt
            )));
        }
        if up <= 1e-12 * r1.max(1e-12) {
            return Err(fail(format!(
                "no room: geometry/saturation/rate caps give ρ ≤ {up:.3e}"
            )));
        }
        let phi = |c: f64, r: f64| c - (r1 - r) / h; // ≤ 0 ⇔ certified
        let c_up = cert.rate_bound(i0, up);
        if phi(c_up, up) <= 0.0 {
            rho[k] = up;
            c_next = c_up;
            continue;
        }
        let (mut hi, mut fhi) = (up, phi(c_up, up));
        let mut lo = up;
        let mut found = None;
        for _ in 0..12 {
            lo *= 0.35;
            let c = cert.rate_bound(i0, lo);
            let f = phi(c, lo);
            if f <= 0.0 {
                found = Some((c, f));
                break;
            }
            hi = lo;
            fhi = f;
        }
        let (mut c_lo, mut flo) = match found {
            Some(x) => x,
            None => return Err(fail("Lyapunov decrease not certified at any level".into())),
        };
        // Illinois regula falsi on φ, keeping a certified lower end.
        let mut side = 0;
        for _ in 0..8 {
            if (hi - lo) <= rel_tol * hi {
                break;
            }
            let mut r = if fhi.is_finite() {
                (lo * fhi - hi * flo) / (fhi - flo)
            } else {
                0.5 * (lo + hi)
            };
            if !(r > lo && r < hi) {
                r = 0.5 * (lo + hi);
            }
            let c = cert.rate_bound(i0, r);
            let f = phi(c, r);
            if f <= 0.0 {
                lo = r;
                flo = f;
                c_lo = c;
                if side == -1 {
                    fhi *= 0.5;
                }
                side = -1;
            } else {
                hi = r;
                fhi = f;
                if side == 1 {
                    flo *= 0.5;
                }
                side = 1;
            }
        }
        rho[k] = lo;
        c_next = c_lo;
    }
    Ok(rho)
}

/// Forward pass (the minimal funnel, problem (5)): from ρ_0, at each knot the smallest ρ_{k+1}
/// with V̇ ≤ ρ̇ at both ends of [t_k, t_{k+1}] (SOS). Caps are checked by the caller.
pub fn certify_forward<D: Dynamics + ?Sized>(
    cert: &mut Certifier<'_, D>,
    knots: &[usize],
    rho0: f64,
    rel_tol: f64,
) -> Result<Vec<f64>, CertError> {
    let dt = cert.traj.dt;
    let mut rho = vec![rho0];
    let mut c_cur = cert.rate_bound(knots[0], rho0);
    for k in 0..knots.len() - 1 {
        let (i0, i1) = (knots[k], knots[k + 1]);
        let h = (i1 - i0) as f64 * dt;
        let r0 = rho[k];
        let fail = |reason: String| CertError {
            knot: k,
            t: i0 as f64 * dt,
            reason,
        };
        if !c_cur.is_finite() {
            return Err(fail("no SOS certificate".into()));
        }
        let low = (r0 + h * c_cur).max(0.05 * r0);
        let ok = |c: f64, r: f64| c <= (r - r0) / h;
        // First try half the predicted decrease: usually certified at once (one SDP), and
        // any certified ρ_{k+1} is sound (slightly above the minimal one).
        if c_cur < 0.0 {
            let guess = (r0 + 0.5 * h * c_cur).max(0.05 * r0);
            let c = cert.rate_bound(i1, guess);
            if ok(c, guess) {
                rho.push(guess);
                c_cur = c;
                continue;
            }
        }
        let mut hi = low;
        let mut c_hi = cert.rate_bound(i1, hi);
        let mut steps = 0;
        while !ok(c_hi, hi) {
            hi *= 1.3;
            c_hi = cert.rate_bound(i1, hi);
            steps += 1;
            if steps > 25 {
                return Err(fail("Lyapunov decrease not certified at any level".into()));
            }
        }
        if steps > 0 {
            let mut lo = hi / 1.3;
            for _ in 0..6 {
                if hi - lo <= rel_tol * hi {
                    break;
                }
                let mid = 0.5 * (lo + hi);
                let c = cert.rate_bound(i1, mid);
                if ok(c, mid) {
                    hi = mid;
                    c_hi = c;
                } else {
                    lo = mid;
                }
            }
        }
        rho.push(hi);
        c_cur = c_hi;
    }
    Ok(rho)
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

/// The closed loop u = sat(u₀(t) − K(t)x̃) along a trajectory, with the nominal states and the
/// gains (K linear between grid points) evaluated once at the RK4 stage times of every cell:
/// simulating many initial states (the Monte Carlo check) then costs no nominal integration.
pub struct ClosedLoop<'a, D: Dynamics + ?Sized> {
    dynamics: &'a D,
    traj: &'a Trajectory,
    /// Per cell: nominal state at τ = 0, dt/2, dt.
    x0: Vec<[DVector<f64>; 3]>,
    /// Per cell: gain at τ = 0, dt/2, dt.
    k: Vec<[DMatrix<f64>; 3]>,
    lo: DVector<f64>,
    hi: DVector<f64>,
}

impl<'a, D: Dynamics + ?Sized> ClosedLoop<'a, D> {
    /// The closed loop of `traj` with the TVLQR `gains` (one per grid point).
    pub fn new(dynamics: &'a D, traj: &'a Trajectory, gains: &[DMatrix<f64>]) -> Self {
        let dt = traj.dt;
        let mut x0 = Vec::with_capacity(traj.len());
        let mut k = Vec::with_capacity(traj.len());
        for i in 0..traj.len() {
            let (xa, u0) = (traj.state(i), traj.input(i));
            let mid = dynamics.step(&xa, &u0, dt / 2.0);
            x0.push([xa, mid, traj.state(i + 1)]);
            k.push([
                gains[i].clone(),
                (&gains[i] + &gains[i + 1]) * 0.5,
                gains[i + 1].clone(),
            ]);
        }
        let (lo, hi) = dynamics.input_bounds();
        ClosedLoop {
            dynamics,
            traj,
            x0,
            k,
            lo,
            hi,
        }
    }

    /// Simulate with RK4 from `x_init` at grid index `start` and call `visit(i, x)` at every
    /// grid time from there (stop early when it returns false); returns the final state and
    /// the number of saturated steps.
    pub fn simulate(
        &self,
        start: usize,
        x_init: &DVector<f64>,
        mut visit: impl FnMut(usize, &DVector<f64>) -> bool,
    ) -> (DVector<f64>, usize) {
        let (dynamics, traj) = (self.dynamics, self.traj);
        let dt = traj.dt;
        let mut x = x_init.clone();
        let mut sat = 0;
        for i in start..traj.len() {
            if !visit(i, &x) {
                return (x, sat);
            }
            let u0 = traj.input(i);
            let mut saturated = false;
            let mut ctrl = |stage: usize, x: &DVector<f64>| {
                let mut u = &u0 - &self.k[i][stage] * dynamics.state_error(x, &self.x0[i][stage]);
                for j in 0..u.len() {
                    if u[j] > self.hi[j] || u[j] < self.lo[j] {
                        saturated = true;
                        u[j] = u[j].clamp(self.lo[j], self.hi[j]);
                    }
                }
                u
            };
            let k1 = dynamics.f(&x, &ctrl(0, &x));
            let xa = &x + &k1 * (dt / 2.0);
            let k2 = dynamics.f(&xa, &ctrl(1, &xa));
            let xb = &x + &k2 * (dt / 2.0);
            let k3 = dynamics.f(&xb, &ctrl(1, &xb));
            let xc = &x + &k3 * dt;
            let k4 = dynamics.f(&xc, &ctrl(2, &xc));
            x = dynamics.normalize(&(&x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)));
            sat += saturated as usize;
        }
        visit(traj.len(), &x);
        (x, sat)
    }
}

/// [`ClosedLoop`] for the unicycle in fixed-size arithmetic: the same RK4 stages, gains,
/// nominal states and saturation, without a heap allocation per step (what the Monte Carlo
/// checks run: a thousand closed loops per funnel).
pub struct UnicycleLoop {
    v: f64,
    lo: f64,
    hi: f64,
    dt: f64,
    /// Per cell: u₀.
    u0: Vec<f64>,
    /// Per cell: nominal state at τ = 0, dt/2, dt.
    x0: Vec<[[f64; 3]; 3]>,
    /// Per cell: gain row at τ = 0, dt/2, dt.
    k: Vec<[[f64; 3]; 3]>,
    /// Per grid point: nominal state and S.
    nominal: Vec<[f64; 3]>,
    s: Vec<[[f64; 3]; 3]>,
}

impl UnicycleLoop {
    /// The closed loop of `traj` with TVLQR `gains` and cost-to-go `s` (one per grid point).
    pub fn new(
        robot: &crate::dynamics::Unicycle,
        traj: &Trajectory,
        gains: &[DMatrix<f64>],
        s: &[DMatrix<f64>],
    ) -> Self {
        let dt = traj.dt;
        let arr = |x: &DVector<f64>| [x[0], x[1], x[2]];
        let row = |k: &DMatrix<f64>| [k[(0, 0)], k[(0, 1)], k[(0, 2)]];
        let mut x0 = Vec::with_capacity(traj.len());
        let mut k = Vec::with_capacity(traj.len());
        let mut u0 = Vec::with_capacity(traj.len());
        for i in 0..traj.len() {
            let (xa, u) = (traj.state(i), traj.input(i));
            let mid = robot.step(&xa, &u, dt / 2.0);
            x0.push([arr(&xa), arr(&mid), arr(&traj.state(i + 1))]);
            let half = (&gains[i] + &gains[i + 1]) * 0.5;
            k.push([row(&gains[i]), row(&half), row(&gains[i + 1])]);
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
            v: robot.v,
            lo: -robot.omega_max,
            hi: robot.omega_max,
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

    /// As [`ClosedLoop::simulate`]: RK4 from `x_init` at grid index `start`, `visit(i, x)` at
    /// every grid time (stop early when it returns false); the final state and the number of
    /// saturated steps.
    pub fn simulate(
        &self,
        start: usize,
        x_init: [f64; 3],
        mut visit: impl FnMut(usize, &[f64; 3]) -> bool,
    ) -> ([f64; 3], usize) {
        let dt = self.dt;
        let n = self.u0.len();
        let mut x = x_init;
        let mut sat = 0;
        for i in start..n {
            if !visit(i, &x) {
                return (x, sat);
            }
            let mut saturated = false;
            let mut f = |stage: usize, x: &[f64; 3]| {
                let e = Self::error(x, &self.x0[i][stage]);
                let k = &self.k[i][stage];
                let mut u = self.u0[i] - (k[0] * e[0] + k[1] * e[1] + k[2] * e[2]);
                if u > self.hi || u < self.lo {
                    saturated = true;
                    u = u.clamp(self.lo, self.hi);
                }
                let (s, c) = x[2].sin_cos();
                [self.v * c, self.v * s, u]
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
        }
        visit(n, &x);
        (x, sat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-size loop follows the generic one (same stages, gains, saturation).
    #[test]
    fn unicycle_loop_matches_closed_loop() {
        use crate::dynamics::Unicycle;
        let robot = Unicycle::new(0.5, 1.0);
        let traj = Trajectory::from_segments(
            &robot,
            &[0.0, 0.0, 0.3],
            &[(2.0, vec![0.0]), (3.0, vec![0.6]), (2.0, vec![-0.8])],
            0.01,
        );
        let q = DMatrix::identity(3, 3);
        let r = DMatrix::from_element(1, 1, 0.05);
        let lqr = Tvlqr::solve(&robot, &traj, &q, &r, &q);
        let generic = ClosedLoop::new(&robot, &traj, &lqr.k);
        let fast = UnicycleLoop::new(&robot, &traj, &lqr.k, &lqr.s);
        // A large initial error, so that the input saturates for a while.
        let x_init = [0.3, -0.4, 1.2];
        let mut a = Vec::new();
        let (_, sat_a) = generic.simulate(5, &DVector::from_column_slice(&x_init), |i, x| {
            a.push((i, [x[0], x[1], x[2]]));
            true
        });
        let mut b = Vec::new();
        let (_, sat_b) = fast.simulate(5, x_init, |i, x| {
            b.push((i, *x));
            true
        });
        assert!(sat_a > 0, "the test should saturate");
        assert_eq!(sat_a, sat_b);
        assert_eq!(a.len(), b.len());
        for ((i, x), (j, y)) in a.iter().zip(&b) {
            assert_eq!(i, j);
            for k in 0..3 {
                assert!((x[k] - y[k]).abs() < 1e-12, "step {i}: {x:?} vs {y:?}");
            }
        }
        let e = DVector::from_vec(vec![0.1, -0.2, 0.3]);
        let x = [
            traj.states[7][0] + 0.1,
            traj.states[7][1] - 0.2,
            traj.states[7][2] + 0.3,
        ];
        let v = (e.transpose() * &lqr.s[7] * &e)[(0, 0)];
        assert!((fast.value(7, &x) - v).abs() < 1e-12);
    }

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
