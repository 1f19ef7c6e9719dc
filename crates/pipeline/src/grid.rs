//! Grid missions for benchmarks at scale (issue 20's measurements): an n × n grid of square
//! cells, a unicycle, two sensors, four patrol goals near the corners and one sensor-guarded
//! cell. `write` makes a mission folder (`mission.toml`, `map.toml`, `grid.spec`) that
//! `dynabs synth` and `dynabs run` read like any other.

use crate::error::Error;
use abstraction::Encoding;
use std::fmt::Write as _;
use std::path::Path;

/// The side of a cell (m): a unicycle of turning radius 0.5 m turns around inside one.
pub const CELL: f64 = 3.0;

/// The name of the cell in column `i`, row `j`.
pub fn cell(i: usize, j: usize) -> String {
    format!("c{i}_{j}")
}

/// The map: n × n cells of [`CELL`] m.
pub fn map_toml(n: usize) -> String {
    let side = CELL * n as f64;
    let mut text = format!("# A {n} x {n} grid of {CELL} m cells.\nboundary = [[0, 0], [{side}, 0], [{side}, {side}], [0, {side}]]\n");
    for j in 0..n {
        for i in 0..n {
            let (x0, y0) = (CELL * i as f64, CELL * j as f64);
            let (x1, y1) = (x0 + CELL, y0 + CELL);
            let _ = write!(
                text,
                "\n[[regions]]\nname = \"{}\"\npoints = [[{x0}, {y0}], [{x1}, {y0}], [{x1}, {y1}], [{x0}, {y1}]]\n",
                cell(i, j)
            );
        }
    }
    text
}

/// The mission: start in the first cell; patrol the four corner cells unless an alarm is on;
/// while it is, never head for the guarded centre cell; go to the service cell whenever
/// service is requested.
pub fn spec(n: usize) -> String {
    let last = n - 1;
    let corners = [cell(0, 0), cell(last, 0), cell(0, last), cell(last, last)];
    let guarded = cell(n / 2, n / 2);
    let service = cell(last, n / 2);
    let mut text = format!(
        "# A {n} x {n} grid patrol.\nsensors: alarm, service\n\nassumptions:\n  initially {} and not alarm and not service\n  always eventually not alarm\n\nguarantees:\n",
        corners[0]
    );
    for c in &corners {
        let _ = writeln!(text, "  always eventually alarm or {c}");
    }
    let _ = writeln!(text, "  always next(alarm) -> not next(heading({guarded}))");
    let _ = writeln!(text, "  always eventually service -> {service}");
    text
}

/// Writes the mission folder of an n × n grid (n ≥ 2) into `dir`, its regions encoded as
/// `encoding` says (`encoding` in `mission.toml`).
pub fn write(dir: &Path, n: usize, encoding: Encoding) -> Result<(), Error> {
    if n < 2 {
        return Err(Error::BadInput(format!("a grid needs n ≥ 2, got {n}")));
    }
    let mission = format!(
        "name = \"grid-{n}x{n}\"\nmap = \"map.toml\"\nspec = \"grid.spec\"\nencoding = \"{}\"\n\n[robot]\nmodel = \"unicycle\"\nv = 0.5\nomega_max = 1.0\n",
        encoding.name()
    );
    let io = |e: std::io::Error| Error::BadInput(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(dir).map_err(io)?;
    for (name, text) in [
        ("mission.toml", mission),
        ("map.toml", map_toml(n)),
        ("grid.spec", spec(n)),
    ] {
        crate::output::write_atomic(&dir.join(name), text.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_mission_loads_with_its_adjacency() {
        let dir = crate::output::tests::scratch("grid");
        for encoding in [Encoding::OneHot, Encoding::Binary] {
            write(&dir, 3, encoding).unwrap();
            let m = crate::Mission::load(&dir).unwrap();
            assert_eq!(m.abstraction.regions().len(), 9);
            assert_eq!(m.abstraction.encoding(), encoding);
            let spec = m.encode(&m.abstraction).unwrap();
            let solver = gr1::symbolic::Solver::new(&spec, &Default::default()).unwrap();
            assert!(solver.realizable());
        }
        assert!(write(&dir, 1, Encoding::Auto).is_err());
    }
}
