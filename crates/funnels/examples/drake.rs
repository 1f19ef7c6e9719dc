//! The funnel benchmark against Drake (issue 16, `shared/DESIGN.md`): unicycle v = 1 m/s,
//! |ω| ≤ 1 rad/s; path 2 m straight, a 90° left arc of radius 1.5 m, 1.6 m straight; outlet
//! {x̃ᵀ10I x̃ ≤ 1}. Drake 1.51 (Clarabel, TVLQR Q = I, R = 0.1, Q_f = 10I, 20 knots, sound
//! variant: saturation capped, both interval ends): 6.97 s, inlet 7.27e-4 m²·rad.
//!
//! Here: the continuous-time proof of `funnels::proof` (every t of every interval, not only
//! knot ends), no input saturation anywhere on the funnel, each funnel re-proved and checked
//! by 1,000 Monte Carlo samples. One row per design (R, knot spacing), median of `RUNS` runs.
//!
//! `cargo run --release -p funnels --example drake`

use funnels::funnel::{McReport, SdpStats, Slice};
use funnels::pass::Pass;
use funnels::proof::{knots_of, lyapunov_data, Lyapunov};
use funnels::trajectory::{Trajectory, Tvlqr};
use funnels::{Funnel, Unicycle};
use nalgebra::DMatrix;
use std::time::Instant;
use workspace::Map;

const DRAKE_INLET: f64 = 7.27e-4;
const DRAKE_TIME: f64 = 6.97;
const RUNS: usize = 3;

/// The funnel along Drake's path for TVLQR weights (Q = I, R, Q_f = 10I) and knot spacing.
fn funnel(robot: &Unicycle, r: f64, knot_dt: f64) -> Result<(Funnel, usize), String> {
    let w = robot.v / 1.5;
    let arc = std::f64::consts::FRAC_PI_2 / w;
    let traj = Trajectory::from_segments(
        robot,
        &[0.0, 0.0, 0.0],
        &[(2.0, vec![0.0]), (arc, vec![w]), (1.6, vec![0.0])],
        0.01,
    );
    let q = DMatrix::identity(3, 3);
    let rm = DMatrix::from_element(1, 1, r);
    let qf = DMatrix::identity(3, 3) * 10.0;
    let riccati = Tvlqr::solve(robot, &traj, &q, &rm, &qf);
    let knots = knots_of(&traj, (knot_dt / traj.dt).round() as usize);
    let (s, k) = lyapunov_data(&traj, &knots, &riccati.s, r, None);
    let lyap = Lyapunov::new(robot, &traj, &s, &k).ok_or("singular S")?;
    let caps: Vec<f64> = (0..=traj.len()).map(|i| lyap.saturation_cap(i)).collect();
    let mut pass = Pass {
        lyapunov: &lyap,
        knots: &knots,
        caps: &caps,
        floor: &[],
        rel_tol: 0.03,
        stats: SdpStats::default(),
    };
    let cert = pass.backward(1.0).map_err(|e| e.reason)?;
    let slices = knots
        .iter()
        .zip(&cert.rho)
        .map(|(&i, &rho)| Slice {
            t: i as f64 * traj.dt,
            index: i,
            x0: traj.states[i].clone(),
            s: s[i].clone(),
            rho,
        })
        .collect();
    let f = Funnel {
        trajectory: traj,
        gains: k,
        s,
        knots: slices,
        sdp_count: pass.stats.count,
        sdp_time: pass.stats.time,
        build_time: 0.0,
        mc: McReport::default(),
        target: 0,
        allowed: vec![0],
        inlet_contract: None,
        tree_contract: None,
        cover: Vec::new(),
        join: None,
        entry_steps: 0,
        branches: Vec::new(),
        certificates: cert.certificates,
    };
    Ok((f, pass.stats.count))
}

fn main() {
    std::env::set_var("OPENBLAS_NUM_THREADS", "1");
    let robot = Unicycle::new(1.0, 1.0);
    // Free space around the path: only the dynamics, the input bound and the outlet bind.
    let map = Map::from_toml_str(
        r#"regions = [{ name = "free", points = [[-50, -50], [50, -50], [50, 50], [-50, 50]] }]"#,
        "free.toml",
    )
    .expect("map");
    println!("Drake (sound, 20 knots, R = 0.1): inlet {DRAKE_INLET:.2e} m²·rad in {DRAKE_TIME} s");
    println!("design            | inlet (m²·rad) | ×Drake | time (s) | SDPs | intervals | re-proof | MC escapes / samples");
    for &(r, knot_dt) in &[
        (0.1, 0.3),
        (2.0, 0.5),
        (5.0, 0.5),
        (10.0, 0.5),
        (20.0, 0.5),
        (50.0, 0.5),
    ] {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..RUNS {
            let t0 = Instant::now();
            let res = funnel(&robot, r, knot_dt);
            times.push(t0.elapsed().as_secs_f64());
            last = Some(res);
        }
        times.sort_by(f64::total_cmp);
        let name = format!("R = {r}, knots {knot_dt} s");
        match last.expect("runs") {
            Err(e) => println!("{name:<17} | failed: {e}"),
            Ok((f, sdps)) => {
                let proof = f.prove(&map, &robot);
                let mc = f.monte_carlo(&map, &robot, 1000, 1, 1.0);
                let inlet = f.inlet_volume();
                println!(
                    "{name:<17} | {inlet:.3e}      | {:>6.1} | {:>8.3} | {sdps:>4} | {:>9} | {:<8} | {} / {}",
                    inlet / DRAKE_INLET,
                    times[RUNS / 2],
                    f.certificates.len(),
                    if proof.is_ok() { "ok" } else { "FAILED" },
                    mc.escapes,
                    mc.samples
                );
            }
        }
    }
}
