//! SVG pictures over a workspace map: regions, obstacles and names, plus ellipses (funnel
//! slices) and polylines (trajectories). Plain SVG text elements: no fonts are needed to
//! write a picture, the viewer renders the labels.
//!
//! World coordinates are meters with y up; the canvas flips them.
//!
//! ```
//! let map = workspace::Map::from_toml_str(
//!     "[[regions]]\nname = \"r1\"\npoints = [[0, 0], [2, 0], [2, 1], [0, 1]]\n",
//!     "m.toml",
//! ).unwrap();
//! let mut canvas = viz::svg::Canvas::new(&map, 400.0);
//! canvas.map(&map);
//! canvas.polyline(&[[0.2, 0.5], [1.8, 0.5]], &viz::svg::Style::stroke("#c00", 2.0));
//! let svg = canvas.finish();
//! assert!(svg.starts_with("<svg"));
//! assert!(svg.contains(">r1</text>"));
//! ```

use std::fmt::Write as _;
use workspace::geo::{Centroid, Polygon};
use workspace::Map;

/// How a shape is painted.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    /// Fill colour (`none` for none).
    pub fill: String,
    /// Fill opacity in [0, 1].
    pub fill_opacity: f64,
    /// Stroke colour (`none` for none).
    pub stroke: String,
    /// Stroke width in pixels.
    pub stroke_width: f64,
    /// Dash pattern, e.g. `4 2`.
    pub dash: Option<String>,
}

impl Style {
    /// An outline only.
    pub fn stroke(colour: &str, width: f64) -> Style {
        Style {
            fill: "none".into(),
            fill_opacity: 0.0,
            stroke: colour.into(),
            stroke_width: width,
            dash: None,
        }
    }

    /// A filled shape with a thin outline of the same colour.
    pub fn filled(colour: &str, opacity: f64) -> Style {
        Style {
            fill: colour.into(),
            fill_opacity: opacity,
            stroke: colour.into(),
            stroke_width: 0.8,
            dash: None,
        }
    }

    /// The same style, dashed.
    pub fn dashed(mut self, pattern: &str) -> Style {
        self.dash = Some(pattern.into());
        self
    }

    fn attrs(&self) -> String {
        let mut s = format!(
            "fill=\"{}\" fill-opacity=\"{:.3}\" stroke=\"{}\" stroke-width=\"{:.2}\"",
            self.fill, self.fill_opacity, self.stroke, self.stroke_width
        );
        if let Some(d) = &self.dash {
            let _ = write!(s, " stroke-dasharray=\"{d}\"");
        }
        s
    }
}

/// Escapes text for an SVG text node or attribute.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A picture in the map's coordinates.
pub struct Canvas {
    min: [f64; 2],
    max: [f64; 2],
    scale: f64,
    margin: f64,
    body: String,
}

impl Canvas {
    /// A canvas showing the whole map, `width` pixels wide.
    pub fn new(map: &Map, width: f64) -> Canvas {
        let (min, max) = map.bounds();
        let span = (max[0] - min[0]).max(1e-9);
        Canvas {
            min,
            max,
            scale: width / span,
            margin: 10.0,
            body: String::new(),
        }
    }

    fn px(&self, p: [f64; 2]) -> (f64, f64) {
        (
            self.margin + (p[0] - self.min[0]) * self.scale,
            self.margin + (self.max[1] - p[1]) * self.scale,
        )
    }

    /// Draws the regions (light fills, names at their centroids) and the obstacles (grey).
    pub fn map(&mut self, map: &Map) {
        self.polygon(map.boundary(), &Style::stroke("#333", 1.5));
        for r in map.regions() {
            self.polygon(&r.polygon, &Style::filled("#9ecae1", 0.35));
        }
        for o in map.obstacles() {
            self.polygon(&o.polygon, &Style::filled("#555", 0.9));
        }
        for r in map.regions() {
            if let Some(c) = r.polygon.centroid() {
                self.text([c.x(), c.y()], &r.name, 12.0, "#08306b");
            }
        }
    }

    /// A polygon (exterior ring; holes drawn as outlines).
    pub fn polygon(&mut self, poly: &Polygon<f64>, style: &Style) {
        let ring = |pts: &mut dyn Iterator<Item = [f64; 2]>, this: &Self| -> String {
            pts.map(|p| {
                let (x, y) = this.px(p);
                format!("{x:.2},{y:.2}")
            })
            .collect::<Vec<_>>()
            .join(" ")
        };
        let outer = ring(&mut poly.exterior().points().map(|p| [p.x(), p.y()]), self);
        let _ = writeln!(self.body, "<polygon points=\"{outer}\" {}/>", style.attrs());
        for hole in poly.interiors() {
            let h = ring(&mut hole.points().map(|p| [p.x(), p.y()]), self);
            let _ = writeln!(
                self.body,
                "<polygon points=\"{h}\" {}/>",
                Style::stroke("#333", 1.0).attrs()
            );
        }
    }

    /// A polyline through world points.
    pub fn polyline(&mut self, points: &[[f64; 2]], style: &Style) {
        let pts: Vec<String> = points
            .iter()
            .map(|&p| {
                let (x, y) = self.px(p);
                format!("{x:.2},{y:.2}")
            })
            .collect();
        let _ = writeln!(
            self.body,
            "<polyline points=\"{}\" {}/>",
            pts.join(" "),
            style.attrs()
        );
    }

    /// The ellipse {p : (p−c)ᵀM(p−c) ≤ 1} (M symmetric positive definite).
    pub fn ellipse(&mut self, center: [f64; 2], m: [[f64; 2]; 2], style: &Style) {
        // Eigen-decomposition of the 2×2 SPD matrix: semi-axes 1/√λ along the eigenvectors.
        let (a, b, d) = (m[0][0], m[0][1], m[1][1]);
        let tr = a + d;
        let det = a * d - b * b;
        let disc = ((tr * tr / 4.0) - det).max(0.0).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
        if !(l1 > 0.0 && l2 > 0.0 && l1.is_finite()) {
            return;
        }
        let angle = if b.abs() < 1e-15 {
            if a <= d {
                0.0
            } else {
                std::f64::consts::FRAC_PI_2
            }
        } else {
            (l2 - a).atan2(b)
        };
        let (cx, cy) = self.px(center);
        let (rx, ry) = (self.scale / l2.sqrt(), self.scale / l1.sqrt());
        // The y flip mirrors angles.
        let _ = writeln!(
            self.body,
            "<ellipse cx=\"{cx:.2}\" cy=\"{cy:.2}\" rx=\"{rx:.2}\" ry=\"{ry:.2}\" transform=\"rotate({:.2} {cx:.2} {cy:.2})\" {}/>",
            -angle.to_degrees(),
            style.attrs()
        );
    }

    /// A filled circle of `radius` pixels at a world point.
    pub fn dot(&mut self, p: [f64; 2], radius: f64, colour: &str) {
        let (x, y) = self.px(p);
        let _ = writeln!(
            self.body,
            "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{radius:.2}\" fill=\"{colour}\"/>"
        );
    }

    /// Centered text at a world point.
    pub fn text(&mut self, p: [f64; 2], text: &str, size: f64, colour: &str) {
        let (x, y) = self.px(p);
        let _ = writeln!(
            self.body,
            "<text x=\"{x:.2}\" y=\"{y:.2}\" font-family=\"sans-serif\" font-size=\"{size:.1}\" text-anchor=\"middle\" fill=\"{colour}\">{}</text>",
            escape(text)
        );
    }

    /// A caption in the top-left corner (pixel coordinates).
    pub fn caption(&mut self, line: usize, text: &str) {
        let _ = writeln!(
            self.body,
            "<text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"12\" fill=\"#000\">{}</text>",
            self.margin + 4.0,
            self.margin + 14.0 * (line as f64 + 1.0),
            escape(text)
        );
    }

    /// The finished SVG document.
    pub fn finish(self) -> String {
        let w = 2.0 * self.margin + (self.max[0] - self.min[0]) * self.scale;
        let h = 2.0 * self.margin + (self.max[1] - self.min[1]) * self.scale;
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.2} {h:.2}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            self.body
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_axes_follow_the_matrix() {
        let map = Map::from_toml_str(
            "[[regions]]\nname = \"r\"\npoints = [[0, 0], [10, 0], [10, 10], [0, 10]]\n",
            "m",
        )
        .unwrap();
        let mut c = Canvas::new(&map, 100.0);
        // semi-axes 2 (x) and 1 (y): M = diag(1/4, 1)
        c.ellipse(
            [5.0, 5.0],
            [[0.25, 0.0], [0.0, 1.0]],
            &Style::stroke("#000", 1.0),
        );
        let svg = c.finish();
        assert!(svg.contains("rx=\"20.00\" ry=\"10.00\""), "{svg}");
    }
}
