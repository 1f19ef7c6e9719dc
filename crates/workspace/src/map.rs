//! Map types and their validation.
//!
//! A [`Map`] is always valid: it can only be built through [`MapSpec::build`] (or the readers in
//! [`crate::io`], which go through it). Coordinates are in meters.

use geo::{Area, BooleanOps, Polygon, Validation};

use crate::error::{MapError, MapErrorKind};
use crate::geom::{self, BBox, P};

/// Largest accepted coordinate magnitude, in meters (after scaling).
pub const MAX_COORD: f64 = 1e9;

/// Relative tolerance: the map's tolerance is this times the diagonal of its bounding box.
pub const REL_TOLERANCE: f64 = 1e-6;

/// A named region of the workspace (a completion proposition of the mission).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Identifier (letters, digits, `_`; not starting with a digit).
    pub name: String,
    /// The polygon, in meters (holes allowed).
    pub polygon: Polygon<f64>,
}

/// A named obstacle. Obstacles may overlap regions and each other, and may stick out of the
/// boundary; the free workspace is the union of the regions minus the obstacles' interiors.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Identifier.
    pub name: String,
    /// The polygon, in meters.
    pub polygon: Polygon<f64>,
}

/// A polygon as written in a map file: raw coordinates (before `scale`), optional holes, and the
/// 1-based line of its entry (for error messages).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PolygonSpec {
    /// Name of the region / obstacle.
    pub name: String,
    /// Exterior ring (a closing point equal to the first one is allowed).
    pub points: Vec<[f64; 2]>,
    /// Hole rings.
    pub holes: Vec<Vec<[f64; 2]>>,
    /// Line of the entry in its file, if known.
    pub line: Option<usize>,
}

/// An unvalidated map, as read from a file. [`MapSpec::build`] validates it into a [`Map`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapSpec {
    /// Factor applied to every coordinate (default 1: coordinates in meters).
    pub scale: Option<f64>,
    /// The workspace boundary; default: the bounding box of the regions.
    pub boundary: Option<Vec<[f64; 2]>>,
    /// Line of the boundary entry, if known.
    pub boundary_line: Option<usize>,
    /// Line of the scale entry, if known.
    pub scale_line: Option<usize>,
    /// Regions, in order (their indices are the region indices of the [`Map`]).
    pub regions: Vec<PolygonSpec>,
    /// Obstacles.
    pub obstacles: Vec<PolygonSpec>,
}

/// An edge of a region with the parts of it shared with other regions: `(t0, t1, k)` means the
/// points `a + t (b - a)`, `t ∈ [t0, t1]`, lie on region `k`'s boundary too.
#[derive(Debug, Clone)]
pub(crate) struct Edge {
    pub a: P,
    pub b: P,
    pub shared: Vec<(f64, f64, usize)>,
}

/// The free pieces of the common boundary of a pair of regions.
pub(crate) type Face = ((usize, usize), Vec<(P, P)>);

/// A validated workspace map (meters).
///
/// ```
/// use workspace::Map;
/// let map = Map::from_toml_str(r#"
/// [[regions]]
/// name = "left"
/// points = [[0, 0], [1, 0], [1, 1], [0, 1]]
/// [[regions]]
/// name = "right"
/// points = [[1, 0], [2, 0], [2, 1], [1, 1]]
/// "#, "doc.toml").unwrap();
/// assert_eq!(map.regions().len(), 2);
/// assert_eq!(map.region_index("right"), Some(1));
/// assert_eq!(map.adjacency(), vec![(0, 1)]);
/// ```
#[derive(Debug, Clone)]
pub struct Map {
    pub(crate) boundary: Polygon<f64>,
    pub(crate) regions: Vec<Region>,
    pub(crate) obstacles: Vec<Obstacle>,
    pub(crate) tolerance: f64,
    pub(crate) bbox: BBox,
    pub(crate) region_bbox: Vec<BBox>,
    pub(crate) region_edges: Vec<Vec<Edge>>,
    pub(crate) obstacle_bbox: Vec<BBox>,
    pub(crate) obstacle_edges: Vec<Vec<(P, P)>>,
    pub(crate) adjacency: Vec<(usize, usize)>,
    pub(crate) neighbors: Vec<Vec<usize>>,
    pub(crate) faces: Vec<Face>,
}

impl Map {
    /// The workspace boundary.
    pub fn boundary(&self) -> &Polygon<f64> {
        &self.boundary
    }
    /// The regions; a region's index in this slice is its index everywhere in the API.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }
    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }
    /// Region `i`, if any.
    pub fn region(&self, i: usize) -> Option<&Region> {
        self.regions.get(i)
    }
    /// Index of the region named `name`.
    pub fn region_index(&self, name: &str) -> Option<usize> {
        self.regions.iter().position(|r| r.name == name)
    }
    /// The region names, in index order.
    pub fn region_names(&self) -> Vec<&str> {
        self.regions.iter().map(|r| r.name.as_str()).collect()
    }
    /// Length tolerance in meters: `REL_TOLERANCE` × the diagonal of the map's bounding box.
    /// Edges closer than this count as shared (hand-written maps have rounding).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }
    /// Bounding box of the map (boundary and regions): `([xmin, ymin], [xmax, ymax])`.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        (self.bbox.min, self.bbox.max)
    }
}

fn is_identifier(name: &str) -> Result<(), &'static str> {
    let mut chars = name.chars();
    match chars.next() {
        None => return Err("empty"),
        Some(c) if c.is_ascii_digit() => return Err("starts with a digit"),
        Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
            return Err("only ASCII letters, digits and `_` are allowed")
        }
        _ => {}
    }
    if chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Ok(())
    } else {
        Err("only ASCII letters, digits and `_` are allowed")
    }
}

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, line: Option<usize>, kind: MapErrorKind) -> MapError {
        MapError::new(self.file, line, kind)
    }

    /// Scale, check and clean one ring.
    fn ring(
        &self,
        what: &str,
        pts: &[[f64; 2]],
        scale: f64,
        line: Option<usize>,
    ) -> Result<Vec<P>, MapError> {
        let mut out: Vec<P> = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            if !p[0].is_finite() || !p[1].is_finite() {
                return Err(self.err(
                    line,
                    MapErrorKind::NonFinite {
                        what: what.into(),
                        index: i,
                    },
                ));
            }
            let q = [p[0] * scale, p[1] * scale];
            if !(q[0].abs() <= MAX_COORD && q[1].abs() <= MAX_COORD) {
                return Err(self.err(
                    line,
                    MapErrorKind::TooLarge {
                        what: what.into(),
                        index: i,
                    },
                ));
            }
            if out.last() != Some(&q) {
                out.push(q);
            }
        }
        while out.len() > 1 && out.first() == out.last() {
            out.pop();
        }
        if out.len() < 3 {
            return Err(self.err(
                line,
                MapErrorKind::TooFewPoints {
                    what: what.into(),
                    distinct: out.len(),
                },
            ));
        }
        if out.iter().all(|&p| geom::orient(out[0], out[1], p) == 0) {
            return Err(self.err(line, MapErrorKind::ZeroArea { what: what.into() }));
        }
        self.check_simple(what, &out, line)?;
        let bb = BBox::of(out.iter().copied());
        let d = bb.diagonal();
        let area = geom::ring_signed_area(&out).abs();
        if area.is_nan() || area <= 1e-12 * d * d {
            return Err(self.err(line, MapErrorKind::ZeroArea { what: what.into() }));
        }
        Ok(out)
    }

    fn check_simple(&self, what: &str, r: &[P], line: Option<usize>) -> Result<(), MapError> {
        let n = r.len();
        let e = |i: usize| (r[i], r[(i + 1) % n]);
        let bad = |i: usize, j: usize| {
            let (a, b) = e(i);
            let (c, d) = e(j);
            self.err(
                line,
                MapErrorKind::SelfIntersecting {
                    what: what.into(),
                    edge_a: i,
                    edge_b: j,
                    segments: format!(
                        "{}-{} and {}-{}",
                        geom::fmt_point(a),
                        geom::fmt_point(b),
                        geom::fmt_point(c),
                        geom::fmt_point(d)
                    ),
                },
            )
        };
        let boxes: Vec<BBox> = (0..n).map(|i| BBox::of([e(i).0, e(i).1])).collect();
        for i in 0..n {
            // adjacent edge i, i+1 share r[i+1]: they must not fold back onto each other
            let (a, b) = e(i);
            let (_, c) = e((i + 1) % n);
            if geom::orient(a, b, c) == 0 && geom::dot(geom::sub(a, b), geom::sub(c, b)) > 0.0 {
                return Err(bad(i, (i + 1) % n));
            }
            for j in i + 2..n {
                if i == 0 && j == n - 1 {
                    continue; // adjacent through the closing vertex
                }
                if !boxes[i].intersects(&boxes[j]) {
                    continue;
                }
                let (c, d) = e(j);
                if geom::segments_intersect(a, b, c, d) {
                    return Err(bad(i, j));
                }
            }
        }
        Ok(())
    }

    fn polygon(
        &self,
        what: &str,
        spec_points: &[[f64; 2]],
        holes: &[Vec<[f64; 2]>],
        scale: f64,
        line: Option<usize>,
    ) -> Result<Polygon<f64>, MapError> {
        let ext = self.ring(what, spec_points, scale, line)?;
        let mut hs = Vec::with_capacity(holes.len());
        for (k, h) in holes.iter().enumerate() {
            hs.push(self.ring(&format!("{what} hole {k}"), h, scale, line)?);
        }
        let poly = geom::polygon(&ext, &hs);
        if !hs.is_empty() {
            if let Err(e) = poly.check_validation() {
                return Err(self.err(
                    line,
                    MapErrorKind::BadHoles {
                        what: what.into(),
                        reason: e.to_string(),
                    },
                ));
            }
        }
        Ok(poly)
    }
}

impl MapSpec {
    /// Validate the spec into a [`Map`]; `file` names the source in error messages.
    ///
    /// Checks, in order: scale; at least one region; names (identifiers, unique over regions
    /// and obstacles); each polygon (finite coordinates of at most [`MAX_COORD`] m, at least 3
    /// distinct points, simple, positive area, holes inside and disjoint); regions inside the
    /// boundary; regions not overlapping by positive area (more than tolerance × map size).
    ///
    /// ```
    /// use workspace::{MapSpec, PolygonSpec, MapErrorKind};
    /// let bowtie = PolygonSpec {
    ///     name: "r".into(),
    ///     points: vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
    ///     ..Default::default()
    /// };
    /// let spec = MapSpec { regions: vec![bowtie], ..Default::default() };
    /// let err = spec.build("m.toml").unwrap_err();
    /// assert!(matches!(err.kind, MapErrorKind::SelfIntersecting { .. }));
    /// ```
    pub fn build(&self, file: &str) -> Result<Map, MapError> {
        let cx = Ctx { file };
        let scale = self.scale.unwrap_or(1.0);
        if !(scale.is_finite() && scale > 0.0) {
            return Err(cx.err(self.scale_line, MapErrorKind::BadScale(scale)));
        }
        if self.regions.is_empty() {
            return Err(cx.err(None, MapErrorKind::Empty));
        }
        // names
        let mut seen: std::collections::HashMap<&str, Option<usize>> = Default::default();
        for p in self.regions.iter().chain(self.obstacles.iter()) {
            if let Err(reason) = is_identifier(&p.name) {
                return Err(cx.err(
                    p.line,
                    MapErrorKind::BadName {
                        name: p.name.clone(),
                        reason,
                    },
                ));
            }
            if let Some(first) = seen.get(p.name.as_str()) {
                let first = match first {
                    Some(l) => format!("at line {l}"),
                    None => "earlier".into(),
                };
                return Err(cx.err(
                    p.line,
                    MapErrorKind::DuplicateName {
                        name: p.name.clone(),
                        first,
                    },
                ));
            }
            seen.insert(&p.name, p.line);
        }
        // polygons
        let polygons = |kind: &str, list: &[PolygonSpec]| {
            let one = |p: &PolygonSpec| {
                let what = format!("{kind} `{}`", p.name);
                let polygon = cx.polygon(&what, &p.points, &p.holes, scale, p.line)?;
                Ok((p.name.clone(), polygon))
            };
            list.iter().map(one).collect::<Result<Vec<_>, MapError>>()
        };
        let regions: Vec<Region> = polygons("region", &self.regions)?
            .into_iter()
            .map(|(name, polygon)| Region { name, polygon })
            .collect();
        let obstacles: Vec<Obstacle> = polygons("obstacle", &self.obstacles)?
            .into_iter()
            .map(|(name, polygon)| Obstacle { name, polygon })
            .collect();
        let region_bbox: Vec<BBox> = regions
            .iter()
            .map(|r| BBox::of(geom::rings(&r.polygon)[0].iter().copied()))
            .collect();
        let regions_bb = region_bbox.iter().fold(BBox::empty(), |a, b| a.union(b));
        let boundary = match &self.boundary {
            Some(b) => cx.polygon("boundary", b, &[], scale, self.boundary_line)?,
            None => geom::polygon(
                &[
                    regions_bb.min,
                    [regions_bb.max[0], regions_bb.min[1]],
                    regions_bb.max,
                    [regions_bb.min[0], regions_bb.max[1]],
                ],
                &[],
            ),
        };
        let bbox = regions_bb.union(&BBox::of(geom::rings(&boundary)[0].iter().copied()));
        let diag = bbox.diagonal();
        let tolerance = REL_TOLERANCE * diag;
        let area_tol = tolerance * diag;
        // inside the boundary
        for (r, p) in regions.iter().zip(&self.regions) {
            let outside = r.polygon.difference(&boundary).unsigned_area();
            if outside > area_tol {
                return Err(cx.err(
                    p.line,
                    MapErrorKind::OutsideBoundary {
                        name: r.name.clone(),
                        area: outside,
                    },
                ));
            }
        }
        // overlaps
        for j in 0..regions.len() {
            for i in 0..j {
                if !region_bbox[i].intersects(&region_bbox[j]) {
                    continue;
                }
                let area = regions[i]
                    .polygon
                    .intersection(&regions[j].polygon)
                    .unsigned_area();
                if area > area_tol {
                    return Err(cx.err(
                        self.regions[j].line,
                        MapErrorKind::Overlap {
                            a: regions[i].name.clone(),
                            b: regions[j].name.clone(),
                            area,
                        },
                    ));
                }
            }
        }
        Ok(Map::assemble(
            boundary,
            regions,
            obstacles,
            tolerance,
            bbox,
            region_bbox,
        ))
    }
}

impl Map {
    fn assemble(
        boundary: Polygon<f64>,
        regions: Vec<Region>,
        obstacles: Vec<Obstacle>,
        tolerance: f64,
        bbox: BBox,
        region_bbox: Vec<BBox>,
    ) -> Map {
        let raw_edges: Vec<Vec<(P, P)>> = regions.iter().map(|r| geom::edges(&r.polygon)).collect();
        let mut region_edges: Vec<Vec<Edge>> = Vec::with_capacity(regions.len());
        for (i, es) in raw_edges.iter().enumerate() {
            let mut out = Vec::with_capacity(es.len());
            for &(a, b) in es {
                let mut shared = Vec::new();
                let len = geom::norm(geom::sub(b, a));
                let mut ebox = BBox::of([a, b]);
                ebox.min = [ebox.min[0] - tolerance, ebox.min[1] - tolerance];
                ebox.max = [ebox.max[0] + tolerance, ebox.max[1] + tolerance];
                for (k, ks) in raw_edges.iter().enumerate() {
                    if k == i || !region_bbox[k].intersects(&ebox) {
                        continue;
                    }
                    for &(c, d) in ks {
                        if let Some((t0, t1)) = collinear_overlap(a, b, len, c, d, tolerance) {
                            shared.push((t0, t1, k));
                        }
                    }
                }
                shared.sort_by(|x, y| x.0.total_cmp(&y.0));
                out.push(Edge { a, b, shared });
            }
            region_edges.push(out);
        }
        let obstacle_edges: Vec<Vec<(P, P)>> =
            obstacles.iter().map(|o| geom::edges(&o.polygon)).collect();
        let obstacle_bbox: Vec<BBox> = obstacle_edges
            .iter()
            .map(|es| BBox::of(es.iter().map(|e| e.0)))
            .collect();
        let mut map = Map {
            boundary,
            regions,
            obstacles,
            tolerance,
            bbox,
            region_bbox,
            region_edges,
            obstacle_bbox,
            obstacle_edges,
            adjacency: Vec::new(),
            neighbors: Vec::new(),
            faces: Vec::new(),
        };
        crate::adjacency::compute(&mut map);
        map
    }
}

/// If the segment cd lies along ab (both ends within `tol` of the line ab) and their overlap is
/// longer than `tol`, the overlap as parameters on ab.
fn collinear_overlap(a: P, b: P, len: f64, c: P, d: P, tol: f64) -> Option<(f64, f64)> {
    if len <= tol {
        return None;
    }
    if geom::line_dist(a, b, c) > tol || geom::line_dist(a, b, d) > tol {
        return None;
    }
    let u = geom::sub(b, a);
    let tc = geom::dot(geom::sub(c, a), u) / (len * len);
    let td = geom::dot(geom::sub(d, a), u) / (len * len);
    let t0 = tc.min(td).max(0.0);
    let t1 = tc.max(td).min(1.0);
    if (t1 - t0) * len > tol {
        Some((t0, t1))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers() {
        assert!(is_identifier("r1").is_ok());
        assert!(is_identifier("_x_2").is_ok());
        assert!(is_identifier("1r").is_err());
        assert!(is_identifier("").is_err());
        assert!(is_identifier("a-b").is_err());
        assert!(is_identifier("é").is_err());
    }
}
