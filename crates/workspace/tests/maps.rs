//! Map files, validation errors, adjacency.

use std::path::PathBuf;

use workspace::{Map, MapErrorKind, MapSpec, PolygonSpec, RegionSet};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn shared(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared")
        .join(name)
}

const THREE: &str = r#"
# a, b, c: a and b share the edge x = 2 (0 <= y <= 1); b and c share half of b's top edge;
# a and c touch at one point only. c's corner is off by rounding (1e-9).
[[regions]]
name = "a"
points = [[0, 0], [2, 0], [2, 1], [0, 1]]

[[regions]]
name = "b"
points = [[2, 0], [4, 0], [4, 1], [2, 1]]

[[regions]]
name = "c"
points = [[3, 1.000000001], [5, 1], [5, 3], [3, 3]]

[[regions]]
name = "d"
points = [[0, 1], [2, 1], [2.5, 2], [1, 3]]
"#;

#[test]
fn three_region_adjacency_is_exact() {
    let map = Map::from_toml_str(THREE, "three.toml").unwrap();
    assert_eq!(map.region_names(), ["a", "b", "c", "d"]);
    // a-b: shared edge; b-c: shared 1 m of b's top (with rounding); a-d: shared top of a;
    // b-d: only the point (2, 1); c-d: nothing; a-c: nothing.
    assert_eq!(map.adjacency(), vec![(0, 1), (0, 3), (1, 2)]);
    assert_eq!(map.neighbors(0), &[1, 3]);
    assert_eq!(map.neighbors(1), &[0, 2]);
    assert_eq!(map.neighbors(2), &[1]);
    assert_eq!(map.neighbors(3), &[0]);
    assert_eq!(map.neighbors(99), &[] as &[usize]);
    assert!(map.are_adjacent(2, 1) && !map.are_adjacent(1, 3));
    let faces = map.transition_faces(1, 2);
    assert_eq!(faces.len(), 1);
    let (p, q) = faces[0];
    let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
    assert!((len - 1.0).abs() < 1e-6, "{faces:?}");
    assert!(map.transition_faces(0, 2).is_empty());
    // default boundary: the bounding box
    assert_eq!(map.bounds(), ([0.0, 0.0], [5.0, 3.0]));
}

#[test]
fn obstacles_cut_adjacency() {
    let text = format!(
        "{THREE}\n[[obstacles]]\nname = \"wall\"\npoints = [[1.9, -1], [2.1, -1], [2.1, 0.5], [1.9, 0.5]]\n\
         [[obstacles]]\npoints = [[2.9, 0.9], [4.1, 0.9], [4.1, 1.1], [2.9, 1.1]]\n"
    );
    let map = Map::from_toml_str(&text, "t.toml").unwrap();
    // a-b is half blocked (still adjacent through y in [0.5, 1]); b-c fully blocked
    assert_eq!(map.adjacency(), vec![(0, 1), (0, 3)]);
    assert_eq!(map.geometric_adjacency(), vec![(0, 1), (0, 3), (1, 2)]);
    let f = map.transition_faces(0, 1);
    assert_eq!(f.len(), 1);
    let ys = [f[0].0[1], f[0].1[1]];
    assert!(
        (ys[0].min(ys[1]) - 0.5).abs() < 1e-9 && (ys[0].max(ys[1]) - 1.0).abs() < 1e-9,
        "{f:?}"
    );
    assert_eq!(map.obstacles()[1].name, "obstacle2");
}

/// The adjacency the original spec encodes: `| ! Xc | | X a b` lines of SYS_TRANS.
fn slugsin_adjacency(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut in_sys = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_sys = line == "[SYS_TRANS]";
            continue;
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        if !in_sys || toks.len() < 5 || toks[0] != "|" || toks[1] != "!" || !toks[2].ends_with('c')
        {
            continue;
        }
        let from = toks[2].trim_end_matches('c');
        if toks[3..].iter().any(|t| t.ends_with('\'')) {
            continue;
        }
        for t in toks[3..].iter().filter(|t| **t != "|" && **t != from) {
            let (a, b) = (from.to_string(), t.to_string());
            out.push(if a < b { (a, b) } else { (b, a) });
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn inspection_map_adjacency_is_the_papers_chain() {
    let map = Map::from_file(data("inspection.toml")).unwrap();
    assert_eq!(map.regions().len(), 9);
    assert_eq!(map.obstacles().len(), 3);
    let (lo, hi) = map.bounds();
    assert_eq!(lo, [0.0, 0.0]);
    assert!((hi[0] - 400.0 / 26.5).abs() < 1e-9 && (hi[1] - 300.0 / 26.5).abs() < 1e-9);
    let chain = [
        "r1", "target1", "r12", "target2", "r23", "target3", "r34", "target4",
    ];
    let mut expected: Vec<(&str, &str)> = chain.windows(2).map(|w| (w[0], w[1])).collect();
    expected.push(("target4", "region9"));
    assert_eq!(map.adjacency_names(), expected);
    // without the obstacles, more pairs would touch (their common edges lie inside obstacle 2)
    let geo = map.geometric_adjacency();
    let names = |(i, j): (usize, usize)| {
        (
            map.regions()[i].name.as_str(),
            map.regions()[j].name.as_str(),
        )
    };
    let geo: Vec<_> = geo.into_iter().map(names).collect();
    for extra in [
        ("r23", "r34"),
        ("target2", "target4"),
        ("target2", "region9"),
    ] {
        assert!(geo.contains(&extra), "{geo:?}");
    }

    // the same graph as the original spec's "possible movement" (skip if shared/ is absent)
    let spec_path = shared("examples/inspection/original_adapted.slugsin");
    if let Ok(text) = std::fs::read_to_string(&spec_path) {
        let from_spec = slugsin_adjacency(&text);
        assert_eq!(from_spec.len(), 7, "{from_spec:?}");
        let mut ours: Vec<(String, String)> = map
            .adjacency_names()
            .into_iter()
            .filter(|(a, b)| chain.contains(a) && chain.contains(b))
            .map(|(a, b)| {
                if a < b {
                    (a.to_string(), b.to_string())
                } else {
                    (b.to_string(), a.to_string())
                }
            })
            .collect();
        ours.sort();
        assert_eq!(ours, from_spec);
    } else {
        eprintln!(
            "note: {} not found; compared with the built-in chain only",
            spec_path.display()
        );
    }
}

#[test]
fn inspection_toml_is_the_conversion_of_map_facts() {
    let Ok(facts) = std::fs::read_to_string(shared("examples/inspection/map-facts.json")) else {
        eprintln!("note: map-facts.json not found");
        return;
    };
    let converted = workspace::ltlmop_to_toml(&facts, "map-facts.json", None).unwrap();
    let a = Map::from_toml_str(&converted, "converted.toml").unwrap();
    let b = Map::from_file(data("inspection.toml")).unwrap();
    assert_eq!(a.regions(), b.regions());
    assert_eq!(a.obstacles(), b.obstacles());
    assert_eq!(a.boundary(), b.boundary());
    let c = Map::from_ltlmop_json(&facts, None).unwrap();
    assert_eq!(c.regions(), b.regions());
    // an explicit scale overrides meters_per_pixel
    let px = Map::from_ltlmop_json(&facts, Some(1.0)).unwrap();
    assert_eq!(px.bounds().1, [400.0, 300.0]);
}

#[test]
fn ltlmop_regions_file() {
    let map = Map::from_file(data("corridor.regions")).unwrap();
    assert_eq!(map.region_names(), ["west", "middle", "east"]);
    assert_eq!(map.obstacles().len(), 1);
    assert_eq!(map.obstacles()[0].name, "crate1");
    assert_eq!(map.bounds(), ([-0.0, 0.0], [300.0, 100.0]));
    assert_eq!(map.regions()[1].polygon.interiors().len(), 1);
    // middle-east is covered by the crate
    assert_eq!(map.adjacency(), vec![(0, 1)]);
    assert_eq!(map.geometric_adjacency(), vec![(0, 1), (1, 2)]);
    // the hole of `middle` is not part of it
    assert_eq!(map.region_containing([150.0, 50.0]), None);
    assert_eq!(map.region_containing([150.0, 20.0]), Some(1));
    // scaled import and TOML conversion
    let text = std::fs::read_to_string(data("corridor.regions")).unwrap();
    let m = Map::from_ltlmop_json(&text, Some(0.01)).unwrap();
    assert_eq!(m.bounds(), ([0.0, 0.0], [3.0, 1.0]));
    let toml = workspace::ltlmop_to_toml(&text, "corridor.regions", Some(0.01)).unwrap();
    assert!(toml.contains("scale = 0.01"), "{toml}");
    assert!(
        toml.contains("holes = [[[140, 40], [160, 40], [160, 60], [140, 60]]]"),
        "{toml}"
    );
    let back = Map::from_toml_str(&toml, "c.toml").unwrap();
    assert_eq!(back.regions(), m.regions());
    assert_eq!(back.adjacency(), m.adjacency());
}

#[test]
fn toml_round_trip() {
    let map = Map::from_file(data("inspection.toml")).unwrap();
    let text = map.to_toml_string();
    let back = Map::from_toml_str(&text, "rt.toml").unwrap();
    assert_eq!(back.regions(), map.regions());
    assert_eq!(back.obstacles(), map.obstacles());
    assert_eq!(back.adjacency(), map.adjacency());
}

/// (file, line, predicate on the kind, message fragment)
type Case = (
    &'static str,
    Option<usize>,
    fn(&MapErrorKind) -> bool,
    &'static str,
);

#[test]
fn bad_maps_name_file_line_and_cause() {
    use MapErrorKind as K;
    let cases: Vec<Case> = vec![
        (
            "self_intersecting.toml",
            Some(7),
            |k| {
                matches!(
                    k,
                    K::SelfIntersecting {
                        edge_a: 0,
                        edge_b: 2,
                        ..
                    }
                )
            },
            "region `bowtie`: not simple",
        ),
        (
            "overlap.toml",
            Some(6),
            |k| matches!(k, K::Overlap { area, .. } if (area - 1.0).abs() < 1e-9),
            "regions `a` and `b` overlap",
        ),
        (
            "outside_boundary.toml",
            Some(8),
            |k| matches!(k, K::OutsideBoundary { area, .. } if (area - 1.0).abs() < 1e-9),
            "`sticks_out` is not inside the boundary",
        ),
        (
            "duplicate_name.toml",
            Some(6),
            |k| matches!(k, K::DuplicateName { .. }),
            "duplicate name `room` (first defined at line 2)",
        ),
        (
            "bad_name.toml",
            Some(6),
            |k| matches!(k, K::BadName { .. }),
            "invalid name `room-2`",
        ),
        (
            "one_point.toml",
            Some(2),
            |k| matches!(k, K::TooFewPoints { distinct: 1, .. }),
            "needs at least 3 distinct points, has 1",
        ),
        (
            "zero_area.toml",
            Some(6),
            |k| matches!(k, K::ZeroArea { .. }),
            "region `flat`: has zero area",
        ),
        (
            "sliver.toml",
            Some(6),
            |k| matches!(k, K::ZeroArea { .. }),
            "region `sliver`: has zero area",
        ),
        (
            "nan.toml",
            Some(2),
            |k| matches!(k, K::NonFinite { index: 1, .. }),
            "coordinate 1 is not finite",
        ),
        (
            "huge.toml",
            Some(2),
            |k| matches!(k, K::TooLarge { index: 1, .. }),
            "too large",
        ),
        (
            "syntax.toml",
            Some(3),
            |k| matches!(k, K::Syntax(_)),
            "syntax",
        ),
        (
            "three_coordinates.toml",
            Some(3),
            |k| matches!(k, K::Syntax(_)),
            "region `r`: point 1 has 3 coordinates, expected [x, y]",
        ),
        (
            "empty.toml",
            Some(1),
            |k| matches!(k, K::Empty),
            "the map has no region",
        ),
        (
            "bad_scale.toml",
            Some(1),
            |k| matches!(k, K::BadScale(_)),
            "scale must be a finite positive number, got -2",
        ),
        (
            "unknown_field.toml",
            Some(4),
            |k| matches!(k, K::Syntax(_)),
            "colour",
        ),
        (
            "obstacle_self_intersecting.toml",
            Some(6),
            |k| matches!(k, K::SelfIntersecting { .. }),
            "obstacle `knot`: not simple",
        ),
        (
            "hole_outside.toml",
            Some(2),
            |k| matches!(k, K::BadHoles { .. }),
            "region `donut`: invalid holes",
        ),
        (
            "missing_name.toml",
            Some(5),
            |k| matches!(k, K::Syntax(_)),
            "region 2 has no `name`",
        ),
        (
            "touching_vertex.toml",
            Some(3),
            |k| matches!(k, K::SelfIntersecting { .. }),
            "region `eight`: not simple",
        ),
        (
            "bad.regions",
            Some(15),
            |k| matches!(k, K::SelfIntersecting { .. }),
            "region `b`: not simple",
        ),
    ];
    for (file, line, pred, fragment) in cases {
        let path = data("bad").join(file);
        let err = Map::from_file(&path).expect_err(file);
        let msg = err.to_string();
        assert_eq!(err.file, path.display().to_string(), "{msg}");
        assert_eq!(err.line, line, "{file}: {msg}");
        assert!(pred(&err.kind), "{file}: {msg}");
        assert!(msg.contains(fragment), "{file}: {msg}");
        let prefix = match line {
            Some(l) => format!("{}:{l}: ", path.display()),
            None => format!("{}: ", path.display()),
        };
        assert!(msg.starts_with(&prefix), "{msg}");
    }
}

#[test]
fn missing_file_is_an_io_error() {
    let err = Map::from_file(data("no_such_map.toml")).unwrap_err();
    assert!(matches!(err.kind, MapErrorKind::Io(_)));
}

/// A tiny deterministic generator (no external crate needed).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 11
    }
    fn f(&mut self) -> f64 {
        (self.next() as f64) / ((1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn never_panics_on_garbage() {
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        1e9,
        0.0,
        -0.0,
        1e-300,
        5e-324,
        f64::MAX,
    ];
    let mut rng = Lcg(7);
    for _ in 0..400 {
        let coord = |rng: &mut Lcg| -> f64 {
            match rng.below(5) {
                0 => specials[rng.below(specials.len())],
                1 => rng.below(3) as f64,
                _ => rng.f() * 10.0 - 5.0,
            }
        };
        let poly = |rng: &mut Lcg, name: String| {
            let n = rng.below(7);
            let points = (0..n).map(|_| [coord(rng), coord(rng)]).collect();
            PolygonSpec {
                name,
                points,
                holes: Vec::new(),
                line: None,
            }
        };
        let spec = MapSpec {
            scale: [
                None,
                Some(1.0),
                Some(0.0),
                Some(f64::NAN),
                Some(1e-200),
                Some(1e200),
            ][rng.below(6)],
            boundary: if rng.below(3) == 0 {
                Some(poly(&mut rng, "b".into()).points)
            } else {
                None
            },
            regions: (0..rng.below(4))
                .map(|i| poly(&mut rng, format!("r{i}")))
                .collect(),
            obstacles: (0..rng.below(3))
                .map(|i| poly(&mut rng, format!("o{i}")))
                .collect(),
            ..Default::default()
        };
        if let Ok(map) = spec.build("fuzz") {
            // valid maps must answer queries without panicking too
            let _ = map.adjacency();
            let _ = map.region_containing([0.0, 0.0]);
            let _ = map.free_space().contains_point([f64::NAN, 0.0]);
            let _ = map.to_toml_string();
        }
    }
    // garbage text
    for text in [
        "",
        "[[regions]]",
        "regions = 5",
        "[[regions]]\nname = 3",
        "scale = nan\n[[regions]]\nname=\"a\"\npoints=[]",
    ] {
        assert!(Map::from_toml_str(text, "g.toml").is_err(), "{text}");
    }
    for text in [
        "",
        "{",
        "[]",
        "{\"regions\": []}",
        "Regions:\n[{\"name\": \"a\"}]",
        "Regions:",
        "[{\"name\": \"a\", \"type\": \"rect\"}]",
    ] {
        assert!(Map::from_ltlmop_json(text, None).is_err(), "{text}");
    }
}

#[test]
fn random_valid_polygons_never_panic() {
    // star-shaped (hence simple) random polygons at random places: overlapping maps must be
    // rejected with an error, disjoint ones accepted, and queries must not panic
    let mut rng = Lcg(11);
    let (mut ok, mut rejected) = (0, 0);
    for _ in 0..150 {
        let scale = [1.0, 1e-3, 1e6][rng.below(3)];
        let star = |rng: &mut Lcg, name: String| {
            let c = [rng.f() * 20.0, rng.f() * 20.0];
            let n = 3 + rng.below(9);
            let points = (0..n)
                .map(|k| {
                    let t = (k as f64 + 0.8 * rng.f()) * std::f64::consts::TAU / n as f64;
                    let r = 0.5 + 3.0 * rng.f();
                    [c[0] + r * t.cos(), c[1] + r * t.sin()]
                })
                .collect();
            PolygonSpec {
                name,
                points,
                holes: Vec::new(),
                line: None,
            }
        };
        let spec = MapSpec {
            scale: Some(scale),
            regions: (0..1 + rng.below(4))
                .map(|i| star(&mut rng, format!("r{i}")))
                .collect(),
            obstacles: (0..rng.below(3))
                .map(|i| star(&mut rng, format!("o{i}")))
                .collect(),
            ..Default::default()
        };
        match spec.build("stars") {
            Ok(map) => {
                ok += 1;
                let _ = map.adjacency();
                let e = workspace::Ellipse::new(
                    [10.0 * scale, 10.0 * scale],
                    [[1.0 / (scale * scale), 0.0], [0.0, 1.0 / (scale * scale)]],
                )
                .unwrap();
                let _ = map.free_space().contains_ellipse(&e);
                let _ = map.regions_touched_by_ellipse(&e);
                let back = Map::from_toml_str(&map.to_toml_string(), "rt").unwrap();
                assert_eq!(back.adjacency(), map.adjacency());
            }
            Err(e) => {
                rejected += 1;
                assert!(matches!(e.kind, MapErrorKind::Overlap { .. }), "{e}");
            }
        }
    }
    assert!(ok > 10 && rejected > 10, "ok {ok}, rejected {rejected}");
}

#[test]
fn interior_samples_keep_their_distance_from_the_boundary() {
    let map = Map::from_toml_str(
        r#"regions = [
            { name = "a", points = [[0, 0], [4, 0], [4, 4], [0, 4]] },
            { name = "b", points = [[4, 0], [8, 0], [8, 4], [4, 4]] },
        ]"#,
        "square.toml",
    )
    .unwrap();
    let a = map.allowed(&RegionSet::from_indices([0]));
    assert!((a.clearance([2.0, 2.0]) - 2.0).abs() < 1e-12);
    assert!(
        (a.clearance([3.5, 1.0]) - 0.5).abs() < 1e-12,
        "the shared edge counts"
    );
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..200 {
        let p = a.sample_interior(1.0, &mut uniform, 1000).expect("a point");
        assert!(
            (1.0..=3.0).contains(&p[0]) && (1.0..=3.0).contains(&p[1]),
            "{p:?}"
        );
    }
    assert_eq!(
        a.sample_interior(2.5, &mut uniform, 1000),
        None,
        "no point 2.5 m inside"
    );
}
