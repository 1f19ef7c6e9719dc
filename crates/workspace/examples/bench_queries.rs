//! Rough timing of the funnel-slice queries on the inspection map.
//! `cargo run --release -p workspace --example bench_queries`

use std::time::Instant;
use workspace::{Ellipse, Map};

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/inspection.toml");
    let map = Map::from_file(path).expect("inspection map");
    let set = map.region_set(&["r1", "target1", "r12"]).unwrap();
    let allowed = map.allowed(&set);
    let n = 200_000;
    let t = Instant::now();
    let mut inside = 0usize;
    for k in 0..n {
        let x = 0.5 + 5.0 * (k as f64 / n as f64);
        let e = Ellipse::new([x, 6.0], [[4.0, 0.5], [0.5, 2.0]]).unwrap();
        inside += allowed.contains_ellipse(&e) as usize;
    }
    let dt = t.elapsed();
    println!(
        "contains_ellipse: {n} queries in {dt:?} ({:.2} µs each), {inside} inside",
        dt.as_secs_f64() * 1e6 / n as f64
    );
    let t = Instant::now();
    let mut touched = 0usize;
    for k in 0..n {
        let x = 0.5 + 14.0 * (k as f64 / n as f64);
        let e = Ellipse::new([x, 5.0], [[4.0, 0.5], [0.5, 2.0]]).unwrap();
        touched += map.regions_touched_by_ellipse(&e).len();
    }
    let dt = t.elapsed();
    println!(
        "regions_touched_by_ellipse: {n} queries in {dt:?} ({:.2} µs each), {touched} hits",
        dt.as_secs_f64() * 1e6 / n as f64
    );
}
