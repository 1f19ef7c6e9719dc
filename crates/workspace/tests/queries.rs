//! Geometric queries against brute-force sampling.

use std::path::PathBuf;

use geo::{Contains, Intersects};
use workspace::{AllowedSet, ConvexPolygon, Ellipse, Map, QueryError, RegionSet};

fn inspection() -> Map {
    Map::from_file(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/inspection.toml"))
        .unwrap()
}

/// A hand-made map: four regions (one with a hole) and two obstacles.
fn rooms() -> Map {
    Map::from_toml_str(
        r#"
[[regions]]
name = "a"
points = [[0, 0], [4, 0], [4, 3], [0, 3]]
holes = [[[1, 1], [2, 1], [2, 2], [1, 2]]]
[[regions]]
name = "b"
points = [[4, 0], [7, 0], [7, 2], [4, 3]]
[[regions]]
name = "c"
points = [[0, 3], [4, 3], [3, 5], [0, 5]]
[[regions]]
name = "d"
points = [[4, 3], [7, 2], [7, 5], [3, 5]]
[[obstacles]]
name = "pillar"
points = [[5, 0.5], [6, 0.5], [5.5, 1.5]]
[[obstacles]]
name = "door_frame"
points = [[3.8, 2.5], [4.2, 2.5], [4.2, 3.5], [3.8, 3.5]]
"#,
        "rooms.toml",
    )
    .unwrap()
}

struct Lcg(u64);
impl Lcg {
    fn f(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.f() * n as f64) as usize % n
    }
}

/// Points of the closed ellipse: the center, rings at several radii, and the boundary.
fn ellipse_samples(e: &Ellipse, rings: usize, per_ring: usize) -> Vec<[f64; 2]> {
    let mut v = vec![e.center()];
    for r in 1..=rings {
        let rho = r as f64 / rings as f64;
        for k in 0..per_ring {
            let t = (k as f64 + 0.5 * (r % 2) as f64) * std::f64::consts::TAU / per_ring as f64;
            v.push(e.from_unit([rho * t.cos(), rho * t.sin()]));
        }
    }
    v
}

fn random_ellipse(rng: &mut Lcg, center: [f64; 2], rmin: f64, rmax: f64) -> Ellipse {
    let (r1, r2) = (rng.range(rmin, rmax), rng.range(rmin, rmax));
    let th = rng.range(0.0, std::f64::consts::PI);
    let (c, s) = (th.cos(), th.sin());
    // M = R diag(1/r1², 1/r2²) Rᵀ
    let (a, b) = (1.0 / (r1 * r1), 1.0 / (r2 * r2));
    let m = [
        [a * c * c + b * s * s, (a - b) * c * s],
        [(a - b) * c * s, a * s * s + b * c * c],
    ];
    Ellipse::new(center, m).unwrap()
}

fn random_point_in(rng: &mut Lcg, map: &Map, i: usize) -> [f64; 2] {
    let poly = &map.regions()[i].polygon;
    let (lo, hi) = map.bounds();
    loop {
        let p = [rng.range(lo[0], hi[0]), rng.range(lo[1], hi[1])];
        if poly.contains(&geo::Point::new(p[0], p[1])) {
            return p;
        }
    }
}

/// A Π_inv-like set: a region and some of its neighbours.
fn random_set(rng: &mut Lcg, map: &Map) -> (usize, RegionSet) {
    let i = rng.below(map.regions().len());
    let mut s = RegionSet::from_indices([i]);
    for &j in map.neighbors(i) {
        if rng.f() < 0.6 {
            s.insert(j);
        }
    }
    if rng.f() < 0.15 {
        s = map.all_regions();
    }
    (i, s)
}

/// Brute-force membership: in a closed member region (checked with geo directly), not strictly
/// inside an obstacle.
fn brute_allowed(map: &Map, set: &RegionSet, p: [f64; 2]) -> bool {
    let pt = geo::Point::new(p[0], p[1]);
    set.iter().any(|i| map.regions()[i].polygon.intersects(&pt))
        && !map.obstacles().iter().any(|o| o.polygon.contains(&pt))
}

fn check_ellipses(map: &Map, seed: u64, n: usize, rmin: f64, rmax: f64) {
    let mut rng = Lcg(seed);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..n {
        let (i, set) = random_set(&mut rng, map);
        let c = random_point_in(&mut rng, map, i);
        let e = random_ellipse(&mut rng, c, rmin, rmax);
        let allowed: AllowedSet = map.allowed(&set);
        let exact = allowed.contains_ellipse(&e);
        let samples = ellipse_samples(&e, 6, 48);
        let sampled = samples.iter().all(|&p| brute_allowed(map, &set, p));
        if exact {
            inside += 1;
            assert!(
                sampled,
                "exact says inside, a sample is outside: {e:?} {:?}",
                set.iter().collect::<Vec<_>>()
            );
        } else {
            outside += 1;
            if sampled {
                // borderline: a slightly larger ellipse must stick out
                let big = e.scaled(1.03).unwrap();
                let dense = ellipse_samples(&big, 12, 256);
                assert!(
                    dense.iter().any(|&p| !brute_allowed(map, &set, p)),
                    "exact says outside, no sample of the 1.03× ellipse is outside: {e:?}"
                );
            }
        }
        // the cached query and the point query agree on the center
        assert_eq!(allowed.contains_point(c), brute_allowed(map, &set, c));
    }
    assert!(
        inside >= n / 10 && outside >= n / 10,
        "inside {inside}, outside {outside}"
    );
}

#[test]
fn ellipse_inside_matches_sampling_inspection() {
    let map = inspection();
    check_ellipses(&map, 1, 250, 0.1, 1.5);
}

#[test]
fn ellipse_inside_matches_sampling_rooms() {
    let map = rooms();
    check_ellipses(&map, 2, 250, 0.05, 0.8);
}

#[test]
fn interior_edges_are_not_boundary() {
    let map = rooms();
    // a disk across the a-b edge, away from the door frame and the pillar
    let e = Ellipse::new([4.0, 1.5], [[25.0, 0.0], [0.0, 25.0]]).unwrap(); // radius 0.2
    assert!(map
        .allowed(&map.region_set(&["a", "b"]).unwrap())
        .contains_ellipse(&e));
    assert!(!map
        .allowed(&map.region_set(&["a"]).unwrap())
        .contains_ellipse(&e));
    assert!(!map
        .allowed(&map.region_set(&["b", "d"]).unwrap())
        .contains_ellipse(&e));
    assert_eq!(map.regions_touched_by_ellipse(&e), vec![0, 1]);
    // the hole of a: a disk inside it is in no region; one around it is not in a
    let in_hole = Ellipse::new([1.5, 1.5], [[100.0, 0.0], [0.0, 100.0]]).unwrap();
    assert!(map.regions_touched_by_ellipse(&in_hole).is_empty());
    assert!(!map.free_space().contains_ellipse(&in_hole));
    let around = Ellipse::new([1.5, 1.5], [[1.0, 0.0], [0.0, 1.0]]).unwrap();
    assert!(!map.free_space().contains_ellipse(&around));
    // tangent to the outer wall y = 0 from inside: allowed
    let tangent = Ellipse::new([3.0, 0.5], [[4.0, 0.0], [0.0, 4.0]]).unwrap(); // radius 0.5
    assert!(map
        .allowed(&map.region_set(&["a"]).unwrap())
        .contains_ellipse(&tangent));
    // touching the pillar's interior
    let near_pillar = Ellipse::new([5.5, 0.3], [[16.0, 0.0], [0.0, 16.0]]).unwrap(); // radius 0.25
    assert!(!map.free_space().contains_ellipse(&near_pillar));
    assert_eq!(map.obstacles_touched_by_ellipse(&near_pillar), vec![0]);
    let below_pillar = Ellipse::new([5.5, 0.2], [[100.0, 0.0], [0.0, 100.0]]).unwrap(); // radius 0.1
    assert!(map.free_space().contains_ellipse(&below_pillar));
}

#[test]
fn touched_regions_match_sampling() {
    for (map, seed, rmin, rmax) in [(inspection(), 3, 0.1, 2.0), (rooms(), 4, 0.05, 1.2)] {
        let mut rng = Lcg(seed);
        for _ in 0..150 {
            let i = rng.below(map.regions().len());
            let c = random_point_in(&mut rng, &map, i);
            let e = random_ellipse(&mut rng, c, rmin, rmax);
            let exact = map.regions_touched_by_ellipse(&e);
            let hit = |samples: &[[f64; 2]]| -> Vec<usize> {
                (0..map.regions().len())
                    .filter(|&k| {
                        samples.iter().any(|p| {
                            map.regions()[k]
                                .polygon
                                .contains(&geo::Point::new(p[0], p[1]))
                        })
                    })
                    .collect()
            };
            let sampled = hit(&ellipse_samples(&e, 6, 64));
            for k in &sampled {
                assert!(
                    exact.contains(k),
                    "sampled {sampled:?} not in exact {exact:?}"
                );
            }
            for k in &exact {
                if !sampled.contains(k) {
                    let dense = hit(&ellipse_samples(&e.scaled(1.03).unwrap(), 16, 512));
                    assert!(
                        dense.contains(k),
                        "exact {exact:?}, region {k} not found by dense sampling"
                    );
                }
            }
            assert!(exact.contains(&i));
        }
    }
}

#[test]
fn convex_polygons_match_sampling() {
    let map = inspection();
    let mut rng = Lcg(5);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..200 {
        let (i, set) = random_set(&mut rng, &map);
        let c = random_point_in(&mut rng, &map, i);
        // a random convex polygon: points on an ellipse at sorted angles
        let e = random_ellipse(&mut rng, c, 0.1, 1.5);
        let mut ts: Vec<f64> = (0..3 + rng.below(5))
            .map(|_| rng.range(0.0, std::f64::consts::TAU))
            .collect();
        ts.sort_by(f64::total_cmp);
        let pts: Vec<[f64; 2]> = ts.iter().map(|t| e.from_unit([t.cos(), t.sin()])).collect();
        let Ok(poly) = ConvexPolygon::new(&pts) else {
            continue;
        };
        let allowed = map.allowed(&set);
        let exact = allowed.contains_convex_polygon(&poly);
        let gpoly = geo::Polygon::new(
            geo::LineString::from(pts.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()),
            vec![],
        );
        // samples: a grid over the bounding box, kept if inside the polygon, plus the vertices
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in &pts {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let grid = 40;
        let mut samples: Vec<[f64; 2]> = pts.clone();
        for a in 0..=grid {
            for b in 0..=grid {
                let p = [
                    lo[0] + (hi[0] - lo[0]) * a as f64 / grid as f64,
                    lo[1] + (hi[1] - lo[1]) * b as f64 / grid as f64,
                ];
                if gpoly.contains(&geo::Point::new(p[0], p[1])) {
                    samples.push(p);
                }
            }
        }
        let sampled = samples.iter().all(|&p| brute_allowed(&map, &set, p));
        if exact {
            inside += 1;
            assert!(sampled, "exact says inside, a sample is outside: {pts:?}");
        } else {
            outside += 1;
            if sampled {
                // borderline: the polygon scaled by 1.03 about its vertex average must stick out
                let m = poly.interior_point();
                let big: Vec<[f64; 2]> = pts
                    .iter()
                    .map(|p| [m[0] + 1.03 * (p[0] - m[0]), m[1] + 1.03 * (p[1] - m[1])])
                    .collect();
                let gbig = geo::Polygon::new(
                    geo::LineString::from(big.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>()),
                    vec![],
                );
                let mut found = big.iter().any(|&p| !brute_allowed(&map, &set, p));
                let g = 150;
                'outer: for a in 0..=g {
                    for b in 0..=g {
                        let p = [
                            lo[0] - 0.05 * (hi[0] - lo[0])
                                + 1.1 * (hi[0] - lo[0]) * a as f64 / g as f64,
                            lo[1] - 0.05 * (hi[1] - lo[1])
                                + 1.1 * (hi[1] - lo[1]) * b as f64 / g as f64,
                        ];
                        if gbig.contains(&geo::Point::new(p[0], p[1]))
                            && !brute_allowed(&map, &set, p)
                        {
                            found = true;
                            break 'outer;
                        }
                    }
                }
                assert!(
                    found || found_by_edges(&map, &set, &big),
                    "exact says outside, sampling finds nothing: {pts:?}"
                );
            }
        }
    }
    assert!(
        inside >= 20 && outside >= 20,
        "inside {inside}, outside {outside}"
    );
}

/// Points along the polygon's edges (for thin slivers the grid may miss).
fn found_by_edges(map: &Map, set: &RegionSet, pts: &[[f64; 2]]) -> bool {
    (0..pts.len()).any(|k| {
        let (a, b) = (pts[k], pts[(k + 1) % pts.len()]);
        (0..=400).any(|s| {
            let t = s as f64 / 400.0;
            !brute_allowed(
                map,
                set,
                [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
            )
        })
    })
}

#[test]
fn region_containing_matches_brute_force() {
    let map = inspection();
    let mut rng = Lcg(6);
    let (lo, hi) = map.bounds();
    for _ in 0..3000 {
        let p = [
            rng.range(lo[0] - 1.0, hi[0] + 1.0),
            rng.range(lo[1] - 1.0, hi[1] + 1.0),
        ];
        let pt = geo::Point::new(p[0], p[1]);
        let brute = map.regions().iter().position(|r| r.polygon.intersects(&pt));
        assert_eq!(map.region_containing(p), brute, "{p:?}");
        let free = brute.is_some() && !map.obstacles().iter().any(|o| o.polygon.contains(&pt));
        assert_eq!(map.is_free(p), free);
        assert_eq!(map.free_space().contains_point(p), free);
    }
    // named points of the inspection map (pixels / 26.5)
    let px = |x: f64, y: f64| [x / 26.5, y / 26.5];
    assert_eq!(
        map.region_containing(px(20.0, 100.0)),
        map.region_index("r1")
    );
    assert_eq!(
        map.region_containing(px(20.0, 290.0)),
        map.region_index("target1")
    );
    assert_eq!(
        map.region_containing(px(250.0, 60.0)),
        map.region_index("target3")
    );
    assert!(map.in_obstacle(px(100.0, 20.0)));
    assert_eq!(map.region_containing([f64::NAN, 1.0]), None);
}

#[test]
fn bad_query_arguments() {
    assert!(matches!(
        Ellipse::new([0.0, 0.0], [[1.0, 0.0], [0.0, -1.0]]),
        Err(QueryError::BadEllipse(_))
    ));
    assert!(Ellipse::new([0.0, 0.0], [[1.0, 0.5], [0.4, 1.0]]).is_err());
    assert!(Ellipse::new([f64::NAN, 0.0], [[1.0, 0.0], [0.0, 1.0]]).is_err());
    assert!(Ellipse::new([0.0, 0.0], [[f64::INFINITY, 0.0], [0.0, 1.0]]).is_err());
    assert!(Ellipse::new([0.0, 0.0], [[1e-320, 0.0], [0.0, 1e-320]]).is_err());
    assert!(Ellipse::new([0.0, 0.0], [[1.0, 1.0], [1.0, 1.0]]).is_err());
    assert!(Ellipse::from_inverse([0.0, 0.0], [[0.0, 0.0], [0.0, 1.0]]).is_err());
    assert!(ConvexPolygon::new(&[[0.0, 0.0], [1.0, 0.0]]).is_err());
    assert!(ConvexPolygon::new(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).is_err());
    assert!(ConvexPolygon::new(&[[0.0, 0.0], [f64::NAN, 0.0], [0.0, 1.0]]).is_err());
    // a pentagram's points in star order wind twice
    let star: Vec<[f64; 2]> = (0..5)
        .map(|k| {
            let t = (2 * k % 5) as f64 * std::f64::consts::TAU / 5.0;
            [t.cos(), t.sin()]
        })
        .collect();
    assert!(ConvexPolygon::new(&star).is_err());
    let map = inspection();
    assert!(matches!(
        map.region_set(&["nowhere"]),
        Err(QueryError::UnknownRegion(_))
    ));
    // out-of-range indices in a set are ignored
    let s = RegionSet::from_indices([0, 500]);
    assert_eq!(map.allowed(&s).members(), &[0]);
    assert_eq!(s.len(), 2);
}

#[test]
#[allow(clippy::needless_range_loop)]
fn from_inverse_is_the_projection_shape() {
    // Σ = diag(4, 1) ⇒ M = diag(1/4, 1)
    let a = Ellipse::from_inverse([1.0, 1.0], [[4.0, 1.0], [1.0, 1.0]]).unwrap();
    let m = a.matrix();
    // M Σ = I
    let s = [[4.0, 1.0], [1.0, 1.0]];
    for r in 0..2 {
        for c in 0..2 {
            let v = m[r][0] * s[0][c] + m[r][1] * s[1][c];
            assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    assert!((a.half_extents()[0] - 2.0).abs() < 1e-12 && (a.half_extents()[1] - 1.0).abs() < 1e-12);
}
