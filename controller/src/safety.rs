//! The safety governor: a small reactive layer after the network that lowers the linear velocity
//! so that the robot could still stop before the nearest laser return in its path, and the turn
//! on the spot so that its tail does not swing into what it passed.
//!
//! Each laser return is a point in the robot's frame (origin midway between the wheels, x
//! forward, y left; the laser `laser_ahead_m` ahead of the axle). A command (v, w) is **clear**
//! when, driving the arc it commands for the distance the robot needs to stop
//!
//! ```text
//! d_stop(v) = v * reaction_s + v^2 / (2 * deceleration_mps2)
//! ```
//!
//! (the command holds for the reaction time, then the robot brakes at the deceleration), no
//! return enters the footprint grown by `margin_m` at the front and `side_margin_m` at the
//! sides and rear. A command that is not clear gets the fastest linear velocity in
//! [0, v) that is, found by bisection with the turn kept as commanded (so the robot can still
//! turn away from what is ahead). A command left with no linear velocity turns on the spot: it
//! is clear when turning through `|w| * reaction_s + w^2 / (2 * angular_deceleration_rps2)`
//! keeps every return out of the grown footprint, and otherwise gets the fastest clear turn in
//! the same direction. A command lowered either way is flagged `SAFETY_LIMITED`.
//!
//! The laser sees nothing behind itself, where the tail swings when the robot turns. So the
//! governor remembers the returns it saw that have since passed behind the laser, up to
//! [`REMEMBER_BEYOND_M`] beyond the footprint's reach: between scans every point moves by the motion of the command
//! sent ([`SafetyGovernor::moved`], dead reckoning from the commands, which the robot follows
//! within its acceleration limits), and each scan replaces everything in the laser's view.
//!
//! The governor never adds speed or turn, never reverses a turn and does not govern reversing,
//! and a beam with no return or no measurement is no point. The deceleration defaults are the
//! P3-DX firmware's (ARCOS `TransDecel` 300 mm/s², `RotDecel` 100 °/s²): the motor bridge passes
//! a slower command through at once (see its `limits` section), so the firmware's deceleration
//! is what stops the robot.

use mmae_ipc::{Beam, LaserScan};
use serde::{Deserialize, Serialize};

/// The governor's parameters (`[safety]` in the controller's configuration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Whether the governor limits commands.
    pub enabled: bool,
    /// The deceleration the robot brakes at, m/s² (the P3-DX firmware's default, 0.3).
    pub deceleration_mps2: f32,
    /// The angular deceleration a turn stops at, rad/s² (the firmware's default, 100 °/s²).
    pub angular_deceleration_rps2: f32,
    /// How long a command holds before braking starts, seconds: a frame period (the next
    /// command) plus the bridge's and the firmware's latency.
    pub reaction_s: f32,
    /// Room kept between the front of the robot and a return when it has stopped, metres.
    pub margin_m: f32,
    /// Room kept at the sides and rear of the robot along its path, metres.
    pub side_margin_m: f32,
    /// From the axle to the front of the robot, metres (ARIA's `RobotLengthFront` for the P3-DX).
    pub length_front_m: f32,
    /// From the axle to the rear of the robot, metres (`RobotLengthRear`).
    pub length_rear_m: f32,
    /// Width of the robot, metres (`RobotWidth`).
    pub width_m: f32,
    /// How far the laser sits ahead of the axle, metres (`LaserX`).
    pub laser_ahead_m: f32,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            deceleration_mps2: 0.3,
            angular_deceleration_rps2: 100f32.to_radians(),
            reaction_s: 0.15,
            margin_m: 0.1,
            side_margin_m: 0.05,
            length_front_m: 0.210,
            length_rear_m: 0.301,
            width_m: 0.425,
            laser_ahead_m: 0.018,
        }
    }
}

impl SafetyConfig {
    /// The defaults with the governor off, as the paper's experiments ran.
    pub fn off() -> Self {
        Self { enabled: false, ..Self::default() }
    }

    /// Checks every value's range; the error is the key and what it must be.
    pub fn validate(&self) -> Result<(), (&'static str, f32, &'static str)> {
        let positive = [
            ("safety.deceleration_mps2", self.deceleration_mps2),
            ("safety.angular_deceleration_rps2", self.angular_deceleration_rps2),
            ("safety.length_front_m", self.length_front_m),
            ("safety.width_m", self.width_m),
        ];
        for (key, value) in positive {
            if !(value > 0.0 && value <= 100.0) {
                return Err((key, value, "must be above 0 and at most 100"));
            }
        }
        let non_negative = [
            ("safety.reaction_s", self.reaction_s),
            ("safety.margin_m", self.margin_m),
            ("safety.side_margin_m", self.side_margin_m),
            ("safety.length_rear_m", self.length_rear_m),
        ];
        for (key, value) in non_negative {
            if !(0.0..=100.0).contains(&value) {
                return Err((key, value, "must be in [0, 100]"));
            }
        }
        let within =
            self.laser_ahead_m.is_finite() && self.laser_ahead_m.abs() <= self.length_front_m.max(self.length_rear_m);
        if !within {
            return Err(("safety.laser_ahead_m", self.laser_ahead_m, "must lie within the footprint"));
        }
        Ok(())
    }

    /// The distance the robot needs to stop from `linear_mps`, metres.
    pub fn stopping_distance_m(&self, linear_mps: f32) -> f32 {
        linear_mps * self.reaction_s + linear_mps * linear_mps / (2.0 * self.deceleration_mps2)
    }

    /// The footprint grown by `margin_m` at the front and `side_margin_m` at the sides and rear.
    fn grown(&self) -> Footprint {
        let half = 0.5 * self.width_m + self.side_margin_m;
        Footprint {
            front: self.length_front_m + self.margin_m,
            rear: self.length_rear_m + self.side_margin_m,
            half_ahead: half,
            half_behind: half,
        }
    }

    /// The angle the robot turns through before a turn at `angular_rps` stops, radians.
    pub fn stopping_angle_rad(&self, angular_rps: f32) -> f32 {
        let w = angular_rps.abs();
        w * self.reaction_s + w * w / (2.0 * self.angular_deceleration_rps2)
    }
}

/// What the governor made of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// The linear velocity to send, m/s (at most the commanded one).
    pub linear_mps: f32,
    /// The angular velocity to send, rad/s (the commanded one, or a slower turn the same way
    /// when the robot turns on the spot).
    pub angular_rps: f32,
    /// Whether either is below the commanded one.
    pub limited: bool,
}

/// Largest step along the path between two footprint checks, metres.
const STEP_M: f32 = 0.02;
/// Largest turn between two footprint checks, radians (2°: a corner 0.37 m from the axle moves
/// 13 mm).
const STEP_RAD: f32 = 0.035;
/// Bisection steps for the fastest clear velocity (a 4096th of the commanded one).
const BISECTIONS: usize = 12;
/// Returns behind the laser are remembered up to this far beyond the farthest corner of the
/// grown footprint, metres (0.94 m from the axle for ARIA's P3-DX): as far as a return can be
/// and still enter the footprint along the stopping distance of a robot at 0.5 m/s.
pub const REMEMBER_BEYOND_M: f32 = 0.5;
/// The most remembered returns (two sweeps' worth); past that the oldest are forgotten.
const MEMORY: usize = 2 * LaserScan::BEAMS;
/// Returns of the newest scan and remembered ones.
const CAPACITY: usize = LaserScan::BEAMS + MEMORY;
/// A point this far behind the laser's line (its ±90° beams) is out of its view, metres.
const BEHIND_M: f32 = 0.005;

/// The governor with the returns of the newest scan and the remembered ones, in fixed buffers.
#[derive(Debug, Clone)]
pub struct SafetyGovernor {
    config: SafetyConfig,
    /// Returns in the robot's frame, the remembered ones (oldest first) then the newest scan's;
    /// the first `count` are valid.
    points: [[f32; 2]; CAPACITY],
    count: usize,
}

impl SafetyGovernor {
    /// A governor that has seen no scan (nothing to stop for).
    pub fn new(config: SafetyConfig) -> Self {
        Self { config, points: [[0.0; 2]; CAPACITY], count: 0 }
    }

    /// Its configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The returns it holds, in the robot's frame.
    pub fn points(&self) -> &[[f32; 2]] {
        &self.points[..self.count]
    }

    /// Takes the returns of a scan (a measured range is a point; no return or no measurement
    /// is none). The scan must have [`LaserScan::BEAMS`] beams.
    pub fn observe(&mut self, scan: &LaserScan) {
        self.keep_remembered();
        for (i, &r) in scan.ranges_m.iter().enumerate() {
            if let Beam::Range(r) = scan.classify(r) {
                self.push_return(scan.angle_min_rad + i as f32 * scan.angle_increment_rad, r);
            }
        }
    }

    /// Takes the ranges of an LMS200-shaped sweep (181 beams from -90 degrees, 1 degree apart) in
    /// metres; a range at or beyond `range_max_m`, negative or not finite is no return.
    pub fn observe_ranges(&mut self, ranges_m: &[f32; LaserScan::BEAMS], range_max_m: f32) {
        self.keep_remembered();
        for (i, &r) in ranges_m.iter().enumerate() {
            if r.is_finite() && r >= 0.0 && r < range_max_m {
                self.push_return(LaserScan::LMS200_ANGLE_MIN_RAD + i as f32 * LaserScan::LMS200_ANGLE_INCREMENT_RAD, r);
            }
        }
    }

    /// Keeps, before a scan's returns are added, the points out of the laser's view and near
    /// enough to remember: the newest [`MEMORY`] of them, in their order.
    fn keep_remembered(&mut self) {
        let behind = self.config.laser_ahead_m - BEHIND_M;
        let remember = self.config.grown().corner() + REMEMBER_BEYOND_M;
        let mut kept = 0;
        for k in 0..self.count {
            let [x, y] = self.points[k];
            if x < behind && x * x + y * y <= remember * remember {
                self.points[kept] = [x, y];
                kept += 1;
            }
        }
        let drop = kept.saturating_sub(MEMORY);
        self.points.copy_within(drop..kept, 0);
        self.count = kept - drop;
    }

    /// Adds the return at `range_m` along the laser's `angle_rad` as a point in the robot's frame.
    fn push_return(&mut self, angle_rad: f32, range_m: f32) {
        if self.count < CAPACITY {
            self.points[self.count] =
                [self.config.laser_ahead_m + range_m * angle_rad.cos(), range_m * angle_rad.sin()];
            self.count += 1;
        }
    }

    /// Takes returns given directly in the robot's frame (at most [`LaserScan::BEAMS`]), in
    /// place of everything it held.
    pub fn observe_points(&mut self, points: &[[f32; 2]]) {
        self.count = points.len().min(LaserScan::BEAMS);
        self.points[..self.count].copy_from_slice(&points[..self.count]);
    }

    /// Moves every point it holds by the robot's motion at (v, w) for `dt_s` seconds: the
    /// returns, seen from where the robot is now.
    pub fn moved(&mut self, linear_mps: f32, angular_rps: f32, dt_s: f32) {
        if !(linear_mps.is_finite() && angular_rps.is_finite() && dt_s > 0.0) {
            return;
        }
        let heading = angular_rps * dt_s;
        let (x, y) = if linear_mps == 0.0 {
            (0.0, 0.0)
        } else {
            let (x, y, _) = along_arc(linear_mps * dt_s, angular_rps / linear_mps);
            (x, y)
        };
        let (sin, cos) = heading.sin_cos();
        for p in &mut self.points[..self.count] {
            let (dx, dy) = (p[0] - x, p[1] - y);
            *p = [cos * dx + sin * dy, -sin * dx + cos * dy];
        }
    }

    /// The command with its linear velocity limited (and its turn, when no linear velocity is
    /// left), if the governor is on.
    pub fn limit(&self, linear_mps: f32, angular_rps: f32) -> Limited {
        let unchanged = Limited { linear_mps, angular_rps, limited: false };
        // Reversing (and NaN) is not governed.
        if !self.config.enabled || linear_mps.is_nan() || angular_rps.is_nan() || linear_mps < 0.0 {
            return unchanged;
        }
        let mut linear = linear_mps;
        if linear > 0.0 && !self.clear(linear, angular_rps) {
            linear = fastest_clear(linear, |v| self.clear(v, angular_rps));
        }
        let mut angular = angular_rps;
        if linear == 0.0 && angular != 0.0 && !self.clear(0.0, angular) {
            angular = fastest_clear(1.0, |share| self.clear(0.0, share * angular_rps)) * angular_rps;
        }
        Limited { linear_mps: linear, angular_rps: angular, limited: linear < linear_mps || angular != angular_rps }
    }

    /// Whether driving (v, w) until stopped keeps every return out of the grown footprint:
    /// along the arc for the stopping distance, or for v = 0 turning on the spot through the
    /// stopping angle. A turn on the spot keeps returns out of the footprint grown by
    /// `side_margin_m` behind the axle only (where the tail swings), and may keep one that is
    /// already within that margin as long as the footprint itself does not reach it, so that a
    /// robot stopped at the margin before an obstacle can still turn away from it.
    pub fn clear(&self, linear_mps: f32, angular_rps: f32) -> bool {
        let c = &self.config;
        let grown = c.grown();
        // No point farther from the axle than `reach` can meet the footprint on the way.
        let near =
            |reach: f32| self.points[..self.count].iter().filter(move |p| p[0] * p[0] + p[1] * p[1] <= reach * reach);
        if linear_mps > 0.0 {
            let stop = c.stopping_distance_m(linear_mps);
            let curvature = angular_rps / linear_mps;
            let step = if curvature.abs() > 0.0 { STEP_M.min(STEP_RAD / curvature.abs()) } else { STEP_M };
            let steps = (stop / step).ceil() as usize;
            let poses = || (0..=steps).map(|k| along_arc((k as f32 * step).min(stop), curvature));
            near(stop + grown.corner()).all(|&p| poses().all(|pose| !grown.holds(p, pose)))
        } else {
            let angle = c.stopping_angle_rad(angular_rps);
            let turn = angular_rps.signum();
            let steps = (angle / STEP_RAD).ceil() as usize;
            let poses = || (0..=steps).map(|k| (0.0, 0.0, turn * (k as f32 * STEP_RAD).min(angle)));
            let half = 0.5 * c.width_m;
            let bare =
                Footprint { front: c.length_front_m, rear: c.length_rear_m, half_ahead: half, half_behind: half };
            let tail = Footprint { rear: bare.rear + c.side_margin_m, half_behind: half + c.side_margin_m, ..bare };
            near(tail.corner()).all(|&p| {
                let footprint = if tail.holds(p, (0.0, 0.0, 0.0)) { bare } else { tail };
                poses().all(|pose| !footprint.holds(p, pose))
            })
        }
    }
}

/// A footprint about the axle: how far it reaches ahead of and behind the axle, and to either
/// side of the centre line ahead of and behind the axle, metres.
#[derive(Debug, Clone, Copy)]
struct Footprint {
    front: f32,
    rear: f32,
    half_ahead: f32,
    half_behind: f32,
}

impl Footprint {
    /// The farthest it reaches from the axle.
    fn corner(&self) -> f32 {
        (self.front.powi(2) + self.half_ahead.powi(2)).max(self.rear.powi(2) + self.half_behind.powi(2)).sqrt()
    }

    /// Whether the point `p` lies in it for a robot at `pose` (x, y, heading), all in the
    /// robot's frame now.
    fn holds(&self, p: [f32; 2], (x, y, heading): (f32, f32, f32)) -> bool {
        let (sin, cos) = heading.sin_cos();
        let (dx, dy) = (p[0] - x, p[1] - y);
        let (lx, ly) = (cos * dx + sin * dy, -sin * dx + cos * dy);
        let half = if lx >= 0.0 { self.half_ahead } else { self.half_behind };
        lx <= self.front && lx >= -self.rear && ly.abs() <= half
    }
}

/// The largest value in [0, `blocked`) that `clear` finds clear, by bisection from 0 (taken as
/// clear): to a 4096th of `blocked`.
fn fastest_clear(blocked: f32, clear: impl Fn(f32) -> bool) -> f32 {
    let (mut low, mut high) = (0.0f32, blocked);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (low + high);
        if clear(mid) {
            low = mid;
        } else {
            high = mid;
        }
    }
    low
}

/// The pose after `s` metres along an arc of `curvature` (1/m, left positive) from the origin,
/// heading along x.
fn along_arc(s: f32, curvature: f32) -> (f32, f32, f32) {
    let heading = s * curvature;
    if curvature.abs() < 1e-6 {
        (s, 0.0, heading)
    } else {
        (heading.sin() / curvature, (1.0 - heading.cos()) / curvature, heading)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Returns of a wall across the path `distance` metres ahead of the axle, and of two side
    /// walls `half_width` either side of the centre line, as the laser would see them.
    fn corridor(wall_ahead: Option<f32>, half_width: f32, laser_ahead: f32) -> LaserScan {
        let mut scan = LaserScan::new_lms200(0, 0);
        for i in 0..LaserScan::BEAMS {
            let a = scan.angle_min_rad + i as f32 * scan.angle_increment_rad;
            let (sin, cos) = a.sin_cos();
            let mut r = f32::INFINITY;
            if let Some(d) = wall_ahead.filter(|_| cos > 1e-6) {
                r = r.min((d - laser_ahead) / cos);
            }
            if sin.abs() > 1e-6 {
                r = r.min(half_width / sin.abs());
            }
            scan.ranges_m[i] = if r <= 8.0 { r } else { f32::INFINITY };
        }
        scan
    }

    /// Drives straight at a wall from rest `start_gap` metres before it, the network asking for
    /// `speed` every 0.1 s; the robot takes a command `reaction_s` after it and brakes at the
    /// deceleration. Returns the closest the front came to the wall, and the speed when the
    /// run ended.
    fn drive_at_wall(speed: f32, start_gap: f32) -> (f32, f32) {
        let config = SafetyConfig::default();
        let mut governor = SafetyGovernor::new(config);
        let wall = config.length_front_m + start_gap;
        let (mut x, mut v) = (0.0f32, 0.0f32);
        let mut target = 0.0;
        let dt = 0.001;
        let mut closest = f32::INFINITY;
        // Commands on their way to the wheels: (when they take effect, linear velocity).
        let mut pending = std::collections::VecDeque::new();
        for tick in 0..120_000 {
            let t = tick as f32 * dt;
            if tick % 100 == 0 {
                governor.observe(&corridor(Some(wall - x), 5.0, config.laser_ahead_m));
                pending.push_back((t + config.reaction_s, governor.limit(speed, 0.0).linear_mps));
            }
            while let Some(&(_, command)) = pending.front().filter(|&&(at, _)| t >= at) {
                target = command;
                pending.pop_front();
            }
            // Speeding up is instant (worst case); slowing is at the deceleration.
            v = if target >= v { target } else { (v - config.deceleration_mps2 * dt).max(target) };
            x += v * dt;
            closest = closest.min(wall - x - config.length_front_m);
        }
        (closest, v)
    }

    #[test]
    fn a_wall_ahead_stops_the_robot_short_of_it_at_every_speed() {
        for speed in [0.05, 0.1, 0.2, 0.3, 0.4, 0.45, 0.6] {
            for gap in [0.3f32, 0.6, 1.0, 2.0, 4.0] {
                let (closest, end_speed) = drive_at_wall(speed, gap);
                assert!(closest > 0.0, "speed {speed}, gap {gap}: the front reached the wall ({closest} m)");
                assert!(end_speed < 1e-3, "speed {speed}, gap {gap}: still moving at {end_speed}");
                // It stops at about the margin, not long before.
                let margin = SafetyConfig::default().margin_m;
                assert!(closest < margin + 0.03, "speed {speed}, gap {gap}: stopped {closest} m short");
            }
        }
    }

    #[test]
    fn an_open_corridor_is_never_slowed() {
        let config = SafetyConfig::default();
        let mut governor = SafetyGovernor::new(config);
        for half_width in [0.7f32, 1.0, 1.5] {
            governor.observe(&corridor(None, half_width, config.laser_ahead_m));
            for speed in [0.05f32, 0.1, 0.2, 0.3, 0.45] {
                for turn in [-0.3f32, -0.1, 0.0, 0.1, 0.3] {
                    let l = governor.limit(speed, turn);
                    let unchanged = Limited { linear_mps: speed, angular_rps: turn, limited: false };
                    assert_eq!(l, unchanged, "{half_width} {speed} {turn}");
                }
            }
        }
    }

    #[test]
    fn a_limited_command_is_the_fastest_clear_one_and_keeps_its_turn() {
        let config = SafetyConfig::default();
        let mut governor = SafetyGovernor::new(config);
        governor.observe(&corridor(Some(config.length_front_m + 0.4), 5.0, config.laser_ahead_m));
        let l = governor.limit(0.45, 0.2);
        assert!(l.limited && l.linear_mps > 0.0 && l.linear_mps < 0.45, "{l:?}");
        assert!(governor.clear(l.linear_mps, 0.2));
        assert!(!governor.clear(l.linear_mps + 0.45 / 1024.0, 0.2));
        // Off: nothing changes; reversing and turning on the spot are not governed.
        assert!(!SafetyGovernor { config: SafetyConfig::off(), ..governor.clone() }.limit(0.45, 0.0).limited);
        assert!(!governor.limit(-0.2, 0.0).limited);
        assert!(!governor.limit(0.0, 1.0).limited);
        assert_eq!(l.angular_rps, 0.2);
    }

    /// The scan of a straight wall along the x axis `distance` metres to the right of the axle,
    /// seen by a robot turned `heading` radians to the left of it.
    fn wall_on_the_right(distance: f32, heading: f32, laser_ahead: f32) -> LaserScan {
        let mut scan = LaserScan::new_lms200(0, 0);
        // The laser's height above the wall line.
        let above = distance + laser_ahead * heading.sin();
        for i in 0..LaserScan::BEAMS {
            let sin = (heading + scan.angle_min_rad + i as f32 * scan.angle_increment_rad).sin();
            let r = if sin < -1e-6 { above / -sin } else { f32::INFINITY };
            scan.ranges_m[i] = if r <= 8.0 { r } else { f32::INFINITY };
        }
        scan
    }

    /// Drives 0.6 m along a wall 0.34 m to the right of the axle (clear of the 0.2125 m half
    /// width and its margin), then turns left on the spot, the governor seeing a scan every
    /// 0.1 s and the robot following each command for 0.1 s; with `memory` off the governor
    /// forgets all but the newest scan. Returns the nearest the footprint came to the wall
    /// and how far the robot turned, radians.
    fn spin_beside_a_wall(memory: bool) -> (f32, f32) {
        let config = SafetyConfig::default();
        let mut governor = SafetyGovernor::new(config);
        let distance = 0.34;
        let (mut y, mut heading) = (0.0f32, 0.0f32);
        let mut nearest = f32::INFINITY;
        for tick in 0..60 {
            let scan = wall_on_the_right(distance - y, heading, config.laser_ahead_m);
            if !memory {
                governor = SafetyGovernor::new(config);
            }
            governor.observe(&scan);
            let asked = if tick < 20 { (0.3, 0.0) } else { (0.0, 1.0) };
            let l = governor.limit(asked.0, asked.1);
            for _ in 0..100 {
                let dt = 0.001;
                y += l.linear_mps * heading.sin() * dt;
                heading += l.angular_rps * dt;
                // How far each corner of the footprint is above the wall line at -distance.
                let (sin, cos) = heading.sin_cos();
                let half = 0.5 * config.width_m;
                for cx in [config.length_front_m, -config.length_rear_m] {
                    for cy in [-half, half] {
                        nearest = nearest.min(y + sin * cx + cos * cy + distance);
                    }
                }
            }
            governor.moved(l.linear_mps, l.angular_rps, 0.1);
        }
        (nearest, heading)
    }

    #[test]
    fn a_turn_on_the_spot_stops_before_the_tail_reaches_a_wall_the_laser_passed() {
        let (nearest, turned) = spin_beside_a_wall(true);
        assert!(nearest > 0.0, "the tail reached the wall ({nearest} m)");
        assert!(turned > 0.1, "it did not turn at all ({turned} rad)");
        // The newest scan alone does not see the wall behind the laser: the tail strikes it.
        let (nearest, turned) = spin_beside_a_wall(false);
        assert!(nearest < 0.0, "with the newest scan alone the tail stayed {nearest} m off, turned {turned}");
    }

    #[test]
    fn returns_move_with_the_robot_and_only_those_behind_the_laser_outlive_a_scan() {
        let mut governor = SafetyGovernor::new(SafetyConfig::default());
        governor.observe_points(&[[1.0, 0.0], [0.3, 0.3]]);
        governor.moved(0.5, 0.0, 1.0);
        let close = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5;
        assert!(close(governor.points()[0], [0.5, 0.0]) && close(governor.points()[1], [-0.2, 0.3]));
        // A quarter turn to the left on the spot.
        governor.moved(0.0, std::f32::consts::FRAC_PI_2, 1.0);
        assert!(close(governor.points()[0], [0.0, -0.5]) && close(governor.points()[1], [0.3, 0.2]));
        // A scan with no return keeps only the point behind the laser, beside the axle.
        let mut empty = LaserScan::new_lms200(0, 0);
        empty.ranges_m.fill(f32::INFINITY);
        governor.observe(&empty);
        assert_eq!(governor.points().len(), 1);
        assert!(close(governor.points()[0], [0.0, -0.5]), "{:?}", governor.points());
        // Far behind is forgotten.
        governor.moved(2.0, 0.0, 1.0);
        governor.observe(&empty);
        assert!(governor.points().is_empty());
    }

    #[test]
    fn a_return_beside_the_path_of_a_turn_slows_it_and_the_same_return_is_clear_going_straight() {
        let mut governor = SafetyGovernor::new(SafetyConfig::default());
        // A post 0.45 m ahead and 0.4 m to the left: clear of the straight path, in the way of
        // a turn to the left.
        governor.observe_points(&[[0.45, 0.4]]);
        assert!(governor.clear(0.45, 0.0));
        assert!(!governor.clear(0.45, 1.0));
        assert!(governor.limit(0.45, 1.0).limited);
    }

    #[test]
    fn out_of_range_values_are_refused_by_key() {
        for (text, key) in [
            (SafetyConfig { deceleration_mps2: 0.0, ..Default::default() }, "safety.deceleration_mps2"),
            (SafetyConfig { margin_m: f32::NAN, ..Default::default() }, "safety.margin_m"),
            (SafetyConfig { reaction_s: -1.0, ..Default::default() }, "safety.reaction_s"),
            (SafetyConfig { laser_ahead_m: 2.0, ..Default::default() }, "safety.laser_ahead_m"),
        ] {
            assert_eq!(text.validate().unwrap_err().0, key);
        }
        SafetyConfig::default().validate().unwrap();
    }
}
