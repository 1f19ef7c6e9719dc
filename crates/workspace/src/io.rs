//! Map files: the TOML format, and import of LTLMoP `.regions` files and of the reasyns-derived
//! JSON layout of `examples/inspection/map-facts.json`.
//!
//! # The TOML format
//!
//! ```toml
//! # units: meters after multiplying by `scale` (optional, default 1)
//! scale = 0.5
//! # optional; default: the bounding box of the regions
//! boundary = [[0, 0], [8, 0], [8, 2], [0, 2]]
//!
//! [[regions]]
//! name = "r1"                      # letters, digits, `_`; not starting with a digit
//! points = [[0, 0], [4, 0], [4, 2], [0, 2]]
//! holes = []                       # optional: list of rings
//!
//! [[regions]]
//! name = "r2"
//! points = [[4, 0], [8, 0], [8, 2], [4, 2]]
//!
//! [[obstacles]]
//! name = "pillar"                  # optional: default `obstacle<N>`
//! points = [[1, 1], [2, 1], [2, 1.5]]
//! ```
//!
//! Polygons are lists of `[x, y]` points, in either orientation, with or without a closing point.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::error::{MapError, MapErrorKind};
use crate::geom;
use crate::map::{Map, MapSpec, PolygonSpec};

type Pt = [f64; 2];

fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// File bytes as text; non-UTF-8 input is an error at the line and column of the first bad byte.
fn decode_utf8(file: &str, bytes: Vec<u8>) -> Result<String, MapError> {
    String::from_utf8(bytes).map_err(|e| {
        let bytes = e.as_bytes();
        let at = e.utf8_error().valid_up_to();
        let good = &bytes[..at];
        let start = good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let col = std::str::from_utf8(&good[start..]).map_or(at - start, |s| s.chars().count()) + 1;
        MapError::new(
            file,
            Some(good.iter().filter(|&&b| b == b'\n').count() + 1),
            MapErrorKind::NotUtf8 {
                byte: bytes[at],
                col,
            },
        )
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlMap {
    scale: Option<Spanned<f64>>,
    boundary: Option<Spanned<TomlRing>>,
    #[serde(default)]
    regions: Vec<Spanned<TomlPoly>>,
    #[serde(default)]
    obstacles: Vec<Spanned<TomlPoly>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlPoly {
    name: Option<Spanned<String>>,
    points: Spanned<TomlRing>,
    #[serde(default)]
    holes: Vec<TomlRing>,
}

/// A ring as written: each point is checked to have exactly two coordinates.
type TomlRing = Vec<Spanned<Vec<f64>>>;

fn toml_ring(text: &str, file: &str, what: &str, ring: TomlRing) -> Result<Vec<Pt>, MapError> {
    ring.into_iter()
        .enumerate()
        .map(|(i, p)| {
            let line = line_of(text, p.span().start);
            match p.into_inner()[..] {
                [x, y] => Ok([x, y]),
                ref v => Err(MapError::new(
                    file,
                    Some(line),
                    MapErrorKind::Syntax(format!(
                        "{what}: point {i} has {} coordinates, expected [x, y]",
                        v.len()
                    )),
                )),
            }
        })
        .collect()
}

/// Parse the TOML map format into an unvalidated [`MapSpec`] (entries carry their lines).
pub fn parse_toml(text: &str, file: &str) -> Result<MapSpec, MapError> {
    let raw: TomlMap = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start));
        MapError::new(
            file,
            line,
            MapErrorKind::Syntax(e.message().trim().to_string()),
        )
    })?;
    let poly = |p: Spanned<TomlPoly>, kind: &str, i: usize| -> Result<PolygonSpec, MapError> {
        let entry_line = line_of(text, p.span().start);
        let p = p.into_inner();
        let (name, line) = match p.name {
            Some(n) => {
                let l = line_of(text, n.span().start);
                (n.into_inner(), l)
            }
            None if kind == "obstacle" => (
                format!("obstacle{}", i + 1),
                line_of(text, p.points.span().start),
            ),
            None => {
                return Err(MapError::new(
                    file,
                    Some(entry_line),
                    MapErrorKind::Syntax(format!("{kind} {} has no `name`", i + 1)),
                ))
            }
        };
        let what = format!("{kind} `{name}`");
        let points = toml_ring(text, file, &what, p.points.into_inner())?;
        let holes = p
            .holes
            .into_iter()
            .enumerate()
            .map(|(k, h)| toml_ring(text, file, &format!("{what} hole {k}"), h))
            .collect::<Result<_, _>>()?;
        Ok(PolygonSpec {
            name,
            points,
            holes,
            line: Some(line),
        })
    };
    if raw.regions.is_empty() {
        // The whole file is at fault: point at its start.
        return Err(MapError::new(file, Some(1), MapErrorKind::Empty));
    }
    let mut spec = MapSpec::default();
    if let Some(s) = raw.scale {
        spec.scale_line = Some(line_of(text, s.span().start));
        spec.scale = Some(s.into_inner());
    }
    if let Some(b) = raw.boundary {
        spec.boundary_line = Some(line_of(text, b.span().start));
        spec.boundary = Some(toml_ring(text, file, "boundary", b.into_inner())?);
    }
    for (i, r) in raw.regions.into_iter().enumerate() {
        spec.regions.push(poly(r, "region", i)?);
    }
    for (i, o) in raw.obstacles.into_iter().enumerate() {
        spec.obstacles.push(poly(o, "obstacle", i)?);
    }
    Ok(spec)
}

fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x}")
    }
}

fn fmt_ring(r: &[Pt]) -> String {
    let pts: Vec<String> = r
        .iter()
        .map(|p| format!("[{}, {}]", fmt_num(p[0]), fmt_num(p[1])))
        .collect();
    format!("[{}]", pts.join(", "))
}

impl MapSpec {
    /// Write the spec in the TOML map format (coordinates as given, with `scale` if set).
    pub fn to_toml(&self) -> String {
        let mut s = String::from("# dynabs workspace map; coordinates × scale = meters\n");
        if let Some(k) = self.scale {
            s += &format!("scale = {}\n", fmt_num(k));
        }
        if let Some(b) = &self.boundary {
            s += &format!("boundary = {}\n", fmt_ring(b));
        }
        for (kind, list) in [("regions", &self.regions), ("obstacles", &self.obstacles)] {
            for p in list {
                s += &format!(
                    "\n[[{kind}]]\nname = {}\npoints = {}\n",
                    toml::Value::String(p.name.clone()),
                    fmt_ring(&p.points)
                );
                if !p.holes.is_empty() {
                    let hs: Vec<String> = p.holes.iter().map(|h| fmt_ring(h)).collect();
                    s += &format!("holes = [{}]\n", hs.join(", "));
                }
            }
        }
        s
    }
}

impl Map {
    /// Read and validate a map in the TOML format; `file` names the source in errors.
    ///
    /// ```
    /// use workspace::Map;
    /// let err = Map::from_toml_str("[[regions]]\nname = \"9lives\"\npoints = [[0,0],[1,0],[0,1]]\n", "cat.toml")
    ///     .unwrap_err();
    /// assert_eq!(err.to_string(), "cat.toml:2: invalid name `9lives`: starts with a digit");
    /// ```
    pub fn from_toml_str(text: &str, file: &str) -> Result<Map, MapError> {
        parse_toml(text, file)?.build(file)
    }

    /// Read a map file: `.regions` → LTLMoP, `.json` → LTLMoP JSON or the map-facts layout,
    /// anything else → TOML.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Map, MapError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let bytes = files::read(path).map_err(|e| {
            let kind = match e {
                files::ReadError::TooLarge { .. } => MapErrorKind::InputLimit(e.to_string()),
                _ => MapErrorKind::Io(e.to_string()),
            };
            MapError::new(&file, None, kind)
        })?;
        let text = decode_utf8(&file, bytes)?;
        match path.extension().and_then(|e| e.to_str()) {
            Some("regions") | Some("json") => parse_ltlmop(&text, &file, None)?.build(&file),
            _ => Map::from_toml_str(&text, &file),
        }
    }

    /// The map as a [`MapSpec`] in meters (no scale), e.g. to write it back as TOML.
    pub fn to_spec(&self) -> MapSpec {
        let poly = |name: &str, p: &geo::Polygon<f64>| {
            let rs = geom::rings(p);
            PolygonSpec {
                name: name.to_string(),
                points: rs[0].clone(),
                holes: rs[1..].to_vec(),
                line: None,
            }
        };
        MapSpec {
            scale: None,
            boundary: Some(geom::rings(&self.boundary)[0].clone()),
            boundary_line: None,
            scale_line: None,
            regions: self
                .regions
                .iter()
                .map(|r| poly(&r.name, &r.polygon))
                .collect(),
            obstacles: self
                .obstacles
                .iter()
                .map(|o| poly(&o.name, &o.polygon))
                .collect(),
        }
    }

    /// The map in the TOML format, in meters.
    pub fn to_toml_string(&self) -> String {
        self.to_spec().to_toml()
    }

    /// Import an LTLMoP map: a whole `.regions` file, its `Regions:` JSON array alone, or the
    /// reasyns-derived layout of `map-facts.json` (see [`parse_ltlmop`]). `scale` (meters per
    /// unit) overrides the file's `meters_per_pixel`; default 1.
    ///
    /// ```
    /// use workspace::Map;
    /// let json = r#"[
    ///   {"name": "boundary", "position": [0, 0], "type": "rect", "size": [200, 100]},
    ///   {"name": "a", "position": [0, 0], "type": "rect", "size": [100, 100]},
    ///   {"name": "b", "position": [100, 0], "type": "poly", "holeList": [],
    ///    "points": [[0, 0], [100, 0], [100, 100], [0, 100]]}
    /// ]"#;
    /// let map = Map::from_ltlmop_json(json, Some(0.01)).unwrap();
    /// assert_eq!(map.region_names(), vec!["a", "b"]);
    /// assert_eq!(map.bounds(), ([0.0, 0.0], [2.0, 1.0]));
    /// assert_eq!(map.adjacency(), vec![(0, 1)]);
    /// ```
    pub fn from_ltlmop_json(text: &str, scale: Option<f64>) -> Result<Map, MapError> {
        parse_ltlmop(text, "<ltlmop>", scale)?.build("<ltlmop>")
    }
}

/// Convert an LTLMoP / map-facts map to the TOML format (coordinates as in the source, with
/// the scale), after checking that it is a valid map.
pub fn ltlmop_to_toml(text: &str, file: &str, scale: Option<f64>) -> Result<String, MapError> {
    let spec = parse_ltlmop(text, file, scale)?;
    spec.build(file)?;
    Ok(spec.to_toml())
}

#[derive(Deserialize)]
struct LtlmopRegion {
    name: String,
    #[serde(default)]
    points: Option<Vec<Pt>>,
    #[serde(default)]
    position: Option<Pt>,
    #[serde(default, rename = "type")]
    kind: Option<serde_json::Value>,
    #[serde(default)]
    size: Option<Pt>,
    #[serde(default, rename = "holeList")]
    hole_list: Vec<Vec<Pt>>,
    #[serde(default, rename = "isObstacle")]
    is_obstacle: bool,
}

#[derive(Deserialize)]
struct FactsMap {
    #[serde(default)]
    meters_per_pixel: Option<f64>,
    #[serde(default)]
    boundary: Option<Vec<Pt>>,
    regions: Vec<FactsRegion>,
    #[serde(default)]
    obstacles: Vec<FactsObstacle>,
}

#[derive(Deserialize)]
struct FactsRegion {
    #[serde(default)]
    index: Option<i64>,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    spec_name: Option<String>,
    #[serde(default)]
    paper_name: Option<String>,
    points: Vec<Pt>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum FactsObstacle {
    Points(Vec<Pt>),
    Named {
        name: Option<String>,
        points: Vec<Pt>,
    },
}

/// Line of the first `"key": value` in `text` (value as it appears, e.g. `"r1"` or `9`).
fn find_key_line(text: &str, key: &str, value: &str) -> Option<usize> {
    let qkey = format!("\"{key}\"");
    let mut from = 0;
    while let Some(pos) = text[from..].find(value) {
        let at = from + pos;
        let before = text[..at].trim_end();
        if let Some(b) = before.strip_suffix(':') {
            let after = &text[at + value.len()..];
            let ends_ok =
                after.trim_start().starts_with([',', '}', '\n']) || after.trim().is_empty();
            if b.trim_end().ends_with(&qkey) && ends_ok {
                return Some(line_of(text, at));
            }
        }
        from = at + value.len();
    }
    None
}

fn json_err(file: &str, text: &str, base: usize, e: serde_json::Error) -> MapError {
    let line = if e.line() > 0 {
        Some(line_of(text, base) + e.line() - 1)
    } else {
        None
    };
    MapError::new(file, line, MapErrorKind::Syntax(e.to_string()))
}

/// Parse an LTLMoP map into an unvalidated [`MapSpec`].
///
/// Accepted layouts:
/// - an LTLMoP `.regions` file (sections `Obstacles:` with obstacle names one per line, and
///   `Regions:` with a JSON array), or that JSON array alone. Each region has `name`, `points`
///   relative to `position`, `holeList` (rings relative to `position`), `type` (`"rect"` with
///   `position` and `size`, or `"poly"`), optionally `isObstacle`. The region named `boundary`
///   is the boundary; regions listed under `Obstacles:` (or with `isObstacle: true`) are
///   obstacles. Coordinates are kept as they are (LTLMoP's y axis points down: the map is
///   mirrored, which changes no topology).
/// - the JSON object of `map-facts.json`: `meters_per_pixel`, `boundary`, `regions` with
///   `points` and names (`name`, else `spec_name`, else `paper_name`, else `region<index>`),
///   `obstacles` as point lists (named `obstacle<N>`) or `{name, points}` objects.
pub fn parse_ltlmop(text: &str, file: &str, scale: Option<f64>) -> Result<MapSpec, MapError> {
    let trimmed = text.trim_start();
    if trimmed.starts_with('{') {
        return parse_facts(text, file, scale);
    }
    let (json_start, obstacle_names) = if trimmed.starts_with('[') {
        (text.len() - trimmed.len(), Vec::new())
    } else {
        let Some(sec) = text
            .find("\nRegions:")
            .map(|p| p + 1)
            .or_else(|| text.starts_with("Regions:").then_some(0))
        else {
            return Err(MapError::new(
                file,
                None,
                MapErrorKind::Syntax("no `Regions:` section (not an LTLMoP .regions file)".into()),
            ));
        };
        let Some(open) = text[sec..].find('[') else {
            return Err(MapError::new(
                file,
                Some(line_of(text, sec)),
                MapErrorKind::Syntax("`Regions:` is not followed by a JSON array".into()),
            ));
        };
        let mut names = Vec::new();
        if let Some(o) = text.find("\nObstacles:") {
            for l in text[o + 1..].lines().skip(1) {
                let l = l.trim();
                if l.is_empty() || l.ends_with(':') || l.contains(": #") {
                    break;
                }
                names.push(l.to_string());
            }
        }
        (sec + open, names)
    };
    let mut stream =
        serde_json::Deserializer::from_str(&text[json_start..]).into_iter::<Vec<LtlmopRegion>>();
    let regions = match stream.next() {
        Some(Ok(r)) => r,
        Some(Err(e)) => return Err(json_err(file, text, json_start, e)),
        None => {
            return Err(MapError::new(
                file,
                None,
                MapErrorKind::Syntax("empty region list".into()),
            ))
        }
    };
    let mut spec = MapSpec {
        scale,
        ..Default::default()
    };
    for r in regions {
        let line = find_key_line(text, "name", &format!("\"{}\"", r.name));
        let pos = r.position.unwrap_or([0.0, 0.0]);
        let shift = |ring: &[Pt]| -> Vec<Pt> {
            ring.iter()
                .map(|p| [p[0] + pos[0], p[1] + pos[1]])
                .collect()
        };
        let is_rect = match &r.kind {
            Some(serde_json::Value::String(s)) => s.eq_ignore_ascii_case("rect"),
            _ => r.points.as_ref().is_none_or(|p| p.is_empty()),
        };
        let points = if is_rect && r.points.as_ref().is_none_or(|p| p.is_empty()) {
            let Some([w, h]) = r.size else {
                return Err(MapError::new(
                    file,
                    line,
                    MapErrorKind::Syntax(format!("region `{}`: rectangle without `size`", r.name)),
                ));
            };
            shift(&[[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
        } else {
            shift(r.points.as_deref().unwrap_or(&[]))
        };
        let holes: Vec<Vec<Pt>> = r.hole_list.iter().map(|h| shift(h)).collect();
        if r.name == "boundary" {
            spec.boundary = Some(points);
            spec.boundary_line = line;
            continue;
        }
        let p = PolygonSpec {
            name: r.name.clone(),
            points,
            holes,
            line,
        };
        if r.is_obstacle || obstacle_names.contains(&r.name) {
            spec.obstacles.push(p);
        } else {
            spec.regions.push(p);
        }
    }
    Ok(spec)
}

fn parse_facts(text: &str, file: &str, scale: Option<f64>) -> Result<MapSpec, MapError> {
    let facts: FactsMap = serde_json::from_str(text).map_err(|e| json_err(file, text, 0, e))?;
    let mut spec = MapSpec {
        scale: scale.or(facts.meters_per_pixel),
        boundary_line: facts
            .boundary
            .as_ref()
            .and_then(|_| find_key_line(text, "boundary", "[")),
        boundary: facts.boundary,
        ..Default::default()
    };
    spec.scale_line = find_key_line(
        text,
        "meters_per_pixel",
        &format!("{}", facts.meters_per_pixel.unwrap_or(f64::NAN)),
    );
    for (i, r) in facts.regions.into_iter().enumerate() {
        let index = r.index.unwrap_or(i as i64 + 1);
        let (name, line) = if let Some(n) = r.name {
            let l = find_key_line(text, "name", &format!("\"{n}\""));
            (n, l)
        } else if let Some(n) = r.spec_name {
            let l = find_key_line(text, "spec_name", &format!("\"{n}\""));
            (n, l)
        } else if let Some(n) = r.paper_name {
            let l = find_key_line(text, "paper_name", &format!("\"{n}\""));
            (n, l)
        } else {
            (
                format!("region{index}"),
                find_key_line(text, "index", &index.to_string()),
            )
        };
        spec.regions.push(PolygonSpec {
            name,
            points: r.points,
            holes: Vec::new(),
            line,
        });
    }
    for (i, o) in facts.obstacles.into_iter().enumerate() {
        let (name, points) = match o {
            FactsObstacle::Points(p) => (format!("obstacle{}", i + 1), p),
            FactsObstacle::Named { name, points } => {
                (name.unwrap_or(format!("obstacle{}", i + 1)), points)
            }
        };
        spec.obstacles.push(PolygonSpec {
            name,
            points,
            holes: Vec::new(),
            line: None,
        });
    }
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_lines() {
        let t = "{\n  \"name\": \"a\",\n  \"x\": 1,\n  \"name\": \"b\"\n}";
        assert_eq!(find_key_line(t, "name", "\"b\""), Some(4));
        assert_eq!(find_key_line(t, "x", "1"), Some(3));
        assert_eq!(find_key_line(t, "name", "\"c\""), None);
    }
}
