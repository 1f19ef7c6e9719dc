//! The continuous-time, robust proof of funnels (`funnels::proof`): re-checking a funnel from
//! its own numbers catches every tampering; the disturbance bound is what the Monte Carlo
//! check sees; the interval proof rejects a violation that lies strictly between two knots
//! whose own conditions hold.

use funnels::{Disturbance, Funnel, FunnelBuilder, Settings, Start, Unicycle};
use workspace::{Map, RegionSet};

fn corridor() -> Map {
    Map::from_toml_str(
        r#"
regions = [
  { name = "a", points = [[0, 0], [4, 0], [4, 5], [0, 5]] },
  { name = "b", points = [[4, 0], [8, 0], [8, 5], [4, 5]] },
  { name = "c", points = [[8, 0], [12, 0], [12, 5], [8, 5]] },
]"#,
        "corridor.toml",
    )
    .unwrap()
}

fn funnel(map: &Map, robot: &Unicycle) -> Funnel {
    let settings = Settings {
        max_attempts: 1,
        mc_samples: 400,
        ..Settings::default()
    };
    FunnelBuilder::new(map, robot, settings)
        .build(&Start::Region(1), 2, &RegionSet::from_indices([1, 2]))
        .unwrap()
}

/// A funnel proves; each change to one of its numbers (ρ, S, K, the nominal, a certificate's
/// Gram matrix or multiplier) makes the re-check fail (the certificate's γ is not trusted
/// either: the bound is recomputed from the residual, so changing γ alone changes nothing), and a changed Monte Carlo figure is caught by
/// `planner`'s comparison with a fresh run (tested there); here the proof alone.
#[test]
fn tampered_funnels_are_rejected() {
    let map = corridor();
    let robot = Unicycle::new(1.0, 1.0).with_disturbance(Disturbance {
        velocity: 0.02,
        turn_rate: 0.02,
    });
    let f = funnel(&map, &robot);
    let report = f.prove(&map, &robot).expect("a built funnel proves");
    assert_eq!(report.intervals + 1, f.knots.len());
    let tamper = |what: &str, g: &dyn Fn(&mut Funnel)| {
        let mut t = f.clone();
        g(&mut t);
        assert!(t.prove(&map, &robot).is_err(), "{what} was not caught");
    };
    tamper("ρ × 20", &|t| {
        t.knots.iter_mut().for_each(|k| k.rho *= 20.0)
    });
    tamper("one knot's ρ × 1.5", &|t| t.knots[1].rho *= 1.5);
    tamper("gains × −5", &|t| {
        t.gains.iter_mut().for_each(|k| *k *= -5.0)
    });
    tamper("gains × 1.01 on one interval", &|t| {
        let (a, b) = (t.knots[1].index, t.knots[2].index);
        t.gains[a..b].iter_mut().for_each(|k| *k *= 1.01);
    });
    tamper("S × 0.5", &|t| t.s.iter_mut().for_each(|s| *s *= 0.5));
    tamper("one S entry", &|t| t.s[3][(0, 1)] += 1e-3);
    tamper("the nominal shifted", &|t| {
        t.trajectory.states[5][1] += 1e-3
    });
    tamper("a nominal input", &|t| t.trajectory.inputs[5][0] += 1e-3);
    tamper("a multiplier coefficient", &|t| {
        t.certificates[0].multiplier[4] += 0.5
    });
    tamper("a Gram entry", &|t| t.certificates[0].grams[1][11] += 0.1);
    tamper("no certificates", &|t| t.certificates.clear());
    // The same funnel does not prove for a robot with a much larger disturbance.
    let worse = robot.with_disturbance(Disturbance {
        velocity: 0.5,
        turn_rate: 0.5,
    });
    assert!(f.prove(&map, &worse).is_err());
}

/// The Monte Carlo check draws random and adversarial disturbances within the robot's bound:
/// at the bound the funnel has no escape; at several times the bound the adversarial samples
/// leave it.
#[test]
fn disturbance_beyond_the_bound_escapes() {
    let map = corridor();
    let d = 0.02;
    let robot = Unicycle::new(1.0, 1.0).with_disturbance(Disturbance {
        velocity: d,
        turn_rate: d,
    });
    let f = funnel(&map, &robot);
    let at = f.monte_carlo(&map, &robot, 400, 7, 1.0);
    assert!(at.passed(), "{at:?}");
    let over = robot.with_disturbance(Disturbance {
        velocity: FACTOR * d,
        turn_rate: FACTOR * d,
    });
    let beyond = f.monte_carlo(&map, &over, 400, 7, 1.0);
    assert!(beyond.escapes > 0, "{beyond:?}");
}

/// How far beyond the certified bound the adversarial disturbance must go before samples
/// escape (the certificate bounds the worst case over the whole level set, so it is
/// conservative).
const FACTOR: f64 = 2.0;

/// A funnel whose knot ends are untouched but whose law is changed strictly between two knots
/// (the gain reversed and tripled on the middle cells of the longest interval): everything a check at
/// the knots reads is the same, yet the funnel is rejected, and the Monte Carlo check sees
/// the escapes the change causes.
#[test]
fn a_change_between_knots_is_caught() {
    let map = corridor();
    let robot = Unicycle::new(1.0, 1.0);
    let f = funnel(&map, &robot);
    assert!(f.prove(&map, &robot).is_ok());
    let (a, b) = f
        .knots
        .windows(2)
        .map(|w| (w[0].index, w[1].index))
        .max_by_key(|(a, b)| b - a)
        .unwrap();
    assert!(b - a >= 20, "a long interval: {a}..{b}");
    let mut t = f.clone();
    for k in &mut t.gains[a + 2..b - 2] {
        *k *= -3.0;
    }
    // The data at the knots is the same.
    for k in [a, b] {
        assert_eq!(t.gains[k], f.gains[k]);
        assert_eq!(t.s[k], f.s[k]);
    }
    let err = t.prove(&map, &robot).unwrap_err();
    assert!(err.contains("interval"), "{err}");
    let mc = t.monte_carlo(&map, &robot, 400, 3, 1.0);
    assert!(mc.escapes > 0, "{mc:?}");
}

/// With speed feedback ([`Unicycle::speed_feedback`]) the law sets the speed too and corrects
/// the along-track error a velocity disturbance causes: a funnel under a 5 % velocity
/// disturbance proves, has no Monte Carlo escape (the samples saturating inside it count as
/// escapes), and its speed gains are part of what the proof checks.
#[test]
fn speed_feedback_funnels_prove_under_a_velocity_disturbance() {
    let map = corridor();
    let robot = Unicycle::new(0.5, 1.0)
        .with_disturbance(Disturbance {
            velocity: 0.025,
            turn_rate: 0.01,
        })
        .with_speed_feedback(0.2);
    let f = funnel(&map, &robot);
    assert!(f.gains.iter().all(|k| k.nrows() == 2));
    assert!(f.gains.iter().any(|k| k.row(1).amax() > 0.0));
    f.prove(&map, &robot).expect("a built funnel proves");
    let mc = f.monte_carlo(&map, &robot, 400, 3, 1.0);
    assert!(mc.passed(), "{mc:?}");
    // The speed row is proved, not trusted: reversing it breaks the proof.
    let mut t = f.clone();
    t.gains.iter_mut().for_each(|k| {
        let row = -3.0 * k.row(1);
        k.set_row(1, &row);
    });
    assert!(t.prove(&map, &robot).is_err());
    // Nor is the proof of a speed-controlled funnel valid for a fixed-speed robot.
    let fixed = Unicycle::new(0.5, 1.0).with_disturbance(robot.disturbance);
    assert!(f.prove(&map, &fixed).is_err());
    // Without speed feedback, the same robot and transition have no funnel: the along-track
    // error the disturbance adds is not corrected.
    assert!(FunnelBuilder::new(
        &map,
        &fixed,
        Settings {
            max_attempts: 1,
            mc_samples: 400,
            ..Settings::default()
        }
    )
    .build(&Start::Region(1), 2, &RegionSet::from_indices([1, 2]))
    .is_err());
}

/// Under a disturbance the nominal paths leave the feedback turn rate to work with (on a tight
/// arc the saturation cap falls below the levels the disturbance sustains): the limit is below
/// ω_max, the nominal of a built funnel stays within it, and without a disturbance the limit is
/// ω_max itself.
#[test]
fn nominal_paths_keep_turn_rate_headroom_under_a_disturbance() {
    let map = corridor();
    let calm = Unicycle::new(0.5, 1.0).with_speed_feedback(0.2);
    let settings = Settings {
        max_attempts: 1,
        mc_samples: 400,
        ..Settings::default()
    };
    assert_eq!(
        FunnelBuilder::new(&map, &calm, settings.clone()).nominal_turn_limit(),
        1.0
    );
    let robot = calm.with_disturbance(Disturbance {
        velocity: 0.025,
        turn_rate: 0.01,
    });
    let builder = FunnelBuilder::new(&map, &robot, settings);
    let limit = builder.nominal_turn_limit();
    assert!(limit > 0.5 && limit < 0.95, "{limit}");
    let f = builder
        .build(&Start::Region(0), 2, &RegionSet::from_indices([0, 1, 2]))
        .unwrap();
    let turns = f.trajectory.inputs.iter().map(|u| u[0].abs());
    assert!(turns.fold(0.0, f64::max) <= limit + 1e-9);
    f.prove(&map, &robot).expect("a built funnel proves");
}
