//! The reactive demonstrator: a driver whose every command follows from the laser scan it sees.
//!
//! The goal-driven demonstrators of [`crate::demonstrator`] turn left or right at a junction
//! depending on a goal the network never sees, so the same scan is paired with different
//! commands and a network that sees only scans learns their average. This driver knows no map
//! and no goal: from the scan alone it works out, for every direction ahead, how far the
//! footprint (plus a margin) could travel straight that way, picks the most open direction,
//! preferring straight ahead and the course it already holds, and steers for the middle of the
//! open sector around it, which keeps it in the middle of a corridor. Speed follows the room
//! ahead; with no room ahead it turns on the spot, except in a passage narrower than the circle
//! it turns in (a doorway, a narrow corridor), where it drives on through if the footprint itself
//! fits. Commands are rate-limited like a local
//! planner's and checked against a short forward simulation of the footprint before they go out,
//! so it never collides.

use crate::body::Body;
use crate::demonstrator::{CommandShaping, DemonstratorConfig};
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::laser::{ANGLE_INCREMENT_RAD, ANGLE_MIN_RAD, BEAMS};
use crate::robot::VelocityCommand;

/// Tuning of the reactive driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactiveConfig {
    /// Top linear speed in m/s.
    pub max_linear_mps: f64,
    /// Top angular speed in rad/s.
    pub max_angular_rps: f64,
    /// Rate limits and the safety check, as the goal-driven demonstrators have them.
    pub shaping: CommandShaping,
    /// Clearance kept between the footprint and anything the laser sees, in metres.
    pub margin_m: f64,
    /// Free travel counted at most in any direction, in metres: beyond it every direction is
    /// equally open, so the preferences decide.
    pub horizon_m: f64,
    /// Free travel a direction loses per radian away from straight ahead, in metres.
    pub straight_preference_m_per_rad: f64,
    /// Free travel a direction loses per radian away from the last chosen course, in metres.
    pub course_preference_m_per_rad: f64,
    /// Directions within this much free travel of the chosen one belong to its open sector.
    pub sector_tolerance_m: f64,
    /// Gain of the heading controller, rad/s per rad of heading error.
    pub heading_gain: f64,
    /// Free travel ahead below which the robot does not drive forwards, in metres.
    pub stop_distance_m: f64,
    /// Free travel the best direction needs before a robot turning on the spot drives again, in
    /// metres (more than the stop distance, so it does not creep into a dead end and stall).
    pub resume_distance_m: f64,
    /// Slowest forward speed it drives at, in m/s; where the room ahead allows less, it turns
    /// on the spot instead of creeping.
    pub min_linear_mps: f64,
    /// Free travel ahead over which the speed rises from zero to the top, in metres.
    pub slow_down_m: f64,
    /// Heading error above which the robot turns on the spot, in radians.
    pub turn_in_place_rad: f64,
}

impl ReactiveConfig {
    /// The default tuning for a robot of `body`.
    pub fn for_body(body: Body) -> Self {
        let mut config = Self::default();
        config.shaping.body = body;
        config
    }
}

impl Default for ReactiveConfig {
    fn default() -> Self {
        let planned = DemonstratorConfig::default();
        Self {
            max_linear_mps: planned.max_linear_mps,
            max_angular_rps: planned.max_angular_rps,
            shaping: planned.shaping(),
            margin_m: 0.1,
            horizon_m: 3.0,
            straight_preference_m_per_rad: 0.6,
            course_preference_m_per_rad: 0.4,
            sector_tolerance_m: 0.05,
            heading_gain: 1.5,
            stop_distance_m: 0.15,
            resume_distance_m: 1.0,
            min_linear_mps: 0.05,
            slow_down_m: 1.5,
            turn_in_place_rad: 1.0,
        }
    }
}

/// Where [`ReactiveDriver::steer`] would go.
#[derive(Debug, Clone, Copy)]
struct Steer {
    /// The middle of the open sector, radians from the heading.
    aim: f64,
    /// The speed the room ahead and the aim allow, m/s.
    linear: f64,
    /// Whether the way is clearly free and nearly ahead.
    open: bool,
}

/// Candidate directions: one a degree across the laser's field of view.
const DIRECTIONS: usize = BEAMS;

/// The reactive driver of one robot.
#[derive(Debug, Clone)]
pub struct ReactiveDriver {
    config: ReactiveConfig,
    /// Unit vectors of the candidate directions (and of the beams: the same angles).
    dirs: [(f64, f64); DIRECTIONS],
    /// The course chosen at the last tick, relative to the heading then, in radians.
    course_rad: f64,
    /// Which way it is turning on the spot (+1 left), kept until the way ahead is free again.
    spin: Option<f64>,
    last: VelocityCommand,
}

impl ReactiveDriver {
    /// A driver with the given tuning, standing still.
    pub fn new(config: ReactiveConfig) -> Self {
        let dirs = std::array::from_fn(|k| {
            let a = direction_angle(k);
            (a.cos(), a.sin())
        });
        Self { config, dirs, course_rad: 0.0, spin: None, last: VelocityCommand::STOP }
    }

    /// The tuning.
    pub fn config(&self) -> &ReactiveConfig {
        &self.config
    }

    /// How far the footprint plus margin could travel straight in each candidate direction
    /// before touching a laser return, capped at the horizon, in metres. The swept strip is as
    /// wide as the circle the footprint turns in about the axle, so the robot only drives where
    /// it can still turn round on the spot.
    pub fn free_travel(&self, ranges: &[f32; BEAMS]) -> [f64; DIRECTIONS] {
        let c = &self.config;
        let reach = c.shaping.body.turning_radius_m() + c.margin_m;
        self.travel(ranges, reach, reach)
    }

    /// As [`ReactiveDriver::free_travel`] for the footprint itself (its half width and its front,
    /// plus the margin): where the robot fits, though it may not turn round there.
    pub fn narrow_travel(&self, ranges: &[f32; BEAMS]) -> [f64; DIRECTIONS] {
        let c = &self.config;
        let body = c.shaping.body;
        self.travel(ranges, body.width_m / 2.0 + c.margin_m, body.length_front_m + c.margin_m)
    }

    /// Free travel of a strip `half_width` wide either side, whose front is `front` ahead of the axle.
    fn travel(&self, ranges: &[f32; BEAMS], half_width: f64, front: f64) -> [f64; DIRECTIONS] {
        let c = &self.config;
        let laser_ahead = c.shaping.body.laser_ahead_m;
        // Returns as seen from the axle, which is behind the laser.
        let points: [(f64, f64); BEAMS] = std::array::from_fn(|k| {
            let r = if ranges[k].is_finite() { f64::from(ranges[k]) } else { c.horizon_m + front };
            (r * self.dirs[k].0 + laser_ahead, r * self.dirs[k].1)
        });
        std::array::from_fn(|d| {
            let (ux, uy) = self.dirs[d];
            let mut free = c.horizon_m;
            for &(px, py) in &points {
                let along = px * ux + py * uy;
                let across = (px * uy - py * ux).abs();
                if across < half_width && along > 0.0 {
                    free = free.min(along - front);
                }
            }
            free.max(0.0)
        })
    }

    /// The command for the robot at `pose` that sees `ranges`, one control tick long. The map is
    /// used only for the final safety check, never to choose where to go.
    pub fn command(&mut self, ranges: &[f32; BEAMS], grid: &Grid, pose: &Pose) -> VelocityCommand {
        let desired = self.desired(ranges);
        self.smooth_and_check(grid, pose, desired)
    }

    /// The most open direction in `free` (preferring straight ahead and the course held), the
    /// middle of its open sector, and the speed the room ahead allows towards it.
    fn steer(&self, free: &[f64; DIRECTIONS]) -> Steer {
        let c = &self.config;
        let score = |d: usize| {
            let a = direction_angle(d);
            free[d]
                - c.straight_preference_m_per_rad * a.abs()
                - c.course_preference_m_per_rad * (a - self.course_rad).abs()
        };
        let best = (0..DIRECTIONS).max_by(|&a, &b| score(a).total_cmp(&score(b))).unwrap_or(DIRECTIONS / 2);
        let aim = self.sector_middle(free, best);
        let room = ((free[DIRECTIONS / 2] - c.stop_distance_m) / c.slow_down_m).clamp(0.0, 1.0);
        let aligned = (1.0 - aim.abs() / c.turn_in_place_rad).max(0.0);
        // Clearly free and nearly ahead.
        let open = free[best] >= c.resume_distance_m && aim.abs() < c.turn_in_place_rad / 2.0;
        Steer { aim, linear: c.max_linear_mps * room * aligned, open }
    }

    /// The command before rate limiting and the safety check.
    fn desired(&mut self, ranges: &[f32; BEAMS]) -> VelocityCommand {
        let c = self.config;
        let free = self.free_travel(ranges);
        let wide = self.steer(&free);
        let must_turn = wide.linear < c.min_linear_mps || wide.aim.abs() > c.turn_in_place_rad;
        // Turning on the spot goes on, the same way, until the way is clearly free and nearly
        // ahead: deciding afresh every tick would swing to and fro in a dead end.
        let mut go = wide;
        if (self.spin.is_some() && !wide.open) || must_turn {
            // A passage narrower than the turning circle (a doorway, a narrow corridor): no room
            // to turn round in it, but the footprint fits, so drive on through it.
            let narrow = self.steer(&self.narrow_travel(ranges));
            if !(narrow.open && narrow.linear >= c.min_linear_mps) {
                return self.spin_on(&free, wide.aim);
            }
            go = narrow;
        }
        self.spin = None;
        self.course_rad = go.aim;
        let angular = (c.heading_gain * go.aim).clamp(-c.max_angular_rps, c.max_angular_rps);
        VelocityCommand::new(go.linear, angular)
    }

    /// Turns on the spot: towards `aim` if it lies well to a side, else towards the side with
    /// more room, and on the same way once started.
    fn spin_on(&mut self, free: &[f64; DIRECTIONS], aim: f64) -> VelocityCommand {
        let c = &self.config;
        let side = if aim.abs() > c.turn_in_place_rad / 2.0 {
            aim.signum()
        } else {
            // Nothing open to one side: turn towards the side with more room.
            let left: f64 = free[DIRECTIONS / 2..].iter().sum();
            let right: f64 = free[..DIRECTIONS / 2].iter().sum();
            if left >= right { 1.0 } else { -1.0 }
        };
        let turn = *self.spin.get_or_insert(side);
        self.course_rad = turn * std::f64::consts::FRAC_PI_2;
        VelocityCommand::new(0.0, turn * c.max_angular_rps)
    }

    /// The middle of the open sector around direction `best`: the directions next to it whose
    /// free travel is within the tolerance of its own, in radians from the heading.
    fn sector_middle(&self, free: &[f64; DIRECTIONS], best: usize) -> f64 {
        let threshold = free[best] - self.config.sector_tolerance_m;
        let mut lo = best;
        while lo > 0 && free[lo - 1] >= threshold {
            lo -= 1;
        }
        let mut hi = best;
        while hi + 1 < DIRECTIONS && free[hi + 1] >= threshold {
            hi += 1;
        }
        0.5 * (direction_angle(lo) + direction_angle(hi))
    }

    /// Tells the driver the command the robot was given in its stead (a learner drove), so
    /// that its next command changes from that one, as from its own.
    pub fn executed(&mut self, command: VelocityCommand) {
        self.last = command;
    }

    /// Limits the change from the last command, then makes sure the command is safe.
    fn smooth_and_check(&mut self, grid: &Grid, pose: &Pose, desired: VelocityCommand) -> VelocityCommand {
        self.last = self.config.shaping.apply(grid, pose, self.last, desired);
        self.last
    }
}

impl Default for ReactiveDriver {
    fn default() -> Self {
        Self::new(ReactiveConfig::default())
    }
}

/// Angle of candidate direction `k` relative to the heading: the angle of beam `k`.
fn direction_angle(k: usize) -> f64 {
    ANGLE_MIN_RAD + k as f64 * ANGLE_INCREMENT_RAD
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Body, Laser, LaserConfig, World};

    /// The scan the P3-DX's laser sees with the robot at `pose`.
    fn scan(world: &World, pose: &Pose) -> [f32; BEAMS] {
        scan_from(world, &Body::P3DX.laser_pose(pose))
    }

    fn scan_from(world: &World, laser: &Pose) -> [f32; BEAMS] {
        let mut ranges = [0.0; BEAMS];
        Laser::new(LaserConfig::default()).scan(&world.grid, laser, &mut ranges);
        ranges
    }

    #[test]
    fn free_travel_ahead_in_a_corridor_is_the_distance_to_the_end_wall() {
        let world = World::builtin("short").unwrap();
        let pose = Pose::new(4.0, 0.0, 0.0);
        // From the axle at x = 4 facing +x, the end wall is 2.5 m ahead; the turning circle and
        // the margin take 0.3685 + 0.1 m for the P3-DX (its laser 18 mm ahead of the axle), and
        // 0.2967 + 0.1 m for the paper's centred body.
        for (body, reach) in [(Body::P3DX, 0.301f64.hypot(0.2125) + 0.1), (Body::STAGE, 0.2275f64.hypot(0.1905) + 0.1)]
        {
            let driver = ReactiveDriver::new(ReactiveConfig::for_body(body));
            let free = driver.free_travel(&scan_from(&world, &body.laser_pose(&pose)));
            assert!((free[90] - (2.5 - reach)).abs() < 1e-3, "{body}: {}", free[90]);
            // Sideways, the walls are 1 m away.
            assert!((free[180] - (1.0 - reach)).abs() < 1e-3, "{body}: {}", free[180]);
            assert!(free[90] > free[60] && free[90] > free[120]);
        }
    }

    #[test]
    fn steers_back_to_the_middle_of_a_corridor() {
        let world = World::builtin("long").unwrap();
        let mut driver = ReactiveDriver::default();
        let right_of_centre = driver.desired(&scan(&world, &Pose::new(0.0, -0.4, 0.0)));
        assert!(right_of_centre.angular_rps > 0.02, "{right_of_centre:?}");
        assert!(right_of_centre.linear_mps > 0.3, "{right_of_centre:?}");
        let mut driver = ReactiveDriver::default();
        let left_of_centre = driver.desired(&scan(&world, &Pose::new(0.0, 0.4, 0.0)));
        assert!(left_of_centre.angular_rps < -0.02, "{left_of_centre:?}");
    }

    #[test]
    fn facing_a_wall_it_turns_on_the_spot_and_keeps_turning_the_same_way() {
        let world = World::builtin("short").unwrap();
        let mut driver = ReactiveDriver::default();
        // 0.3 m from the end wall, facing it.
        let first = driver.desired(&scan(&world, &Pose::new(6.2, 0.0, 0.0)));
        assert_eq!(first.linear_mps, 0.0);
        assert!(first.angular_rps.abs() == 1.0, "{first:?}");
        let again = driver.desired(&scan(&world, &Pose::new(6.2, 0.0, 0.1_f64.copysign(first.angular_rps))));
        assert_eq!(again.angular_rps, first.angular_rps);
    }
}
