//! A funnel tree (`funnels::tree`) as one atomic controller: the executor enters the branch
//! whose start contract contains the robot's state (sequential composition, Definition 4.1,
//! branch by branch) and follows that branch's law inside its funnel to its outlet.

use funnels::{Ellipsoid, FunnelBuilder, Settings, Start, Unicycle};
use sim::executor::Command;
use sim::funnel::FunnelController;
use sim::plant::integrate;
use sim::run::AtomicController;
use workspace::{Map, RegionSet};

#[test]
fn executor_follows_the_branch_it_entered() {
    let map = Map::from_toml_str(
        r#"
regions = [
  { name = "a", points = [[0, 0], [4, 0], [4, 5], [0, 5]] },
  { name = "b", points = [[4, 0], [8, 0], [8, 5], [4, 5]] },
  { name = "c", points = [[8, 0], [12, 0], [12, 5], [8, 5]] },
]"#,
        "corridor.toml",
    )
    .unwrap();
    let robot = Unicycle::new(1.0, 1.0);
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            mc_samples: 200,
            ..Settings::default()
        },
    );
    // Twice as wide across the direction of travel as an outlet: no single window covers it.
    let mut s = b.terminal_weight(0.0);
    for (i, j) in [(1, 1), (1, 2), (2, 1), (2, 2)] {
        s[(i, j)] /= 4.0;
    }
    let contract = Ellipsoid {
        center: vec![5.0, 2.5, 0.0],
        s,
        rho: 0.02,
        angles: vec![2],
    };
    let tree = b
        .build_tree_to(
            &Start::Outlet(contract.clone()),
            None,
            2,
            &RegionSet::from_indices([0, 1, 2]),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!tree.branches.is_empty());
    // The monitor's regions: the abstraction's, here in the map's order.
    let allowed = (0..3).map(abstraction::RegionId::new).collect();
    let c = FunnelController::new(&tree, robot, allowed);
    let mut rng = funnels::funnel::Rng::new(23);
    let mut seen = vec![false; tree.tree().count()];
    let target = map.allowed(&RegionSet::from_indices([2]));
    for n in 0..40 {
        let x = contract.from_unit(&rng.in_ball(3));
        let t0 = c.entry(&x).expect("every contract point enters a branch");
        let b = c.active_branch();
        seen[b] = true;
        let f = tree.tree().nth(b).unwrap();
        assert!(f.inlet_contract.as_ref().unwrap().contains(&x));
        assert!((c.duration() - f.trajectory.duration()).abs() < 1e-12);
        // Closed loop on the chosen branch: inside its funnel at every step, into the target.
        if n % 8 == 0 {
            let (mut t, mut y) = (t0, x.clone());
            let dt = f.trajectory.dt;
            while t + dt <= c.duration() {
                let [v, omega] = c.command(t, &y);
                let pose = integrate([y[0], y[1], y[2]], Command { v, omega, dt }, [0.0; 3]);
                y = pose.to_vec();
                t += dt;
                assert!(c.in_funnel(t, &y), "left branch {b} at t = {t:.2} s");
            }
            assert!(target.contains_point([y[0], y[1]]));
        }
    }
    assert!(
        seen.iter().filter(|&&s| s).count() >= 2,
        "one branch took every entry: {seen:?}"
    );
}
