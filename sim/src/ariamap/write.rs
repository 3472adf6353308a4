//! Writing any grid as an ARIA map that MobileSim loads.
//!
//! Only the surface of the matter is written: the occupied cells with a free neighbour (of eight),
//! which is all a laser or a robot can reach. Straight runs of such cells along a row or a column
//! become `LINES` through their cell centres, and the other cells `DATA` points at their centres,
//! with `Resolution` the cell size, so that reading the map back at that resolution draws the
//! same surface. Outside the grid counts as occupied here, so where free cells touch the edge of
//! the grid the cells just beyond it are written too and the world stays closed. The start
//! poses become `RobotHome` objects, where MobileSim places its robot.

use super::AriaMapError;
use crate::geometry::Pose;
use crate::grid::Grid;
use std::fmt::Write as _;
use std::path::Path;

/// Runs of at least this many surface cells along a row or column are written as one line.
pub const MIN_LINE_CELLS: usize = 5;

/// Writes `grid` and its start poses as an ARIA map file.
pub fn save(grid: &Grid, start_poses: &[Pose], path: &Path) -> Result<(), AriaMapError> {
    std::fs::write(path, format(grid, start_poses))
        .map_err(|source| AriaMapError::Write { path: path.to_path_buf(), source })
}

/// The text of the ARIA map of `grid` with its start poses.
pub fn format(grid: &Grid, start_poses: &[Pose]) -> String {
    let surface = Surface::of(grid);
    let (lines, covered) = surface.straight_runs();
    let mm = |v: f64| (v * 1000.0).round() as i64;
    let centre = |(i, j): (i64, i64)| grid.cell_centre(i, j);
    let points: Vec<(i64, i64)> = surface
        .cells()
        .filter(|c| !covered[surface.index(*c)])
        .map(|c| {
            let p = centre(c);
            (mm(p.x), mm(p.y))
        })
        .collect();
    let lines: Vec<[i64; 4]> = lines
        .iter()
        .map(|&(a, b)| {
            let (p, q) = (centre(a), centre(b));
            [mm(p.x), mm(p.y), mm(q.x), mm(q.y)]
        })
        .collect();

    let mut text = String::from("2D-Map\n");
    let bounds = |pairs: &mut dyn Iterator<Item = (i64, i64)>| {
        pairs.fold(None, |b: Option<((i64, i64), (i64, i64))>, (x, y)| {
            Some(b.map_or(((x, y), (x, y)), |(lo, hi)| ((lo.0.min(x), lo.1.min(y)), (hi.0.max(x), hi.1.max(y)))))
        })
    };
    let line_ends = || lines.iter().flat_map(|l| [(l[0], l[1]), (l[2], l[3])]);
    let point_bounds = bounds(&mut points.iter().copied()).or_else(|| bounds(&mut line_ends()));
    if let Some(((x0, y0), (x1, y1))) = point_bounds {
        let _ = writeln!(text, "MinPos: {x0} {y0}\nMaxPos: {x1} {y1}");
    }
    let _ = writeln!(text, "NumPoints: {}", points.len());
    if let Some(((x0, y0), (x1, y1))) = bounds(&mut line_ends()) {
        let _ = writeln!(text, "LineMinPos: {x0} {y0}\nLineMaxPos: {x1} {y1}");
    }
    let _ = writeln!(text, "NumLines: {}", lines.len());
    let _ = writeln!(text, "Resolution: {}", mm(grid.resolution()).max(1));
    for (k, p) in start_poses.iter().enumerate() {
        let deg = (crate::geometry::wrap_angle(p.theta).to_degrees() * 10.0).round() / 10.0;
        let _ = writeln!(text, "Cairn: RobotHome {} {} {deg:?} \"\" ICON \"start{}\"", mm(p.x), mm(p.y), k + 1);
    }
    text.push_str("LINES\n");
    for [x1, y1, x2, y2] in &lines {
        let _ = writeln!(text, "{x1} {y1} {x2} {y2}");
    }
    text.push_str("DATA\n");
    for (x, y) in &points {
        let _ = writeln!(text, "{x} {y}");
    }
    text
}

/// A straight run of surface cells, as its two end cells.
type Run = ((i64, i64), (i64, i64));

/// The surface cells of a grid, over the grid and the ring of cells around it.
struct Surface {
    /// Width and height of the grid plus the ring.
    width: usize,
    height: usize,
    cells: Vec<bool>,
}

impl Surface {
    fn of(grid: &Grid) -> Self {
        let (width, height) = (grid.width() + 2, grid.height() + 2);
        let mut cells = vec![false; width * height];
        for j in -1..=grid.height() as i64 {
            for i in -1..=grid.width() as i64 {
                if !grid.is_occupied(i, j) {
                    continue;
                }
                let touches_free =
                    (-1..=1).any(|dj| (-1..=1).any(|di| (di, dj) != (0, 0) && !grid.is_occupied(i + di, j + dj)));
                cells[(j + 1) as usize * width + (i + 1) as usize] = touches_free;
            }
        }
        Self { width, height, cells }
    }

    /// Index of grid cell (i, j), which may lie in the ring.
    fn index(&self, (i, j): (i64, i64)) -> usize {
        (j + 1) as usize * self.width + (i + 1) as usize
    }

    fn at(&self, c: (i64, i64)) -> bool {
        self.cells[self.index(c)]
    }

    /// Every surface cell, row by row from the bottom.
    fn cells(&self) -> impl Iterator<Item = (i64, i64)> + '_ {
        (0..self.height as i64)
            .flat_map(move |j| (0..self.width as i64).map(move |i| (i - 1, j - 1)))
            .filter(|c| self.at(*c))
    }

    /// Runs of [`MIN_LINE_CELLS`] or more along rows, then columns, as their end cells, and
    /// which cells they cover.
    fn straight_runs(&self) -> (Vec<Run>, Vec<bool>) {
        let mut runs = Vec::new();
        let mut covered = vec![false; self.cells.len()];
        let (w, h) = (self.width as i64, self.height as i64);
        for (outer, inner, cell) in [
            (h, w, (|o, k| (k - 1, o - 1)) as fn(i64, i64) -> (i64, i64)),
            (w, h, (|o, k| (o - 1, k - 1)) as fn(i64, i64) -> (i64, i64)),
        ] {
            for o in 0..outer {
                let mut k = 0;
                while k < inner {
                    if !self.at(cell(o, k)) {
                        k += 1;
                        continue;
                    }
                    let start = k;
                    while k < inner && self.at(cell(o, k)) {
                        k += 1;
                    }
                    if (k - start) as usize >= MIN_LINE_CELLS {
                        runs.push((cell(o, start), cell(o, k - 1)));
                        for m in start..k {
                            covered[self.index(cell(o, m))] = true;
                        }
                    }
                }
            }
        }
        (runs, covered)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;
    use glam::DVec2;

    #[test]
    fn a_room_is_four_lines_and_no_points() {
        // A 2 m x 1 m room inside a 0.1 m wall, at 0.1 m cells.
        let mut c = Canvas::new(DVec2::new(-1.1, -0.6), DVec2::new(1.05, 0.55), 0.1, true);
        c.rect(DVec2::new(-1.0, -0.5), DVec2::new(1.0, 0.5), false);
        let grid = c.into_grid().unwrap();
        let text = format(&grid, &[Pose::from_degrees(0.25, 0.0, 90.0)]);
        assert!(text.starts_with("2D-Map\n"), "{text}");
        assert!(text.contains("NumLines: 4\n") && text.contains("NumPoints: 0\n"), "{text}");
        assert!(text.contains("Resolution: 100\n"), "{text}");
        assert!(text.contains("Cairn: RobotHome 250 0 90.0 \"\" ICON \"start1\"\n"), "{text}");
        // The wall's inner face: the row of cells just below y = -0.5, centres at y = -0.55.
        assert!(text.contains("-1050 -550 1050 -550\n"), "{text}");
    }
}
