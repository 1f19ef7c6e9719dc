//! The public entry point: [`FunnelBuilder`] computes verified funnels for transitions
//! (paper Sec. IV-A) and minimal funnels for failed ones (problem (5), invariant (6)).

use crate::dynamics::{Dynamics, Gain, Unicycle};
use crate::entry::EntryWindow;
use crate::funnel::{Ellipsoid, McReport, Rng, SdpStats, Slice, UnicycleLoop};
use crate::pass::{Certified, Pass};
use crate::plan::{self, Candidate, PlanOptions};
use crate::proof::{IntervalCertificate, Lyapunov};
use crate::trajectory::{Trajectory, Tvlqr};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use workspace::{AllowedSet, Map, RegionSet};

/// Region index in the map.
pub type RegionIdx = usize;

/// Tuning of the funnel computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Trajectory / simulation grid step (s).
    pub dt: f64,
    /// Time between certificate knots (s).
    pub knot_dt: f64,
    /// Diagonal of the TVLQR state weight Q.
    pub q: [f64; 3],
    /// TVLQR input weight R of the turn rate.
    pub r: f64,
    /// TVLQR input weight of the speed (used with speed feedback,
    /// [`Unicycle::speed_feedback`]): with Q's along-track entry q₁ the stationary along-track
    /// gain is √(q₁/r_speed) 1/s.
    #[serde(default = "default_r_speed")]
    pub r_speed: f64,
    /// Diagonal of the terminal weight Q_f.
    pub qf: [f64; 3],
    /// Nominal turn rate as a fraction of ω_max (the rest is left to the feedback).
    pub turn_fraction: f64,
    /// Clearance of nominal paths from the allowed set's boundary (m).
    pub clearance: f64,
    /// Clearance of the nominal end point inside the target (m).
    pub end_clearance: f64,
    /// Headings tried per sampled pose.
    pub headings: usize,
    /// Sampled points per region.
    pub points: usize,
    /// Funnels tried (candidate trajectories) before giving up.
    pub max_attempts: usize,
    /// Monte Carlo samples per funnel.
    pub mc_samples: usize,
    /// Relative tolerance of the search on ρ at each knot.
    pub rho_tol: f64,
    /// Bound on the angular half-width of the funnel (rad); keeps the Taylor form accurate.
    pub max_angle: f64,
    /// Seed of the Monte Carlo sampler.
    pub seed: u64,
    /// Turn rate fraction of the tightest nominal paths, tried when `turn_fraction` gives no
    /// path (≤ 1: the rest of ω_max is left to the feedback).
    pub tight_turn_fraction: f64,
    /// Level of the outlet {x̃ᵀQ_f x̃ ≤ ρ(T)} (S(T) = Q_f): ρ(T) ≤ this, so that outlets are
    /// small goal sets that successor inlets can contain (sequential composition).
    pub outlet_level: f64,
}

fn default_r_speed() -> f64 {
    4.0
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            dt: 0.01,
            knot_dt: 0.5,
            q: [1.0, 1.0, 1.0],
            r: 2.0,
            r_speed: default_r_speed(),
            qf: [1.0, 1.0, 1.0],
            turn_fraction: 0.6,
            clearance: 0.15,
            end_clearance: 0.3,
            headings: 8,
            points: 6,
            max_attempts: 3,
            mc_samples: 1000,
            rho_tol: 0.03,
            max_angle: 1.0,
            seed: 1,
            tight_turn_fraction: 0.9,
            outlet_level: 0.01,
        }
    }
}

/// Where a funnel starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Start {
    /// Anywhere in a region (initial transitions: the predecessor is undefined).
    Region(RegionIdx),
    /// The outlet L_ij(T) of the predecessor's funnel: the new funnel's inlet must contain it
    /// (sequential composition, Definition 4).
    Outlet(Ellipsoid),
    /// A given pose (a coverage funnel from a sampled state, [`crate::cover`]): the start
    /// contract is the small ellipsoid of [`Start::Region`] about it.
    Pose([f64; 3]),
}

/// Why no funnel was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FunnelFailure {
    /// A region index is not in the map.
    #[error("unknown region index {0}")]
    UnknownRegion(usize),
    /// No nominal trajectory with the required clearance exists (within the samples tried).
    #[error("no nominal trajectory into region {target} inside the allowed regions: {reason}")]
    NoTrajectory {
        /// Target region.
        target: RegionIdx,
        /// Explanation.
        reason: String,
    },
    /// Trajectories exist but no certified funnel (or no composable one) was found.
    #[error("no verified funnel into region {target} ({attempts} trajectories tried): {reason}")]
    NotCertified {
        /// Target region.
        target: RegionIdx,
        /// Trajectories tried.
        attempts: usize,
        /// The last reason.
        reason: String,
    },
    /// Funnels were certified, but for none of them did the entry window cover the start
    /// contract (sequential composition, Definition 4.1, see [`crate::entry`]): the case a funnel
    /// tree ([`FunnelBuilder::build_tree_to`]) can fix. (When some trajectory failed for
    /// another reason, the failure is [`FunnelFailure::NotCertified`].)
    #[error("no composable funnel into region {target} ({attempts} trajectories certified, none covers the start contract): {reason}")]
    EntryWindow {
        /// Target region.
        target: RegionIdx,
        /// Trajectories tried (all certified).
        attempts: usize,
        /// The smallest shortfall need/ρ over the trajectories tried (> 1).
        shortfall: f64,
        /// The shortfall of the last trajectory, or what the tree tried.
        reason: String,
    },
    /// The Monte Carlo check found escapes: a bug in the certificate.
    #[error("Monte Carlo check failed (a bug): {0:?}")]
    MonteCarlo(McReport),
    /// The independent re-check ([`Funnel::prove`]) of a funnel just built failed: a bug.
    #[error("the re-check of a funnel just built failed (a bug): {0}")]
    Proof(String),
}

/// Why one candidate trajectory gave no funnel.
enum AttemptError {
    /// Certified, but the entry window does not cover the start contract: need/ρ > 1.
    Window(f64, String),
    /// Anything else.
    Other(String),
}

impl AttemptError {
    fn reason(self) -> String {
        match self {
            AttemptError::Window(_, r) | AttemptError::Other(r) => r,
        }
    }
}

/// A verified funnel: nominal trajectory, TVLQR gains, the certified slices, the Monte Carlo
/// report. V(t, x̃) = x̃ᵀS(t)x̃ ≤ ρ(t), ρ linear between knots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Funnel {
    /// Nominal trajectory.
    pub trajectory: Trajectory,
    /// K(t_i) at every grid point (u = u₀ − K x̃, saturated).
    pub gains: Vec<DMatrix<f64>>,
    /// S(t_i) at every grid point.
    pub s: Vec<DMatrix<f64>>,
    /// The certified slices at the knots.
    pub knots: Vec<Slice>,
    /// SDPs solved for this funnel.
    pub sdp_count: usize,
    /// Total SDP solve time (s).
    pub sdp_time: f64,
    /// Wall time to build (s), including trajectories tried and the Monte Carlo check.
    pub build_time: f64,
    /// Monte Carlo cross-check.
    pub mc: McReport,
    /// Target region.
    pub target: RegionIdx,
    /// The allowed regions the funnel was verified in.
    pub allowed: Vec<RegionIdx>,
    /// The set the inlet was verified to contain: the predecessor's outlet
    /// ([`Start::Outlet`]), or for [`Start::Region`] a small ellipsoid {x̃ᵀQ_f x̃ ≤
    /// outlet_level / 4} about the start pose (where executions start, and the goal of funnels
    /// that must compose into this one).
    #[serde(default)]
    pub inlet_contract: Option<Ellipsoid>,
    /// The entry window: the executor may start the clock at any grid index 0..=entry_steps
    /// (the straight pre-roll through the contract, see [`crate::entry`]).
    #[serde(default)]
    pub entry_steps: usize,
    /// The other branches of a funnel tree ([`crate::tree`], [`FunnelBuilder::build_tree_to`]):
    /// funnels with their own trajectories and entry windows, whose start contracts together
    /// with this funnel's cover the transition's start contract, all ending in this funnel's
    /// goal contract (Definition 4.1 holds branch by branch). Empty for a single funnel.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub branches: Vec<Funnel>,
    /// The start contract a funnel tree covers as a whole (this funnel's own `inlet_contract`
    /// is its first part): the branches' contracts cover it, which
    /// [`FunnelBuilder::tree_covers`] re-checks. None for a single funnel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tree_contract: Option<Ellipsoid>,
    /// Coverage funnels (LQR-trees, [`crate::cover`]): funnels from sampled states of the start
    /// region, each ending inside a slice of an earlier member ([`Funnel::members`]) of this
    /// funnel and handing over to it there ([`Funnel::join`]). Empty unless coverage was grown.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cover: Vec<Funnel>,
    /// For a coverage funnel: the member and grid index whose slice contains its outlet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub join: Option<crate::cover::Join>,
    /// One SOS certificate per knot interval, proving it for all of its times
    /// ([`crate::proof`]): with the funnel's own numbers they let [`Funnel::prove`] re-check it
    /// without an SDP.
    #[serde(default)]
    pub certificates: Vec<IntervalCertificate>,
}

impl Funnel {
    /// The feedback gain (world frame) at τ ∈ [0, dt] into cell i: the cell's gain turned with
    /// the nominal (one body-frame gain per knot interval, [`crate::proof`]).
    pub fn gain_at(&self, i: usize, tau: f64) -> Gain {
        let traj = &self.trajectory;
        let i = i.min(traj.len() - 1);
        crate::proof::turn_gain(&self.gains[i], traj.inputs[i][0], tau)
    }

    /// The Lyapunov function and law of the funnel for `robot` (None: a singular S).
    pub fn lyapunov(&self, robot: &Unicycle) -> Option<Lyapunov> {
        Lyapunov::new(robot, &self.trajectory, &self.s, &self.gains)
    }

    /// This funnel and its tree branches ([`Funnel::branches`]), this one first.
    pub fn tree(&self) -> impl Iterator<Item = &Funnel> {
        std::iter::once(self).chain(self.branches.iter())
    }

    /// The start contract of the whole funnel: a tree's [`Funnel::tree_contract`], else the
    /// funnel's `inlet_contract` (None: it starts anywhere in its region).
    pub fn start_contract(&self) -> Option<&Ellipsoid> {
        self.tree_contract.as_ref().or(self.inlet_contract.as_ref())
    }

    /// The member ([`Funnel::members`]) a robot at `x` enters, and the grid index at which its
    /// clock starts: the first branch of the tree (this funnel first) whose start contract
    /// contains `x` (exact test; that branch's entry window covers its contract), else the
    /// first branch whose entry window or slices contain it ([`Funnel::takeover_index`], as for
    /// a single funnel), else the first coverage funnel whose slices do
    /// ([`Funnel::cover_entry`]). The flag tells whether `x` was in the chosen branch's start
    /// contract (always set for a single funnel's own slices, never for coverage funnels).
    pub fn tree_entry(&self, x: &[f64]) -> Option<(usize, usize, bool)> {
        self.branch_entry(x)
            .or_else(|| self.cover_entry(x).map(|(m, i)| (m, i, false)))
    }

    fn branch_entry(&self, x: &[f64]) -> Option<(usize, usize, bool)> {
        if self.branches.is_empty() {
            return self.takeover_index(x).map(|i| (0, i, true));
        }
        let by_contract = self.tree().enumerate().find_map(|(b, f)| {
            let inside = f.inlet_contract.as_ref().is_some_and(|c| c.contains(x));
            inside
                .then(|| f.entry_index(x))
                .flatten()
                .map(|i| (b, i, true))
        });
        by_contract.or_else(|| {
            self.tree()
                .enumerate()
                .find_map(|(b, f)| f.takeover_index(x).map(|i| (b, i, false)))
        })
    }

    /// ρ at grid point i (linear between knots).
    pub fn rho_at(&self, i: usize) -> f64 {
        rho_interp(&self.knots, i)
    }
    /// The slice at grid point i as an ellipsoid.
    pub fn slice_at(&self, i: usize) -> Ellipsoid {
        Ellipsoid {
            center: self.trajectory.states[i].clone(),
            s: self.s[i].clone(),
            rho: self.rho_at(i),
            angles: vec![2],
        }
    }
    /// The inlet L(0).
    pub fn inlet(&self) -> Ellipsoid {
        self.slice_at(0)
    }
    /// The outlet L(T), inside the target region.
    pub fn outlet(&self) -> Ellipsoid {
        self.slice_at(self.trajectory.len())
    }
    /// Is x in the inlet (a slice of the entry window, see [`Funnel::entry_index`])?
    pub fn inlet_contains(&self, x: &[f64]) -> bool {
        self.entry_index(x).is_some()
    }
    /// Volume of the inlet (m²·rad).
    pub fn inlet_volume(&self) -> f64 {
        self.inlet().volume()
    }
    /// Σ of slice volumes at the knots (the paper's vol[L], problem (5)).
    pub fn volume_sum(&self) -> f64 {
        self.knots
            .iter()
            .map(|k| self.slice_at(k.index).volume())
            .sum()
    }
    /// The regions the funnel's slices touch (every grid point): eq. (6).
    pub fn regions_touched(&self, map: &Map) -> RegionSet {
        let mut r = RegionSet::new();
        for i in 0..=self.trajectory.len() {
            if let Some(e) = self.slice_at(i).xy_projection() {
                for k in map.regions_touched_by_ellipse(&e) {
                    r.insert(k);
                }
            }
        }
        r
    }
    /// Re-run the Monte Carlo check with `samples` samples, ρ multiplied by `scale` (a
    /// deliberately too large ρ must be caught).
    pub fn monte_carlo(
        &self,
        map: &Map,
        robot: &Unicycle,
        samples: usize,
        seed: u64,
        scale: f64,
    ) -> McReport {
        let set = map.allowed(&RegionSet::from_indices(self.allowed.iter().copied()));
        let tset = map.allowed(&RegionSet::from_indices([self.target]));
        monte_carlo(robot, self, &set, &tset, samples, seed, scale)
    }

    /// Where the executor starts this funnel's clock for a robot at `x`: the grid index of the
    /// entry window whose slice has the lowest level V/ρ, if x is in that slice (None: x is
    /// outside the inlet). Along-track freedom of a constant-speed robot, see
    /// [`crate::entry`].
    pub fn entry_index(&self, x: &[f64]) -> Option<usize> {
        self.lowest_level(0..=self.entry_steps.min(self.trajectory.len()), x)
    }

    /// Where a robot at `x` can take this funnel over mid-flight (reactive composition,
    /// Definition 4: the state lies in some slice L(t)): the entry window's index when it
    /// has one, else the grid index of the lowest-level slice containing x.
    pub fn takeover_index(&self, x: &[f64]) -> Option<usize> {
        self.entry_index(x)
            .or_else(|| self.lowest_level(0..=self.trajectory.len(), x))
    }

    fn lowest_level(&self, range: std::ops::RangeInclusive<usize>, x: &[f64]) -> Option<usize> {
        range
            .map(|i| (i, self.slice_at(i).level(x)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .filter(|&(_, l)| l <= 1.0)
            .map(|(i, _)| i)
    }
}

/// The level of a [`Start::Pose`] contract in the terminal weight's metric.
const POSE_CONTRACT: f64 = 1e-6;

/// The longest self-loop (s) a region start contract is sized for under a disturbance.
const REGION_LOOP: f64 = 20.0;

/// The smallest level ρ* whose set {ξᵀSξ ≤ ρ*} a straight stationary funnel (cost-to-go S,
/// its LQR gains) keeps invariant against the robot's disturbance, to first order: on the
/// corrected block (e_y, θ̃, and e_x with speed feedback; z on the unit sphere,
/// ξ = √ρ S^{-1/2} z), −V̇ = ρ zᵀM̃z − 2√ρ Σ_j |(S^{1/2}z)_j| d_j in the worst case (M̃ the
/// closed loop's decay Q + KᵀRK in the frame of S, d = (d_v, d_v, d_ω) per body axis), so
/// √ρ* = max_z 2Σ_j |(S^{1/2}z)_j| d_j / zᵀM̃z (0 without disturbance). With speed feedback
/// the maximum is taken over [`FLOOR_DIRECTIONS`] directions; without it, on the cross-track
/// block, the larger per-axis bound 2Σ_j d_j√S_jj / λ_min(M̃) is kept: the larger outlets it
/// gives are what lets the entry windows of a fixed-speed robot cover its start contracts,
/// which are long along the track (with the sampled value a corridor's fall 2.4× short). With
/// speed feedback the per-axis bound is up to 45× too large (the inspection example's outlets
/// then no longer fit its rooms). ρ* only sizes outlets and start contracts (what the SOS
/// proof then certifies); it is not part of the proof. Without speed feedback the along-track
/// error is not corrected; outlets are lengthened for it instead
/// ([`FunnelBuilder::along_track_weight`]).
fn robust_floor(robot: &Unicycle, s: &DMatrix<f64>, q: &DMatrix<f64>, r: [f64; 2]) -> f64 {
    let d = robot.disturbance;
    if d.is_zero() {
        return 0.0;
    }
    let block: &[usize] = if robot.has_speed_feedback() {
        &[0, 1, 2]
    } else {
        &[1, 2]
    };
    let n = block.len();
    let sub = |m: &DMatrix<f64>| DMatrix::from_fn(n, n, |a, b| m[(block[a], block[b])]);
    // Q + KᵀRK with the stationary gains: the turn row (S)₃/r, the speed row (S)₁/r_v.
    let mut m = sub(q);
    for (row, weight) in [(2, r[0]), (0, r[1])] {
        if row == 0 && !robot.has_speed_feedback() {
            continue;
        }
        let k = DMatrix::from_fn(1, n, |_, b| s[(row, block[b])] / weight);
        m += k.transpose() * &k * weight;
    }
    let e = sub(s).symmetric_eigen();
    let root = |p: f64| {
        &e.eigenvectors
            * DMatrix::from_diagonal(&e.eigenvalues.map(|l| l.max(1e-300).powf(p)))
            * e.eigenvectors.transpose()
    };
    let (half, inv_half) = (root(0.5), root(-0.5));
    let decay = &inv_half * m * &inv_half;
    let bound = |j: usize| [d.velocity, d.velocity, d.turn_rate][block[j]];
    if !robot.has_speed_feedback() {
        let lambda = decay.symmetric_eigenvalues().min();
        if lambda.is_nan() || lambda <= 0.0 {
            return f64::INFINITY;
        }
        let push: f64 = (0..n)
            .map(|j| bound(j) * s[(block[j], block[j])].sqrt())
            .sum();
        return (2.0 * push / lambda).powi(2);
    }
    let mut worst = 0.0f64;
    for z in sphere_directions(n, FLOOR_DIRECTIONS) {
        let z = nalgebra::DVector::from_vec(z);
        let rate = (z.transpose() * &decay * &z)[(0, 0)];
        if rate.is_nan() || rate <= 0.0 {
            return f64::INFINITY;
        }
        let sz = &half * &z;
        let push: f64 = (0..n).map(|j| sz[j].abs() * bound(j)).sum();
        worst = worst.max(2.0 * push / rate);
    }
    worst * worst
}

/// The outlet level, in robust floors, of a fixed-speed robot: the floor there is the per-axis
/// bound of the cross-track block alone, and the outlets must also absorb the along-track
/// growth.
const OUTLET_FLOORS: f64 = 4.0;

/// The outlet level, in robust floors, with speed feedback: the floor is the sampled worst case
/// over the whole level set, and every successor's entry window must contain the outlet, so a
/// larger margin only makes the funnels of the narrow rooms fail their windows (on the
/// inspection task at 5 % of v: 2× left 4 transitions without a funnel and the adapted
/// specification unrealizable, 1.5× is implementable).
const OUTLET_FLOORS_SPEED_FEEDBACK: f64 = 1.5;

/// The level, in robust floors, at which [`FunnelBuilder::turn_headroom`] keeps the turn rate
/// unsaturated.
const HEADROOM_LEVELS: f64 = 2.0;

/// Directions sampled by [`robust_floor`].
const FLOOR_DIRECTIONS: usize = 2000;

/// `count` unit vectors spread over the sphere in `n` = 2 or 3 dimensions (a circle's equal
/// angles; the Fibonacci lattice), with their opposites implied (the quantities are even).
fn sphere_directions(n: usize, count: usize) -> Vec<Vec<f64>> {
    (0..count)
        .map(|i| {
            let t = (i as f64 + 0.5) / count as f64;
            if n == 2 {
                let a = std::f64::consts::PI * t;
                vec![a.cos(), a.sin()]
            } else {
                let zc = 1.0 - 2.0 * t;
                let rr = (1.0 - zc * zc).max(0.0).sqrt();
                let a = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                vec![rr * a.cos(), rr * a.sin(), zc]
            }
        })
        .collect()
}

/// Q, R (the turn rate's) and Q_f of the settings.
fn weights(s: &Settings) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    (
        DMatrix::from_diagonal(&DVector::from_column_slice(&s.q)),
        DMatrix::from_element(1, 1, s.r),
        DMatrix::from_diagonal(&DVector::from_column_slice(&s.qf)),
    )
}

/// TVLQR along `traj` with terminal weight `qf`: on the turn rate alone, or with speed feedback
/// on (ω, δv) with R = diag(r, r_speed) ([`crate::SpeedTracking`]).
fn tvlqr(robot: &Unicycle, settings: &Settings, traj: &Trajectory, qf: &DMatrix<f64>) -> Tvlqr {
    let (q, r, _) = weights(settings);
    if robot.has_speed_feedback() {
        let r2 = DMatrix::from_diagonal(&DVector::from_vec(vec![settings.r, settings.r_speed]));
        Tvlqr::solve(&crate::SpeedTracking(*robot), traj, &q, &r2, qf)
    } else {
        Tvlqr::solve(robot, traj, &q, &r, qf)
    }
}

pub(crate) fn rho_interp(knots: &[Slice], i: usize) -> f64 {
    let k = knots.partition_point(|s| s.index <= i);
    if k == 0 {
        return knots[0].rho;
    }
    if k >= knots.len() {
        return knots[knots.len() - 1].rho;
    }
    let (a, b) = (&knots[k - 1], &knots[k]);
    let s = (i - a.index) as f64 / (b.index - a.index) as f64;
    a.rho * (1.0 - s) + b.rho * s
}

/// The Monte Carlo cross-check of a funnel (ρ and the contract's level scaled by `scale`):
/// half of the samples are drawn in the start contract and enter by the executor's rule ([`Funnel::entry_index`]),
/// the others in a random slice of the entry window and start there; every one is simulated
/// in closed loop and must stay in the funnel and the allowed set at every grid time, and end
/// in the target.
fn monte_carlo(
    robot: &Unicycle,
    f: &Funnel,
    set: &AllowedSet<'_>,
    tset: &AllowedSet<'_>,
    samples: usize,
    seed: u64,
    scale: f64,
) -> McReport {
    let traj = &f.trajectory;
    let rhos: Vec<f64> = (0..=traj.len())
        .map(|i| scale * rho_interp(&f.knots, i))
        .collect();
    let rho = |i: usize| rhos[i];
    let closed_loop = UnicycleLoop::new(robot, traj, &f.gains, &f.s);
    let level = |i: usize, x: &[f64; 3]| closed_loop.value(i, x) / rho(i);
    let arr = |x: DVector<f64>| [x[0], x[1], x[2]];
    // One generator per sample (seeded from `seed` and the index): parallel and reproducible.
    let one = |k: usize| {
        let mut rng = Rng::new(seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let z = rng.in_ball(3);
        let (x, i0) = match &f.inlet_contract {
            Some(c) if k.is_multiple_of(2) => {
                let mut c = c.clone();
                c.rho *= scale;
                let x = arr(robot.normalize(&DVector::from_vec(c.from_unit(&z))));
                let i0 = (0..=f.entry_steps)
                    .min_by(|&a, &b| level(a, &x).total_cmp(&level(b, &x)))
                    .unwrap_or(0);
                (x, i0)
            }
            _ => {
                let i0 = (rng.uniform() * (f.entry_steps + 1) as f64) as usize;
                let i0 = i0.min(f.entry_steps);
                let mut slice = f.slice_at(i0);
                slice.rho = rho(i0);
                (
                    arr(robot.normalize(&DVector::from_vec(slice.from_unit(&z)))),
                    i0,
                )
            }
        };
        let w = disturbance(robot, &closed_loop, k / 2, &mut rng);
        score_sample(&closed_loop, i0, x, level, w, set, tset)
    };
    (0..samples)
        .into_par_iter()
        .map(one)
        .reduce(McReport::default, McReport::merge)
}

/// The disturbance of Monte Carlo sample `k` within the robot's bound: even samples draw a
/// random one on every cell (uniform in the velocity disc and the turn-rate interval), odd ones
/// push outward along ∇V with the full bound (the worst case of the certificate).
pub(crate) fn disturbance<'a>(
    robot: &Unicycle,
    closed_loop: &'a UnicycleLoop,
    k: usize,
    rng: &'a mut Rng,
) -> impl FnMut(usize, &[f64; 3]) -> [f64; 3] + 'a {
    let d = robot.disturbance;
    let adversarial = k % 2 == 1;
    move |i, x| {
        if d.is_zero() {
            return [0.0; 3];
        }
        if adversarial {
            let g = closed_loop.gradient(i, x);
            let n = (g[0] * g[0] + g[1] * g[1]).sqrt();
            let (wx, wy) = if n > 0.0 {
                (d.velocity * g[0] / n, d.velocity * g[1] / n)
            } else {
                (0.0, 0.0)
            };
            [wx, wy, d.turn_rate * g[2].signum()]
        } else {
            let r = d.velocity * rng.uniform().sqrt();
            let a = 2.0 * std::f64::consts::PI * rng.uniform();
            [
                r * a.cos(),
                r * a.sin(),
                d.turn_rate * (2.0 * rng.uniform() - 1.0),
            ]
        }
    }
}

/// One Monte Carlo sample: the closed loop from `x` at grid index `i0` under the disturbance
/// `w`, scored against the funnel (`level` = V/ρ at a grid index: an escape above 1, or an input
/// that saturates on a step that starts inside the funnel, which the certificate rules out),
/// the allowed set at every grid time and the target at the end.
fn score_sample(
    closed_loop: &UnicycleLoop,
    i0: usize,
    x: [f64; 3],
    level: impl Fn(usize, &[f64; 3]) -> f64,
    w: impl FnMut(usize, &[f64; 3]) -> [f64; 3],
    set: &AllowedSet<'_>,
    tset: &AllowedSet<'_>,
) -> McReport {
    let mut rep = McReport {
        samples: 1,
        ..Default::default()
    };
    let (mut esc, mut left, mut inside) = (false, false, false);
    let (xf, sat) = closed_loop.simulate_disturbed(i0, x, w, |i, x, saturated| {
        let l = level(i, x);
        rep.max_level = rep.max_level.max(l);
        esc |= l > 1.0 + 1e-6 || (saturated && inside);
        inside = l <= 1.0;
        left |= !set.contains_point([x[0], x[1]]);
        true
    });
    rep.saturated_steps = sat;
    rep.escapes = esc as usize;
    rep.left_allowed = left as usize;
    rep.missed_target = (!tset.contains_point([xf[0], xf[1]])) as usize;
    rep
}

/// The certified slices at the knots.
fn slices_of(traj: &Trajectory, lqr: &Tvlqr, knots: &[usize], rho: &[f64]) -> Vec<Slice> {
    knots
        .iter()
        .zip(rho)
        .map(|(&i, &r)| Slice {
            t: i as f64 * traj.dt,
            index: i,
            x0: traj.states[i].clone(),
            s: lqr.s[i].clone(),
            rho: r,
        })
        .collect()
}

/// A minimal funnel (problem (5)) and the invariant it induces (eq. (6)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinimalFunnel {
    /// The funnel (its inlet contains the given outlet).
    pub funnel: Funnel,
    /// Π̂_inv: the regions its slices touch.
    pub invariant: Vec<RegionIdx>,
    /// Σ of slice volumes at the knots.
    pub volume: f64,
}

/// Computes funnels on a map for a robot.
///
/// ```
/// use funnels::{FunnelBuilder, Settings, Start, Unicycle};
/// use workspace::{Map, RegionSet};
/// let map = Map::from_toml_str(r#"
/// regions = [
///   { name = "a", points = [[0, 0], [5, 0], [5, 5], [0, 5]] },
///   { name = "b", points = [[5, 0], [10, 0], [10, 5], [5, 5]] },
/// ]"#, "doc.toml").unwrap();
/// let robot = Unicycle::new(1.0, 1.0);
/// let settings = Settings { mc_samples: 200, ..Settings::default() };
/// let b = FunnelBuilder::new(&map, &robot, settings);
/// let f = b.build(&Start::Region(0), 1, &RegionSet::from_indices([0, 1])).unwrap();
/// assert_eq!(f.mc.escapes, 0);
/// assert!(map.allowed(&RegionSet::from_indices([1])).contains_ellipse(&f.outlet().xy_projection().unwrap()));
/// ```
pub struct FunnelBuilder<'a> {
    map: &'a Map,
    robot: Unicycle,
    settings: Settings,
    /// The infinite-horizon TVLQR cost-to-go of straight motion along heading 0.
    s_inf: DMatrix<f64>,
    /// The outlet level in use: `Settings::outlet_level`, raised to what the disturbance needs
    /// ([`FunnelBuilder::outlet_level`]).
    outlet_level: f64,
    /// The cross-track robust floor ρ* ([`robust_floor`]; 0 without disturbance).
    floor: f64,
}

struct Built {
    funnel: Funnel,
}

/// One candidate funnel being sized: its planned path, nominal, TVLQR, Lyapunov function,
/// knots, and the per-grid-point caps of geometry and saturation.
struct Sizing<'s> {
    p: &'s Planned,
    traj: &'s Trajectory,
    lqr: &'s Tvlqr,
    frame: &'s Lyapunov,
    knots: &'s [usize],
    caps: &'s [f64],
}

/// A candidate path with the start contract its inlet must cover and the entry window that
/// covers it.
struct Planned {
    candidate: Candidate,
    contract: Ellipsoid,
    window: EntryWindow,
    /// For a coverage funnel ([`Start::Pose`] with a goal): the goal's shape, taken as the
    /// terminal cost-to-go S(T) (LQR-trees: the Riccati equation starts from the cost-to-go
    /// of the slice it joins), with the outlet as large as the target and the goal leave room
    /// for rather than the small outlet level (the goal is a slice of the funnel joined, which
    /// no successor's contract needs to contain).
    fill: Option<DMatrix<f64>>,
}

impl<'a> FunnelBuilder<'a> {
    /// A builder.
    pub fn new(map: &'a Map, robot: &Unicycle, settings: Settings) -> Self {
        let (q, _, qf) = weights(&settings);
        // Riccati backward over a long straight run: S(0) is the stationary cost-to-go.
        let straight =
            Trajectory::from_segments(robot, &[0.0, 0.0, 0.0], &[(200.0, vec![0.0])], 0.05);
        let lqr = tvlqr(robot, &settings, &straight, &qf);
        let mut s_inf = lqr.s[0].clone();
        if !robot.has_speed_feedback() {
            // The along-track (timing) error is not controllable with v fixed: its cost-to-go
            // only grows with the horizon, so keep the terminal weight's along-track entry at
            // Q_f.
            for j in 1..3 {
                s_inf[(0, j)] = 0.0;
                s_inf[(j, 0)] = 0.0;
            }
            s_inf[(0, 0)] = settings.qf[0];
        }
        let floor = robust_floor(robot, &s_inf, &q, [settings.r, settings.r_speed]);
        let floors = if robot.has_speed_feedback() {
            OUTLET_FLOORS_SPEED_FEEDBACK
        } else {
            OUTLET_FLOORS
        };
        let outlet_level = settings.outlet_level.max(floors * floor);
        FunnelBuilder {
            map,
            robot: *robot,
            settings,
            s_inf,
            outlet_level,
            floor,
        }
    }

    /// The level of outlets {x̃ᵀS(T)x̃ ≤ ρ(T)} the backward pass starts from: the settings'
    /// `outlet_level`, or a multiple ([`OUTLET_FLOORS`], [`OUTLET_FLOORS_SPEED_FEEDBACK`]) of
    /// the smallest level a straight stationary funnel keeps against the disturbance
    /// ([`robust_floor`]) when that is larger.
    pub fn outlet_level(&self) -> f64 {
        self.outlet_level
    }

    /// The along-track entry of the terminal weight of a funnel of `duration` seconds: Q_f's,
    /// lowered under a disturbance so that the outlet's along-track half-length
    /// √(ρ(T)/S₁₁) covers the timing error the disturbance can add on the way (its rate is at
    /// most d_v: with v fixed the along-track error is not corrected), 1.5·d_v·T beyond the
    /// undisturbed half-length.
    fn along_track_weight(&self, duration: f64) -> f64 {
        if self.robot.has_speed_feedback() {
            return self.s_inf[(0, 0)];
        }
        let a = self.outlet_along_track(duration);
        self.settings.qf[0].min(self.outlet_level / (a * a))
    }

    /// The outlet's along-track half-length a_T for a funnel of `duration` (see
    /// [`FunnelBuilder::along_track_weight`]).
    fn outlet_along_track(&self, duration: f64) -> f64 {
        let a0 = (self.outlet_level / self.settings.qf[0]).sqrt();
        a0 + 1.5 * self.robot.disturbance.velocity * duration
    }

    /// The terminal weight at heading θ: the stationary cost-to-go of straight motion, rotated
    /// (so that S(T) matches the S(0) of a successor that starts straight: outlets and inlets
    /// of chained funnels have nearly the same shape).
    pub fn terminal_weight(&self, theta: f64) -> DMatrix<f64> {
        self.terminal_weight_along(theta, self.settings.qf[0])
    }

    /// [`FunnelBuilder::terminal_weight`] with the along-track entry `along`.
    fn terminal_weight_along(&self, theta: f64, along: f64) -> DMatrix<f64> {
        let (c, s) = (theta.cos(), theta.sin());
        let rot = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
        let mut b = self.s_inf.clone();
        b[(0, 0)] = along;
        let m = &rot * b * rot.transpose();
        (&m + m.transpose()) * 0.5
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// A fingerprint of the map, robot and settings (cache validity).
    pub fn fingerprint(&self) -> String {
        let text = format!(
            "{}|{}|{}|{}|{}",
            crate::verify::FORMAT_VERSION,
            env!("CARGO_PKG_VERSION"),
            self.map.to_toml_string(),
            serde_json::to_string(&self.robot).unwrap_or_default(),
            serde_json::to_string(&self.settings).unwrap_or_default()
        );
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x1000_0000_01b3);
        }
        format!("{h:016x}")
    }

    pub(crate) fn plan_options(&self) -> PlanOptions {
        let most = self.nominal_turn_limit() / self.robot.omega_max;
        let tf = self.settings.turn_fraction.min(most);
        let tight = self.settings.tight_turn_fraction.clamp(tf, 1.0).min(most);
        PlanOptions {
            radius: self.robot.v / (tf * self.robot.omega_max),
            tight_radius: self.robot.v / (tight * self.robot.omega_max),
            clearance: self.settings.clearance,
            end_clearance: self.settings.end_clearance.max(self.outlet_reach()),
            check_dt: 0.05,
            headings: self.settings.headings,
            points: self.settings.points,
        }
    }

    /// The largest turn rate of the nominal paths (rad/s): ω_max less the headroom the
    /// feedback needs under a disturbance ([`FunnelBuilder::turn_headroom`]); the settings'
    /// turn fractions apply below it.
    pub fn nominal_turn_limit(&self) -> f64 {
        (self.robot.omega_max - self.turn_headroom()).max(0.0)
    }

    /// The turn rate the feedback needs on top of the nominal's under a disturbance: on a
    /// straight stationary funnel at [`HEADROOM_LEVELS`] × the robust floor, the largest
    /// |K_ω ξ| = √(ρ K_ω S_∞⁻¹ K_ωᵀ) (K_ω = (S_∞)₃/r, the stationary turn gain). Nominal paths
    /// turn at most at ω_max minus it: on a tighter arc the saturation cap falls below the
    /// levels the disturbance needs and no funnel can be proved (0 without a disturbance).
    fn turn_headroom(&self) -> f64 {
        let Some(inv) = self.s_inf.clone().try_inverse() else {
            return 0.0;
        };
        let k = self.s_inf.row(2) / self.settings.r;
        let kk = (&k * inv * k.transpose())[(0, 0)];
        (HEADROOM_LEVELS * self.floor * kk.max(0.0)).sqrt()
    }

    /// How far the outlet {x̃ᵀS_∞x̃ ≤ outlet level} reaches from its center in the plane: the
    /// largest semi-axis of its xy projection, √(ρ λ_max((S_∞⁻¹)_xy)). Nominal paths end at
    /// least this deep inside their target (with the settings' `end_clearance` as a minimum),
    /// so that an outlet large enough for the disturbance fits there; without a disturbance it
    /// is below the minimum.
    fn outlet_reach(&self) -> f64 {
        let Some(inv) = self.s_inf.clone().try_inverse() else {
            return 0.0;
        };
        let xy = inv.fixed_view::<2, 2>(0, 0).into_owned();
        let lmax = xy.symmetric_eigenvalues().max();
        (self.outlet_level * lmax.max(0.0)).sqrt()
    }

    /// The map.
    pub fn map(&self) -> &'a Map {
        self.map
    }

    /// The robot model.
    pub fn robot(&self) -> &Unicycle {
        &self.robot
    }

    fn check_regions(&self, ids: impl IntoIterator<Item = usize>) -> Result<(), FunnelFailure> {
        let n = self.map.regions().len();
        for i in ids {
            if i >= n {
                return Err(FunnelFailure::UnknownRegion(i));
            }
        }
        Ok(())
    }

    /// The funnel for a transition into `target` staying in `allowed` (Π_inv; the target is
    /// added), with ρ(t) as large as can be certified, the outlet inside the target, every
    /// slice inside the allowed regions minus obstacles, and (for [`Start::Outlet`]) the inlet
    /// containing the predecessor's outlet. Checked by Monte Carlo before it is returned.
    /// Same as [`FunnelBuilder::build_to`] without a goal.
    pub fn build(
        &self,
        start: &Start,
        target: RegionIdx,
        allowed: &RegionSet,
    ) -> Result<Funnel, FunnelFailure> {
        self.build_to(start, None, target, allowed)
    }

    /// The start contract of a candidate: the predecessor's outlet, or a small ellipsoid
    /// {x̃ᵀQ_f x̃ ≤ outlet_level} about the candidate's start pose.
    fn start_contract(&self, start: &Start, pose: [f64; 3]) -> Ellipsoid {
        match start {
            Start::Outlet(e) => e.clone(),
            // Long enough along the track for a self-loop of up to REGION_LOOP seconds to
            // return into it under the disturbance.
            // A coverage funnel's start: the pose itself (a millimetre about it), which the
            // funnel must cover; no predecessor's outlet has to fit in it.
            Start::Pose(_) => Ellipsoid {
                center: pose.to_vec(),
                s: self.terminal_weight(pose[2]),
                rho: POSE_CONTRACT,
                angles: vec![2],
            },
            Start::Region(_) => Ellipsoid {
                center: pose.to_vec(),
                s: self.terminal_weight_along(pose[2], self.along_track_weight(REGION_LOOP)),
                rho: (0.25 * self.outlet_level).max(2.0 * self.floor),
                angles: vec![2],
            },
        }
    }

    /// Candidates from `start` into `target` inside `allowed`, each with its start contract and
    /// entry window: the path begins with the window's straight pre-roll through the
    /// contract's center, then goes to the fixed pose of `goal` when given; self-loops (start
    /// in `target`) return to their own contract's center; otherwise Dubins paths to sampled
    /// poses of the target.
    fn candidates_for(
        &self,
        start: &Start,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
    ) -> Result<Vec<Planned>, FunnelFailure> {
        let opt = self.plan_options();
        let (centers, self_loop) = match start {
            Start::Region(r) => {
                self.check_regions([*r])?;
                (plan::region_starts(self.map, *r, &opt), *r == target)
            }
            Start::Outlet(e) => {
                let c = &e.center;
                let r = self.map.region_containing([c[0], c[1]]);
                (vec![[c[0], c[1], c[2]]], r == Some(target))
            }
            Start::Pose(p) => (vec![*p], false),
        };
        let (v, dt) = (self.robot.v, self.settings.dt);
        // Per contract center: the contract, its window, and where planning starts.
        let entries: Vec<(Ellipsoid, EntryWindow, [f64; 3])> = centers
            .iter()
            .filter_map(|&p| {
                let contract = self.start_contract(start, p);
                let w = EntryWindow::new(&contract, v, dt)?;
                let from = w.end_pose();
                Some((contract, w, from))
            })
            .collect();
        let froms: Vec<[f64; 3]> = entries.iter().map(|e| e.2).collect();
        let mut cands = match (goal, self_loop) {
            (Some(g), _) => {
                let gp = [g.center[0], g.center[1], g.center[2]];
                plan::candidates_to(self.map, &self.robot, &froms, gp, target, allowed, &opt)
            }
            (None, true) => entries
                .iter()
                .flat_map(|(c, _, from)| {
                    let back = [c.center[0], c.center[1], c.center[2]];
                    plan::candidates_to(
                        self.map,
                        &self.robot,
                        &[*from],
                        back,
                        target,
                        allowed,
                        &opt,
                    )
                })
                .collect(),
            (None, false) => {
                plan::candidates(self.map, &self.robot, &froms, target, allowed, false, &opt)
            }
        };
        cands.sort_by(|a, b| b.score.total_cmp(&a.score));
        let planned: Vec<Planned> = cands
            .into_iter()
            .filter_map(|c| {
                let (contract, window, _) = entries.iter().find(|e| e.2 == c.start)?;
                let mut segments = vec![(window.duration(v), 0.0)];
                segments.extend(c.segments);
                Some(Planned {
                    candidate: Candidate {
                        start: window.start_pose(),
                        segments,
                        ..c
                    },
                    contract: contract.clone(),
                    window: window.clone(),
                    fill: match (start, goal) {
                        (Start::Pose(_), Some(g)) => Some(g.s.clone()),
                        _ => None,
                    },
                })
            })
            .collect();
        if planned.is_empty() {
            return Err(FunnelFailure::NoTrajectory {
                target,
                reason: format!(
                    "no Dubins path of radius {:.2}..{:.2} m with clearance {:.2} m (self-loop: {self_loop}, fixed end pose: {})",
                    opt.radius,
                    opt.tight_radius,
                    opt.clearance,
                    goal.is_some()
                ),
            });
        }
        Ok(planned)
    }

    /// The funnel for a transition into `target` staying in `allowed` (the target is added),
    /// with ρ(t) as large as can be certified backward from a small outlet: S(T) = Q_f and
    /// ρ(T) ≤ `outlet_level`, the outlet inside the target and, when `goal` is given, inside
    /// `goal` (the nominal path then ends at the goal's center: funnels that must compose into
    /// the same successors share their outlets). Every slice lies inside the allowed regions
    /// minus obstacles; the inlet contains the start contract (the predecessor's outlet, or a
    /// small ellipsoid about the start pose, see [`Funnel::inlet_contract`]); a self-loop
    /// returns to its start pose, so its outlet is inside its own inlet. Checked by Monte
    /// Carlo before it is returned.
    pub fn build_to(
        &self,
        start: &Start,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
    ) -> Result<Funnel, FunnelFailure> {
        let t0 = Instant::now();
        let mut allowed = allowed.clone();
        allowed.insert(target);
        self.check_regions(allowed.iter().chain([target]))?;
        let cands = self.candidates_for(start, goal, target, &allowed)?;
        let mut reason = String::new();
        let mut attempts = 0;
        // The smallest window shortfall, while every attempt failed only at the window.
        let mut shortfall: Option<f64> = None;
        let mut only_window = true;
        let mut sdps = SdpStats::default();
        // A coverage funnel tries one trajectory: another sampled state is cheaper than
        // insisting on this one.
        let tries = match start {
            Start::Pose(_) => 1,
            _ => self.settings.max_attempts,
        };
        for p in cands.iter().take(tries) {
            attempts += 1;
            // A self-loop from a region start returns into its own start contract.
            let goal = match (goal, start) {
                (None, Start::Region(r)) if *r == target => Some(&p.contract),
                (g, _) => g,
            };
            match self.verify_max(p, goal, target, &allowed, &mut sdps) {
                Ok(mut b) => {
                    b.funnel.sdp_count = sdps.count;
                    b.funnel.sdp_time = sdps.time;
                    if !b.funnel.mc.passed() {
                        return Err(FunnelFailure::MonteCarlo(b.funnel.mc));
                    }
                    b.funnel
                        .prove(self.map, &self.robot)
                        .map_err(FunnelFailure::Proof)?;
                    b.funnel.build_time = t0.elapsed().as_secs_f64();
                    return Ok(b.funnel);
                }
                Err(e) => {
                    match &e {
                        AttemptError::Window(r, _) => {
                            shortfall = Some(shortfall.map_or(*r, |s: f64| s.min(*r)));
                        }
                        AttemptError::Other(_) => only_window = false,
                    }
                    reason = e.reason();
                }
            }
        }
        match shortfall {
            Some(shortfall) if only_window => Err(FunnelFailure::EntryWindow {
                target,
                attempts,
                shortfall,
                reason,
            }),
            _ => Err(FunnelFailure::NotCertified {
                target,
                attempts,
                reason,
            }),
        }
    }

    /// The largest ρ with {(x ⊖ c)ᵀS(x ⊖ c) ≤ ρ} ⊆ `outer` (0 when even tiny levels are not).
    fn fit_level(center: &[f64], s: &DMatrix<f64>, outer: &Ellipsoid) -> f64 {
        let mk = |rho: f64| Ellipsoid {
            center: center.to_vec(),
            s: s.clone(),
            rho,
            angles: vec![2],
        };
        let (mut lo, mut hi) = (1e-12, 1e4);
        if !outer.contains_ellipsoid(&mk(lo)) {
            return 0.0;
        }
        if outer.contains_ellipsoid(&mk(hi)) {
            return hi;
        }
        for _ in 0..50 {
            let mid = (lo * hi).sqrt();
            if outer.contains_ellipsoid(&mk(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi / lo < 1.0 + 1e-4 {
                break;
            }
        }
        lo
    }

    /// Largest certifiable ρ at grid point i with the slice's xy-projection inside `set`
    /// (bisection on the exact ellipse-in-polygons test), ≤ `hi`.
    fn geo_cap(
        set: &AllowedSet<'_>,
        x0: &[f64],
        s: &DMatrix<f64>,
        hi: f64,
        sweep: (f64, f64),
    ) -> f64 {
        let fits = |rho: f64| crate::verify::slice_fits(set, x0, s, rho, sweep);
        if fits(hi) {
            return hi;
        }
        let (mut lo, mut up) = (hi * 1e-8, hi);
        if !fits(lo) {
            return 0.0;
        }
        for _ in 0..22 {
            let mid = (lo * up).sqrt();
            if fits(mid) {
                lo = mid;
            } else {
                up = mid;
            }
        }
        lo
    }

    fn knots_of(&self, traj: &Trajectory) -> Vec<usize> {
        crate::proof::knots_of(traj, (self.settings.knot_dt / traj.dt).round() as usize)
    }

    /// Per-grid-point caps: geometry (the slice swept over its cells in `set`, see
    /// [`crate::proof::swept_level`]), saturation on the adjacent cells, angular width; and the
    /// outlet's cap in the target.
    fn caps(
        &self,
        frame: &Lyapunov,
        traj: &Trajectory,
        s: &[DMatrix<f64>],
        set: &AllowedSet<'_>,
        tset: &AllowedSet<'_>,
    ) -> (Vec<f64>, f64) {
        let n = traj.len();
        let ma = self.settings.max_angle;
        let caps: Vec<f64> = (0..=n)
            .map(|i| {
                let ang = s[i]
                    .clone()
                    .try_inverse()
                    .map_or(0.0, |inv| ma * ma / inv[(2, 2)]);
                let c = frame.saturation_cap(i).min(ang);
                let sweep = crate::verify::sweep_at(&self.robot, traj, i);
                Self::geo_cap(set, &traj.states[i], &s[i], c, sweep)
            })
            .collect();
        let end = Self::geo_cap(tset, &traj.states[n], &s[n], caps[n], (0.0, 0.0));
        (caps, end)
    }

    /// A pass over `lyapunov` with the builder's tolerance.
    fn pass<'f>(&self, lyapunov: &'f Lyapunov, knots: &'f [usize], caps: &'f [f64]) -> Pass<'f> {
        Pass {
            lyapunov,
            knots,
            caps,
            floor: &[],
            rel_tol: self.settings.rho_tol,
            stats: SdpStats::default(),
        }
    }

    /// TVLQR along `traj` and the funnel's Lyapunov function and law from it at `knots`
    /// ([`crate::proof::lyapunov_data`]): (S and K at every grid point, the [`Lyapunov`]).
    /// TVLQR along `traj` from the terminal weight (or from `terminal`), and the funnel's
    /// Lyapunov function on `knots`.
    fn lyapunov_of(
        &self,
        traj: &Trajectory,
        knots: &[usize],
        terminal: Option<&DMatrix<f64>>,
    ) -> Option<(Tvlqr, Lyapunov)> {
        let qf = terminal.cloned().unwrap_or_else(|| {
            let along = self.along_track_weight(traj.duration());
            self.terminal_weight_along(traj.states[traj.len()][2], along)
        });
        let riccati = tvlqr(&self.robot, &self.settings, traj, &qf);
        let r_speed = self
            .robot
            .has_speed_feedback()
            .then_some(self.settings.r_speed);
        let (s, k) = crate::proof::lyapunov_data(traj, knots, &riccati.s, self.settings.r, r_speed);
        let lyap = Lyapunov::new(&self.robot, traj, &s, &k)?;
        Some((Tvlqr { s, k }, lyap))
    }

    fn verify_max(
        &self,
        p: &Planned,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        allowed: &RegionSet,
        sdps: &mut SdpStats,
    ) -> Result<Built, AttemptError> {
        let traj = p.candidate.trajectory(&self.robot, self.settings.dt);
        let knots = self.knots_of(&traj);
        let (lqr, lyap) = self
            .lyapunov_of(&traj, &knots, p.fill.as_ref())
            .ok_or_else(|| AttemptError::Other("a singular cost-to-go S".into()))?;
        let set = self.map.allowed(allowed);
        let tset = self.map.allowed(&RegionSet::from_indices([target]));
        let (caps, end) = self.caps(&lyap, &traj, &lqr.s, &set, &tset);
        let n = traj.len();
        let mut room = end;
        if let Some(g) = goal {
            room = room.min(Self::fit_level(&traj.states[n], &lqr.s[n], g));
        }
        if room <= 0.0 {
            return Err(AttemptError::Other(
                "the outlet does not fit in the target (or the goal)".into(),
            ));
        }
        let sizing = Sizing {
            p,
            traj: &traj,
            lqr: &lqr,
            frame: &lyap,
            knots: &knots,
            caps: &caps,
        };
        let (cert, slices) = match self.backward_levels(&sizing, room, sdps) {
            Ok(x) => x,
            // Under a disturbance: the smallest funnel out of the contract instead.
            Err(e) if !self.robot.disturbance.is_zero() => {
                self.forward_levels(&sizing, room, sdps).map_err(|_| e)?
            }
            Err(e) => return Err(e),
        };
        let funnel = self.assemble(
            traj,
            lqr,
            slices,
            cert.certificates,
            p,
            target,
            allowed,
            &set,
            &tset,
            true,
        );
        Ok(Built { funnel })
    }

    /// Ok when every grid point of the entry window has ρ ≥ the level that covers the start
    /// contract ([`EntryWindow::need`]): the contract lies in the union of the window's
    /// slices, so sequential composition holds with the executor's entry rule.
    fn window_covers(
        &self,
        window: &EntryWindow,
        traj: &Trajectory,
        lqr: &Tvlqr,
        slices: &[Slice],
    ) -> Result<(), AttemptError> {
        let (i, need, have) = self.window_shortfall(window, traj, lqr, slices);
        if need > have {
            return Err(AttemptError::Window(
                need / have,
                format!(
                    "not composable: the entry window needs ρ ≥ {need:.4} at t = {:.2} s, certified {have:.4}",
                    i as f64 * traj.dt
                ),
            ));
        }
        Ok(())
    }

    /// The grid point of the entry window with the largest need/ρ ratio: (index, need, ρ).
    fn window_shortfall(
        &self,
        window: &EntryWindow,
        traj: &Trajectory,
        lqr: &Tvlqr,
        slices: &[Slice],
    ) -> (usize, f64, f64) {
        let v = self.robot.v;
        (0..=window.steps(v, traj.dt).min(traj.len()))
            .map(|i| (i, window.need(&lqr.s[i], v, traj.dt), rho_interp(slices, i)))
            .max_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)))
            .expect("the window has index 0")
    }

    /// The largest funnel into an outlet along `traj`: the backward pass ([`Pass::backward`])
    /// from the outlet level, else (once) from 8× it or what the target (and the goal) leave
    /// room for (`room`); its entry window must cover the start contract.
    fn backward_levels(
        &self,
        c: &Sizing<'_>,
        room: f64,
        sdps: &mut SdpStats,
    ) -> Result<(Certified, Vec<Slice>), AttemptError> {
        let mut end = if c.p.fill.is_some() {
            room
        } else {
            room.min(self.outlet_level)
        };
        let mut pass = self.pass(c.frame, c.knots, c.caps);
        let cert = loop {
            match pass.backward(end) {
                Ok(cert) => break Ok(cert),
                Err(e) if end >= room.min(8.0 * self.outlet_level) => {
                    break Err(AttemptError::Other(format!(
                        "knot {} (t = {:.2} s): {}",
                        e.knot, e.t, e.reason
                    )));
                }
                Err(_) => end = room.min(8.0 * self.outlet_level),
            }
        };
        sdps.count += pass.stats.count;
        sdps.time += pass.stats.time;
        let cert = cert?;
        let slices = slices_of(c.traj, c.lqr, c.knots, &cert.rho);
        self.window_covers(&c.p.window, c.traj, c.lqr, &slices)?;
        Ok((cert, slices))
    }

    /// The smallest funnel out of the start contract along `traj` (the levels of problem (5)):
    /// ρ(0) the smallest level that covers the contract over the whole entry window, then the
    /// forward pass ([`Pass::forward`]), kept above the window's need; every slice within
    /// `caps` (geometry and saturation) and the outlet within `end` (the target, and the goal).
    /// Under a disturbance this is also the fallback of [`FunnelBuilder::build_to`] when the
    /// backward pass from the outlet level shrinks the funnel below the contract (a funnel
    /// cannot contract below the levels the disturbance sustains).
    fn forward_levels(
        &self,
        c: &Sizing<'_>,
        end: f64,
        sdps: &mut SdpStats,
    ) -> Result<(Certified, Vec<Slice>), String> {
        let Sizing {
            p,
            traj,
            lqr,
            frame,
            knots,
            caps,
        } = *c;
        let v = self.robot.v;
        let need: Vec<f64> = (0..=p.window.steps(v, traj.dt).min(traj.len()))
            .map(|i| p.window.need(&lqr.s[i], v, traj.dt))
            .collect();
        let rho0 = need.iter().copied().fold(0.0, f64::max);
        if rho0 > caps[0] {
            return Err(format!(
                "the start contract needs ρ(0) = {rho0:.4} > room {:.4}",
                caps[0]
            ));
        }
        let mut pass = self.pass(frame, knots, &[]);
        pass.floor = &need;
        // The forward pass keeps ρ above the window's need; start higher if it still falls
        // short.
        let mut start = rho0;
        let mut certified = Err(String::new());
        for _ in 0..4 {
            let cert = match pass.forward(start) {
                Ok(r) => r,
                Err(e) => {
                    certified = Err(format!("knot {} (t = {:.2} s): {}", e.knot, e.t, e.reason));
                    break;
                }
            };
            let slices = slices_of(traj, lqr, knots, &cert.rho);
            let (_, need, have) = self.window_shortfall(&p.window, traj, lqr, &slices);
            if need <= have {
                certified = Ok((cert, slices));
                break;
            }
            certified = Err(format!(
                "the entry window needs ρ ≥ {need:.4}, certified {have:.4}"
            ));
            start *= 1.02 * need / have;
        }
        sdps.count += pass.stats.count;
        sdps.time += pass.stats.time;
        let (cert, slices) = certified?;
        let n = traj.len();
        if let Some(i) = (0..=n).find(|&i| rho_interp(&slices, i) > caps[i]) {
            return Err(format!(
                "the slice at t = {:.2} s leaves the allowed set or saturates",
                i as f64 * traj.dt
            ));
        }
        if cert.rho[cert.rho.len() - 1] > end {
            return Err("the outlet does not fit in the target (or the goal)".into());
        }
        Ok((cert, slices))
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &self,
        traj: Trajectory,
        lqr: Tvlqr,
        slices: Vec<Slice>,
        certificates: Vec<IntervalCertificate>,
        p: &Planned,
        target: RegionIdx,
        allowed: &RegionSet,
        set: &AllowedSet<'_>,
        tset: &AllowedSet<'_>,
        with_mc: bool,
    ) -> Funnel {
        let mut f = Funnel {
            entry_steps: p.window.steps(self.robot.v, traj.dt).min(traj.len()),
            trajectory: traj,
            gains: lqr.k,
            s: lqr.s,
            knots: slices,
            sdp_count: 0,
            sdp_time: 0.0,
            build_time: 0.0,
            mc: McReport::default(),
            target,
            allowed: allowed.iter().collect(),
            inlet_contract: Some(p.contract.clone()),
            branches: Vec::new(),
            tree_contract: None,
            cover: Vec::new(),
            join: None,
            certificates,
        };
        if with_mc {
            f.mc = monte_carlo(
                &self.robot,
                &f,
                set,
                tset,
                self.settings.mc_samples,
                self.settings.seed,
                1.0,
            );
        }
        f
    }

    /// Problem (5): the smallest funnel whose inlet contains `outlet` (L_ij(T)), that ends in
    /// `target` (r_k) and stays in the free workspace W (Π_inv ignored). ρ(0) is the smallest
    /// level containing the outlet; ρ then grows as little as the certificate allows (forward
    /// pass); among candidate trajectories the one with the smallest Σ of slice volumes wins.
    /// Its Π̂_inv (eq. (6)) is the set of regions its slices touch. Infeasible (Err) when no
    /// candidate yields a funnel inside W ending in r_k.
    pub fn minimal_funnel(
        &self,
        outlet: &Ellipsoid,
        target: RegionIdx,
    ) -> Result<MinimalFunnel, FunnelFailure> {
        self.minimal_funnel_to(outlet, None, target, &self.map.all_regions())
    }

    /// Problem (5) with a fixed goal: as [`FunnelBuilder::minimal_funnel`], and the nominal path
    /// ends at `goal`'s center with the outlet inside `goal` (a self-loop without a goal
    /// returns into `outlet` itself, so it can be repeated). W is the union of the regions
    /// `workspace` (those of the abstraction: a funnel through a region the abstraction does
    /// not know could not be given an invariant) minus obstacles.
    pub fn minimal_funnel_to(
        &self,
        outlet: &Ellipsoid,
        goal: Option<&Ellipsoid>,
        target: RegionIdx,
        workspace: &RegionSet,
    ) -> Result<MinimalFunnel, FunnelFailure> {
        let t0 = Instant::now();
        self.check_regions(workspace.iter().chain([target]))?;
        let all = workspace.clone();
        let c = &outlet.center;
        let self_loop = self.map.region_containing([c[0], c[1]]) == Some(target);
        let goal = match goal {
            Some(g) => Some(g),
            None if self_loop => Some(outlet),
            None => None,
        };
        let start = Start::Outlet(outlet.clone());
        let cands = self.candidates_for(&start, goal, target, &all)?;
        let set = self.map.allowed(&all);
        let tset = self.map.allowed(&RegionSet::from_indices([target]));
        // Each candidate on its own (in parallel): its funnel and volume, or why not.
        let one = |p: &Planned| -> (Result<(f64, Funnel), String>, SdpStats) {
            let mut sdps = SdpStats::default();
            let traj = p.candidate.trajectory(&self.robot, self.settings.dt);
            let knots = self.knots_of(&traj);
            let Some((lqr, frame)) = self.lyapunov_of(&traj, &knots, None) else {
                return (Err("a singular cost-to-go S".into()), sdps);
            };
            let (caps, mut end) = self.caps(&frame, &traj, &lqr.s, &set, &tset);
            if let Some(g) = goal {
                let n = traj.len();
                end = end.min(Self::fit_level(&traj.states[n], &lqr.s[n], g));
            }
            let sizing = Sizing {
                p,
                traj: &traj,
                lqr: &lqr,
                frame: &frame,
                knots: &knots,
                caps: &caps,
            };
            let (cert, slices) = match self.forward_levels(&sizing, end, &mut sdps) {
                Ok(x) => x,
                Err(e) => return (Err(e), sdps),
            };
            let f = self.assemble(
                traj,
                lqr,
                slices,
                cert.certificates,
                p,
                target,
                &all,
                &set,
                &tset,
                false,
            );
            (Ok((f.volume_sum(), f)), sdps)
        };
        let tried: Vec<_> = cands
            .par_iter()
            .take(2 * self.settings.max_attempts)
            .map(one)
            .collect();
        let attempts = tried.len();
        let mut sdps = SdpStats::default();
        let mut best: Option<(f64, Funnel)> = None;
        let mut reason = String::new();
        for (r, st) in tried {
            sdps.count += st.count;
            sdps.time += st.time;
            match r {
                Ok((vol, f)) if best.as_ref().is_none_or(|b| vol < b.0) => best = Some((vol, f)),
                Ok(_) => {}
                Err(e) => reason = e,
            }
        }
        match best {
            None => Err(FunnelFailure::NotCertified {
                target,
                attempts,
                reason,
            }),
            Some((volume, mut funnel)) => {
                funnel.mc = funnel.monte_carlo(
                    self.map,
                    &self.robot,
                    self.settings.mc_samples,
                    self.settings.seed,
                    1.0,
                );
                if !funnel.mc.passed() {
                    return Err(FunnelFailure::MonteCarlo(funnel.mc));
                }
                funnel
                    .prove(self.map, &self.robot)
                    .map_err(FunnelFailure::Proof)?;
                funnel.sdp_count = sdps.count;
                funnel.sdp_time = sdps.time;
                funnel.build_time = t0.elapsed().as_secs_f64();
                let invariant = funnel.regions_touched(self.map).iter().collect();
                Ok(MinimalFunnel {
                    funnel,
                    invariant,
                    volume,
                })
            }
        }
    }

    /// Build several independent funnels in parallel (rayon).
    pub fn build_many(
        &self,
        jobs: &[(Start, RegionIdx, RegionSet)],
    ) -> Vec<Result<Funnel, FunnelFailure>> {
        jobs.par_iter()
            .map(|(s, t, a)| self.build(s, *t, a))
            .collect()
    }
}
