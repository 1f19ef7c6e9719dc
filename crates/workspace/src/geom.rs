//! Small geometric primitives on `[f64; 2]` points (crate-internal).

use geo::{Coord, Kernel, LineString, Orientation, Polygon};

pub(crate) type P = [f64; 2];

#[inline]
pub(crate) fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
pub(crate) fn dot(a: P, b: P) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline]
pub(crate) fn cross(a: P, b: P) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

#[inline]
pub(crate) fn norm(a: P) -> f64 {
    a[0].hypot(a[1])
}

#[inline]
pub(crate) fn lerp(a: P, b: P, t: f64) -> P {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

fn c(p: P) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

/// Robust orientation of (a, b, p): 1 counter-clockwise, -1 clockwise, 0 collinear.
pub(crate) fn orient(a: P, b: P, p: P) -> i8 {
    match geo::kernels::RobustKernel::orient2d(c(a), c(b), c(p)) {
        Orientation::CounterClockwise => 1,
        Orientation::Clockwise => -1,
        Orientation::Collinear => 0,
    }
}

fn on_segment_collinear(a: P, b: P, p: P) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Do the closed segments ab and cd share a point?
pub(crate) fn segments_intersect(a: P, b: P, c_: P, d: P) -> bool {
    let o1 = orient(a, b, c_);
    let o2 = orient(a, b, d);
    let o3 = orient(c_, d, a);
    let o4 = orient(c_, d, b);
    if o1 * o2 < 0 && o3 * o4 < 0 {
        return true;
    }
    (o1 == 0 && on_segment_collinear(a, b, c_))
        || (o2 == 0 && on_segment_collinear(a, b, d))
        || (o3 == 0 && on_segment_collinear(c_, d, a))
        || (o4 == 0 && on_segment_collinear(c_, d, b))
}

/// Parameter t on ab of the crossing with the line through cd, if the segments cross
/// (non-parallel, both parameters within [0, 1]).
pub(crate) fn segment_crossing_param(a: P, b: P, c_: P, d: P) -> Option<f64> {
    let r = sub(b, a);
    let s = sub(d, c_);
    let den = cross(r, s);
    if den == 0.0 {
        return None;
    }
    let qp = sub(c_, a);
    let t = cross(qp, s) / den;
    let u = cross(qp, r) / den;
    if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
        Some(t)
    } else {
        None
    }
}

/// Squared distance from the origin to the segment pq.
#[inline]
pub(crate) fn seg_origin_dist_sq(p: P, q: P) -> f64 {
    let d = sub(q, p);
    let dd = dot(d, d);
    let t = if dd > 0.0 {
        (-dot(p, d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = lerp(p, q, t);
    dot(x, x)
}

/// Perpendicular distance of p from the line through ab (ab of positive length).
pub(crate) fn line_dist(a: P, b: P, p: P) -> f64 {
    let d = sub(b, a);
    cross(d, sub(p, a)).abs() / norm(d)
}

/// Shoelace signed area of a ring given without its closing point.
pub(crate) fn ring_signed_area(r: &[P]) -> f64 {
    let n = r.len();
    if n < 3 {
        return 0.0;
    }
    let o = r[0];
    let mut s = 0.0;
    for i in 1..n - 1 {
        s += cross(sub(r[i], o), sub(r[i + 1], o));
    }
    s / 2.0
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BBox {
    pub min: P,
    pub max: P,
}

impl BBox {
    pub(crate) fn empty() -> Self {
        BBox {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
        }
    }
    pub(crate) fn of(points: impl IntoIterator<Item = P>) -> Self {
        let mut b = BBox::empty();
        for p in points {
            b.add(p);
        }
        b
    }
    pub(crate) fn add(&mut self, p: P) {
        self.min = [self.min[0].min(p[0]), self.min[1].min(p[1])];
        self.max = [self.max[0].max(p[0]), self.max[1].max(p[1])];
    }
    pub(crate) fn union(&self, o: &BBox) -> BBox {
        BBox {
            min: [self.min[0].min(o.min[0]), self.min[1].min(o.min[1])],
            max: [self.max[0].max(o.max[0]), self.max[1].max(o.max[1])],
        }
    }
    #[inline]
    pub(crate) fn intersects(&self, o: &BBox) -> bool {
        self.min[0] <= o.max[0]
            && o.min[0] <= self.max[0]
            && self.min[1] <= o.max[1]
            && o.min[1] <= self.max[1]
    }
    #[inline]
    pub(crate) fn contains(&self, p: P) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
    pub(crate) fn diagonal(&self) -> f64 {
        norm(sub(self.max, self.min))
    }
}

/// The rings of a polygon as point lists without the closing point.
pub(crate) fn rings(poly: &Polygon<f64>) -> Vec<Vec<P>> {
    std::iter::once(poly.exterior())
        .chain(poly.interiors().iter())
        .map(ring_points)
        .collect()
}

pub(crate) fn ring_points(ls: &LineString<f64>) -> Vec<P> {
    let mut v: Vec<P> = ls.coords().map(|c| [c.x, c.y]).collect();
    if v.len() > 1 && v.first() == v.last() {
        v.pop();
    }
    v
}

/// Edges (a, b) of all rings of a polygon.
pub(crate) fn edges(poly: &Polygon<f64>) -> Vec<(P, P)> {
    let mut out = Vec::new();
    for r in rings(poly) {
        let n = r.len();
        for i in 0..n {
            out.push((r[i], r[(i + 1) % n]));
        }
    }
    out
}

/// Build a geo polygon from rings without closing points.
pub(crate) fn polygon(exterior: &[P], holes: &[Vec<P>]) -> Polygon<f64> {
    let ls = |r: &[P]| LineString::from(r.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>());
    Polygon::new(ls(exterior), holes.iter().map(|h| ls(h)).collect())
}

/// Point position in a closed polygon: 1 inside, 0 on the boundary, -1 outside.
pub(crate) fn point_position(poly: &Polygon<f64>, p: P) -> i8 {
    use geo::coordinate_position::{CoordPos, CoordinatePosition};
    match poly.coordinate_position(&c(p)) {
        CoordPos::Inside => 1,
        CoordPos::OnBoundary => 0,
        CoordPos::Outside => -1,
    }
}

pub(crate) fn fmt_point(p: P) -> String {
    format!("({}, {})", p[0], p[1])
}
