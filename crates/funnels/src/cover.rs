//! Coverage funnels: LQR-trees (Tedrake, Manchester, Tobenkin and Roberts, IJRR 2010) grown on
//! a transition's funnel so that its inlets cover the states a robot may start from, not only
//! the neighbourhood of one nominal start pose.
//!
//! *Members.* A funnel's members ([`Funnel::members`]) are the funnel itself, its tree branches
//! ([`crate::tree`]) and its coverage funnels ([`Funnel::cover`]), in that order. A coverage
//! funnel is an ordinary verified funnel ([`FunnelBuilder::build_to`] from
//! [`Start::Pose`], with its own certificate, saturation and geometry checks, entry window and
//! Monte Carlo check) whose outlet lies inside the slice L_m(t_i) of an *earlier* member m at a
//! grid index i ([`Join`]).
//!
//! *Why the hand-over is sound.* Every slice of a funnel is forward invariant under the
//! funnel's law from its own time on: the certificate proves V̇ ≤ ρ̇ on {V = ρ(t)} at every time
//! of every knot interval for every disturbance within the bound ([`crate::proof`]). A robot
//! that ends a coverage funnel is in its outlet, hence in L_m(t_i) (exact S-lemma containment,
//! re-checked by [`Funnel::check_joins`]), and member m started at t_i takes it on to m's end.
//! Since a coverage funnel only joins earlier members, following the joins ends, after at most
//! as many hand-overs as there are members, in the funnel itself or a tree branch, whose outlets
//! compose with the successors as before (Definition 4.1). A state is *covered* by a funnel when
//! it lies in a slice of one of its members ([`Funnel::tree_entry`]): the executor starts that
//! member's clock there.
//!
//! *Growth* ([`FunnelBuilder::grow_cover`]). Given sampled states (the caller draws them from
//! the region's interior) and a second, validation draw, the uncovered states of the first are
//! taken in order; for each, the join targets are
//! the members' grid points ranked by the length of the Dubins path from the state and the size
//! of their slices, and the best one is tried. Batches are built in parallel, added in order,
//! and the covered flags updated, until the target fraction of the validation states is covered
//! (each funnel covers the state it starts from, so the first set would overstate it) or the
//! budget (funnels added, states tried) is spent. What is measured is a sampled fraction; what
//! is proved is each member's certificate and each join.

use crate::builder::{Funnel, FunnelBuilder, Start};
use crate::funnel::Ellipsoid;
use crate::plan;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use workspace::RegionSet;

/// Where a coverage funnel hands over: member `member` of its funnel ([`Funnel::members`]) at
/// grid index `index`, whose slice contains the coverage funnel's outlet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Join {
    /// The member (0: the funnel itself, then its branches, then its coverage funnels).
    pub member: usize,
    /// The grid index of that member's slice.
    pub index: usize,
}

/// How far coverage is grown ([`FunnelBuilder::grow_cover`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverBudget {
    /// Stop once this share of the samples is covered.
    pub fraction: f64,
    /// At most this many coverage funnels added.
    pub max_funnels: usize,
    /// At most this many sampled states tried.
    pub max_attempts: usize,
    /// Stop once a batch adds less than this share of the validation states per funnel it
    /// adds (0: never): the funnels left would buy little coverage.
    pub min_gain: f64,
}

/// What [`FunnelBuilder::grow_cover`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoverGrowth {
    /// Validation states (the share is measured on them).
    pub samples: usize,
    /// Validation states covered before growing.
    pub covered_before: usize,
    /// Validation states covered after.
    pub covered: usize,
    /// Coverage funnels added.
    pub added: usize,
    /// Sampled states tried (each gives one coverage funnel or none).
    pub attempts: usize,
    /// SDPs solved for the funnels added.
    pub sdps: usize,
    /// Wall time (s).
    pub seconds: f64,
    /// Why the last state tried without a funnel got none.
    pub last_failure: Option<String>,
}

impl CoverGrowth {
    /// The share of the validation states that `covered` of them make.
    pub fn share(&self, covered: usize) -> f64 {
        covered as f64 / self.samples.max(1) as f64
    }
}

/// Join targets are taken every this many seconds along a member.
const JOIN_SPACING: f64 = 0.5;
/// The shortest Dubins path (s) to a join target that is tried: room for the pre-roll's end and
/// a turn.
const MIN_JOIN: f64 = 1.0;
/// Join targets tried per sampled state.
const JOIN_TRIES: usize = 1;
/// Seconds of Dubins path a join target's slice is worth per e-fold of volume below the
/// largest slice of its member: a coverage funnel fills its goal, so a large join slice gives a
/// large funnel.
const JOIN_SIZE_WEIGHT: f64 = 2.0;
/// Coverage funnels built in parallel per batch: a fixed number, so that where growth stops
/// (the share and the gain are judged per batch) does not depend on the machine's threads.
const BATCH: usize = 4;
/// The goal of a coverage funnel is its join slice at this share of its level.
const JOIN_LEVEL: f64 = 0.9;

impl Funnel {
    /// The funnel, its tree branches, then its coverage funnels (module documentation).
    pub fn members(&self) -> impl Iterator<Item = &Funnel> {
        self.tree().chain(self.cover.iter())
    }

    /// Member `m` ([`Funnel::members`]), by index (the executor asks at every step).
    pub fn member(&self, m: usize) -> Option<&Funnel> {
        let branches = self.branches.len();
        match m {
            0 => Some(self),
            m if m <= branches => self.branches.get(m - 1),
            m => self.cover.get(m - 1 - branches),
        }
    }

    /// How many members the funnel has.
    pub fn member_count(&self) -> usize {
        1 + self.branches.len() + self.cover.len()
    }

    /// The same funnel as `other`, whatever coverage was grown on either (the same nominal,
    /// law and levels).
    pub fn same_funnel(&self, other: &Funnel) -> bool {
        self.trajectory == other.trajectory
            && self.knots == other.knots
            && self.gains == other.gains
            && self.branches == other.branches
    }

    /// The first coverage funnel with a slice containing `x`: (member, grid index).
    pub fn cover_entry(&self, x: &[f64]) -> Option<(usize, usize)> {
        let first = 1 + self.branches.len();
        self.cover
            .iter()
            .enumerate()
            .find_map(|(k, f)| f.takeover_index(x).map(|i| (first + k, i)))
    }

    /// Re-checks the joins of the coverage funnels without trusting them: each has a join into
    /// an earlier member, at a grid index of it, whose slice contains the coverage funnel's
    /// outlet (exact S-lemma test); coverage funnels have no branches or coverage of their
    /// own, and the funnel and its branches have no join.
    pub fn check_joins(&self) -> Result<(), String> {
        let nested = |b: &Funnel| b.join.is_some() || !b.cover.is_empty();
        if self.join.is_some() || self.branches.iter().any(nested) {
            return Err("a funnel or tree branch carries a join or nested coverage".into());
        }
        let first = 1 + self.branches.len();
        for (k, c) in self.cover.iter().enumerate() {
            let what = format!("coverage funnel {}", k + 1);
            if !c.branches.is_empty() || !c.cover.is_empty() {
                return Err(format!("{what} has branches or coverage of its own"));
            }
            let j = c.join.ok_or_else(|| format!("{what} has no join"))?;
            let m = (j.member < first + k)
                .then(|| self.member(j.member))
                .flatten()
                .ok_or_else(|| format!("{what} joins member {}, not an earlier one", j.member))?;
            if j.index > m.trajectory.len() {
                return Err(format!("{what} joins past the end of member {}", j.member));
            }
            if !m.slice_at(j.index).contains_ellipsoid(&c.outlet()) {
                return Err(format!(
                    "{what}: the outlet is not inside the slice of member {} at t = {:.2} s it joins",
                    j.member,
                    j.index as f64 * m.trajectory.dt
                ));
            }
        }
        Ok(())
    }

    /// The controller time from grid index `index` of member `m` to the end of the funnel,
    /// following the joins (None: no such member, or a join chain longer than the members).
    pub fn time_to_end(&self, m: usize, index: usize) -> Option<f64> {
        let mut f = self.member(m)?;
        let mut total = f.trajectory.duration() - index as f64 * f.trajectory.dt;
        for _ in 0..=self.member_count() {
            let Some(j) = f.join else {
                return Some(total);
            };
            f = self.member(j.member)?;
            total += f.trajectory.duration() - j.index as f64 * f.trajectory.dt;
        }
        None
    }

    /// `n` states drawn on the slices of the funnel's members, where `keep` holds: a grid
    /// point of some member, each equally likely, then a state uniform in its slice (θ wrapped
    /// to (−π, π]). The states a robot following the funnel may be in (the samples of a
    /// mid-flight switch's coverage). At most `50 n` draws: fewer states when `keep` rarely
    /// holds. Deterministic in `seed`.
    pub fn slice_states(
        &self,
        n: usize,
        seed: u64,
        keep: impl Fn(&[f64; 3]) -> bool,
    ) -> Vec<[f64; 3]> {
        let points: Vec<(&Funnel, usize)> = self
            .members()
            .flat_map(|f| (0..=f.trajectory.len()).map(move |i| (f, i)))
            .collect();
        let mut rng = crate::funnel::Rng::new(seed);
        let mut out = Vec::with_capacity(n);
        for _ in 0..50 * n {
            if out.len() >= n || points.is_empty() {
                break;
            }
            let k = ((rng.uniform() * points.len() as f64) as usize).min(points.len() - 1);
            let (f, i) = points[k];
            let x = f.slice_at(i).from_unit(&rng.in_ball(3));
            let x = [x[0], x[1], crate::dynamics::wrap_angle(x[2])];
            if keep(&x) {
                out.push(x);
            }
        }
        out
    }

    /// Where member `m`'s clock at `t` (s, from the member's own start; past its end the time
    /// runs on in the members it joins) lies: (member, its own time).
    pub fn locate(&self, m: usize, t: f64) -> Option<(usize, f64)> {
        let (mut m, mut t) = (m, t);
        for _ in 0..=self.member_count() {
            let f = self.member(m)?;
            let d = f.trajectory.duration();
            match f.join {
                Some(j) if t >= d - 1e-9 => {
                    let next = self.member(j.member)?;
                    t = t - d + j.index as f64 * next.trajectory.dt;
                    m = j.member;
                }
                _ => return Some((m, t)),
            }
        }
        None
    }
}

impl FunnelBuilder<'_> {
    /// Join targets for a coverage funnel from `pose`: (score, host, join), over every member
    /// of every host, best first; the score is the Dubins path's length (s) plus
    /// [`JOIN_SIZE_WEIGHT`] per e-fold of the slice's volume below its member's largest. Only
    /// grid points inside the host's allowed regions and before its outlet are targets.
    fn join_targets(&self, hosts: &[&Funnel], pose: [f64; 3]) -> Vec<(f64, usize, Join)> {
        let radius = self.plan_options().radius;
        let mut out = Vec::new();
        for (h, host) in hosts.iter().enumerate() {
            for (m, f) in host.members().enumerate() {
                let traj = &f.trajectory;
                let step = ((JOIN_SPACING / traj.dt).round() as usize).max(1);
                let largest = f
                    .knots
                    .iter()
                    .map(|k| f.slice_at(k.index).volume())
                    .fold(0.0, f64::max);
                for i in (f.entry_steps..traj.len()).step_by(step) {
                    let q = &traj.states[i];
                    let inside = self
                        .map()
                        .region_containing([q[0], q[1]])
                        .is_some_and(|r| host.allowed.contains(&r));
                    if !inside {
                        continue;
                    }
                    let Some(path) = plan::dubins(pose, [q[0], q[1], q[2]], radius, self.robot().v)
                    else {
                        continue;
                    };
                    let length: f64 = path.iter().map(|p| p.0).sum();
                    if length >= MIN_JOIN {
                        let smaller = (largest / f.slice_at(i).volume()).ln().max(0.0);
                        let score = length + JOIN_SIZE_WEIGHT * smaller;
                        out.push((
                            score,
                            h,
                            Join {
                                member: m,
                                index: i,
                            },
                        ));
                    }
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// A coverage funnel from `pose` into one of `hosts` (module documentation): the host and
    /// the funnel, with its join, or why the join targets tried give no verified funnel.
    pub fn cover_funnel(
        &self,
        hosts: &[&Funnel],
        pose: [f64; 3],
    ) -> Result<(usize, Funnel), String> {
        let mut why = "no join target: no grid point of the funnels lies a Dubins path away".into();
        for (_, h, j) in self.join_targets(hosts, pose).into_iter().take(JOIN_TRIES) {
            match self.join_funnel(hosts[h], pose, j) {
                Ok(f) => return Ok((h, f)),
                Err(e) => why = e,
            }
        }
        Err(why)
    }

    /// The coverage funnel from `pose` into the slice of `host` that `join` names.
    fn join_funnel(&self, host: &Funnel, pose: [f64; 3], join: Join) -> Result<Funnel, String> {
        let slice = host
            .member(join.member)
            .ok_or("no such member")?
            .slice_at(join.index);
        let goal = Ellipsoid {
            rho: JOIN_LEVEL * slice.rho,
            ..slice.clone()
        };
        let target = self
            .map()
            .region_containing([goal.center[0], goal.center[1]])
            .ok_or("the join point is in no region")?;
        let allowed = RegionSet::from_indices(host.allowed.iter().copied());
        let mut f = self
            .build_to(&Start::Pose(pose), Some(&goal), target, &allowed)
            .map_err(|e| e.to_string())?;
        if !slice.contains_ellipsoid(&f.outlet()) {
            return Err("the outlet is not inside the slice it joins".into());
        }
        f.join = Some(join);
        Ok(f)
    }

    /// Grows coverage funnels on `hosts` until `budget.fraction` of `validation` lies in a
    /// slice of some host's member, or the budget is spent (module documentation): funnels
    /// start from the uncovered `samples` in order, and the share is measured on the other
    /// set, since every funnel covers the sample it starts from. Deterministic: the batches
    /// are built in parallel and added in the samples' order. `progress` is called with
    /// (states tried, the budget of states) after every batch.
    pub fn grow_cover(
        &self,
        hosts: &mut [&mut Funnel],
        samples: &[[f64; 3]],
        validation: &[[f64; 3]],
        budget: &CoverBudget,
        progress: Option<&(dyn Fn(usize, usize) + Sync)>,
    ) -> CoverGrowth {
        let t0 = Instant::now();
        let cover = Covering::of(hosts.iter().map(|h| &**h));
        let mut covered = cover.flags(samples);
        let mut valid = cover.flags(validation);
        drop(cover);
        let mut tried = vec![false; samples.len()];
        let count = |c: &[bool]| c.iter().filter(|&&b| b).count();
        let mut g = CoverGrowth {
            samples: validation.len(),
            covered_before: count(&valid),
            ..CoverGrowth::default()
        };
        let batch = BATCH;
        loop {
            let fraction = count(&valid) as f64 / validation.len().max(1) as f64;
            if fraction >= budget.fraction
                || g.added >= budget.max_funnels
                || g.attempts >= budget.max_attempts
            {
                break;
            }
            let (valid_before, added_before) = (count(&valid), g.added);
            let room = batch.min(budget.max_attempts - g.attempts);
            let picks: Vec<usize> = (0..samples.len())
                .filter(|&k| !covered[k] && !tried[k])
                .take(room)
                .collect();
            if picks.is_empty() {
                break;
            }
            let view: Vec<&Funnel> = hosts.iter().map(|h| &**h).collect();
            let built: Vec<Result<(usize, Funnel), String>> = picks
                .par_iter()
                .map(|&k| self.cover_funnel(&view, samples[k]))
                .collect();
            for &k in &picks {
                tried[k] = true;
            }
            g.attempts += picks.len();
            if let Some(p) = progress {
                p(g.attempts, budget.max_attempts);
            }
            for result in built {
                let (h, f) = match result {
                    Ok(x) => x,
                    Err(e) => {
                        g.last_failure = Some(e);
                        continue;
                    }
                };
                if g.added >= budget.max_funnels {
                    break;
                }
                let boxed = Boxed::new(&f);
                mark(&mut covered, samples, &boxed);
                mark(&mut valid, validation, &boxed);
                g.sdps += f.sdp_count;
                g.added += 1;
                hosts[h].cover.push(f);
            }
            let added = g.added - added_before;
            let gain = (count(&valid) - valid_before) as f64 / validation.len().max(1) as f64;
            if added > 0 && gain < budget.min_gain * added as f64 {
                break;
            }
        }
        g.covered = count(&valid);
        g.seconds = t0.elapsed().as_secs_f64();
        g
    }
}

/// Sets the flag of every state of `xs` that lies in a slice of `f`.
fn mark(flags: &mut [bool], xs: &[[f64; 3]], f: &Boxed<'_>) {
    flags.par_iter_mut().zip(xs).for_each(|(c, x)| {
        *c = *c || f.covers(x);
    });
}

/// The members of some funnels with the (x, y) boxes of their slices: whether a state is
/// covered — lies in a slice of one of the members, so that [`Funnel::tree_entry`] enters one
/// of those funnels there — at the cost of two comparisons per member whose box misses it.
pub struct Covering<'f> {
    members: Vec<Boxed<'f>>,
}

impl<'f> Covering<'f> {
    /// The members of `funnels`.
    pub fn of(funnels: impl IntoIterator<Item = &'f Funnel>) -> Self {
        Covering {
            members: funnels
                .into_iter()
                .flat_map(|f| f.members())
                .map(Boxed::new)
                .collect(),
        }
    }

    /// Whether `x` lies in a slice of one of the members.
    pub fn covers(&self, x: &[f64; 3]) -> bool {
        self.members.iter().any(|m| m.covers(x))
    }

    /// [`Covering::covers`] for each of `xs` (in parallel).
    pub fn flags(&self, xs: &[[f64; 3]]) -> Vec<bool> {
        xs.par_iter().map(|x| self.covers(x)).collect()
    }
}

/// A funnel with the (x, y) box that holds all of its grid slices: most states are outside it,
/// and the box costs two comparisons where the slices cost a quadratic form each.
struct Boxed<'f> {
    funnel: &'f Funnel,
    /// x min, x max, y min, y max.
    bounds: [f64; 4],
}

impl<'f> Boxed<'f> {
    fn new(funnel: &'f Funnel) -> Self {
        let mut b = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for i in 0..=funnel.trajectory.len() {
            let e = funnel.slice_at(i);
            // The half-widths √(ρ (S⁻¹)_kk); a singular S bounds nothing.
            let Some(inv) = e.s.clone().try_inverse() else {
                b = [
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                ];
                break;
            };
            let (hx, hy) = ((e.rho * inv[(0, 0)]).sqrt(), (e.rho * inv[(1, 1)]).sqrt());
            b = [
                b[0].min(e.center[0] - hx),
                b[1].max(e.center[0] + hx),
                b[2].min(e.center[1] - hy),
                b[3].max(e.center[1] + hy),
            ];
        }
        Boxed { funnel, bounds: b }
    }

    /// Is `x` in a slice of the funnel ([`Funnel::takeover_index`])?
    fn covers(&self, x: &[f64; 3]) -> bool {
        let b = &self.bounds;
        let inside = (b[0]..=b[1]).contains(&x[0]) && (b[2]..=b[3]).contains(&x[1]);
        inside && self.funnel.takeover_index(x).is_some()
    }
}
