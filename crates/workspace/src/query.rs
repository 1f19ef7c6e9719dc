//! Geometric queries for the funnel layer: points, convex polygons and ellipses (the
//! xy-projections of funnel slices) against unions of regions minus obstacles.
//!
//! The fast path: build an [`AllowedSet`] once per set of regions ([`Map::allowed`]); it holds
//! the boundary of the union of the set's regions (edges shared by two members are interior and
//! left out) and the obstacle edges, with bounding boxes. Then:
//!
//! - a point is allowed iff it lies in a (closed) member region and in no obstacle's interior;
//! - a compact convex set `K` (ellipse, convex polygon) lies in the allowed set iff its center is
//!   allowed and no boundary segment meets `K`'s interior. For an ellipse `{p : (p−c)ᵀM(p−c) ≤ 1}`
//!   that is tested exactly in the coordinates `q = Lᵀ(p − c)` (`M = LLᵀ`), where the ellipse is
//!   the unit disk: each segment's distance to the origin must be at least 1. Touching the
//!   boundary is allowed.

use crate::error::QueryError;
use crate::geom::{self, BBox, P};
use crate::map::Map;

pub use crate::adjacency::Segment;

/// A set of regions of one map (a bit set over region indices).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct RegionSet {
    bits: Vec<u64>,
}

impl RegionSet {
    /// The empty set.
    pub fn new() -> Self {
        Self::default()
    }
    /// The set of the given indices.
    pub fn from_indices(indices: impl IntoIterator<Item = usize>) -> Self {
        let mut s = Self::new();
        for i in indices {
            s.insert(i);
        }
        s
    }
    /// Add region `i`.
    pub fn insert(&mut self, i: usize) {
        let w = i / 64;
        if self.bits.len() <= w {
            self.bits.resize(w + 1, 0);
        }
        self.bits[w] |= 1 << (i % 64);
    }
    /// Is region `i` in the set?
    pub fn contains(&self, i: usize) -> bool {
        self.bits
            .get(i / 64)
            .is_some_and(|w| w >> (i % 64) & 1 == 1)
    }
    /// The indices, ascending.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.bits.iter().enumerate().flat_map(|(w, &b)| {
            (0..64)
                .filter(move |k| b >> k & 1 == 1)
                .map(move |k| w * 64 + k)
        })
    }
    /// Number of members.
    pub fn len(&self) -> usize {
        self.bits.iter().map(|b| b.count_ones() as usize).sum()
    }
    /// No member?
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An ellipse `{p : (p − c)ᵀ M (p − c) ≤ 1}` with `M` symmetric positive definite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    center: P,
    m: [[f64; 2]; 2],
    // Lᵀ = [[l11, l21], [0, l22]] with M = L Lᵀ
    l11: f64,
    l21: f64,
    l22: f64,
    half: P,
}

impl Ellipse {
    /// The ellipse `{p : (p − center)ᵀ m (p − center) ≤ 1}`. `m` must be symmetric (up to
    /// 1e-9 relative) positive definite with finite entries.
    ///
    /// ```
    /// use workspace::Ellipse;
    /// let e = Ellipse::new([1.0, 2.0], [[4.0, 0.0], [0.0, 1.0]]).unwrap(); // semi-axes 0.5, 1
    /// assert!(e.contains([1.4, 2.0]) && !e.contains([1.6, 2.0]));
    /// assert!(Ellipse::new([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]]).is_err()); // indefinite
    /// ```
    pub fn new(center: [f64; 2], m: [[f64; 2]; 2]) -> Result<Self, QueryError> {
        if !center
            .iter()
            .chain(m.iter().flatten())
            .all(|x| x.is_finite())
        {
            return Err(QueryError::BadEllipse("non-finite value"));
        }
        let (a, b1, b2, d) = (m[0][0], m[0][1], m[1][0], m[1][1]);
        if (b1 - b2).abs() > 1e-9 * (b1.abs() + b2.abs()) {
            return Err(QueryError::BadEllipse("matrix is not symmetric"));
        }
        let b = 0.5 * (b1 + b2);
        let det = a * d - b * b;
        if !(a > 0.0 && d > 0.0 && det > 0.0 && det.is_finite()) {
            return Err(QueryError::BadEllipse("matrix is not positive definite"));
        }
        let l11 = a.sqrt();
        let l21 = b / l11;
        let r = d - l21 * l21;
        if r.is_nan() || r <= 0.0 {
            return Err(QueryError::BadEllipse("matrix is numerically singular"));
        }
        let l22 = r.sqrt();
        let half = [(d / det).sqrt(), (a / det).sqrt()];
        if !(half[0].is_finite() && half[1].is_finite()) {
            return Err(QueryError::BadEllipse("ellipse too large"));
        }
        Ok(Ellipse {
            center,
            m: [[a, b], [b, d]],
            l11,
            l21,
            l22,
            half,
        })
    }

    /// The ellipse `{p : (p − center)ᵀ Σ⁻¹ (p − center) ≤ 1}`. The xy-projection of an
    /// ellipsoid `{x : (x − x₀)ᵀ P (x − x₀) ≤ 1}` is this ellipse with `Σ` the upper-left 2×2
    /// block of `P⁻¹`.
    ///
    /// ```
    /// use workspace::Ellipse;
    /// let e = Ellipse::from_inverse([0.0, 0.0], [[4.0, 0.0], [0.0, 1.0]]).unwrap(); // semi-axes 2, 1
    /// assert!(e.contains([1.9, 0.0]) && !e.contains([0.0, 1.1]));
    /// ```
    pub fn from_inverse(center: [f64; 2], sigma: [[f64; 2]; 2]) -> Result<Self, QueryError> {
        let (a, b, d) = (sigma[0][0], 0.5 * (sigma[0][1] + sigma[1][0]), sigma[1][1]);
        if (sigma[0][1] - sigma[1][0]).abs() > 1e-9 * (sigma[0][1].abs() + sigma[1][0].abs()) {
            return Err(QueryError::BadEllipse("matrix is not symmetric"));
        }
        let det = a * d - b * b;
        if !(a > 0.0 && det > 0.0 && det.is_finite()) {
            return Err(QueryError::BadEllipse("matrix is not positive definite"));
        }
        Ellipse::new(center, [[d / det, -b / det], [-b / det, a / det]])
    }

    /// The center.
    pub fn center(&self) -> [f64; 2] {
        self.center
    }
    /// The matrix `M`.
    pub fn matrix(&self) -> [[f64; 2]; 2] {
        self.m
    }
    /// Half widths of the bounding box: `[sqrt((M⁻¹)₁₁), sqrt((M⁻¹)₂₂)]`.
    pub fn half_extents(&self) -> [f64; 2] {
        self.half
    }
    /// The same ellipse with every radius multiplied by `k > 0`.
    pub fn scaled(&self, k: f64) -> Result<Self, QueryError> {
        let s = 1.0 / (k * k);
        Ellipse::new(
            self.center,
            [
                [self.m[0][0] * s, self.m[0][1] * s],
                [self.m[1][0] * s, self.m[1][1] * s],
            ],
        )
    }
    #[inline]
    fn unit_coords(&self, p: P) -> P {
        let dx = p[0] - self.center[0];
        let dy = p[1] - self.center[1];
        [self.l11 * dx + self.l21 * dy, self.l22 * dy]
    }
    /// The point `c + L⁻ᵀ u` for `u` in unit-disk coordinates (`|u| = 1`: on the boundary).
    pub fn from_unit(&self, u: [f64; 2]) -> [f64; 2] {
        let y = u[1] / self.l22;
        let x = (u[0] - self.l21 * y) / self.l11;
        [self.center[0] + x, self.center[1] + y]
    }
    /// Is `p` in the (closed) ellipse?
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let q = self.unit_coords(p);
        geom::dot(q, q) <= 1.0
    }
    fn bbox(&self) -> BBox {
        BBox {
            min: [self.center[0] - self.half[0], self.center[1] - self.half[1]],
            max: [self.center[0] + self.half[0], self.center[1] + self.half[1]],
        }
    }
    /// Does the segment meet the ellipse's interior?
    #[inline]
    fn segment_hits_interior(&self, a: P, b: P) -> bool {
        geom::seg_origin_dist_sq(self.unit_coords(a), self.unit_coords(b)) < 1.0
    }
}

/// A convex polygon (counter-clockwise after construction).
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPolygon {
    pts: Vec<P>,
    bbox: BBox,
}

impl ConvexPolygon {
    /// A convex polygon from its vertices in order (either orientation; collinear vertices
    /// allowed). Errors: non-finite points, fewer than 3 distinct points, zero area, not convex.
    ///
    /// ```
    /// use workspace::ConvexPolygon;
    /// assert!(ConvexPolygon::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]).is_ok());
    /// assert!(ConvexPolygon::new(&[[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [1.0, 1.0]]).is_err());
    /// ```
    pub fn new(points: &[[f64; 2]]) -> Result<Self, QueryError> {
        if !points.iter().flatten().all(|x| x.is_finite()) {
            return Err(QueryError::BadPolygon("non-finite point"));
        }
        let mut pts: Vec<P> = Vec::with_capacity(points.len());
        for &p in points {
            if pts.last() != Some(&p) {
                pts.push(p);
            }
        }
        while pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        if pts.len() < 3 {
            return Err(QueryError::BadPolygon("fewer than 3 distinct points"));
        }
        let area = geom::ring_signed_area(&pts);
        if area == 0.0 || !area.is_finite() {
            return Err(QueryError::BadPolygon("zero area"));
        }
        if area < 0.0 {
            pts.reverse();
        }
        let n = pts.len();
        let mut turn = 0.0;
        for i in 0..n {
            let (a, b, c) = (pts[i], pts[(i + 1) % n], pts[(i + 2) % n]);
            if geom::orient(a, b, c) < 0 {
                return Err(QueryError::BadPolygon("not convex"));
            }
            let (u, v) = (geom::sub(b, a), geom::sub(c, b));
            turn += geom::cross(u, v).atan2(geom::dot(u, v));
        }
        if turn > 2.0 * std::f64::consts::PI + 1e-6 {
            return Err(QueryError::BadPolygon("not convex (winds more than once)"));
        }
        let bbox = BBox::of(pts.iter().copied());
        Ok(ConvexPolygon { pts, bbox })
    }
    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.pts
    }
    /// A point of the interior (the vertex average).
    pub fn interior_point(&self) -> [f64; 2] {
        let n = self.pts.len() as f64;
        let s = self
            .pts
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        [s[0] / n, s[1] / n]
    }
    /// Does the closed segment ab meet the polygon's interior? (Cyrus–Beck with strict
    /// half-planes.)
    fn segment_hits_interior(&self, a: P, b: P) -> bool {
        let n = self.pts.len();
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let d = geom::sub(b, a);
        for i in 0..n {
            let v = self.pts[i];
            let e = geom::sub(self.pts[(i + 1) % n], v);
            let n0 = geom::cross(e, geom::sub(a, v));
            let n1 = geom::cross(e, d);
            if n1 == 0.0 {
                if n0 <= 0.0 {
                    return false;
                }
            } else {
                let t = -n0 / n1;
                if n1 > 0.0 {
                    lo = lo.max(t);
                } else {
                    hi = hi.min(t);
                }
            }
        }
        lo < hi && lo < 1.0 && hi > 0.0
    }
}

/// The union of a set of regions minus the obstacles, prepared for fast queries.
#[derive(Debug, Clone)]
pub struct AllowedSet<'a> {
    map: &'a Map,
    members: Vec<usize>,
    segments: Vec<(P, P)>,
    seg_bbox: Vec<BBox>,
}

impl Map {
    /// Prepare the union of the regions in `set` minus the obstacles for queries (indices not
    /// in the map are ignored).
    ///
    /// ```
    /// use workspace::{Map, Ellipse, RegionSet};
    /// let map = Map::from_toml_str(r#"
    /// regions = [
    ///   { name = "a", points = [[0, 0], [1, 0], [1, 1], [0, 1]] },
    ///   { name = "b", points = [[1, 0], [2, 0], [2, 1], [1, 1]] },
    /// ]"#, "doc.toml").unwrap();
    /// // a disk of radius 0.3 on the edge between a and b
    /// let e = Ellipse::new([1.0, 0.5], [[1.0 / 0.09, 0.0], [0.0, 1.0 / 0.09]]).unwrap();
    /// let ab = map.allowed(&RegionSet::from_indices([0, 1]));
    /// let a = map.allowed(&RegionSet::from_indices([0]));
    /// assert!(ab.contains_ellipse(&e));
    /// assert!(!a.contains_ellipse(&e));
    /// assert_eq!(map.regions_touched_by_ellipse(&e), vec![0, 1]);
    /// ```
    pub fn allowed(&self, set: &RegionSet) -> AllowedSet<'_> {
        let members: Vec<usize> = set.iter().filter(|&i| i < self.regions.len()).collect();
        let mut segments = Vec::new();
        let mut union_bb = BBox::empty();
        for &i in &members {
            union_bb = union_bb.union(&self.region_bbox[i]);
            for e in &self.region_edges[i] {
                let mut cuts: Vec<(f64, f64)> = e
                    .shared
                    .iter()
                    .filter(|s| set.contains(s.2))
                    .map(|s| (s.0, s.1))
                    .collect();
                cuts.sort_by(|x, y| x.0.total_cmp(&y.0));
                let mut t = 0.0;
                for (s, f) in cuts {
                    if s > t {
                        segments.push((geom::lerp(e.a, e.b, t), geom::lerp(e.a, e.b, s)));
                    }
                    t = f64::max(t, f);
                }
                if t < 1.0 {
                    segments.push((geom::lerp(e.a, e.b, t), e.b));
                }
            }
        }
        for (o, es) in self.obstacle_edges.iter().enumerate() {
            if self.obstacle_bbox[o].intersects(&union_bb) {
                segments.extend(es.iter().copied());
            }
        }
        let seg_bbox = segments.iter().map(|&(a, b)| BBox::of([a, b])).collect();
        AllowedSet {
            map: self,
            members,
            segments,
            seg_bbox,
        }
    }

    /// The free workspace: all regions minus the obstacles.
    pub fn free_space(&self) -> AllowedSet<'_> {
        self.allowed(&self.all_regions())
    }

    /// The set of all regions.
    pub fn all_regions(&self) -> RegionSet {
        RegionSet::from_indices(0..self.regions.len())
    }

    /// The set of the named regions.
    pub fn region_set<S: AsRef<str>>(&self, names: &[S]) -> Result<RegionSet, QueryError> {
        let mut s = RegionSet::new();
        for n in names {
            let n = n.as_ref();
            s.insert(
                self.region_index(n)
                    .ok_or_else(|| QueryError::UnknownRegion(n.to_string()))?,
            );
        }
        Ok(s)
    }

    /// The first region (lowest index) whose closed polygon contains `p` (points on a shared
    /// edge belong to both regions; the lower index is returned). Obstacles are ignored.
    ///
    /// ```
    /// use workspace::Map;
    /// let map = Map::from_toml_str(r#"
    /// regions = [
    ///   { name = "a", points = [[0, 0], [1, 0], [1, 1], [0, 1]] },
    ///   { name = "b", points = [[1, 0], [2, 0], [2, 1], [1, 1]] },
    /// ]"#, "doc.toml").unwrap();
    /// assert_eq!(map.region_containing([1.5, 0.5]), Some(1));
    /// assert_eq!(map.region_containing([1.0, 0.5]), Some(0));
    /// assert_eq!(map.region_containing([3.0, 0.5]), None);
    /// ```
    pub fn region_containing(&self, p: [f64; 2]) -> Option<usize> {
        (0..self.regions.len()).find(|&i| {
            self.region_bbox[i].contains(p)
                && geom::point_position(&self.regions[i].polygon, p) >= 0
        })
    }

    /// Is `p` strictly inside some obstacle?
    pub fn in_obstacle(&self, p: [f64; 2]) -> bool {
        (0..self.obstacles.len()).any(|o| {
            self.obstacle_bbox[o].contains(p)
                && geom::point_position(&self.obstacles[o].polygon, p) > 0
        })
    }

    /// Is `p` in the free workspace (in a region, not strictly inside an obstacle)?
    pub fn is_free(&self, p: [f64; 2]) -> bool {
        self.region_containing(p).is_some() && !self.in_obstacle(p)
    }

    /// The regions whose interior meets the ellipse's interior (positive-area intersection),
    /// ascending. Obstacles are ignored. These are the regions a funnel slice touches.
    pub fn regions_touched_by_ellipse(&self, e: &Ellipse) -> Vec<usize> {
        let bb = e.bbox();
        (0..self.regions.len())
            .filter(|&i| {
                self.region_bbox[i].intersects(&bb)
                    && (geom::point_position(&self.regions[i].polygon, e.center) > 0
                        || self.region_edges[i].iter().any(|s| {
                            BBox::of([s.a, s.b]).intersects(&bb)
                                && e.segment_hits_interior(s.a, s.b)
                        }))
            })
            .collect()
    }

    /// The regions whose interior meets the convex polygon's interior, ascending.
    pub fn regions_touched_by_polygon(&self, poly: &ConvexPolygon) -> Vec<usize> {
        let c = poly.interior_point();
        (0..self.regions.len())
            .filter(|&i| {
                self.region_bbox[i].intersects(&poly.bbox)
                    && (geom::point_position(&self.regions[i].polygon, c) > 0
                        || self.region_edges[i].iter().any(|s| {
                            BBox::of([s.a, s.b]).intersects(&poly.bbox)
                                && poly.segment_hits_interior(s.a, s.b)
                        }))
            })
            .collect()
    }

    /// The obstacles whose interior meets the ellipse's interior, ascending.
    pub fn obstacles_touched_by_ellipse(&self, e: &Ellipse) -> Vec<usize> {
        let bb = e.bbox();
        (0..self.obstacles.len())
            .filter(|&o| {
                self.obstacle_bbox[o].intersects(&bb)
                    && (geom::point_position(&self.obstacles[o].polygon, e.center) > 0
                        || self.obstacle_edges[o]
                            .iter()
                            .any(|&(a, b)| e.segment_hits_interior(a, b)))
            })
            .collect()
    }
}

impl AllowedSet<'_> {
    /// The member regions, ascending.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// The boundary of the union of the members (shared edges left out) and the nearby
    /// obstacle edges.
    pub fn boundary_segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Is `p` in a member region (closed) and in no obstacle's interior?
    pub fn contains_point(&self, p: [f64; 2]) -> bool {
        let m = self.map;
        self.members.iter().any(|&i| {
            m.region_bbox[i].contains(p) && geom::point_position(&m.regions[i].polygon, p) >= 0
        }) && !m.in_obstacle(p)
    }

    /// The distance from `p` to the nearest boundary segment (region edges not shared within
    /// the set, and obstacle edges).
    pub fn clearance(&self, p: [f64; 2]) -> f64 {
        self.segments
            .iter()
            .map(|&(a, b)| {
                let (d, q) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
                let len2 = d[0] * d[0] + d[1] * d[1];
                let t = if len2 > 0.0 {
                    ((q[0] * d[0] + q[1] * d[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (q[0] - t * d[0]).hypot(q[1] - t * d[1])
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A point uniform among the points of the set at least `margin` from its boundary (its
    /// interior in that sense), by rejection sampling in the members' bounding box with
    /// `uniform` (values in [0, 1)); `None` when `tries` draws found none.
    pub fn sample_interior(
        &self,
        margin: f64,
        uniform: &mut dyn FnMut() -> f64,
        tries: usize,
    ) -> Option<[f64; 2]> {
        let bb = self
            .members
            .iter()
            .fold(BBox::empty(), |b, &i| b.union(&self.map.region_bbox[i]));
        (0..tries).find_map(|_| {
            let p = [
                bb.min[0] + uniform() * (bb.max[0] - bb.min[0]),
                bb.min[1] + uniform() * (bb.max[1] - bb.min[1]),
            ];
            (self.contains_point(p) && self.clearance(p) >= margin).then_some(p)
        })
    }

    /// Is the whole (closed) ellipse in the allowed set? Touching its boundary is allowed.
    pub fn contains_ellipse(&self, e: &Ellipse) -> bool {
        if !self.contains_point(e.center) {
            return false;
        }
        let bb = e.bbox();
        !self
            .segments
            .iter()
            .zip(&self.seg_bbox)
            .any(|(&(a, b), sb)| sb.intersects(&bb) && e.segment_hits_interior(a, b))
    }

    /// Is the whole convex polygon in the allowed set? Touching its boundary is allowed.
    pub fn contains_convex_polygon(&self, poly: &ConvexPolygon) -> bool {
        if !self.contains_point(poly.interior_point()) {
            return false;
        }
        !self
            .segments
            .iter()
            .zip(&self.seg_bbox)
            .any(|(&(a, b), sb)| sb.intersects(&poly.bbox) && poly.segment_hits_interior(a, b))
    }
}
