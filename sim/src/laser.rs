//! The SICK LMS200 as the paper's Stage simulation had it: 181 beams from -90 to +90 degrees in
//! 1 degree steps (index 0 at -90 degrees, counter-clockwise, as a ROS `LaserScan`), range
//! 0..10 m with no return reported as the maximum range, mounted at the robot's centre.
//!
//! Ray casting is exact against the grid's cells: the range is the distance to the first
//! boundary of the first occupied cell along the beam. Free space is skipped with the grid's
//! clearance field (a jump never passes a wall), and the last cells before a wall are walked
//! one by one (Amanatides and Woo's traversal), so the speed comes without approximation.

use crate::geometry::Pose;
use crate::grid::{Grid, floor_index};
use glam::DVec2;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Number of beams of the LMS200 in 180 degree / 1 degree mode.
pub const BEAMS: usize = 181;
/// Angle of beam 0 relative to the robot's heading, in radians.
pub const ANGLE_MIN_RAD: f64 = -std::f64::consts::FRAC_PI_2;
/// Angle between neighbouring beams in radians.
pub const ANGLE_INCREMENT_RAD: f64 = std::f64::consts::PI / 180.0;
/// Maximum range of the simulated laser in metres.
pub const RANGE_MAX_M: f64 = 10.0;

/// Settings of the simulated laser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserConfig {
    /// Maximum range in metres; no return within it reads as this value.
    pub range_max_m: f64,
    /// Standard deviation of additive Gaussian range noise in metres (0 = exact).
    pub noise_sigma_m: f64,
}

impl Default for LaserConfig {
    fn default() -> Self {
        Self { range_max_m: RANGE_MAX_M, noise_sigma_m: 0.0 }
    }
}

/// The simulated laser: beam directions precomputed once.
#[derive(Debug, Clone)]
pub struct Laser {
    config: LaserConfig,
    /// Unit direction of each beam relative to the robot's heading.
    beam_dirs: [DVec2; BEAMS],
    noise: Option<Normal<f64>>,
}

impl Laser {
    /// A laser with the given settings.
    pub fn new(config: LaserConfig) -> Self {
        let beam_dirs = std::array::from_fn(|k| {
            let a = ANGLE_MIN_RAD + k as f64 * ANGLE_INCREMENT_RAD;
            DVec2::new(a.cos(), a.sin())
        });
        let noise = (config.noise_sigma_m > 0.0)
            .then(|| Normal::new(0.0, config.noise_sigma_m).expect("finite positive sigma"));
        Self { config, beam_dirs, noise }
    }

    /// The settings.
    pub fn config(&self) -> &LaserConfig {
        &self.config
    }

    /// Exact ranges (no noise) from `pose`, beam 0 at -90 degrees.
    pub fn scan(&self, grid: &Grid, pose: &Pose, out: &mut [f32; BEAMS]) {
        let heading = DVec2::from_angle(pose.theta);
        let origin = pose.position();
        for (k, r) in out.iter_mut().enumerate() {
            let dir = heading.rotate(self.beam_dirs[k]);
            *r = cast_ray(grid, origin, dir, self.config.range_max_m) as f32;
        }
    }

    /// Ranges from `pose` with the configured Gaussian noise, clamped to `0..=range_max`.
    pub fn scan_noisy<R: Rng + ?Sized>(&self, grid: &Grid, pose: &Pose, rng: &mut R, out: &mut [f32; BEAMS]) {
        self.scan(grid, pose, out);
        if let Some(noise) = &self.noise {
            let max = self.config.range_max_m;
            for r in out.iter_mut() {
                *r = (*r as f64 + noise.sample(rng)).clamp(0.0, max) as f32;
            }
        }
    }
}

/// Below this clearance (in cells) the caster walks cell by cell instead of jumping.
const WALK_BELOW_CELLS: f64 = 3.0;

/// Distance in metres from `origin` along the unit vector `dir` to the first occupied cell,
/// or `range_max` if there is none within it. An origin inside an occupied cell gives 0.
pub fn cast_ray(grid: &Grid, origin: DVec2, dir: DVec2, range_max: f64) -> f64 {
    let res = grid.resolution();
    let q0 = (origin - grid.origin()) / res;
    let max_t = range_max / res;
    let mut t = 0.0_f64;
    'jumping: loop {
        let q = q0 + dir * t;
        let (mut i, mut j) = (floor_index(q.x), floor_index(q.y));
        let clearance = grid.clearance_cells(i, j) as f64;
        if clearance == 0.0 {
            // Only reachable at the start: jumps and walks stop before occupied cells.
            return t * res;
        }
        if clearance >= WALK_BELOW_CELLS {
            // Any point of this cell is at least clearance - sqrt(2) cells from any occupied cell.
            t += clearance - std::f64::consts::SQRT_2;
            if t >= max_t {
                return range_max;
            }
            continue 'jumping;
        }
        // Walk cell boundaries from the current point.
        let step_i = if dir.x > 0.0 { 1 } else { -1 };
        let step_j = if dir.y > 0.0 { 1 } else { -1 };
        let delta_x = if dir.x != 0.0 { 1.0 / dir.x.abs() } else { f64::INFINITY };
        let delta_y = if dir.y != 0.0 { 1.0 / dir.y.abs() } else { f64::INFINITY };
        let next_x = if dir.x > 0.0 { (i + 1) as f64 } else { i as f64 };
        let next_y = if dir.y > 0.0 { (j + 1) as f64 } else { j as f64 };
        let mut t_max_x = if dir.x != 0.0 { t + (next_x - q.x) / dir.x } else { f64::INFINITY };
        let mut t_max_y = if dir.y != 0.0 { t + (next_y - q.y) / dir.y } else { f64::INFINITY };
        loop {
            if t_max_x < t_max_y {
                t = t_max_x;
                t_max_x += delta_x;
                i += step_i;
            } else {
                t = t_max_y;
                t_max_y += delta_y;
                j += step_j;
            }
            if t >= max_t {
                return range_max;
            }
            // One look-up decides both: occupied cells have zero clearance.
            let clearance = grid.clearance_cells(i, j);
            if clearance == 0.0 {
                return t * res;
            }
            if clearance as f64 >= WALK_BELOW_CELLS + 1.0 {
                // Far from walls again: the point lies on this cell's boundary, and whichever
                // neighbour `floor` picks is free, so jumping resumes safely.
                continue 'jumping;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;
    use rand::SeedableRng;

    /// Brute force: the nearest entry into any occupied cell's square (or the grid's border).
    fn brute_force(grid: &Grid, origin: DVec2, dir: DVec2, range_max: f64) -> f64 {
        let res = grid.resolution();
        let mut best = range_max;
        let slab = |lo: DVec2, hi: DVec2| -> Option<f64> {
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for (o, d, l, h) in [(origin.x, dir.x, lo.x, hi.x), (origin.y, dir.y, lo.y, hi.y)] {
                if d == 0.0 {
                    if o < l || o > h {
                        return None;
                    }
                } else {
                    let (a, b) = ((l - o) / d, (h - o) / d);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
            }
            (t0 <= t1 && t1 >= 0.0).then_some(t0.max(0.0))
        };
        for j in 0..grid.height() as i64 {
            for i in 0..grid.width() as i64 {
                if grid.is_occupied(i, j) {
                    let lo = grid.origin() + DVec2::new(i as f64, j as f64) * res;
                    if let Some(t) = slab(lo, lo + DVec2::splat(res)) {
                        best = best.min(t);
                    }
                }
            }
        }
        // Leaving the grid: the outside counts as occupied.
        let (lo, hi) = (grid.origin(), grid.origin() + grid.size_m());
        for (o, d, l, h) in [(origin.x, dir.x, lo.x, hi.x), (origin.y, dir.y, lo.y, hi.y)] {
            if d > 0.0 {
                best = best.min((h - o) / d);
            } else if d < 0.0 {
                best = best.min((l - o) / d);
            }
        }
        best
    }

    #[test]
    fn wall_at_known_distance_and_angle() {
        // A free 20 m x 20 m box at 5 cm with a wall whose near face is the line x = 3.
        let mut canvas = Canvas::new(DVec2::splat(-10.0), DVec2::splat(10.0), 0.05, false);
        canvas.rect(DVec2::new(3.0, -10.0), DVec2::new(4.0, 10.0), true);
        let grid = canvas.into_grid().unwrap();
        let laser = Laser::new(LaserConfig::default());
        let mut r = [0.0; BEAMS];
        // Facing +x from the origin: beam 90 hits at 3 m, beam 90 +- k at 3 / cos(k deg).
        laser.scan(&grid, &Pose::new(0.0, 0.0, 0.0), &mut r);
        for k in 0..=60 {
            let expected = 3.0 / (k as f64).to_radians().cos();
            assert!((r[90 + k] as f64 - expected).abs() < 1e-5, "beam {}: {} vs {expected}", 90 + k, r[90 + k]);
            assert!((r[90 - k] as f64 - expected).abs() < 1e-5);
        }
        // Beams pointing away from the wall see nothing within 10 m: 10 m, the no-return value.
        assert_eq!(r[0], 10.0);
        assert_eq!(r[180], 10.0);
        // Facing +y (heading 90 degrees): beam 0 looks along +x.
        laser.scan(&grid, &Pose::from_degrees(0.5, 0.0, 90.0), &mut r);
        assert!((r[0] as f64 - 2.5).abs() < 1e-5);
        // Facing 30 degrees: beam 60 (30 degrees to the right) looks along +x.
        laser.scan(&grid, &Pose::from_degrees(0.0, 0.0, 30.0), &mut r);
        assert!((r[60] as f64 - 3.0).abs() < 1e-5);
        assert!((r[90] as f64 - 3.0 / 30f64.to_radians().cos()).abs() < 1e-5);
    }

    #[test]
    fn matches_brute_force_on_random_maps() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for map in 0..6 {
            let res = [0.05, 0.1, 0.0333][map % 3];
            let mut canvas = Canvas::new(DVec2::splat(-6.0), DVec2::splat(6.0), res, false);
            for _ in 0..25 {
                let c = DVec2::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0));
                let s = DVec2::new(rng.random_range(0.02..1.5), rng.random_range(0.02..1.5));
                canvas.rect(c - s, c + s, true);
            }
            let grid = canvas.into_grid().unwrap();
            let mut checked = 0;
            while checked < 300 {
                let o = DVec2::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0));
                if grid.is_occupied_at(o) {
                    continue;
                }
                let a: f64 = rng.random_range(-3.2..3.2);
                let dir = DVec2::from_angle(a);
                let got = cast_ray(&grid, o, dir, 10.0);
                let want = brute_force(&grid, o, dir, 10.0);
                assert!((got - want).abs() < 1e-9, "map {map} from {o} at {a}: {got} vs {want}");
                checked += 1;
            }
        }
    }

    #[test]
    fn noise_is_seeded_and_clamped() {
        let world = crate::World::builtin("short").unwrap();
        let laser = Laser::new(LaserConfig { noise_sigma_m: 1.0, ..Default::default() });
        let pose = Pose::new(0.0, 0.0, 0.0);
        let (mut a, mut b, mut exact) = ([0.0; BEAMS], [0.0; BEAMS], [0.0; BEAMS]);
        laser.scan_noisy(&world.grid, &pose, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1), &mut a);
        laser.scan_noisy(&world.grid, &pose, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1), &mut b);
        laser.scan(&world.grid, &pose, &mut exact);
        assert_eq!(a, b);
        assert!(a.iter().all(|&r| (0.0..=10.0).contains(&r)));
        let mean_abs: f32 = a.iter().zip(&exact).map(|(x, y)| (x - y).abs()).sum::<f32>() / BEAMS as f32;
        assert!(mean_abs > 0.3 && mean_abs < 1.2, "mean |noise| {mean_abs}");
    }
}
