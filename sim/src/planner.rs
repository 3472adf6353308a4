//! Grid path planning with clearance, as a navigation stack's global planner does it.
//!
//! A* over a coarse copy of the map (8-connected). Cells closer to a wall than the robot's
//! circumscribed radius are forbidden, and the cost of a step grows as clearance shrinks, so the
//! path keeps to the middle of corridors and doorways.

use crate::grid::Grid;
use glam::DVec2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Settings of the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// Cell size of the planning grid in metres.
    pub resolution_m: f64,
    /// Cells with less free distance to a wall than this (metres) are forbidden.
    pub min_clearance_m: f64,
    /// Below this free distance (metres) steps cost extra, pulling the path to the middle.
    pub preferred_clearance_m: f64,
    /// How strongly low clearance is penalised (extra cost per metre at zero clearance).
    pub clearance_weight: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self { resolution_m: 0.1, min_clearance_m: 0.32, preferred_clearance_m: 1.0, clearance_weight: 4.0 }
    }
}

/// A planning grid derived from a world's grid.
#[derive(Debug, Clone)]
pub struct Planner {
    config: PlannerConfig,
    width: usize,
    height: usize,
    origin: DVec2,
    /// Free distance to the nearest wall in metres at each planning cell's centre.
    clearance_m: Vec<f32>,
}

impl Planner {
    /// Builds the planning grid for `grid`.
    pub fn new(grid: &Grid, config: PlannerConfig) -> Self {
        let res = config.resolution_m.max(grid.resolution());
        let config = PlannerConfig { resolution_m: res, ..config };
        let size = grid.size_m();
        let (width, height) = ((size.x / res).floor().max(1.0) as usize, (size.y / res).floor().max(1.0) as usize);
        let origin = grid.origin();
        let mut clearance_m = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                let p = origin + (DVec2::new(i as f64, j as f64) + 0.5) * res;
                // The stored clearance is centre to centre; half a cell less is the free distance.
                clearance_m.push((grid.clearance_at(p) - grid.resolution() / 2.0).max(0.0) as f32);
            }
        }
        Self { config, width, height, origin, clearance_m }
    }

    /// The planning cell holding a world point, if it is on the grid.
    fn cell(&self, p: DVec2) -> Option<usize> {
        let c = ((p - self.origin) / self.config.resolution_m).floor();
        (c.x >= 0.0 && c.y >= 0.0 && (c.x as usize) < self.width && (c.y as usize) < self.height)
            .then(|| c.y as usize * self.width + c.x as usize)
    }

    fn centre(&self, idx: usize) -> DVec2 {
        let (i, j) = (idx % self.width, idx / self.width);
        self.origin + (DVec2::new(i as f64, j as f64) + 0.5) * self.config.resolution_m
    }

    /// Whether a point is a place the robot may be planned through.
    pub fn is_traversable(&self, p: DVec2) -> bool {
        self.cell(p).is_some_and(|c| self.clearance_m[c] as f64 >= self.config.min_clearance_m)
    }

    /// Free distance to the nearest wall at a point, in metres (0 off the grid).
    pub fn clearance_m(&self, p: DVec2) -> f64 {
        self.cell(p).map_or(0.0, |c| self.clearance_m[c] as f64)
    }

    /// Centres of every traversable cell reachable from `start`, for picking random goals.
    pub fn reachable_from(&self, start: DVec2) -> Vec<DVec2> {
        let Some(s) = self.nearest_traversable(start) else { return Vec::new() };
        let mut seen = vec![false; self.clearance_m.len()];
        let mut stack = vec![s];
        seen[s] = true;
        let mut out = Vec::new();
        while let Some(c) = stack.pop() {
            out.push(self.centre(c));
            for (n, _) in self.neighbours(c) {
                if !seen[n] {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
        out
    }

    /// The traversable cell nearest to `p` within a few cells (the robot may start close to the
    /// forbidden band, and must still find its way out).
    fn nearest_traversable(&self, p: DVec2) -> Option<usize> {
        let c = self.cell(p)?;
        let ok = |idx: usize| self.clearance_m[idx] as f64 >= self.config.min_clearance_m;
        if ok(c) {
            return Some(c);
        }
        let (ci, cj) = ((c % self.width) as i64, (c / self.width) as i64);
        let mut best: Option<(f64, usize)> = None;
        for dj in -6..=6_i64 {
            for di in -6..=6_i64 {
                let (i, j) = (ci + di, cj + dj);
                if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
                    continue;
                }
                let idx = j as usize * self.width + i as usize;
                let d = self.centre(idx).distance(p);
                if ok(idx) && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, idx));
                }
            }
        }
        best.map(|(_, idx)| idx)
    }

    fn neighbours(&self, c: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (i, j) = ((c % self.width) as i64, (c / self.width) as i64);
        const STEPS: [(i64, i64, f64); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f64::consts::SQRT_2),
            (1, -1, std::f64::consts::SQRT_2),
            (-1, 1, std::f64::consts::SQRT_2),
            (-1, -1, std::f64::consts::SQRT_2),
        ];
        STEPS.iter().filter_map(move |&(di, dj, len)| {
            let (ni, nj) = (i + di, j + dj);
            if ni < 0 || nj < 0 || ni >= self.width as i64 || nj >= self.height as i64 {
                return None;
            }
            let n = nj as usize * self.width + ni as usize;
            (self.clearance_m[n] as f64 >= self.config.min_clearance_m).then_some((n, len))
        })
    }

    /// A path of world points from `start` to `goal` (both included), or `None` if the goal
    /// cannot be reached.
    pub fn plan(&self, start: DVec2, goal: DVec2) -> Option<Vec<DVec2>> {
        let s = self.nearest_traversable(start)?;
        let g = self.cell(goal).filter(|&g| self.clearance_m[g] as f64 >= self.config.min_clearance_m)?;
        let res = self.config.resolution_m;
        let goal_c = self.centre(g);
        let h = |c: usize| self.centre(c).distance(goal_c);
        let mut cost = vec![f64::INFINITY; self.clearance_m.len()];
        let mut came_from = vec![usize::MAX; self.clearance_m.len()];
        let mut open = BinaryHeap::new();
        cost[s] = 0.0;
        open.push(Open { f: h(s), cell: s });
        while let Some(Open { f, cell }) = open.pop() {
            if cell == g {
                break;
            }
            if f > cost[cell] + h(cell) + 1e-9 {
                continue; // A stale entry.
            }
            for (n, len) in self.neighbours(cell) {
                let clearance = self.clearance_m[n] as f64;
                let shortfall = (self.config.preferred_clearance_m - clearance).max(0.0);
                let step = len * res * (1.0 + self.config.clearance_weight * shortfall);
                let c = cost[cell] + step;
                if c < cost[n] {
                    cost[n] = c;
                    came_from[n] = cell;
                    open.push(Open { f: c + h(n), cell: n });
                }
            }
        }
        if !cost[g].is_finite() {
            return None;
        }
        let mut cells = vec![g];
        while let Some(&last) = cells.last() {
            if last == s {
                break;
            }
            cells.push(came_from[last]);
        }
        let mut path: Vec<DVec2> = std::iter::once(start).chain(cells.iter().rev().map(|&c| self.centre(c))).collect();
        path.push(goal);
        Some(path)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Smallest f first; ties broken by cell for determinism.
        other.f.total_cmp(&self.f).then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;

    #[test]
    fn plans_around_a_wall_keeping_clear() {
        // A 6 m x 6 m room with a wall across the middle and a 1 m gap at its top end.
        let mut c = Canvas::new(DVec2::splat(-3.0), DVec2::splat(3.0), 0.05, false);
        c.rect(DVec2::new(-0.1, -3.0), DVec2::new(0.1, 1.5), true);
        let grid = c.into_grid().unwrap();
        let planner = Planner::new(&grid, PlannerConfig::default());
        let path = planner.plan(DVec2::new(-2.0, -2.0), DVec2::new(2.0, -2.0)).expect("a path");
        assert!(path.iter().any(|p| p.y > 1.5), "goes through the gap");
        for p in &path[1..path.len() - 1] {
            assert!(grid.clearance_at(*p) >= 0.32, "{p} too close to a wall");
        }
        // Closing the gap makes the goal unreachable.
        let mut c = Canvas::new(DVec2::splat(-3.0), DVec2::splat(3.0), 0.05, false);
        c.rect(DVec2::new(-0.1, -3.0), DVec2::new(0.1, 3.0), true);
        let planner = Planner::new(&c.into_grid().unwrap(), PlannerConfig::default());
        assert!(planner.plan(DVec2::new(-2.0, -2.0), DVec2::new(2.0, -2.0)).is_none());
    }
}
