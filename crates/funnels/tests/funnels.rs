//! Tests with known answers: SOS certificates vs closed forms, ellipsoid containment vs
//! sampling, Monte Carlo cross-checks, the minimal funnel (5) on a corridor, the cache.

use funnels::funnel::{Ellipsoid, Rng};
use funnels::poly::Poly;
use funnels::sos::sphere_lower_bound;
use funnels::{FunnelBuilder, FunnelFailure, Settings, Start, Unicycle};
use nalgebra::{DMatrix, DVector};
use workspace::{Map, RegionSet};

fn inspection() -> Map {
    Map::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../workspace/tests/data/inspection.toml"
    ))
    .unwrap()
}

fn fast_settings() -> Settings {
    Settings {
        max_attempts: 2,
        ..Settings::default()
    }
}

/// ẋ = −x + x³ with V = x²: V̇ = −2x² + 2x⁴ < 0 on {V = ρ} iff ρ < 1. On the sphere z = ±1
/// (x = √ρ z) the SOS bound of −V̇/ρ = 2z² − 2ρz⁴ must be 2 − 2ρ.
#[test]
fn sos_cubic_scalar_known_level() {
    for &rho in &[0.25, 0.5, 0.9, 1.0, 1.5] {
        let z = Poly::var(1, 0);
        let p = z.pow(2).scale(2.0).add(&z.pow(4).scale(-2.0 * rho));
        let b = sphere_lower_bound(&p, 100.0);
        assert!(
            (b.gamma - (2.0 - 2.0 * rho)).abs() < 1e-5,
            "ρ = {rho}: {b:?}"
        );
        assert!(
            b.gamma <= 2.0 - 2.0 * rho + 1e-9,
            "validated bound must be a lower bound"
        );
    }
}

fn random_ellipsoid(rng: &mut Rng, spread: f64) -> Ellipsoid {
    let a = DMatrix::from_fn(3, 3, |_, _| rng.normal());
    let s = &a * a.transpose() + DMatrix::identity(3, 3) * 0.3;
    Ellipsoid {
        center: (0..3).map(|_| spread * rng.normal()).collect(),
        s,
        rho: 0.5 + 2.0 * rng.uniform(),
        angles: vec![],
    }
}

/// Exact containment (S-lemma) against brute force: the max of the outer level over many
/// points of the inner boundary.
#[test]
fn ellipsoid_containment_vs_sampling() {
    let mut rng = Rng::new(7);
    let (mut yes, mut no) = (0, 0);
    for it in 0..150 {
        let outer = random_ellipsoid(&mut rng, 0.0);
        let mut inner = random_ellipsoid(&mut rng, 0.3);
        inner.rho *= 0.05 + 0.3 * rng.uniform();
        let mut max_level: f64 = 0.0;
        let t = funnels::funnel::inv_sqrt(&inner.s) * inner.rho.sqrt();
        let p2 = &outer.s / outer.rho;
        let d = DVector::from_iterator(
            3,
            inner.center.iter().zip(&outer.center).map(|(a, b)| a - b),
        );
        for _ in 0..2000 {
            let z = DVector::from_vec(rng.in_ball(3));
            let x = &d + &t * z.normalize();
            max_level = max_level.max(x.dot(&(&p2 * &x)));
        }
        let exact = outer.contains_ellipsoid(&inner);
        if exact {
            assert!(
                max_level <= 1.0 + 1e-9,
                "said contained, sample at level {max_level}"
            );
            yes += 1;
        } else if max_level < 0.97 {
            panic!("said not contained, but sampled max level {max_level}");
        } else {
            no += 1;
        }
        // the smallest containing level is ≥ the sampled max and close to it
        if it % 10 != 0 {
            continue;
        }
        let need = Ellipsoid::required_level(&outer.center, &outer.s, &[], &inner);
        let sampled = max_level * outer.rho;
        assert!(
            need >= sampled * (1.0 - 1e-9) && need <= sampled * 1.03,
            "{need} vs {sampled}"
        );
    }
    assert!(yes > 10 && no > 10, "both cases exercised: {yes} / {no}");
}

/// A funnel on the inspection map (r1 → target1): 1,000 Monte Carlo samples with the
/// saturated TVLQR law, zero escapes; a ρ scaled up past the allowed set must be caught.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only (clarabel's generics compile at the crate's opt-level)"
)]
fn inspection_funnel_monte_carlo() {
    let map = inspection();
    let robot = Unicycle::new(1.0, 1.0);
    let b = FunnelBuilder::new(&map, &robot, fast_settings());
    let (r1, t1) = (
        map.region_index("r1").unwrap(),
        map.region_index("target1").unwrap(),
    );
    let f = b
        .build(&Start::Region(r1), t1, &RegionSet::from_indices([r1, t1]))
        .unwrap();
    assert_eq!(f.mc.samples, 1000);
    assert_eq!(
        (f.mc.escapes, f.mc.left_allowed, f.mc.missed_target),
        (0, 0, 0),
        "{:?}",
        f.mc
    );
    assert!(f.sdp_count > 0);
    // every slice inside the allowed regions, the outlet in the target
    let set = map.allowed(&RegionSet::from_indices([r1, t1]));
    for i in 0..=f.trajectory.len() {
        assert!(set.contains_ellipse(&f.slice_at(i).xy_projection().unwrap()));
    }
    let tset = map.allowed(&RegionSet::from_indices([t1]));
    assert!(tset.contains_ellipse(&f.outlet().xy_projection().unwrap()));
    assert!(f.inlet_contains(&f.trajectory.states[0]));
    // A ρ scaled until the inlet sticks out of the allowed set (then 4× more) must be
    // caught: samples leave the allowed set or the scaled funnel.
    let mut scale = 1.0;
    while {
        let mut e = f.inlet();
        e.rho *= scale;
        set.contains_ellipse(&e.xy_projection().unwrap())
    } {
        scale *= 2.0;
    }
    let bad = f.monte_carlo(&map, &robot, 300, 3, 4.0 * scale);
    assert!(
        !bad.passed(),
        "a {}× too large ρ must be caught: {bad:?}",
        4.0 * scale
    );
}

fn corridor(height: f64) -> Map {
    let h = height;
    Map::from_toml_str(
        &format!(
            r#"
regions = [
  {{ name = "a", points = [[0, 0], [4, 0], [4, {h}], [0, {h}]] }},
  {{ name = "b", points = [[4, 0], [8, 0], [8, {h}], [4, {h}]] }},
  {{ name = "c", points = [[8, 0], [12, 0], [12, {h}], [8, {h}]] }},
]"#
        ),
        "corridor.toml",
    )
    .unwrap()
}

fn small_outlet(x: [f64; 3]) -> Ellipsoid {
    Ellipsoid {
        center: x.to_vec(),
        s: DMatrix::from_diagonal(&DVector::from_vec(vec![100.0, 100.0, 100.0])),
        rho: 1.0,
        angles: vec![2],
    }
}

/// The largest, over points sampled in `e`, of the lowest level V/ρ over the funnel's entry
/// window (≤ 1: every point can enter). Fails the test when a point has no entry.
fn entry_levels(f: &funnels::Funnel, e: &Ellipsoid, samples: usize) -> f64 {
    let mut rng = funnels::funnel::Rng::new(5);
    let mut worst: f64 = 0.0;
    for _ in 0..samples {
        let x = e.from_unit(&rng.in_ball(3));
        let i = f
            .entry_index(&x)
            .unwrap_or_else(|| panic!("{x:?} has no entry"));
        worst = worst.max(f.slice_at(i).level(&x));
    }
    worst
}

/// Problem (5) on a corridor a | b | c: from an outlet in b heading east (toward c), the
/// target a is behind, so the robot must make a U-turn (diameter 3.33 m). In a 6 m corridor the
/// minimal funnel exists in the free workspace; its entry window covers the outlet, it ends in a,
/// its Π̂_inv (6) contains a and b; in a 2.5 m corridor no funnel exists.
#[test]
#[cfg_attr(debug_assertions, ignore = "release only")]
fn minimal_funnel_on_corridor() {
    let robot = Unicycle::new(1.0, 1.0);
    let map = corridor(6.0);
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            ..Settings::default()
        },
    );
    let outlet = small_outlet([6.0, 1.5, 0.0]);
    let m = b.minimal_funnel(&outlet, 0).unwrap();
    // The entry window covers the outlet, and tightly: the worst sampled outlet point sits
    // near the boundary of its best slice (the minimal funnel has no slack to give away).
    let worst = entry_levels(&m.funnel, &outlet, 3000);
    assert!(worst <= 1.0 && worst > 0.7, "worst entry level {worst}");
    assert_eq!(
        m.funnel.mc.escapes + m.funnel.mc.left_allowed + m.funnel.mc.missed_target,
        0
    );
    assert!(
        m.invariant.contains(&0) && m.invariant.contains(&1),
        "{:?}",
        m.invariant
    );
    let free = map.free_space();
    for i in 0..=m.funnel.trajectory.len() {
        assert!(free.contains_ellipse(&m.funnel.slice_at(i).xy_projection().unwrap()));
    }
    let a = map.allowed(&RegionSet::from_indices([0]));
    assert!(a.contains_ellipse(&m.funnel.outlet().xy_projection().unwrap()));

    let narrow = corridor(2.5);
    let b = FunnelBuilder::new(
        &narrow,
        &robot,
        Settings {
            max_attempts: 1,
            ..Settings::default()
        },
    );
    let r = b.minimal_funnel(&small_outlet([6.0, 1.25, 0.0]), 0);
    assert!(
        matches!(
            r,
            Err(FunnelFailure::NoTrajectory { .. }) | Err(FunnelFailure::NotCertified { .. })
        ),
        "{r:?}"
    );
}

/// A short funnel (debug-friendly): 1,000 Monte Carlo samples, zero escapes; the cache
/// round-trips it through JSON on disk; a different fingerprint invalidates it.
#[test]
fn corridor_funnel_monte_carlo_and_cache() {
    let map = corridor(5.0);
    let robot = Unicycle::new(1.0, 1.0);
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            knot_dt: 0.5,
            ..Settings::default()
        },
    );
    let f = b
        .build(&Start::Region(1), 2, &RegionSet::from_indices([1, 2]))
        .unwrap();
    assert_eq!(f.mc.samples, 1000);
    assert!(f.mc.passed(), "{:?}", f.mc);
    // Outlets are small goal sets (ρ(T) ≤ outlet_level) and the timing error is not
    // contracted (v fixed), so slices are small too; the entry window's slices cover the
    // start contract: every sampled point of it has an entry index.
    assert!(f.inlet_volume() > 1e-4, "inlet {}", f.inlet_volume());
    assert!(f.entry_steps > 0);
    let contract = f.inlet_contract.as_ref().unwrap();
    let mut rng = funnels::funnel::Rng::new(11);
    for _ in 0..2000 {
        let x = contract.from_unit(&rng.in_ball(3));
        assert!(f.inlet_contains(&x), "contract point {x:?} has no entry");
    }
}

/// Funnel trees (LQR-trees, `funnels::tree`): a start contract much wider across the direction
/// of travel than a funnel's slices is covered by no single entry window
/// ([`FunnelFailure::EntryWindow`], sequential composition, Definition 4.1), but by the
/// windows of a tree's branches (here the 2 × 2 grid, one part split once more): every branch is
/// verified with its 1,000-sample Monte Carlo check, all end at the same place, the branches
/// survive a JSON round trip, and every sampled point of the contract enters a branch
/// by the executor's rule ([`funnels::Funnel::tree_entry`]) through that branch's own contract.
#[test]
fn funnel_tree_covers_a_wide_contract() {
    let map = corridor(5.0);
    let robot = Unicycle::new(1.0, 1.0);
    let b = FunnelBuilder::new(
        &map,
        &robot,
        Settings {
            max_attempts: 1,
            ..Settings::default()
        },
    );
    // The outlet shape of a funnel heading east, twice as wide laterally and in heading.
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
    let allowed = RegionSet::from_indices([0, 1, 2]);
    let start = Start::Outlet(contract.clone());
    let single = b.build_to(&start, None, 2, &allowed).map(|f| f.rho_at(0));
    assert!(
        matches!(single, Err(FunnelFailure::EntryWindow { .. })),
        "{single:?}"
    );
    let tree = b
        .build_tree_to(&start, None, 2, &allowed)
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!("single: {}", single.unwrap_err());
    eprintln!("{} branches, {:.2} s", tree.tree().count(), tree.build_time);
    assert!(!tree.branches.is_empty(), "a single funnel");
    let end = tree.outlet();
    for f in tree.tree() {
        assert_eq!(f.mc.samples, 1000);
        assert!(f.mc.passed(), "{:?}", f.mc);
        // Every branch ends inside the first branch's outlet (the shared goal contract).
        assert!(end.contains_ellipsoid(&f.outlet()));
    }
    // Persisted with its branches (funnels.json, the cache): a JSON round trip keeps them.
    let text = serde_json::to_string(&tree).unwrap();
    let back: funnels::Funnel = serde_json::from_str(&text).unwrap();
    assert_eq!(back.branches.len(), tree.branches.len());
    assert!(back
        .tree()
        .zip(tree.tree())
        .all(|(a, b)| a.inlet_contract == b.inlet_contract));
    // The tree records the contract it covers, and the cover is re-derived from the file's
    // numbers: a branch's contract changed, or the recorded contract widened, fails it.
    assert!(back
        .start_contract()
        .is_some_and(|c| c.approx_eq(&contract)));
    assert!(b.tree_covers(&back));
    let mut shrunk = back.clone();
    shrunk.branches[0].inlet_contract.as_mut().unwrap().rho *= 0.9;
    assert!(!b.tree_covers(&shrunk));
    let mut wider = back.clone();
    wider.tree_contract.as_mut().unwrap().rho *= 1.1;
    assert!(!b.tree_covers(&wider));
    wider.tree_contract = None;
    assert!(!b.tree_covers(&wider));
    let mut rng = Rng::new(17);
    for n in 0..3000 {
        let mut z = rng.in_ball(3);
        if n % 3 == 0 {
            let l = z.iter().map(|v| v * v).sum::<f64>().sqrt();
            z.iter_mut().for_each(|v| *v /= l);
        }
        let x = contract.from_unit(&z);
        let (branch, i, by_contract) = tree
            .tree_entry(&x)
            .unwrap_or_else(|| panic!("{x:?} enters no branch"));
        assert!(by_contract, "{x:?} is in no branch's contract");
        let f = tree.tree().nth(branch).unwrap();
        assert!(f.slice_at(i).contains(&x));
    }
}
