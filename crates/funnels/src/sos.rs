//! Sums-of-squares certificates on the unit sphere, solved as SDPs with Clarabel.
//!
//! [`sphere_lower_bound`] computes the largest γ such that
//!
//! p(z) − γ + λ(z)(zᵀz − 1) = m(z)ᵀ Q m(z),   Q ⪰ 0,
//!
//! with a free multiplier λ (S-procedure on the equality zᵀz = 1) and m(z) the monomials of
//! degree ≤ ⌈deg p / 2⌉. Then p(z) ≥ γ on the unit sphere. The numerical solution is
//! *validated* a posteriori: with r = p − γ + λ(zᵀz−1) − mᵀQm (the residual of the equality
//! constraints, recomputed from the solver's numbers) and λ_min(Q), on the sphere
//! mᵀQm ≥ min(λ_min, 0)·(d+1) (since ‖m(z)‖² ≤ d+1 there) and |r(z)| ≤ Σ|r_α| (|z_i| ≤ 1),
//! so p ≥ γ − max(−λ_min, 0)(d+1) − Σ|r_α| =: γ_valid, which is what is returned.

use crate::poly::{monomials_up_to, Monomial, Poly, Quartic3, Q3_LEN};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, PSDTriangleConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::DMatrix;
use std::collections::HashMap;

/// Result of one SOS program.
#[derive(Debug, Clone, Copy)]
pub struct SosBound {
    /// The validated lower bound of p on the unit sphere (−∞ if the solver failed).
    pub gamma: f64,
    /// The solver's γ before validation.
    pub raw_gamma: f64,
    /// Size of the Gram matrix.
    pub gram_size: usize,
    /// Solve time (s).
    pub solve_time: f64,
}

/// Largest validated γ with p ≥ γ on the unit sphere {zᵀz = 1}, by an SOS program (one SDP).
/// `cap` bounds γ from above (keeps the program bounded; use a value ≥ the expected answer).
///
/// ```
/// use funnels::poly::Poly;
/// use funnels::sos::sphere_lower_bound;
/// // p(z) = z0² + 2 z1² on the unit circle: min is 1.
/// let p = Poly::var(2, 0).pow(2).add(&Poly::var(2, 1).pow(2).scale(2.0));
/// let b = sphere_lower_bound(&p, 10.0);
/// assert!((b.gamma - 1.0).abs() < 1e-5);
/// ```
pub fn sphere_lower_bound(p: &Poly, cap: f64) -> SosBound {
    sphere_certificate(p, cap).bound
}

/// The certificate of an SOS program on the sphere: the solver's γ, the Gram matrix Q in the
/// monomial basis `monomials_up_to(n, half)` and the multiplier λ's coefficients in the basis
/// `monomials_up_to(n, 2·half − 2)`, so that p − γ + λ(zᵀz − 1) − mᵀQm is a small residual
/// anyone can recompute ([`crate::proof`] re-checks funnels from these numbers).
#[derive(Debug, Clone)]
pub struct SphereCertificate {
    /// The bound (validated) and solver figures.
    pub bound: SosBound,
    /// Gram matrix (nb × nb), empty when the solver failed.
    pub gram: DMatrix<f64>,
    /// Multiplier coefficients.
    pub multiplier: Vec<f64>,
}

/// [`sphere_lower_bound`] with the certificate's numbers.
pub fn sphere_certificate(p: &Poly, cap: f64) -> SphereCertificate {
    let n = p.nvars();
    let half = p.degree().div_ceil(2).max(1);
    let basis = monomials_up_to(n, half);
    let nb = basis.len();
    let lam_basis = monomials_up_to(n, 2 * half - 2);
    let eq_basis = monomials_up_to(n, 2 * half);
    let eq_index: HashMap<&Monomial, usize> =
        eq_basis.iter().enumerate().map(|(i, m)| (m, i)).collect();
    let nq = nb * (nb + 1) / 2;
    let nl = lam_basis.len();
    let nx = nq + nl + 1;
    let ig = nq + nl;
    let ne = eq_basis.len();

    let (mut ri, mut ci, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = vec![0.0; ne + nq + 1];
    // equalities: Σ w_ij q_ij − [λ(zᵀz−1)]_α + γ[α=0] = p_α
    let qidx = |i: usize, j: usize| j * (j + 1) / 2 + i; // i ≤ j, column-major upper
    for j in 0..nb {
        for i in 0..=j {
            let m: Monomial = basis[i].iter().zip(&basis[j]).map(|(a, b)| a + b).collect();
            let r = eq_index[&m];
            ri.push(r);
            ci.push(qidx(i, j));
            vv.push(if i == j { 1.0 } else { 2.0 });
        }
    }
    for (k, beta) in lam_basis.iter().enumerate() {
        // −λ_β z^β (zᵀz − 1) = −Σ_l z^{β+2e_l} λ_β + z^β λ_β
        for l in 0..n {
            let mut m = beta.clone();
            m[l] += 2;
            ri.push(eq_index[&m]);
            ci.push(nq + k);
            vv.push(-1.0);
        }
        ri.push(eq_index[beta]);
        ci.push(nq + k);
        vv.push(1.0);
    }
    ri.push(eq_index[&vec![0u8; n]]);
    ci.push(ig);
    vv.push(1.0);
    for (m, c) in p.terms() {
        b[eq_index[m]] = c;
    }
    // PSD cone: s = −A x = svec(Q)
    let s2 = std::f64::consts::SQRT_2;
    for j in 0..nb {
        for i in 0..=j {
            ri.push(ne + qidx(i, j));
            ci.push(qidx(i, j));
            vv.push(if i == j { -1.0 } else { -s2 });
        }
    }
    // γ ≤ cap
    ri.push(ne + nq);
    ci.push(ig);
    vv.push(1.0);
    b[ne + nq] = cap;

    let a = CscMatrix::new_from_triplets(ne + nq + 1, nx, ri, ci, vv);
    let pm = CscMatrix::<f64>::zeros((nx, nx));
    let mut q = vec![0.0; nx];
    q[ig] = -1.0;
    let cones: Vec<SupportedConeT<f64>> =
        vec![ZeroConeT(ne), PSDTriangleConeT(nb), NonnegativeConeT(1)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .direct_solve_method(std::env::var("FUNNELS_SOLVER").unwrap_or_else(|_| "faer".to_string()))
        .max_iter(200)
        .build()
        .expect("clarabel settings");
    let fail = SosBound {
        gamma: f64::NEG_INFINITY,
        raw_gamma: f64::NEG_INFINITY,
        gram_size: nb,
        solve_time: 0.0,
    };
    let failed = |bound: SosBound| SphereCertificate {
        bound,
        gram: DMatrix::zeros(0, 0),
        multiplier: Vec::new(),
    };
    let mut solver = match DefaultSolver::new(&pm, &q, &a, &b, &cones, settings) {
        Ok(s) => s,
        Err(_) => return failed(fail),
    };
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return failed(SosBound {
            solve_time: sol.solve_time,
            ..fail
        });
    }
    let x = &sol.x;
    let gamma = x[ig];
    if std::env::var("FUNNELS_SOS_DEBUG").is_ok() {
        eprintln!(
            "sos: status {:?} iters {} time {:.4} gamma {gamma:.5}",
            sol.status, sol.iterations, sol.solve_time
        );
    }
    let mut qm = DMatrix::<f64>::zeros(nb, nb);
    for j in 0..nb {
        for i in 0..=j {
            qm[(i, j)] = x[qidx(i, j)];
            qm[(j, i)] = x[qidx(i, j)];
        }
    }
    // residual r = p − γ + λ(zᵀz − 1) − mᵀQm
    let mut r = p.add(&Poly::constant(n, -gamma));
    let mut zz = Poly::constant(n, -1.0);
    for l in 0..n {
        zz = zz.add(&Poly::var(n, l).pow(2));
    }
    let mut lam = Poly::zero(n);
    for (k, beta) in lam_basis.iter().enumerate() {
        lam.add_term(beta.clone(), x[nq + k]);
    }
    r = r.add(&lam.mul(&zz));
    for i in 0..nb {
        for j in 0..nb {
            let m: Monomial = basis[i].iter().zip(&basis[j]).map(|(a, b)| a + b).collect();
            r.add_term(m, -qm[(i, j)]);
        }
    }
    let res: f64 = r.terms().map(|(_, c)| c.abs()).sum();
    let lmin = qm.symmetric_eigenvalues().min();
    let valid = gamma - (-lmin).max(0.0) * (half as f64 + 1.0) - res;
    SphereCertificate {
        bound: SosBound {
            gamma: valid,
            raw_gamma: gamma,
            gram_size: nb,
            solve_time: sol.solve_time,
        },
        gram: qm,
        multiplier: x[nq..nq + nl].to_vec(),
    }
}

/// The certificate of [`shared_multiplier_bound`].
#[derive(Debug, Clone)]
pub struct SharedCertificate {
    /// The solver's γ.
    pub gamma: f64,
    /// One Gram matrix (10 × 10, basis `monomials_up_to(3, 2)`) per polynomial.
    pub grams: Vec<DMatrix<f64>>,
    /// The shared multiplier's coefficients (basis `monomials_up_to(3, 2)`).
    pub multiplier: Vec<f64>,
    /// (μ, ν) of every AM–GM term, polynomial by polynomial.
    pub amgm: Vec<Vec<(f64, f64)>>,
    /// Solve time (s).
    pub solve_time: f64,
}

/// An AM–GM term of a polynomial: −(μ·u(z) + ν·c) with μ, ν ≥ 0 and μν ≥ 1 chosen by the
/// program (a bound 2|a|d ≤ μa² + νd² of a disturbance's share, u = a², c = d²).
#[derive(Debug, Clone, Copy)]
pub struct AmGm {
    /// u(z) (a square of a linear form).
    pub u: Quartic3,
    /// c (a squared bound).
    pub c: f64,
}

/// The largest γ such that, for every a, P_a − γ + λ·c_a = m(z)ᵀQ_a m(z) with Q_a ⪰ 0 and one
/// multiplier λ of degree ≤ 2 shared by all, where P_a = p_a − Σ_j (μ_aj u_aj + ν_aj c_aj) with
/// μ_aj ν_aj ≥ 1 (the AM–GM terms `amgm[a]`, chosen by the program; p_a quartic, c_a quadratic,
/// in three variables; m the monomials of degree ≤ 2). So P_a ≥ γ on {c_a = 0}; and because λ
/// is shared, every convex combination Σ w_a P_a ≥ γ on {Σ w_a c_a = 0} (what
/// [`crate::proof`] uses for a whole knot interval). The numbers are returned unvalidated;
/// callers recompute the residuals. None when the solver fails.
pub fn shared_multiplier_bound(
    ps: &[Quartic3],
    cs: &[Quartic3],
    amgm: &[Vec<AmGm>],
    cap: f64,
) -> Option<SharedCertificate> {
    let na = ps.len();
    let basis = monomials_up_to(3, 2);
    let nb = basis.len();
    let nq = nb * (nb + 1) / 2;
    let nl = nb; // λ in the same basis (degree ≤ 2)
    let ne = Q3_LEN;
    let np: usize = amgm.iter().map(|v| v.len()).sum();
    let il = na * nq;
    let ip = il + nl;
    let ig = ip + 2 * np;
    let nx = ig + 1;
    let qidx = |i: usize, j: usize| j * (j + 1) / 2 + i;
    let idx = |m: &[u8]| Quartic3::index_of(m).expect("degree ≤ 4");
    let (mut ri, mut ci, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    let rows = na * ne + na * nq + 3 * np + 1;
    let mut b = vec![0.0; rows];
    let mut pair = 0;
    for a in 0..na {
        let row0 = a * ne;
        for j in 0..nb {
            for i in 0..=j {
                let m: Monomial = basis[i].iter().zip(&basis[j]).map(|(x, y)| x + y).collect();
                ri.push(row0 + idx(&m));
                ci.push(a * nq + qidx(i, j));
                vv.push(if i == j { 1.0 } else { 2.0 });
            }
        }
        // −[λ c_a]_α
        for (k, beta) in basis.iter().enumerate() {
            for (mu, &c) in Quartic3::monomials().iter().zip(&cs[a].0) {
                if c == 0.0 {
                    continue;
                }
                let m: Monomial = beta.iter().zip(mu).map(|(x, y)| x + y).collect();
                if let Some(r) = Quartic3::index_of(&m) {
                    ri.push(row0 + r);
                    ci.push(il + k);
                    vv.push(-c);
                }
            }
        }
        // + μ u + ν c
        for t in &amgm[a] {
            for (r, &u) in t.u.0.iter().enumerate() {
                if u != 0.0 {
                    ri.push(row0 + r);
                    ci.push(ip + 2 * pair);
                    vv.push(u);
                }
            }
            ri.push(row0);
            ci.push(ip + 2 * pair + 1);
            vv.push(t.c);
            pair += 1;
        }
        ri.push(row0);
        ci.push(ig);
        vv.push(1.0);
        b[row0..row0 + ne].copy_from_slice(&ps[a].0);
    }
    let s2 = std::f64::consts::SQRT_2;
    for a in 0..na {
        let row0 = na * ne + a * nq;
        for j in 0..nb {
            for i in 0..=j {
                ri.push(row0 + qidx(i, j));
                ci.push(a * nq + qidx(i, j));
                vv.push(if i == j { -1.0 } else { -s2 });
            }
        }
    }
    // [[μ, 1], [1, ν]] ⪰ 0 for every pair
    for k in 0..np {
        let row0 = na * ne + na * nq + 3 * k;
        ri.push(row0);
        ci.push(ip + 2 * k);
        vv.push(-1.0);
        b[row0 + 1] = s2;
        ri.push(row0 + 2);
        ci.push(ip + 2 * k + 1);
        vv.push(-1.0);
    }
    ri.push(rows - 1);
    ci.push(ig);
    vv.push(1.0);
    b[rows - 1] = cap;
    let am = CscMatrix::new_from_triplets(rows, nx, ri, ci, vv);
    let pm = CscMatrix::<f64>::zeros((nx, nx));
    let mut q = vec![0.0; nx];
    q[ig] = -1.0;
    let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(na * ne)];
    cones.extend((0..na).map(|_| PSDTriangleConeT(nb)));
    cones.extend((0..np).map(|_| PSDTriangleConeT(2)));
    cones.push(NonnegativeConeT(1));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .direct_solve_method(std::env::var("FUNNELS_SOLVER").unwrap_or_else(|_| "faer".to_string()))
        .max_iter(200)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let x = &sol.x;
    let grams = (0..na)
        .map(|a| {
            DMatrix::from_fn(nb, nb, |i, j| {
                let (i, j) = (i.min(j), i.max(j));
                x[a * nq + qidx(i, j)]
            })
        })
        .collect();
    let mut k = 0;
    let amgm = amgm
        .iter()
        .map(|v| {
            v.iter()
                .map(|_| {
                    k += 1;
                    (x[ip + 2 * (k - 1)], x[ip + 2 * (k - 1) + 1])
                })
                .collect()
        })
        .collect();
    Some(SharedCertificate {
        gamma: x[ig],
        grams,
        multiplier: x[il..il + nl].to_vec(),
        amgm,
        solve_time: sol.solve_time,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartic_on_circle() {
        // p = z0⁴ + z1⁴ on the unit circle: min 1/2 at |z0| = |z1|.
        let p = Poly::var(2, 0).pow(4).add(&Poly::var(2, 1).pow(4));
        let b = sphere_lower_bound(&p, 10.0);
        assert!((b.gamma - 0.5).abs() < 1e-5, "{b:?}");
        // with an odd term: p = z0 on the circle, min −1.
        let b = sphere_lower_bound(&Poly::var(2, 0), 10.0);
        assert!((b.gamma + 1.0).abs() < 1e-5, "{b:?}");
    }
}
