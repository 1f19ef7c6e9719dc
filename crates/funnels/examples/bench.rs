//! Funnels of the inspection task: time per funnel and per SDP, inlet volumes, MC escapes.
//! `cargo run --release -p funnels --example bench [MAP.toml]`
use funnels::{FunnelBuilder, Settings, Start, Unicycle};
use std::time::Instant;
use workspace::{Map, RegionSet};

fn main() {
    std::env::set_var("OPENBLAS_NUM_THREADS", "1");
    let path = std::env::args()
        .nth(1)
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../workspace/tests/data/inspection.toml"
            )
            .into()
        });
    let map = Map::from_file(&path).expect("map");
    let robot = Unicycle::new(1.0, 1.0);
    let b = FunnelBuilder::new(&map, &robot, Settings::default());
    let chain = [
        "r1", "target1", "r12", "target2", "r23", "target3", "r34", "target4",
    ];
    let idx: Vec<usize> = chain.iter().map(|n| map.region_index(n).unwrap()).collect();
    let mut jobs = Vec::new();
    for w in idx.windows(2) {
        jobs.push((
            Start::Region(w[0]),
            w[1],
            RegionSet::from_indices([w[0], w[1]]),
        ));
        jobs.push((
            Start::Region(w[1]),
            w[0],
            RegionSet::from_indices([w[0], w[1]]),
        ));
    }
    // self-loops ("stay in r_i"): closed paths inside r_i and its neighbours; and T2 alone,
    // which must fail (the paper: T2 is too small to turn in)
    for &i in &idx {
        let mut inv = RegionSet::from_indices([i]);
        for &n in map.neighbors(i) {
            inv.insert(n);
        }
        jobs.push((Start::Region(i), i, inv));
    }
    let t2 = map.region_index("target2").unwrap();
    jobs.push((Start::Region(t2), t2, RegionSet::from_indices([t2])));
    if let Some(n) = std::env::args().nth(2) {
        jobs.truncate(n.parse().unwrap());
    }
    let t0 = Instant::now();
    let res = b.build_many(&jobs);
    let wall = t0.elapsed().as_secs_f64();
    let (mut ok, mut sdps, mut sdp_t, mut esc) = (0, 0, 0.0, 0);
    let names = map.region_names();
    for ((s, t, _), r) in jobs.iter().zip(&res) {
        let from = match s {
            Start::Region(r) => names[*r],
            Start::Outlet(_) => "outlet",
            Start::Pose(_) => "pose",
        };
        match r {
            Ok(f) => {
                ok += 1;
                sdps += f.sdp_count;
                sdp_t += f.sdp_time;
                esc += f.mc.escapes + f.mc.left_allowed + f.mc.missed_target;
                println!(
                    "{from:>8} -> {:<8} ok  T = {:5.2} s  knots {:2}  SDPs {:4} ({:5.1} ms each)  build {:5.2} s  inlet {:.4} m²·rad  outlet {:.4}  MC {}/{} esc, max V/ρ {:.3}",
                    names[*t],
                    f.trajectory.duration(),
                    f.knots.len(),
                    f.sdp_count,
                    1e3 * f.sdp_time / f.sdp_count.max(1) as f64,
                    f.build_time,
                    f.inlet_volume(),
                    f.outlet().volume(),
                    f.mc.escapes + f.mc.left_allowed + f.mc.missed_target,
                    f.mc.samples,
                    f.mc.max_level
                );
                let t = Instant::now();
                let proof = f.prove(&map, &robot);
                println!(
                    "           re-proved in {:.3} s: {:?}",
                    t.elapsed().as_secs_f64(),
                    proof
                );
            }
            Err(e) => println!("{from:>8} -> {:<8} FAIL {e}", names[*t]),
        }
    }
    println!(
        "{} funnels ({ok} ok) in {wall:.2} s wall on {} threads; {sdps} SDPs, {:.2} ms per SDP; MC escapes {esc}",
        jobs.len(),
        rayon::current_num_threads(),
        1e3 * sdp_t / sdps.max(1) as f64
    );
}
