//! Line plots (several series of (x, y) points, optionally a log-scale y axis) drawn on a
//! [`Canvas`]: axes, ticks, a legend, one polyline and dots per series.
//!
//! ```
//! use viz::plot::{LinePlot, Series};
//! let plot = LinePlot {
//!     title: "time vs n".into(),
//!     x_label: "n".into(),
//!     y_label: "seconds".into(),
//!     log_y: true,
//!     series: vec![Series::new("amba", "#1f77b4", vec![[2.0, 0.1], [3.0, 0.6], [4.0, 2.0]])],
//! };
//! let svg = plot.to_svg(640.0);
//! assert!(svg.starts_with("<svg"));
//! assert!(svg.contains(">amba</text>"));
//! ```

use crate::svg::{Canvas, Style};
use workspace::Map;

/// One curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Stroke colour.
    pub colour: String,
    /// Drawn dashed (e.g. a reference series).
    pub dashed: bool,
    /// The points, drawn in order of x.
    pub points: Vec<[f64; 2]>,
}

impl Series {
    /// A solid series.
    pub fn new(name: &str, colour: &str, points: Vec<[f64; 2]>) -> Series {
        Series {
            name: name.to_string(),
            colour: colour.to_string(),
            dashed: false,
            points,
        }
    }

    /// The same series, dashed.
    pub fn dashed(mut self) -> Series {
        self.dashed = true;
        self
    }
}

/// A plot of several series over shared axes.
#[derive(Clone, Debug, PartialEq)]
pub struct LinePlot {
    /// Caption above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Logarithmic y axis (points with y ≤ 0 are left out).
    pub log_y: bool,
    /// The curves.
    pub series: Vec<Series>,
}

/// The plotting area in canvas (world) units: x in [0, W], y in [0, H]; the legend sits to
/// the right of it, the tick labels below and to the left.
const W: f64 = 1.4;
const H: f64 = 1.0;

impl LinePlot {
    /// The plot as an SVG document `width` pixels wide.
    pub fn to_svg(&self, width: f64) -> String {
        let (lo, hi) = (-0.22, 2.0);
        let frame = format!(
            "[[regions]]\nname = \"plot\"\npoints = [[{lo}, -0.2], [{hi}, -0.2], [{hi}, 1.18], [{lo}, 1.18]]\n"
        );
        let map = Map::from_toml_str(&frame, "plot").expect("a rectangle is a valid map");
        let mut c = Canvas::new(&map, width);
        let ty = |y: f64| if self.log_y { y.log10() } else { y };
        let points: Vec<Vec<[f64; 2]>> = self
            .series
            .iter()
            .map(|s| {
                let mut p: Vec<[f64; 2]> = s
                    .points
                    .iter()
                    .filter(|p| p[0].is_finite() && p[1].is_finite() && (!self.log_y || p[1] > 0.0))
                    .map(|p| [p[0], ty(p[1])])
                    .collect();
                p.sort_by(|a, b| a[0].total_cmp(&b[0]));
                p
            })
            .collect();
        let all = points.iter().flatten();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in all {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if self.log_y {
            (y0, y1) = (y0.floor(), y1.ceil());
        }
        if x1 - x0 < 1e-9 {
            (x0, x1) = (x0 - 1.0, x1 + 1.0);
        }
        if y1 - y0 < 1e-9 {
            (y0, y1) = (y0 - 1.0, y1 + 1.0);
        }
        let at = |p: [f64; 2]| [(p[0] - x0) / (x1 - x0) * W, (p[1] - y0) / (y1 - y0) * H];
        let axis = Style::stroke("#333", 1.0);
        let grid = Style::stroke("#ddd", 0.5);
        c.polyline(&[[0.0, H], [0.0, 0.0], [W, 0.0]], &axis);
        // y ticks: decades on a log axis, five steps otherwise.
        let y_ticks: Vec<f64> = if self.log_y {
            (y0 as i64..=y1 as i64).map(|e| e as f64).collect()
        } else {
            (0..=5).map(|k| y0 + (y1 - y0) * k as f64 / 5.0).collect()
        };
        for &t in &y_ticks {
            let y = at([x0, t])[1];
            c.polyline(&[[0.0, y], [W, y]], &grid);
            let label = if self.log_y {
                format_number(10f64.powf(t))
            } else {
                format_number(t)
            };
            c.text([-0.08, y - 0.012], &label, 10.0, "#333");
        }
        for t in nice_ticks(x0, x1) {
            let x = at([t, y0])[0];
            c.polyline(&[[x, 0.0], [x, -0.015]], &axis);
            c.text([x, -0.06], &format_number(t), 10.0, "#333");
        }
        c.text([W / 2.0, -0.14], &self.x_label, 11.0, "#000");
        c.text([0.0, H + 0.05], &self.y_label, 11.0, "#000");
        c.caption(0, &self.title);
        for (k, (s, pts)) in self.series.iter().zip(&points).enumerate() {
            let mut style = Style::stroke(&s.colour, 1.8);
            if s.dashed {
                style = style.dashed("5 3");
            }
            let world: Vec<[f64; 2]> = pts.iter().map(|&p| at(p)).collect();
            if world.len() > 1 {
                c.polyline(&world, &style);
            }
            for &p in &world {
                c.dot(p, 2.5, &s.colour);
            }
            let ly = H - 0.07 * k as f64;
            c.polyline(&[[W + 0.05, ly], [W + 0.15, ly]], &style);
            c.text([W + 0.35, ly - 0.012], &s.name, 10.0, "#000");
        }
        c.finish()
    }
}

/// About six round tick positions covering [lo, hi].
fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let raw = (hi - lo) / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A short label: integers without decimals, small numbers with enough digits.
fn format_number(v: f64) -> String {
    if v == v.round() && v.abs() < 1e9 {
        format!("{}", v as i64)
    } else if v.abs() >= 0.01 {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').to_string()
    } else {
        format!("{v:.0e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axis_has_one_tick_per_decade_and_every_point() {
        let plot = LinePlot {
            title: "t".into(),
            x_label: "n".into(),
            y_label: "s".into(),
            log_y: true,
            series: vec![
                Series::new("a", "#f00", vec![[1.0, 0.05], [2.0, 3.0], [3.0, 0.0]]),
                Series::new("b", "#00f", vec![[1.0, 40.0]]).dashed(),
            ],
        };
        let svg = plot.to_svg(500.0);
        // 0.05 .. 40 spans the decades 0.01 .. 100.
        for label in [">0.01<", ">0.1<", ">1<", ">10<", ">100<"] {
            assert!(svg.contains(label), "{label} missing");
        }
        assert!(!svg.contains(">1000<"));
        // y = 0 is left out on a log axis: two dots for "a", one for "b".
        assert_eq!(svg.matches("<circle").count(), 3);
        assert!(svg.contains("stroke-dasharray"));
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_ticks(0.0, 48.0), vec![0.0, 10.0, 20.0, 30.0, 40.0]);
        assert_eq!(nice_ticks(2.0, 16.0), vec![5.0, 10.0, 15.0]);
        assert_eq!(format_number(0.25), "0.25");
        assert_eq!(format_number(3.0), "3");
    }
}
