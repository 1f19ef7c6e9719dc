//! Probe: one corridor funnel under a disturbance (argument: d).
use funnels::{Disturbance, FunnelBuilder, Settings, Start, Unicycle};
use workspace::{Map, RegionSet};
fn main() {
    let d: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    let dw: f64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(d);
    let map = Map::from_toml_str(
        r#"
regions = [
  { name = "a", points = [[0, 0], [4, 0], [4, 5], [0, 5]] },
  { name = "b", points = [[4, 0], [8, 0], [8, 5], [4, 5]] },
  { name = "c", points = [[8, 0], [12, 0], [12, 5], [8, 5]] },
]"#,
        "c.toml",
    )
    .unwrap();
    let robot = Unicycle::new(1.0, 1.0).with_disturbance(Disturbance {
        velocity: d,
        turn_rate: dw,
    });
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            mc_samples: 400,
            ..Settings::default()
        },
    );
    println!("outlet level {}", b.outlet_level());
    match b.build(&Start::Region(1), 2, &RegionSet::from_indices([1, 2])) {
        Ok(f) => {
            println!("ok inlet {:.3e} mc {:?}", f.inlet_volume(), f.mc);
            for k in [1.0, 1.5, 2.0, 3.0, 5.0, 8.0] {
                let over = robot.with_disturbance(Disturbance {
                    velocity: k * d,
                    turn_rate: k * dw,
                });
                let mc = f.monte_carlo(&map, &over, 400, 7, 1.0);
                println!("x{k}: escapes {} max level {:.3}", mc.escapes, mc.max_level);
            }
        }
        Err(e) => println!("fail {e}"),
    }
}
