//! A mutable occupancy raster in world coordinates, for drawing worlds before they are frozen
//! into a [`Grid`].

use crate::grid::{Grid, GridError};
use glam::DVec2;

/// A raster of occupied/free cells that shapes are painted onto in world coordinates.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: usize,
    height: usize,
    resolution: f64,
    origin: DVec2,
    occupied: Vec<bool>,
}

impl Canvas {
    /// A canvas covering `[min, max]` in metres at `resolution` m/cell, every cell set to `fill`.
    pub fn new(min: DVec2, max: DVec2, resolution: f64, fill: bool) -> Self {
        let size = (max - min) / resolution;
        let width = size.x.ceil().max(1.0) as usize;
        let height = size.y.ceil().max(1.0) as usize;
        Self { width, height, resolution, origin: min, occupied: vec![fill; width * height] }
    }

    /// Width in cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Metres per cell.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// World position of the lower-left corner.
    pub fn origin(&self) -> DVec2 {
        self.origin
    }

    /// Whether cell (i, j) is occupied (outside counts as occupied).
    pub fn get(&self, i: i64, j: i64) -> bool {
        if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
            return true;
        }
        self.occupied[j as usize * self.width + i as usize]
    }

    /// Sets cell (i, j); cells outside are ignored.
    pub fn set(&mut self, i: i64, j: i64, occupied: bool) {
        if i >= 0 && j >= 0 && (i as usize) < self.width && (j as usize) < self.height {
            self.occupied[j as usize * self.width + i as usize] = occupied;
        }
    }

    /// World position of the centre of cell (i, j).
    pub fn cell_centre(&self, i: i64, j: i64) -> DVec2 {
        self.origin + (DVec2::new(i as f64, j as f64) + 0.5) * self.resolution
    }

    /// Sets every cell whose centre satisfies `inside` (tested only within the bounding box).
    pub fn paint(&mut self, min: DVec2, max: DVec2, occupied: bool, inside: impl Fn(DVec2) -> bool) {
        let lo = ((min - self.origin) / self.resolution).floor();
        let hi = ((max - self.origin) / self.resolution).ceil();
        let (i0, j0) = ((lo.x as i64).max(0), (lo.y as i64).max(0));
        let (i1, j1) = ((hi.x as i64).min(self.width as i64), (hi.y as i64).min(self.height as i64));
        for j in j0..j1 {
            for i in i0..i1 {
                if inside(self.cell_centre(i, j)) {
                    self.occupied[j as usize * self.width + i as usize] = occupied;
                }
            }
        }
    }

    /// Axis-aligned rectangle `[min, max]`.
    pub fn rect(&mut self, min: DVec2, max: DVec2, occupied: bool) {
        self.paint(min, max, occupied, |p| p.cmpge(min).all() && p.cmple(max).all());
    }

    /// Disc of `radius` around `centre`.
    pub fn disc(&mut self, centre: DVec2, radius: f64, occupied: bool) {
        let r = DVec2::splat(radius);
        self.paint(centre - r, centre + r, occupied, |p| p.distance_squared(centre) <= radius * radius);
    }

    /// Annulus between `inner` and `outer` radius around `centre`.
    pub fn annulus(&mut self, centre: DVec2, inner: f64, outer: f64, occupied: bool) {
        let r = DVec2::splat(outer);
        self.paint(centre - r, centre + r, occupied, |p| {
            let d2 = p.distance_squared(centre);
            d2 >= inner * inner && d2 <= outer * outer
        });
    }

    /// A thick segment from `a` to `b` (all points within `half_width` of the segment).
    pub fn capsule(&mut self, a: DVec2, b: DVec2, half_width: f64, occupied: bool) {
        let r = DVec2::splat(half_width);
        self.paint(a.min(b) - r, a.max(b) + r, occupied, |p| segment_distance(p, a, b) <= half_width);
    }

    /// A convex polygon (vertices in either winding).
    pub fn convex_polygon(&mut self, vertices: &[DVec2], occupied: bool) {
        if vertices.len() < 3 {
            return;
        }
        let min = vertices.iter().copied().fold(DVec2::splat(f64::INFINITY), DVec2::min);
        let max = vertices.iter().copied().fold(DVec2::splat(f64::NEG_INFINITY), DVec2::max);
        self.paint(min, max, occupied, |p| {
            let mut sign = 0.0_f64;
            for k in 0..vertices.len() {
                let (a, b) = (vertices[k], vertices[(k + 1) % vertices.len()]);
                let c = (b - a).perp_dot(p - a);
                if c != 0.0 {
                    if sign != 0.0 && c.signum() != sign {
                        return false;
                    }
                    sign = c.signum();
                }
            }
            true
        });
    }

    /// Freezes the canvas into a grid (computing its clearance field).
    pub fn into_grid(self) -> Result<Grid, GridError> {
        Grid::new(self.width, self.height, self.resolution, self.origin, self.occupied)
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}
