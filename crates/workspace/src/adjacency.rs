//! The topology graph, computed from the geometry.
//!
//! Regions `i` and `j` are adjacent iff their boundaries share a segment of positive length
//! (longer than [`Map::tolerance`], edges within the tolerance of each other count as shared)
//! that is not covered by the interior of an obstacle: the robot can cross from one to the
//! other. (In the paper's inspection map several shared edges lie entirely inside an obstacle;
//! those pairs are not adjacent.) [`Map::geometric_adjacency`] ignores the obstacles.

use crate::geom::{self, P};
use crate::map::Map;

/// A segment of the plane, `[start, end]`.
pub type Segment = ([f64; 2], [f64; 2]);

pub(crate) fn compute(map: &mut Map) {
    let n = map.regions.len();
    let mut faces = Vec::new();
    let mut adjacency = Vec::new();
    let mut neighbors = vec![Vec::new(); n];
    for i in 0..n {
        for k in i + 1..n {
            let shared = shared_segments(map, i, k);
            if shared.is_empty() {
                continue;
            }
            let mut free = Vec::new();
            for (a, b) in shared {
                free.extend(free_pieces(map, a, b));
            }
            let len: f64 = free
                .iter()
                .map(|(a, b)| geom::norm(geom::sub(*b, *a)))
                .sum();
            faces.push(((i, k), free));
            if len > map.tolerance {
                adjacency.push((i, k));
                neighbors[i].push(k);
                neighbors[k].push(i);
            }
        }
    }
    map.adjacency = adjacency;
    map.neighbors = neighbors;
    map.faces = faces;
}

/// Pieces of region i's boundary that lie on region k's boundary.
fn shared_segments(map: &Map, i: usize, k: usize) -> Vec<(P, P)> {
    let mut out = Vec::new();
    for e in &map.region_edges[i] {
        for &(t0, t1, kk) in &e.shared {
            if kk == k {
                out.push((geom::lerp(e.a, e.b, t0), geom::lerp(e.a, e.b, t1)));
            }
        }
    }
    out
}

/// Parameter intervals of the segment ab that lie in the interior of obstacle `o`.
pub(crate) fn inside_obstacle(map: &Map, o: usize, a: P, b: P) -> Vec<(f64, f64)> {
    let bb = geom::BBox::of([a, b]);
    if !bb.intersects(&map.obstacle_bbox[o]) {
        return Vec::new();
    }
    let mut ts = vec![0.0, 1.0];
    let d = geom::sub(b, a);
    let dd = geom::dot(d, d);
    for &(c, e) in &map.obstacle_edges[o] {
        if let Some(t) = geom::segment_crossing_param(a, b, c, e) {
            ts.push(t);
        }
        // vertices of the obstacle on the segment (collinear runs)
        if dd > 0.0 && geom::orient(a, b, c) == 0 {
            let t = geom::dot(geom::sub(c, a), d) / dd;
            if (0.0..=1.0).contains(&t) {
                ts.push(t);
            }
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    let poly = &map.obstacles[o].polygon;
    let mut out: Vec<(f64, f64)> = Vec::new();
    for w in ts.windows(2) {
        if w[1] <= w[0] {
            continue;
        }
        let m = geom::lerp(a, b, 0.5 * (w[0] + w[1]));
        if geom::point_position(poly, m) > 0 {
            match out.last_mut() {
                Some(last) if last.1 == w[0] => last.1 = w[1],
                _ => out.push((w[0], w[1])),
            }
        }
    }
    out
}

/// The pieces of segment ab outside every obstacle's interior.
pub(crate) fn free_pieces(map: &Map, a: P, b: P) -> Vec<(P, P)> {
    let mut blocked: Vec<(f64, f64)> = (0..map.obstacles.len())
        .flat_map(|o| inside_obstacle(map, o, a, b))
        .collect();
    blocked.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out = Vec::new();
    let mut t = 0.0;
    for (s, e) in blocked {
        if s > t {
            out.push((geom::lerp(a, b, t), geom::lerp(a, b, s)));
        }
        t = f64::max(t, e);
    }
    if t < 1.0 {
        out.push((geom::lerp(a, b, t), b));
    }
    out
}

impl Map {
    /// The topology graph: pairs `(i, j)`, `i < j`, of adjacent regions, sorted.
    ///
    /// ```
    /// use workspace::Map;
    /// // three unit squares in a row, an obstacle covering the edge between b and c
    /// let map = Map::from_toml_str(r#"
    /// regions = [
    ///   { name = "a", points = [[0, 0], [1, 0], [1, 1], [0, 1]] },
    ///   { name = "b", points = [[1, 0], [2, 0], [2, 1], [1, 1]] },
    ///   { name = "c", points = [[2, 0], [3, 0], [3, 1], [2, 1]] },
    /// ]
    /// obstacles = [ { name = "wall", points = [[1.9, -0.1], [2.1, -0.1], [2.1, 1.1], [1.9, 1.1]] } ]
    /// "#, "doc.toml").unwrap();
    /// assert_eq!(map.adjacency(), vec![(0, 1)]);
    /// assert_eq!(map.geometric_adjacency(), vec![(0, 1), (1, 2)]);
    /// assert_eq!(map.neighbors(1), &[0]);
    /// ```
    pub fn adjacency(&self) -> Vec<(usize, usize)> {
        self.adjacency.clone()
    }

    /// Adjacency ignoring obstacles: boundaries share a segment longer than the tolerance.
    pub fn geometric_adjacency(&self) -> Vec<(usize, usize)> {
        let mut v: Vec<(usize, usize)> = self
            .region_edges
            .iter()
            .enumerate()
            .flat_map(|(i, es)| {
                es.iter().flat_map(move |e| {
                    let len = geom::norm(geom::sub(e.b, e.a));
                    e.shared
                        .iter()
                        .filter(move |s| (s.1 - s.0) * len > 0.0 && s.2 > i)
                        .map(move |s| (i, s.2))
                })
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Neighbours of region `i` in the topology graph (ascending); empty for a bad index.
    pub fn neighbors(&self, i: usize) -> &[usize] {
        self.neighbors.get(i).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// Are regions `i` and `j` adjacent?
    pub fn are_adjacent(&self, i: usize, j: usize) -> bool {
        self.neighbors(i).contains(&j)
    }

    /// The transition faces between regions `i` and `j`: the pieces of their common boundary
    /// outside every obstacle (empty if they are not adjacent).
    pub fn transition_faces(&self, i: usize, j: usize) -> Vec<Segment> {
        let key = (i.min(j), i.max(j));
        if !self.are_adjacent(i, j) {
            return Vec::new();
        }
        self.faces
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, f)| f.clone())
            .unwrap_or_default()
    }

    /// The adjacency as region-name pairs.
    pub fn adjacency_names(&self) -> Vec<(&str, &str)> {
        self.adjacency
            .iter()
            .map(|&(i, j)| (self.regions[i].name.as_str(), self.regions[j].name.as_str()))
            .collect()
    }
}
