//! Drawing a parsed map into a grid, and its start poses.

use super::{AriaMap, AriaMapError, DEFAULT_RESOLUTION_M, ObjectRole};
use crate::canvas::Canvas;
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::laser::cast_ray;
use glam::DVec2;
use std::path::Path;

/// The most cells a side of a rasterised map may have (500 m at 0.05 m).
const MAX_CELLS_PER_SIDE: usize = 10_000;

/// How far a start pose without a heading looks for free space, metres.
const LOOK_M: f64 = 10.0;

/// How a map becomes a grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasterOptions {
    /// Cell size in metres.
    pub resolution_m: f64,
    /// Free space drawn around the map's contents, metres.
    pub margin_m: f64,
}

impl Default for RasterOptions {
    fn default() -> Self {
        Self { resolution_m: DEFAULT_RESOLUTION_M, margin_m: 1.0 }
    }
}

impl AriaMap {
    /// The map as a grid. Each point is a square of the map's `Resolution` (or of one cell if
    /// it has none); lines and walls cover every cell they pass through; obstacle boxes are
    /// filled. The cells are laid out so that points on the map's resolution grid fall on cell
    /// centres when the two resolutions agree. `path` names the file in errors.
    pub fn rasterise(&self, options: &RasterOptions, path: &Path) -> Result<Grid, AriaMapError> {
        let res = options.resolution_m;
        if !(res.is_finite() && res > 0.0) {
            return Err(AriaMapError::BadResolution(res));
        }
        let point_side = self.resolution_m.unwrap_or(res);
        let half = DVec2::splat(point_side / 2.0);
        let walls: Vec<[DVec2; 2]> = self
            .lines
            .iter()
            .copied()
            .chain(self.objects.iter().filter(|o| o.role == ObjectRole::Wall).filter_map(|o| o.segment()))
            .collect();
        let boxes: Vec<[DVec2; 4]> =
            self.objects.iter().filter(|o| o.role == ObjectRole::Obstacle).filter_map(|o| o.rectangle()).collect();
        let matter = self.points.iter().flat_map(|p| [*p - half, *p + half]);
        let matter = matter.chain(walls.iter().flatten().copied()).chain(boxes.iter().flatten().copied());
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for p in matter {
            (lo, hi) = (lo.min(p), hi.max(p));
        }
        if !lo.is_finite() {
            return Err(AriaMapError::Empty { path: path.to_path_buf() });
        }
        for o in self.objects.iter().filter(|o| matches!(o.role, ObjectRole::Start { .. })) {
            let p = start_position(o);
            (lo, hi) = (lo.min(p), hi.max(p));
        }
        // Anchor the cells on the points' own lattice (the corner of the lowest point's square),
        // or, in a map of lines only, on the lines' ends as cell centres.
        let lowest = |ps: &mut dyn Iterator<Item = DVec2>| ps.fold(DVec2::INFINITY, DVec2::min) - half;
        let anchor = [lowest(&mut self.points.iter().copied()), lowest(&mut walls.iter().flatten().copied())]
            .into_iter()
            .find(|a| a.is_finite())
            .unwrap_or(lo);
        let margin = (options.margin_m.max(0.0) / res).ceil();
        let origin = anchor - (((anchor - lo) / res).ceil().max(DVec2::ZERO) + margin) * res;
        let cells = ((hi - origin) / res).ceil() + margin;
        if cells.x > MAX_CELLS_PER_SIDE as f64 || cells.y > MAX_CELLS_PER_SIDE as f64 {
            let size = cells * res;
            return Err(AriaMapError::TooLarge {
                path: path.to_path_buf(),
                width_m: size.x,
                height_m: size.y,
                resolution_m: res,
                max_cells: MAX_CELLS_PER_SIDE,
            });
        }
        // Half a cell short of the exact size so that Canvas's ceil() cannot add a cell.
        let mut canvas = Canvas::new(origin, origin + (cells - 0.5) * res, res, false);
        let mark = |canvas: &mut Canvas, p: DVec2| {
            let c = ((p - origin) / res).floor();
            canvas.set(c.x as i64, c.y as i64, true);
        };
        for p in &self.points {
            canvas.rect(*p - half, *p + half, true);
            // A point smaller than a cell still fills the cell it is in.
            mark(&mut canvas, *p);
        }
        // Every cell a segment touches has its centre within half a diagonal of it.
        let reach = res * std::f64::consts::FRAC_1_SQRT_2;
        for [a, b] in &walls {
            canvas.capsule(*a, *b, reach, true);
        }
        for corners in &boxes {
            canvas.convex_polygon(corners, true);
            mark(&mut canvas, (corners[0] + corners[2]) * 0.5);
        }
        canvas.into_grid().map_err(|source| AriaMapError::Grid { path: path.to_path_buf(), source })
    }

    /// The start poses of the map's objects in `grid` (the map rasterised): `RobotHome`s first,
    /// then `Dock`s, then goals, each in file order. A pose without a heading looks the way
    /// with the most free space (the first such direction counter-clockwise from +x).
    pub fn start_poses(&self, grid: &Grid) -> Vec<Pose> {
        let rank = |kind: &str| match kind {
            "RobotHome" => 0,
            "Dock" => 1,
            _ => 2,
        };
        let mut starts: Vec<_> = self
            .objects
            .iter()
            .filter_map(|o| match o.role {
                ObjectRole::Start { heading } => Some((rank(&o.kind), o, heading)),
                _ => None,
            })
            .collect();
        starts.sort_by_key(|(r, o, _)| (*r, o.line));
        starts
            .into_iter()
            .map(|(_, o, heading)| {
                let p = start_position(o);
                let theta = if heading { o.pose.theta } else { most_open_heading(grid, p) };
                Pose::new(p.x, p.y, crate::geometry::wrap_angle(theta))
            })
            .collect()
    }
}

/// Where a start object stands: its pose, or the centre of its rectangle.
fn start_position(o: &super::MapObject) -> DVec2 {
    match o.rectangle() {
        Some(c) => (c[0] + c[2]) * 0.5,
        None => o.pose.position(),
    }
}

/// The heading, in whole degrees, along which the free distance from `p` is greatest.
fn most_open_heading(grid: &Grid, p: DVec2) -> f64 {
    let mut best = (f64::NEG_INFINITY, 0.0);
    for deg in 0..360 {
        let a = f64::from(deg).to_radians();
        let free = cast_ray(grid, p, DVec2::from_angle(a), LOOK_M);
        if free > best.0 + 1e-9 {
            best = (free, a);
        }
    }
    best.1
}
