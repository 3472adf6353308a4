//! Furnishing a room: desks and cabinets against its walls, tables with chairs and desk islands
//! in its middle, none of it in front of a door.

use super::Rect;
use super::layout::uniform;
use glam::DVec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What a room was furnished with.
#[derive(Debug, Default)]
pub(super) struct Furnished {
    /// Desks and cabinets, as their corners.
    pub boxes: Vec<[DVec2; 4]>,
    /// Legs of tables and chairs.
    pub legs: Vec<DVec2>,
    /// Tables and chairs.
    pub clusters: usize,
}

/// Side of a chair's square of legs, metres.
const CHAIR_M: f64 = 0.42;

/// Furnishes `room` (its free interior), keeping clear of its doors (middle, width, inward
/// normal) and of `keep_out`.
pub(super) fn furnish(room: Rect, doors: &[(DVec2, f64, DVec2)], keep_out: &[Rect], rng: &mut ChaCha8Rng) -> Furnished {
    let mut f = Furnished::default();
    let size = room.size();
    if size.x < 1.5 || size.y < 1.5 {
        return f;
    }
    let mut placed: Vec<Rect> = Vec::new();
    let free = |r: &Rect, placed: &[Rect]| {
        room.contains(r.min)
            && room.contains(r.max)
            && !keep_out.iter().any(|k| k.overlaps(r))
            && !placed.iter().any(|p| p.grown(0.15).overlaps(r))
            && !doors.iter().any(|(d, w, _)| r.overlaps(&Rect::new(*d - (w / 2.0 + 0.5), *d + (w / 2.0 + 0.5))))
    };
    // Against the walls: desks (sometimes with a chair) and cabinets.
    let wall_items = 1 + (2.0 * (size.x + size.y) / 6.0) as usize;
    for _ in 0..wall_items {
        let desk = rng.random_bool(0.6);
        let (len, depth) = if desk {
            (uniform(rng, (1.2, 1.8)), uniform(rng, (0.6, 0.8)))
        } else {
            (uniform(rng, (0.8, 2.0)), uniform(rng, (0.4, 0.6)))
        };
        let side = rng.random_range(0..4usize);
        for _ in 0..8 {
            let (along, across) = if side < 2 { (size.x, size.y) } else { (size.y, size.x) };
            if along < len + 0.1 || across < depth + 1.0 {
                break;
            }
            let t = uniform(rng, (0.0, along - len));
            // The box's back against the wall of `side` (bottom, top, left, right), and the
            // direction it faces.
            let (r, facing) = match side {
                0 => (Rect::new(room.min + DVec2::new(t, 0.0), room.min + DVec2::new(t + len, depth)), DVec2::Y),
                1 => (
                    Rect::new(
                        DVec2::new(room.min.x + t, room.max.y - depth),
                        DVec2::new(room.min.x + t + len, room.max.y),
                    ),
                    DVec2::NEG_Y,
                ),
                2 => (Rect::new(room.min + DVec2::new(0.0, t), room.min + DVec2::new(depth, t + len)), DVec2::X),
                _ => (
                    Rect::new(
                        DVec2::new(room.max.x - depth, room.min.y + t),
                        DVec2::new(room.max.x, room.min.y + t + len),
                    ),
                    DVec2::NEG_X,
                ),
            };
            if !free(&r, &placed) {
                continue;
            }
            f.boxes.push(corners(r.centre(), r.size() / 2.0, 0.0));
            placed.push(r);
            if desk && rng.random_bool(0.6) {
                let seat = r.centre() + facing * (r.size().dot(facing.abs()) / 2.0 + 0.1 + CHAIR_M / 2.0);
                chair(&mut f, &mut placed, seat, rng.random_range(-0.4..0.4), &free);
            }
            break;
        }
    }
    // In the middle: tables with chairs round them, and desk islands.
    let middle = room.grown(-0.9);
    let area = size.x * size.y;
    let items = if middle.size().min_element() < 1.2 { 0 } else { 1 + (area / 18.0) as usize };
    for _ in 0..items {
        for _ in 0..8 {
            let c = DVec2::new(uniform(rng, (middle.min.x, middle.max.x)), uniform(rng, (middle.min.y, middle.max.y)));
            let angle = if rng.random_bool(0.5) { 0.0 } else { rng.random_range(-0.5..0.5) };
            if rng.random_bool(0.65) {
                let half = DVec2::new(uniform(rng, (0.4, 0.9)), uniform(rng, (0.35, 0.5)));
                let bounds = rotated_bounds(c, half, angle);
                if !free(&bounds, &placed) {
                    continue;
                }
                f.legs.extend(corners(c, half - 0.05, angle));
                f.clusters += 1;
                placed.push(bounds);
                let u = DVec2::from_angle(angle);
                for side in [u, -u, u.perp(), -u.perp()] {
                    if rng.random_bool(0.6) {
                        let reach = half.x * side.dot(u).abs() + half.y * side.dot(u.perp()).abs();
                        let seat = c + side * (reach + 0.1 + CHAIR_M / 2.0);
                        chair(&mut f, &mut placed, seat, angle, &free);
                    }
                }
            } else {
                let half = DVec2::new(uniform(rng, (0.6, 0.9)), uniform(rng, (0.3, 0.4)));
                let bounds = rotated_bounds(c, half, angle);
                if !free(&bounds, &placed) {
                    continue;
                }
                f.boxes.push(corners(c, half, angle));
                placed.push(bounds);
            }
            break;
        }
    }
    f
}

/// A chair's four legs around `seat`, if there is room.
fn chair(f: &mut Furnished, placed: &mut Vec<Rect>, seat: DVec2, angle: f64, free: &impl Fn(&Rect, &[Rect]) -> bool) {
    let half = DVec2::splat(CHAIR_M / 2.0);
    let bounds = rotated_bounds(seat, half, angle);
    // A chair may stand close to its table or desk, but not on it.
    let others: Vec<Rect> = placed.iter().map(|p| p.grown(-0.14)).collect();
    if !free(&bounds, &others) {
        return;
    }
    f.legs.extend(corners(seat, half - 0.03, angle));
    f.clusters += 1;
    placed.push(bounds);
}

/// The corners of a rectangle of half size `half` about `c`, turned by `angle`.
fn corners(c: DVec2, half: DVec2, angle: f64) -> [DVec2; 4] {
    let u = DVec2::from_angle(angle);
    let v = u.perp();
    [c - u * half.x - v * half.y, c + u * half.x - v * half.y, c + u * half.x + v * half.y, c - u * half.x + v * half.y]
}

/// The axis-aligned bounds of a turned rectangle.
fn rotated_bounds(c: DVec2, half: DVec2, angle: f64) -> Rect {
    let p = corners(c, half, angle);
    let lo = p.iter().copied().fold(DVec2::INFINITY, DVec2::min);
    let hi = p.iter().copied().fold(DVec2::NEG_INFINITY, DVec2::max);
    Rect::new(lo, hi)
}
