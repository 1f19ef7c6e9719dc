//! Funnel trees (LQR-trees): when one entry window cannot cover a start contract, split the
//! contract into smaller ellipsoids that cover it and give each its own funnel — its own
//! trajectory, pre-roll and entry window — all ending in the same goal contract, so the
//! successors compose unchanged (sequential composition, Definition 4.1, holds branch by branch:
//! the robot is in the contract, hence in some part, hence in that branch's entry window).
//!
//! *The split.* Write the contract as E = {c + B z : |z| ≤ 1}, B = Σ^{1/2}, Σ = ρ_E S_E⁻¹.
//! What an entry window must cover is the cross-track part A = S^{1/2}(I − d dᵀ)B of E in the
//! funnel's metric S ([`crate::entry`]); its top right singular vector v₁ (singular values
//! σ₁ ≥ σ₂) is the direction in z-space to cut. The unit ball is cut into k slabs
//! a_j ≤ v₁·z ≤ b_j of width 2/k, and slab j is covered by the ellipsoid
//! E_j = {c + B(m_j v₁ + R diag(α, β, β) w) : |w| ≤ 1}, m_j = (a_j + b_j)/2, R = [v₁ v₂ v₃].
//!
//! *Proof of covering.* A point z of the ball in slab j has z₁ = v₁·z ∈ [a_j, b_j] and
//! |z⊥|² ≤ 1 − z₁². It is in E_j iff (z₁ − m_j)²/α² + |z⊥|²/β² ≤ 1, which holds when
//! (z₁ − m_j)²/α² + (1 − z₁²)/β² ≤ 1, i.e. (β > 1, K = β² − 1) when
//! α² ≥ h(z₁) = β²(z₁ − m_j)²/(K + z₁²). h′(z) ∝ (z − m)(K + m z), so on [a_j, b_j] the maximum of h
//! is at an end or at z* = −K/m: [`split_contract`] takes α² as the largest of these values
//! (exactly, no sampling), so every slab lies in its ellipsoid and the union of the E_j is E
//! (an affine image of a covering is a covering). The angle coordinate is treated as in
//! [`Ellipsoid::level`] (differences wrapped); parts are only made for contracts whose heading
//! extent is far below π, where the wrap plays no role.
//!
//! *The 2 × 2 grid.* Outlet-shaped contracts are nearly round in the funnel's metric
//! (σ₂ ≈ σ₁), where slabs gain little; then the ball is cut by the planes z₁ = 0 and z₂ = 0 and
//! each quarter is covered by E_j = {c + B(m_j + R diag(α, α, γ) w) : |w| ≤ 1},
//! m_j = (±½, ±½, 0), α² = ½/(1 − 1/γ²). Proof: on a quarter |z_i − m_i| ≤ ½ (i = 1, 2), so
//! the first two terms of the quadratic form add up to ≤ 1/(2α²) = 1 − 1/γ², and z₃² ≤ 1 gives
//! the third ≤ 1/γ². The third axis v₃ spans the kernel of A (B v₃ ∥ d): inflating it only
//! lengthens the part along the direction of travel, which the pre-roll absorbs.
//!
//! The prediction ‖A_j‖₂ ≈ max(α σ₁, β σ₂) (with d unchanged) picks β and the split; the
//! branches themselves are verified from their own windows, so the prediction only decides
//! what is tried.

use crate::builder::{Funnel, FunnelBuilder, FunnelFailure, RegionIdx, Start};
use crate::entry::EntryWindow;
use crate::funnel::Ellipsoid;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::time::Instant;
use workspace::RegionSet;

/// Along-track inflation γ of the parts of the 2 × 2 grid (see the module documentation).
const GRID_GAMMA: f64 = 2.5;

/// The covering of a contract by `k` parts (see the module documentation): k = 2, 3 slabs
/// across v₁, or for k = 4 the 2 × 2 grid across v₁ and v₂. Returns the parts and the predicted
/// cross-track spread of the worst part relative to the whole contract's (< 1 when the split
/// helps). None when k is not 2, 3 or 4, the contract is degenerate, or its heading extent is
/// not small.
pub fn split_contract(
    contract: &Ellipsoid,
    metric: &DMatrix<f64>,
    k: usize,
) -> Option<(Vec<Ellipsoid>, f64)> {
    if !(2..=4).contains(&k) || contract.center.len() != 3 {
        return None;
    }
    let sigma = contract.s.clone().try_inverse()? * contract.rho;
    if sigma[(2, 2)].sqrt() > 0.5 {
        return None;
    }
    let b = sym_sqrt(&sigma);
    let th = contract.center[2];
    let d = DVector::from_vec(vec![th.cos(), th.sin(), 0.0]);
    let proj = DMatrix::identity(3, 3) - &d * d.transpose();
    let a = sym_sqrt(metric) * proj * &b;
    // Right singular vectors of A: eigenvectors of AᵀA, largest first.
    let eig = (a.transpose() * &a).symmetric_eigen();
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let sv = |i: usize| eig.eigenvalues[order[i]].max(0.0).sqrt();
    let (s1, s2) = (sv(0), sv(1));
    if s1 <= 0.0 {
        return None;
    }
    let r = DMatrix::from_columns(&[
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvectors.column(order[1]).into_owned(),
        eig.eigenvectors.column(order[2]).into_owned(),
    ]);
    // Part centers in z-space (coordinates along v₁, v₂) and semi-axes along v₁, v₂, v₃.
    let (centers, axes, ratio): (Vec<[f64; 2]>, [f64; 3], f64) = if k == 4 {
        // Cells [−1, 0] or [0, 1] in z₁ and z₂; |z_i − m_i| ≤ 1/2 on a cell, so
        // Σ_i (z_i − m_i)²/α² ≤ 1/(2α²) = 1 − 1/γ² and z₃²/γ² ≤ 1/γ².
        let g = GRID_GAMMA;
        let alpha = (0.5 / (1.0 - 1.0 / (g * g))).sqrt();
        let c = [[-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]].to_vec();
        (c, [alpha, alpha, g], alpha * s1.max(s2) / s1)
    } else {
        let w = 2.0 / k as f64;
        let slabs: Vec<(f64, f64)> = (0..k)
            .map(|j| (-1.0 + j as f64 * w, -1.0 + (j + 1) as f64 * w))
            .collect();
        // β on a grid; α from the exact bound; keep the best predicted spread.
        let (ratio, alpha, beta) = [1.02, 1.05, 1.1, 1.15, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0, 2.5]
            .iter()
            .map(|&beta| {
                let alpha = slabs
                    .iter()
                    .map(|&(lo, hi)| slab_alpha(lo, hi, beta))
                    .fold(0.0, f64::max);
                ((alpha * s1).max(beta * s2) / s1, alpha, beta)
            })
            .min_by(|x, y| x.0.total_cmp(&y.0))?;
        let c = slabs
            .iter()
            .map(|&(lo, hi)| [0.5 * (lo + hi), 0.0])
            .collect();
        (c, [alpha, beta, beta], ratio)
    };
    let shape = &b * &r * DMatrix::from_diagonal(&DVector::from_vec(axes.to_vec()));
    let sigma_j = &shape * shape.transpose();
    let s_j = sigma_j.try_inverse()?;
    let s_j = (&s_j + s_j.transpose()) * 0.5;
    let parts = centers
        .iter()
        .map(|m| {
            let off = &b * (r.column(0) * m[0] + r.column(1) * m[1]);
            let mut center: Vec<f64> = (0..3).map(|i| contract.center[i] + off[i]).collect();
            center[2] = crate::dynamics::wrap_angle(center[2]);
            Ellipsoid {
                center,
                s: s_j.clone(),
                rho: 1.0,
                angles: contract.angles.clone(),
            }
        })
        .collect();
    Some((parts, ratio))
}

/// The smallest α such that the slab lo ≤ z₁ ≤ hi of the unit ball lies in the ellipsoid
/// (z₁ − m)²/α² + |z⊥|²/β² ≤ 1, m = (lo + hi)/2, β > 1: α² = max h on [lo, hi] (module
/// documentation), taken at the ends or at the critical point −K/m.
fn slab_alpha(lo: f64, hi: f64, beta: f64) -> f64 {
    let m = 0.5 * (lo + hi);
    let kk = beta * beta - 1.0;
    let h = |z: f64| beta * beta * (z - m).powi(2) / (kk + z * z);
    let mut best = h(lo).max(h(hi));
    if m.abs() > 1e-12 {
        let z = -kk / m;
        if (lo..=hi).contains(&z) {
            best = best.max(h(z));
        }
    }
    best.sqrt()
}

/// Most parts of one split: contracts are cut into 2 or 3 slabs or a 2 × 2 grid.
pub const MAX_BRANCHES: usize = 4;

/// Levels of splitting: a part whose own window still falls short is split once more (a tree
/// has at most 4 + 4 · 3 = 16 branches).
pub const SPLIT_LEVELS: usize = 2;

impl FunnelBuilder<'_> {
    /// [`FunnelBuilder::build_to`], and when it fails only because no entry window covers the
    /// start contract ([`FunnelFailure::EntryWindow`]), a funnel tree: the contract is split
    /// into 2..=[`MAX_BRANCHES`] parts that cover it ([`split_contract`], metric: the
    /// terminal weight at the contract's heading, the shape of funnels on a straight
    /// pre-roll), and each part gets its own funnel (`build_to`, Monte Carlo check included)
    /// ending in `goal` — or, with no goal, in the first branch's outlet — so every branch ends
    /// in the same contract; a part that still fails so is split again, up to
    /// [`SPLIT_LEVELS`] levels. The first branch is returned with the others in
    /// [`Funnel::branches`]; its `build_time` and SDP counts are the tree's totals.
    pub fn build_tree_to(
        &self,
        start: &Start,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
    ) -> Result<Funnel, FunnelFailure> {
        self.tree_to(start, goal, target, allowed, SPLIT_LEVELS)
    }

    /// [`FunnelBuilder::build_tree_to`] with at most `levels` levels of splitting: a part whose
    /// own window falls short is split again (its parts cover it, so they cover the contract).
    fn tree_to(
        &self,
        start: &Start,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
        levels: usize,
    ) -> Result<Funnel, FunnelFailure> {
        let t0 = Instant::now();
        let single = self.build_to(start, goal, target, allowed);
        if levels == 0 {
            return single;
        }
        let (
            Err(FunnelFailure::EntryWindow {
                attempts,
                shortfall,
                reason,
                ..
            }),
            Start::Outlet(e),
        ) = (&single, start)
        else {
            return single;
        };
        let metric = self.terminal_weight(e.center[2]);
        // The splits that promise to help, fewest parts first among those whose predicted
        // need (∝ spread²) falls below the certified level, then by predicted spread.
        let mut splits: Vec<(Vec<Ellipsoid>, f64)> = (2..=MAX_BRANCHES)
            .filter_map(|k| split_contract(e, &metric, k))
            .filter(|(_, ratio)| *ratio < 0.97)
            .collect();
        let enough = |ratio: f64| ratio * ratio * shortfall <= 0.9;
        splits.sort_by(|a, b| {
            (
                !enough(a.1),
                if enough(a.1) { a.0.len() as f64 } else { a.1 },
            )
                .partial_cmp(&(
                    !enough(b.1),
                    if enough(b.1) { b.0.len() as f64 } else { b.1 },
                ))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut tried = Vec::new();
        for (parts, _) in splits {
            let k = parts.len();
            match self.branches_for(&parts, goal, target, allowed, levels - 1) {
                Ok(mut branches) => {
                    let mut root = branches.remove(0);
                    root.branches = branches;
                    root.tree_contract = Some(e.clone());
                    root.sdp_count += root.branches.iter().map(|b| b.sdp_count).sum::<usize>();
                    root.sdp_time += root.branches.iter().map(|b| b.sdp_time).sum::<f64>();
                    root.build_time = t0.elapsed().as_secs_f64();
                    return Ok(root);
                }
                Err(why) => tried.push(format!("{k} parts: {why}")),
            }
        }
        Err(FunnelFailure::EntryWindow {
            target,
            attempts: *attempts,
            shortfall: *shortfall,
            reason: format!("{reason}; no funnel tree either ({})", tried.join("; ")),
        })
    }

    /// One funnel per part: the first to `goal` (or a free end), the others, in parallel, to
    /// `goal` or the first one's outlet.
    fn branches_for(
        &self,
        parts: &[Ellipsoid],
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
        levels: usize,
    ) -> Result<Vec<Funnel>, String> {
        // A part's funnel, or its own tree (flattened: its branches' contracts cover it).
        let flat = |f: Funnel| {
            let mut f = f;
            f.tree_contract = None;
            let rest = std::mem::take(&mut f.branches);
            std::iter::once(f).chain(rest)
        };
        let first = self
            .tree_to(
                &Start::Outlet(parts[0].clone()),
                goal,
                target,
                allowed,
                levels,
            )
            .map_err(|e| format!("branch 1: {e}"))?;
        let end = goal.cloned().unwrap_or_else(|| first.outlet());
        let rest: Vec<Result<Funnel, String>> = parts[1..]
            .par_iter()
            .enumerate()
            .map(|(j, p)| {
                self.tree_to(
                    &Start::Outlet(p.clone()),
                    Some(&end),
                    target,
                    allowed,
                    levels,
                )
                .map_err(|e| format!("branch {}: {e}", j + 2))
            })
            .collect();
        let mut out: Vec<Funnel> = flat(first).collect();
        for r in rest {
            out.extend(flat(r?));
        }
        Ok(out)
    }
}

impl FunnelBuilder<'_> {
    /// Do the start contracts of a funnel tree's branches cover its [`Funnel::tree_contract`]?
    /// Re-derived, not trusted: the contract is split again as [`FunnelBuilder::build_tree_to`]
    /// splits it ([`split_contract`], whose parts cover it by the proof above), and every part
    /// must be a branch's contract or be covered so in turn, at most [`SPLIT_LEVELS`] levels
    /// deep. True for a single funnel.
    pub fn tree_covers(&self, f: &Funnel) -> bool {
        if f.branches.is_empty() {
            return f.tree_contract.is_none();
        }
        let (Some(whole), false) = (
            &f.tree_contract,
            f.tree().any(|b| b.inlet_contract.is_none()),
        ) else {
            return false;
        };
        let contracts: Vec<&Ellipsoid> =
            f.tree().filter_map(|b| b.inlet_contract.as_ref()).collect();
        self.covered(whole, &contracts, SPLIT_LEVELS)
    }

    /// Is `e` one of `contracts`, or covered by them through one of its splits?
    fn covered(&self, e: &Ellipsoid, contracts: &[&Ellipsoid], levels: usize) -> bool {
        if contracts.iter().any(|c| c.approx_eq(e)) {
            return true;
        }
        if levels == 0 {
            return false;
        }
        let metric = self.terminal_weight(e.center[2]);
        (2..=MAX_BRANCHES).any(|k| {
            split_contract(e, &metric, k).is_some_and(|(parts, _)| {
                parts.iter().all(|p| self.covered(p, contracts, levels - 1))
            })
        })
    }
}

/// Is `x` in the union of `parts`? (The executor's and the tests' exact point test.)
pub fn covered_by(parts: &[Ellipsoid], x: &[f64]) -> bool {
    parts.iter().any(|p| p.contains(x))
}

/// The cross-track spread ‖S^{1/2}M‖₂ of `contract`'s entry window in the metric `s` (the
/// quantity the split reduces).
pub fn cross_spread(contract: &Ellipsoid, s: &DMatrix<f64>, v: f64, dt: f64) -> Option<f64> {
    let w = EntryWindow::new(contract, v, dt)?;
    let m = &w.cross;
    Some(
        (m.transpose() * s * m)
            .symmetric_eigenvalues()
            .max()
            .max(0.0)
            .sqrt(),
    )
}

fn sym_sqrt(a: &DMatrix<f64>) -> DMatrix<f64> {
    let e = a.clone().symmetric_eigen();
    let d = DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()));
    &e.eigenvectors * d * e.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::funnel::Rng;

    fn wide() -> Ellipsoid {
        // Wide across the direction of travel (heading 0.3): lateral and heading spread.
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let rot = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
        let d = DMatrix::from_diagonal(&DVector::from_vec(vec![25.0, 1.0, 8.0]));
        let sh = &rot * d * rot.transpose();
        Ellipsoid {
            center: vec![1.0, 2.0, 0.3],
            s: (&sh + sh.transpose()) * 0.5,
            rho: 0.2,
            angles: vec![2],
        }
    }

    /// Every sampled point of the contract (interior and boundary) is in some part, for every
    /// k; and a part misses points when α is shrunk by 3% (the bound is tight, not loose).
    #[test]
    fn parts_cover_the_contract() {
        let e = wide();
        let metric = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 3.0, 1.0, 0.0, 1.0, 2.0]);
        let mut rng = Rng::new(3);
        for k in 2..=4 {
            let (parts, ratio) = split_contract(&e, &metric, k).unwrap();
            assert_eq!(parts.len(), k);
            assert!(ratio < 1.0, "k = {k}: the split does not help ({ratio})");
            for n in 0..20_000 {
                let mut z = rng.in_ball(3);
                if n % 2 == 0 {
                    let l = z.iter().map(|v| v * v).sum::<f64>().sqrt();
                    z.iter_mut().for_each(|v| *v /= l);
                }
                let x = e.from_unit(&z);
                assert!(covered_by(&parts, &x), "k = {k}: {x:?} in no part");
            }
            // Shrunk parts leave holes.
            let shrunk: Vec<Ellipsoid> = parts
                .iter()
                .map(|p| Ellipsoid {
                    rho: p.rho * 0.94,
                    ..p.clone()
                })
                .collect();
            let holes = (0..20_000)
                .filter(|_| {
                    let mut z = rng.in_ball(3);
                    let l = z.iter().map(|v| v * v).sum::<f64>().sqrt();
                    z.iter_mut().for_each(|v| *v /= l);
                    !covered_by(&shrunk, &e.from_unit(&z))
                })
                .count();
            assert!(holes > 0, "k = {k}: shrunk parts still cover");
        }
    }

    /// The parts' cross-track spread (what an entry window must cover) is smaller than the
    /// contract's.
    #[test]
    fn parts_are_narrower_across() {
        let e = wide();
        let metric = DMatrix::identity(3, 3) * 2.0;
        let whole = cross_spread(&e, &metric, 0.5, 0.01).unwrap();
        let (parts, _) = split_contract(&e, &metric, 3).unwrap();
        for p in &parts {
            let s = cross_spread(p, &metric, 0.5, 0.01).unwrap();
            assert!(s < 0.9 * whole, "part spread {s} vs whole {whole}");
        }
    }

    #[test]
    fn slab_alpha_is_exact_on_a_grid() {
        for &(lo, hi, beta) in &[
            (-1.0, 0.0, 1.3),
            (-1.0 / 3.0, 1.0 / 3.0, 1.1),
            (0.5, 1.0, 1.05),
        ] {
            let a = slab_alpha(lo, hi, beta);
            let m = 0.5 * (lo + hi);
            let worst = (0..=1000)
                .map(|i| lo + (hi - lo) * i as f64 / 1000.0)
                .map(|z: f64| (z - m).powi(2) / (a * a) + (1.0 - z * z) / (beta * beta))
                .fold(0.0, f64::max);
            assert!(worst <= 1.0 + 1e-9, "{lo}..{hi}: {worst}");
            assert!(worst > 0.999, "{lo}..{hi}: loose ({worst})");
        }
    }
}
