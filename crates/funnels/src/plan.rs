//! Nominal trajectories for the unicycle: Dubins curves between sampled poses, checked
//! against the allowed regions minus obstacles with a clearance margin (paper Sec. IV-A,
//! step 1). Self-loops are closed paths start → waypoint → start.

use crate::dynamics::{wrap_angle, Unicycle};
use crate::trajectory::Trajectory;
use dubins_paths::{DubinsPath, PathType, PosRot, SegmentType};
use std::f64::consts::PI;
use workspace::{AllowedSet, Map, RegionSet};

/// Distance from `p` to the boundary of the allowed set (its boundary segments, including
/// nearby obstacle edges); negative when `p` is not in the set. (A query the workspace crate
/// does not offer.)
pub fn clearance(set: &AllowedSet<'_>, p: [f64; 2]) -> f64 {
    if !set.contains_point(p) {
        return -1.0;
    }
    set.boundary_segments()
        .iter()
        .map(|&(a, b)| seg_dist(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    (qx * qx + qy * qy).sqrt()
}

/// Grid points of region `r` (minus obstacles) sorted by decreasing clearance *inside r*,
/// thinned so that kept points are at least `spread` apart; at most `count`.
pub fn deep_points(
    map: &Map,
    r: usize,
    step: f64,
    spread: f64,
    count: usize,
) -> Vec<([f64; 2], f64)> {
    let set = map.allowed(&RegionSet::from_indices([r]));
    let poly = &map.regions()[r].polygon;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in poly.exterior().coords() {
        x0 = x0.min(c.x);
        y0 = y0.min(c.y);
        x1 = x1.max(c.x);
        y1 = y1.max(c.y);
    }
    let mut pts = Vec::new();
    let mut y = y0 + step / 2.0;
    while y < y1 {
        let mut x = x0 + step / 2.0;
        while x < x1 {
            let c = clearance(&set, [x, y]);
            if c > 0.0 {
                pts.push(([x, y], c));
            }
            x += step;
        }
        y += step;
    }
    pts.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut kept: Vec<([f64; 2], f64)> = Vec::new();
    for p in pts {
        if kept.len() >= count {
            break;
        }
        if kept
            .iter()
            .all(|k| ((k.0[0] - p.0[0]).powi(2) + (k.0[1] - p.0[1]).powi(2)).sqrt() >= spread)
        {
            kept.push(p);
        }
    }
    kept
}

/// A candidate nominal path: piecewise-constant turn rates from a start pose.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Start pose (x, y, θ).
    pub start: [f64; 3],
    /// (duration, ω) pieces.
    pub segments: Vec<(f64, f64)>,
    /// Smallest clearance along the path (m).
    pub min_clearance: f64,
    /// Clearance of the end point inside the target (m).
    pub end_clearance: f64,
    /// Higher is better.
    pub score: f64,
}

impl Candidate {
    /// The trajectory on a grid of step ≤ `dt`.
    pub fn trajectory(&self, robot: &Unicycle, dt: f64) -> Trajectory {
        let segs: Vec<(f64, Vec<f64>)> = self.segments.iter().map(|&(d, w)| (d, vec![w])).collect();
        Trajectory::from_segments(robot, &self.start, &segs, dt)
    }
}

fn pieces(p: &DubinsPath, radius: f64, v: f64) -> Vec<(f64, f64)> {
    let types = p.path_type.to_segment_types();
    let mut out = Vec::new();
    for (i, t) in types.iter().enumerate() {
        let len = p.param[i] * radius;
        if len <= 1e-9 {
            continue;
        }
        let w = match t {
            SegmentType::L => v / radius,
            SegmentType::R => -v / radius,
            SegmentType::S => 0.0,
        };
        out.push((len / v, w));
    }
    out
}

/// Dubins path pieces (duration, ω) from `a` to `b` with turning radius `radius`.
pub fn dubins(a: [f64; 3], b: [f64; 3], radius: f64, v: f64) -> Option<Vec<(f64, f64)>> {
    let p = DubinsPath::shortest_from(
        PosRot::from_floats(a[0], a[1], a[2]),
        PosRot::from_floats(b[0], b[1], b[2]),
        radius,
    )
    .ok()?;
    Some(pieces(&p, radius, v))
}

/// Every Dubins word (LSL, LSR, RSL, RSR, RLR, LRL) that joins `a` to `b`, as pieces.
pub fn dubins_all(a: [f64; 3], b: [f64; 3], radius: f64, v: f64) -> Vec<Vec<(f64, f64)>> {
    PathType::ALL
        .iter()
        .filter_map(|&t| {
            DubinsPath::new(
                PosRot::from_floats(a[0], a[1], a[2]),
                PosRot::from_floats(b[0], b[1], b[2]),
                radius,
                t,
            )
            .ok()
        })
        .map(|p| pieces(&p, radius, v))
        .filter(|p| !p.is_empty())
        .collect()
}

/// Options of the trajectory search.
#[derive(Debug, Clone, Copy)]
pub struct PlanOptions {
    /// Turning radius of the nominal paths (m), > v/ω_max to leave turn rate for feedback.
    pub radius: f64,
    /// A tighter turning radius tried after `radius` (m), ≥ v/ω_max (equal to `radius`: none).
    pub tight_radius: f64,
    /// Clearance required along the path (m).
    pub clearance: f64,
    /// Clearance required at the end point inside the target (m).
    pub end_clearance: f64,
    /// Grid step of the path check (s).
    pub check_dt: f64,
    /// Number of headings tried at each sampled point.
    pub headings: usize,
    /// Number of sampled points per region.
    pub points: usize,
}

fn headings(k: usize) -> Vec<f64> {
    (0..k)
        .map(|i| wrap_angle(2.0 * PI * i as f64 / k as f64))
        .collect()
}

/// Check a path: sampled every `check_dt`, the clearance in `set` must stay ≥ `clear`;
/// returns the smallest clearance and the end pose.
fn check_path(
    robot: &Unicycle,
    set: &AllowedSet<'_>,
    start: [f64; 3],
    segs: &[(f64, f64)],
    clear: f64,
    check_dt: f64,
) -> Option<(f64, [f64; 3])> {
    let mut x = nalgebra::DVector::from_vec(start.to_vec());
    let mut minc = clearance(set, [x[0], x[1]]);
    if minc < clear {
        return None;
    }
    use crate::dynamics::Dynamics;
    for &(d, w) in segs {
        let n = (d / check_dt).ceil().max(1.0) as usize;
        let u = nalgebra::DVector::from_vec(vec![w]);
        for _ in 0..n {
            x = robot.step(&x, &u, d / n as f64);
            let c = clearance(set, [x[0], x[1]]);
            if c < clear {
                return None;
            }
            minc = minc.min(c);
        }
    }
    Some((minc, [x[0], x[1], x[2]]))
}

/// Candidate nominal paths from the given start poses into region `target`, inside `allowed`,
/// best first. When `target` is the start region (`self_loop`), the paths are closed:
/// start → waypoint → start. The turning radius `opt.radius` is tried first, then tighter
/// ones down to `opt.tight_radius` when it gives nothing.
pub fn candidates(
    map: &Map,
    robot: &Unicycle,
    starts: &[[f64; 3]],
    target: usize,
    allowed: &RegionSet,
    self_loop: bool,
    opt: &PlanOptions,
) -> Vec<Candidate> {
    let mut radii = vec![opt.radius];
    if opt.tight_radius < opt.radius - 1e-9 {
        radii.push(0.5 * (opt.radius + opt.tight_radius));
        radii.push(opt.tight_radius);
    }
    for r in radii {
        let c = candidates_at(map, robot, starts, target, allowed, self_loop, opt, r);
        if !c.is_empty() {
            return c;
        }
    }
    Vec::new()
}

/// Candidates for one turning radius: see [`candidates`].
#[allow(clippy::too_many_arguments)]
fn candidates_at(
    map: &Map,
    robot: &Unicycle,
    starts: &[[f64; 3]],
    target: usize,
    allowed: &RegionSet,
    self_loop: bool,
    opt: &PlanOptions,
    radius: f64,
) -> Vec<Candidate> {
    let set = map.allowed(allowed);
    let tset = map.allowed(&RegionSet::from_indices([target]));
    let mut out = Vec::new();
    let score = |minc: f64, endc: f64, dur: f64| minc.min(1.0) + endc.min(1.5) - 0.02 * dur;
    if self_loop {
        let mut ways: Vec<[f64; 2]> = Vec::new();
        for r in allowed.iter() {
            for (p, _) in deep_points(map, r, 0.25, 1.0, opt.points) {
                ways.push(p);
            }
        }
        for &s in starts {
            let endc = clearance(&tset, [s[0], s[1]]);
            // pure circles
            for w in [robot.v / radius, -robot.v / radius] {
                let segs = vec![(2.0 * PI * radius / robot.v, w)];
                if let Some((minc, _)) =
                    check_path(robot, &set, s, &segs, opt.clearance, opt.check_dt)
                {
                    out.push(Candidate {
                        start: s,
                        segments: segs.clone(),
                        min_clearance: minc,
                        end_clearance: endc,
                        score: score(minc, endc, 2.0 * PI * radius),
                    });
                }
            }
            for wp in &ways {
                for h in headings(opt.headings) {
                    let w = [wp[0], wp[1], h];
                    let (Some(a), Some(b)) =
                        (dubins(s, w, radius, robot.v), dubins(w, s, radius, robot.v))
                    else {
                        continue;
                    };
                    let segs: Vec<(f64, f64)> = a.into_iter().chain(b).collect();
                    if let Some((minc, _)) =
                        check_path(robot, &set, s, &segs, opt.clearance, opt.check_dt)
                    {
                        let dur: f64 = segs.iter().map(|x| x.0).sum();
                        out.push(Candidate {
                            start: s,
                            segments: segs,
                            min_clearance: minc,
                            end_clearance: endc,
                            score: score(minc, endc, dur),
                        });
                    }
                }
            }
        }
    } else {
        let goals = deep_points(map, target, 0.2, 0.6, opt.points);
        let free = map.free_space();
        let push = |s: [f64; 3], segs: Vec<(f64, f64)>, gc: f64, out: &mut Vec<Candidate>| {
            if let Some((minc, end)) =
                check_path(robot, &set, s, &segs, opt.clearance, opt.check_dt)
            {
                let dur: f64 = segs.iter().map(|x| x.0).sum();
                // The successors are not known yet: prefer ends with room to turn either way.
                let room = maneuver_room(&free, end, radius, opt.clearance);
                out.push(Candidate {
                    start: s,
                    segments: segs,
                    min_clearance: minc,
                    end_clearance: gc,
                    score: score(minc, gc, dur) + room,
                });
            }
        };
        let goal_poses: Vec<([f64; 3], f64)> = goals
            .iter()
            .filter(|(_, gc)| *gc >= opt.end_clearance)
            .flat_map(|&(g, gc)| {
                headings(opt.headings)
                    .into_iter()
                    .map(move |h| ([g[0], g[1], h], gc))
            })
            .collect();
        // Every Dubins word straight to the goal poses ...
        for &s in starts {
            for &(gp, gc) in &goal_poses {
                for segs in dubins_all(s, gp, radius, robot.v) {
                    push(s, segs, gc, &mut out);
                }
            }
        }
        // ... and, when none fits (winding corridors), two shortest words through a waypoint.
        if out.is_empty() {
            let ways: Vec<[f64; 2]> = allowed
                .iter()
                .flat_map(|r| deep_points(map, r, 0.25, 1.0, opt.points))
                .map(|(p, _)| p)
                .collect();
            for &s in starts {
                for wp in &ways {
                    for h in headings(opt.headings) {
                        let w = [wp[0], wp[1], h];
                        let Some(a) = dubins(s, w, radius, robot.v) else {
                            continue;
                        };
                        if check_path(robot, &set, s, &a, opt.clearance, opt.check_dt).is_none() {
                            continue;
                        }
                        for &(gp, gc) in &goal_poses {
                            if let Some(b) = dubins(w, gp, radius, robot.v) {
                                push(s, a.iter().copied().chain(b).collect(), gc, &mut out);
                            }
                        }
                    }
                }
            }
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out
}

/// How freely a robot can leave `pose`: for each of its two turning circles of `radius`, the
/// fraction of the circle (sampled every 15°) with clearance ≥ `clear` in `free`; 0..=2.
pub fn maneuver_room(free: &AllowedSet<'_>, pose: [f64; 3], radius: f64, clear: f64) -> f64 {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let mut room = 0.0;
    for side in [1.0, -1.0] {
        // Center of the turning circle: to the left (side 1) or right of the heading.
        let center = [pose[0] - side * radius * s, pose[1] + side * radius * c];
        let n = 24;
        let ok = (0..n)
            .filter(|&k| {
                let a = 2.0 * PI * k as f64 / n as f64;
                let p = [center[0] + radius * a.cos(), center[1] + radius * a.sin()];
                clearance(free, p) >= clear
            })
            .count();
        room += ok as f64 / n as f64;
    }
    room
}

/// Candidate nominal paths from the start poses to the fixed end pose `goal` (inside
/// `target`), inside `allowed`, best first: every Dubins word directly, and the shortest
/// words through waypoints (deep points of the allowed regions × headings); when a start equals
/// the goal (a self-loop back to the same pose) also the two full circles. Both turning radii
/// of `opt` are tried (the tighter one scores lower: less turn rate left for feedback).
pub fn candidates_to(
    map: &Map,
    robot: &Unicycle,
    starts: &[[f64; 3]],
    goal: [f64; 3],
    target: usize,
    allowed: &RegionSet,
    opt: &PlanOptions,
) -> Vec<Candidate> {
    let set = map.allowed(allowed);
    let tset = map.allowed(&RegionSet::from_indices([target]));
    let endc = clearance(&tset, [goal[0], goal[1]]);
    let mut out = Vec::new();
    if endc < 0.0 {
        return out;
    }
    let mut radii = vec![opt.radius];
    if opt.tight_radius < opt.radius - 1e-9 {
        radii.push(0.5 * (opt.radius + opt.tight_radius));
        radii.push(opt.tight_radius);
    }
    let mut ways: Vec<[f64; 2]> = Vec::new();
    for r in allowed.iter() {
        for (p, _) in deep_points(map, r, 0.25, 1.0, opt.points) {
            ways.push(p);
        }
    }
    let same = |a: [f64; 3], b: [f64; 3]| {
        (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-6 && wrap_angle(a[2] - b[2]).abs() < 1e-6
    };
    for (ri, &radius) in radii.iter().enumerate() {
        let penalty = 0.3 * ri as f64;
        let push = |s: [f64; 3], segs: Vec<(f64, f64)>, out: &mut Vec<Candidate>| {
            let dur: f64 = segs.iter().map(|x| x.0).sum();
            if dur <= 0.0 {
                return;
            }
            if let Some((minc, end)) =
                check_path(robot, &set, s, &segs, opt.clearance, opt.check_dt)
            {
                if (end[0] - goal[0]).hypot(end[1] - goal[1]) > 1e-3 {
                    return;
                }
                out.push(Candidate {
                    start: s,
                    segments: segs,
                    min_clearance: minc,
                    end_clearance: endc,
                    score: minc.min(1.0) - 0.02 * dur * robot.v - penalty,
                });
            }
        };
        for &s in starts {
            if same(s, goal) {
                for w in [robot.v / radius, -robot.v / radius] {
                    push(s, vec![(2.0 * PI * radius / robot.v, w)], &mut out);
                }
            } else {
                for segs in dubins_all(s, goal, radius, robot.v) {
                    push(s, segs, &mut out);
                }
            }
            for wp in &ways {
                for h in headings(opt.headings) {
                    let w = [wp[0], wp[1], h];
                    let (Some(a), Some(b)) = (
                        dubins(s, w, radius, robot.v),
                        dubins(w, goal, radius, robot.v),
                    ) else {
                        continue;
                    };
                    push(s, a.into_iter().chain(b).collect(), &mut out);
                }
            }
        }
        if !out.is_empty() {
            break;
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out
}

/// Start poses in region `r`: its deepest points × headings.
pub fn region_starts(map: &Map, r: usize, opt: &PlanOptions) -> Vec<[f64; 3]> {
    let mut v = Vec::new();
    for (p, _) in deep_points(map, r, 0.2, 0.6, opt.points.min(4)) {
        for h in headings(opt.headings) {
            v.push([p[0], p[1], h]);
        }
    }
    v
}
