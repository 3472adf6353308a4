//! Start poses by the rule of trials in real buildings: in a corridor, 0.7 to 1.5 m from the
//! nearest wall, with at least 5 m free ahead for the P3-DX's footprint.

use super::Rect;
use crate::body::Body;
use crate::geometry::{Pose, wrap_angle};
use crate::grid::Grid;
use glam::DVec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Nearest and farthest a start pose may be from the nearest wall, metres.
pub const WALL_DISTANCE_M: (f64, f64) = (0.7, 1.5);
/// Free travel a start pose must have straight ahead, metres.
pub const FREE_AHEAD_M: f64 = 5.0;
/// The body whose footprint must have that travel free (the widest and longest here).
pub const BODY: Body = Body::P3DX;

/// Distance from `p` to the nearest point of an occupied cell, metres, searched up to `max_m`
/// (`max_m` if none is nearer).
pub fn wall_distance_m(grid: &Grid, p: DVec2, max_m: f64) -> f64 {
    let res = grid.resolution();
    let (i0, j0) = grid.cell_of(p - max_m);
    let (i1, j1) = grid.cell_of(p + max_m);
    let mut best = max_m;
    for j in j0..=j1 {
        for i in i0..=i1 {
            if !grid.is_occupied(i, j) {
                continue;
            }
            let lo = grid.origin() + DVec2::new(i as f64, j as f64) * res;
            let nearest = p.clamp(lo, lo + res);
            best = best.min(nearest.distance(p));
        }
    }
    best
}

/// Whether the footprint of [`BODY`] can drive `length` metres straight ahead of `pose`.
pub fn free_ahead(grid: &Grid, pose: &Pose, length: f64) -> bool {
    let u = DVec2::from_angle(pose.theta);
    let step = grid.resolution();
    let mut s = 0.0;
    while s <= length + 1e-9 {
        let p = Pose::new(pose.x + u.x * s, pose.y + u.y * s, pose.theta);
        if BODY.collides(grid, &p) {
            return false;
        }
        s += step;
    }
    true
}

/// Whether a pose keeps the rule.
pub fn keeps_the_rule(grid: &Grid, pose: &Pose) -> bool {
    let d = wall_distance_m(grid, pose.position(), WALL_DISTANCE_M.1 + 0.1);
    (WALL_DISTANCE_M.0..=WALL_DISTANCE_M.1).contains(&d) && free_ahead(grid, pose, FREE_AHEAD_M)
}

/// Up to `count` poses in `corridors` that keep the rule, spread over the building by
/// farthest-point sampling.
pub(super) fn choose(grid: &Grid, corridors: &[Rect], count: usize, rng: &mut ChaCha8Rng) -> Vec<Pose> {
    let mut candidates = Vec::new();
    for c in corridors {
        let size = c.size();
        let along = if size.x >= size.y { DVec2::X } else { DVec2::Y };
        let across = along.perp();
        let length = size.dot(along);
        let mut t = 0.5;
        while t < length - 0.5 {
            for lateral in [-0.4, -0.2, 0.0, 0.2, 0.4] {
                let p = along * (c.min.dot(along) + t) + across * (c.centre().dot(across) + lateral);
                let p = DVec2::new((p.x * 1000.0).round() / 1000.0, (p.y * 1000.0).round() / 1000.0);
                let flip = rng.random_bool(0.5);
                for forward in [flip, !flip] {
                    let base = if forward { along.to_angle() } else { (-along).to_angle() };
                    let jitter = rng.random_range(-8.0..8.0_f64);
                    // Rounded to what the poses file keeps, so that the file gives the same poses.
                    let deg = (wrap_angle(base).to_degrees() * 10.0 + jitter * 10.0).round() / 10.0;
                    let pose = Pose::from_degrees(p.x, p.y, deg);
                    if keeps_the_rule(grid, &pose) {
                        candidates.push(pose);
                        break;
                    }
                }
            }
            t += 0.5;
        }
    }
    if candidates.is_empty() || count == 0 {
        return Vec::new();
    }
    let first = rng.random_range(0..candidates.len());
    crate::poses::spread(&candidates, first, count)
}
