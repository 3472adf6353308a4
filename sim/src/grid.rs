//! The occupancy grid every world is made of, with its clearance field.
//!
//! Cell `(i, j)` covers `[x0 + i·r, x0 + (i+1)·r) × [y0 + j·r, y0 + (j+1)·r)` where `(x0, y0)`
//! is the world position of the lower-left corner of the grid and `r` the resolution. Row 0 is
//! at the bottom (smallest y), as in a ROS `OccupancyGrid`. Everything outside the grid counts as
//! occupied, so every world is closed.

use glam::DVec2;

/// Errors building a grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// Width or height is zero.
    #[error("grid has no cells ({width} x {height})")]
    Empty {
        /// Width in cells.
        width: usize,
        /// Height in cells.
        height: usize,
    },
    /// The resolution is not a positive finite number.
    #[error("resolution {0} m/cell is not a positive finite number")]
    BadResolution(f64),
    /// The origin is not finite.
    #[error("origin ({0}, {1}) is not finite")]
    BadOrigin(f64, f64),
    /// The occupancy vector does not have `width * height` cells.
    #[error("occupancy has {got} cells, expected {expected}")]
    WrongLength {
        /// Number of cells given.
        got: usize,
        /// `width * height`.
        expected: usize,
    },
}

/// An immutable occupancy grid with a precomputed clearance field.
#[derive(Debug, Clone)]
pub struct Grid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: DVec2,
    occupied: Vec<bool>,
    /// Distance in cells from each cell's centre to the nearest occupied cell's centre
    /// (0 in occupied cells). Lets the laser and the collision check skip free space safely.
    clearance_cells: Vec<f32>,
}

impl Grid {
    /// Builds a grid from row-major occupancy (row 0 at the bottom).
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: DVec2,
        occupied: Vec<bool>,
    ) -> Result<Self, GridError> {
        if width == 0 || height == 0 {
            return Err(GridError::Empty { width, height });
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(GridError::BadResolution(resolution));
        }
        if !origin.is_finite() {
            return Err(GridError::BadOrigin(origin.x, origin.y));
        }
        if occupied.len() != width * height {
            return Err(GridError::WrongLength { got: occupied.len(), expected: width * height });
        }
        let clearance_cells = distance_transform(width, height, &occupied);
        Ok(Self { width, height, resolution, origin, occupied, clearance_cells })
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

    /// World position of the lower-left corner of cell (0, 0).
    pub fn origin(&self) -> DVec2 {
        self.origin
    }

    /// World size in metres (width, height).
    pub fn size_m(&self) -> DVec2 {
        DVec2::new(self.width as f64, self.height as f64) * self.resolution
    }

    /// World position of the centre of the grid.
    pub fn centre(&self) -> DVec2 {
        self.origin + self.size_m() * 0.5
    }

    /// Whether cell (i, j) is occupied; cells outside the grid are.
    #[inline]
    pub fn is_occupied(&self, i: i64, j: i64) -> bool {
        if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
            return true;
        }
        self.occupied[j as usize * self.width + i as usize]
    }

    /// The cell holding a world point (it may lie outside the grid).
    #[inline]
    pub fn cell_of(&self, p: DVec2) -> (i64, i64) {
        let c = (p - self.origin) / self.resolution;
        (floor_index(c.x), floor_index(c.y))
    }

    /// World position of the centre of cell (i, j).
    #[inline]
    pub fn cell_centre(&self, i: i64, j: i64) -> DVec2 {
        self.origin + (DVec2::new(i as f64, j as f64) + 0.5) * self.resolution
    }

    /// Whether the world point lies in an occupied cell (or outside the grid).
    #[inline]
    pub fn is_occupied_at(&self, p: DVec2) -> bool {
        let (i, j) = self.cell_of(p);
        self.is_occupied(i, j)
    }

    /// Distance in cells from the centre of cell (i, j) to the centre of the nearest occupied
    /// cell; exactly 0 for occupied cells and outside the grid, at least 1 for free cells.
    #[inline]
    pub fn clearance_cells(&self, i: i64, j: i64) -> f32 {
        if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
            return 0.0;
        }
        self.clearance_cells[j as usize * self.width + i as usize]
    }

    /// A lower bound, in metres, on the distance from a world point to any occupied cell.
    #[inline]
    pub fn free_radius_at(&self, p: DVec2) -> f64 {
        let (i, j) = self.cell_of(p);
        // The point is within sqrt(2)/2 cells of its cell's centre, and any point of an occupied
        // cell within sqrt(2)/2 of that cell's centre.
        ((self.clearance_cells(i, j) as f64 - std::f64::consts::SQRT_2) * self.resolution).max(0.0)
    }

    /// Distance in metres from a world point to the centre of the nearest occupied cell,
    /// as stored for the point's cell (a clearance for planning, not a bound).
    #[inline]
    pub fn clearance_at(&self, p: DVec2) -> f64 {
        let (i, j) = self.cell_of(p);
        self.clearance_cells(i, j) as f64 * self.resolution
    }

    /// Row-major occupancy, row 0 at the bottom.
    pub fn occupancy(&self) -> &[bool] {
        &self.occupied
    }
}

/// Exact Euclidean distance transform (Felzenszwalb and Huttenlocher, 2012): for every cell the
/// distance in cells to the nearest occupied cell. A grid with no occupied cell gets the distance
/// to its border, since the outside counts as occupied.
fn distance_transform(width: usize, height: usize, occupied: &[bool]) -> Vec<f32> {
    // A ring of occupied cells around the grid stands for the outside.
    let (w, h) = (width + 2, height + 2);
    let inf = 1e20_f64;
    let mut f = vec![inf; w * h];
    for j in 0..h {
        for i in 0..w {
            let border = i == 0 || j == 0 || i == w - 1 || j == h - 1;
            if border || occupied[(j - 1) * width + (i - 1)] {
                f[j * w + i] = 0.0;
            }
        }
    }
    let n = w.max(h);
    let (mut line, mut out) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    for i in 0..w {
        for j in 0..h {
            line[j] = f[j * w + i];
        }
        squared_distance_1d(&line[..h], &mut out[..h], &mut v, &mut z);
        for j in 0..h {
            f[j * w + i] = out[j];
        }
    }
    for j in 0..h {
        line[..w].copy_from_slice(&f[j * w..(j + 1) * w]);
        squared_distance_1d(&line[..w], &mut out[..w], &mut v, &mut z);
        f[j * w..(j + 1) * w].copy_from_slice(&out[..w]);
    }
    let mut result = Vec::with_capacity(width * height);
    for j in 1..=height {
        for i in 1..=width {
            result.push(f[j * w + i].sqrt() as f32);
        }
    }
    result
}

/// One-dimensional squared distance transform of a sampled function (lower envelope of parabolas).
fn squared_distance_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let qf = q as f64;
        loop {
            let p = v[k] as f64;
            let s = ((f[q] + qf * qf) - (f[v[k]] + p * p)) / (2.0 * qf - 2.0 * p);
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola dominates from the start.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        let qf = q as f64;
        while z[k + 1] < qf {
            k += 1;
        }
        let p = v[k] as f64;
        *out = (qf - p) * (qf - p) + f[v[k]];
    }
}

/// `x.floor() as i64`, without the call to libm's `floor` that the baseline x86-64 target
/// makes (it has no rounding instruction); the ray casting and collision tests take it for
/// every cell they visit. The same value for every `f64`: NaN gives 0, and values beyond
/// `i64` saturate, as `as` does.
#[inline]
pub(crate) fn floor_index(x: f64) -> i64 {
    let t = x as i64;
    // `t` is `x` rounded towards zero; below zero that is one too high unless `x` is whole.
    // Where `x` is too large in magnitude to have a fraction, `t as f64` cannot exceed it.
    // Below `i64::MIN`, `t` has saturated there and must stay.
    if (t as f64) > x { t.saturating_sub(1) } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn floor_index_is_floor_as_i64_everywhere() {
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1.0000000000000002,
            -0.9999999999999999,
            2.5e-300,
            -2.5e-300,
            4503599627370495.5,
            -4503599627370495.5,
            9007199254740993.0,
            -9007199254740993.0,
            9.3e18,
            -9.3e18,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            i64::MIN as f64,
            i64::MAX as f64,
        ];
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let random = (0..100_000).map(|k| {
            let scale = [1.0, 1e3, 1e9, 1e17][k % 4];
            rng.random_range(-1.0..1.0) * scale
        });
        for x in special.into_iter().chain(random) {
            assert_eq!(floor_index(x), x.floor() as i64, "{x:e}");
        }
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (w, h) = (23, 17);
        let occ: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.05)).collect();
        let grid = Grid::new(w, h, 0.1, DVec2::ZERO, occ.clone()).unwrap();
        for j in 0..h as i64 {
            for i in 0..w as i64 {
                let mut best = f64::INFINITY;
                for jj in -1..=h as i64 {
                    for ii in -1..=w as i64 {
                        if grid.is_occupied(ii, jj) {
                            let d = (((ii - i).pow(2) + (jj - j).pow(2)) as f64).sqrt();
                            best = best.min(d);
                        }
                    }
                }
                let got = grid.clearance_cells(i, j) as f64;
                assert!((got - best).abs() < 1e-4, "cell ({i},{j}): {got} vs {best}");
            }
        }
    }

    #[test]
    fn outside_is_occupied_and_cells_map_back() {
        let grid = Grid::new(4, 3, 0.5, DVec2::new(-1.0, -0.75), vec![false; 12]).unwrap();
        assert!(grid.is_occupied(-1, 0));
        assert!(grid.is_occupied(0, 3));
        assert!(!grid.is_occupied(3, 2));
        assert_eq!(grid.cell_of(DVec2::new(-1.0, -0.75)), (0, 0));
        assert_eq!(grid.cell_of(DVec2::new(0.99, 0.74)), (3, 2));
        assert_eq!(grid.cell_centre(0, 0), DVec2::new(-0.75, -0.5));
        assert!(Grid::new(0, 3, 0.5, DVec2::ZERO, vec![]).is_err());
        assert!(Grid::new(2, 2, -1.0, DVec2::ZERO, vec![false; 4]).is_err());
        assert!(Grid::new(2, 2, 1.0, DVec2::ZERO, vec![false; 3]).is_err());
    }
}
