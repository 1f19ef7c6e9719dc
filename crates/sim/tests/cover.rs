//! Coverage funnels (`funnels::cover`, LQR-trees) as part of one atomic controller: a robot
//! that starts outside the funnel but inside a coverage funnel is entered there, follows the
//! coverage funnel to its outlet, is handed over to the slice it joins and follows the funnel
//! to the target, inside the funnel of the member it follows at every step; joins are
//! re-checked, not trusted.

use funnels::{Funnel, FunnelBuilder, Settings, Start, Unicycle};
use sim::executor::Command;
use sim::funnel::FunnelController;
use sim::plant::integrate;
use sim::run::AtomicController;
use workspace::{Map, RegionSet};

fn map() -> Map {
    Map::from_toml_str(
        r#"
regions = [
  { name = "a", points = [[0, 0], [6, 0], [6, 6], [0, 6]] },
  { name = "b", points = [[6, 0], [10, 0], [10, 6], [6, 6]] },
]"#,
        "cover.toml",
    )
    .unwrap()
}

/// Runs the controller in closed loop (no disturbance) from `x` entered at `t0`, asserting it
/// stays in the funnel it follows; returns the final state.
fn follow(c: &FunnelController<'_>, t0: f64, x: &[f64], dt: f64) -> Vec<f64> {
    let (mut t, mut y) = (t0, x.to_vec());
    while t + dt <= c.duration() + 1e-9 {
        let [v, omega] = c.command(t, &y);
        y = integrate([y[0], y[1], y[2]], Command { v, omega, dt }, [0.0; 3]).to_vec();
        t += dt;
        assert!(c.in_funnel(t, &y), "left the funnel at t = {t:.2} s");
    }
    y
}

#[test]
fn a_start_in_a_coverage_funnel_is_handed_over_at_its_join() {
    let map = map();
    let robot = Unicycle::new(0.5, 1.0);
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            mc_samples: 200,
            ..Settings::default()
        },
    );
    let allowed = RegionSet::from_indices([0, 1]);
    let mut host = b
        .build(&Start::Region(0), 1, &allowed)
        .unwrap_or_else(|e| panic!("{e}"));
    // Facing away from the target, in the middle of `a`: outside every slice of the funnel.
    let pose = [3.0, 3.0, std::f64::consts::PI];
    assert!(host.tree_entry(&pose).is_none());
    let (h, cover) = b
        .cover_funnel(&[&host], pose)
        .unwrap_or_else(|e| panic!("no coverage funnel from the middle of the room: {e}"));
    assert_eq!(h, 0);
    host.cover.push(cover);
    host.check_joins().unwrap();
    host.prove(&map, &robot).unwrap();

    let regions = (0..2).map(abstraction::RegionId::new).collect();
    let c = FunnelController::new(&host, robot, regions);
    let t0 = c.entry(&pose).expect("the pose is covered now");
    assert_eq!(c.active_branch(), 1);
    let own = host.cover[0].trajectory.duration();
    assert!(c.duration() > own, "the time runs on past the join");
    assert_eq!(Some(c.duration()), host.time_to_end(1, 0));
    let end = follow(&c, t0, &pose, host.trajectory.dt);
    assert!(map
        .allowed(&RegionSet::from_indices([1]))
        .contains_point([end[0], end[1]]));
    assert!(host.outlet().contains(&end), "ends in the funnel's outlet");

    // The states a robot following the funnel may be in (a switch's samples): in a slice of
    // some member, on both members, where the filter holds, the same for the same seed.
    let in_a = |x: &[f64; 3]| x[0] < 6.0;
    let states = host.slice_states(300, 11, in_a);
    assert_eq!(states.len(), 300);
    assert_eq!(states, host.slice_states(300, 11, in_a));
    let covering = funnels::Covering::of([&host]);
    assert!(covering.flags(&states).iter().all(|&c| c));
    assert!(states.iter().all(in_a));
    let own = funnels::Covering::of([&host.cover[0]]);
    let on_cover = own.flags(&states).iter().filter(|&&c| c).count();
    assert!(
        on_cover > 0 && on_cover < 300,
        "{on_cover} of 300 on the coverage funnel"
    );
    let mut bare = host.clone();
    bare.cover.clear();
    assert!(covering.covers(&pose) && !funnels::Covering::of([&bare]).covers(&pose));

    // Tampered joins are caught.
    let mut bad: Funnel = host.clone();
    bad.cover[0].join.as_mut().unwrap().member = 1;
    assert!(bad
        .check_joins()
        .unwrap_err()
        .contains("not an earlier one"));
    let mut bad = host.clone();
    let j = bad.cover[0].join.as_mut().unwrap();
    j.index = if j.index > 200 {
        0
    } else {
        host.trajectory.len()
    };
    assert!(bad.prove(&map, &robot).is_err());
    let mut bad = host.clone();
    bad.cover[0].join = None;
    assert!(bad.check_joins().unwrap_err().contains("no join"));
}
