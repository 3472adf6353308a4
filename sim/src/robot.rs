//! The Pioneer P3-DX: differential drive about its wheel axle, with the footprint and laser
//! mounting of its [`Body`] (ARIA's P3-DX by default), integrated in sub-steps between 10 Hz
//! control ticks. A collision is the footprint touching an occupied cell. Optional actuator
//! dynamics (acceleration limits and command latency), off by default as in the paper's Stage
//! simulation, make the simulated robot respond like a real one.

use crate::body::Body;
use crate::geometry::{Pose, wrap_angle};
use crate::grid::Grid;
use glam::DVec2;
use std::collections::VecDeque;

/// Control period of the paper's simulation, in seconds.
pub const CONTROL_PERIOD_S: f64 = 0.1;

/// A velocity command: linear m/s along the heading, angular rad/s counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityCommand {
    /// Linear velocity in m/s.
    pub linear_mps: f64,
    /// Angular velocity in rad/s.
    pub angular_rps: f64,
}

impl VelocityCommand {
    /// A command from m/s and rad/s.
    pub const fn new(linear_mps: f64, angular_rps: f64) -> Self {
        Self { linear_mps, angular_rps }
    }

    /// Zero velocity.
    pub const STOP: Self = Self::new(0.0, 0.0);
}

/// How the motors follow commands when actuator dynamics are on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorDynamics {
    /// Largest change of linear velocity, in m/s².
    pub max_linear_accel_mps2: f64,
    /// Largest change of angular velocity, in rad/s².
    pub max_angular_accel_rps2: f64,
    /// Delay between a command being given and the motors starting to follow it, in control ticks.
    pub latency_ticks: usize,
}

impl Default for ActuatorDynamics {
    /// The P3-DX firmware's default accelerations (TransAccel 300 mm/s², RotAccel 100 deg/s²)
    /// and one tick of latency.
    fn default() -> Self {
        Self { max_linear_accel_mps2: 0.3, max_angular_accel_rps2: 100f64.to_radians(), latency_ticks: 1 }
    }
}

/// Settings of the simulated robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// The footprint and laser mounting.
    pub body: Body,
    /// Integration sub-steps per control tick.
    pub substeps: u32,
    /// Actuator dynamics; `None` means the robot follows each command at once, as in Stage.
    pub dynamics: Option<ActuatorDynamics>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self { body: Body::default(), substeps: 10, dynamics: None }
    }
}

/// What happened during one control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The footprint touched an occupied cell; the robot stays at the pose where it did.
    pub collided: bool,
    /// Distance driven during the tick, in metres.
    pub distance_m: f64,
}

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct Robot {
    config: RobotConfig,
    pose: Pose,
    /// The velocity the wheels actually have.
    velocity: VelocityCommand,
    /// Commands waiting out the latency, oldest first.
    pending: VecDeque<VelocityCommand>,
    collided: bool,
}

impl Robot {
    /// A robot at `pose`, standing still.
    pub fn new(config: RobotConfig, pose: Pose) -> Self {
        Self { config, pose, velocity: VelocityCommand::STOP, pending: VecDeque::new(), collided: false }
    }

    /// The current pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The velocity the wheels have now.
    pub fn velocity(&self) -> VelocityCommand {
        self.velocity
    }

    /// Whether the robot has collided (it then stays where it is).
    pub fn has_collided(&self) -> bool {
        self.collided
    }

    /// The settings.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// Whether the footprint at the current pose touches an occupied cell.
    pub fn in_collision(&self, grid: &Grid) -> bool {
        self.config.body.collides(grid, &self.pose)
    }

    /// Where the laser is now.
    pub fn laser_pose(&self) -> Pose {
        self.config.body.laser_pose(&self.pose)
    }

    /// Applies `command` for `dt` seconds (one control tick), integrating in sub-steps and
    /// stopping at the first sub-step whose footprint touches an occupied cell.
    pub fn step(&mut self, grid: &Grid, command: VelocityCommand, dt: f64) -> StepOutcome {
        if self.collided {
            return StepOutcome { collided: true, distance_m: 0.0 };
        }
        let target = match self.config.dynamics {
            None => command,
            Some(dyn_) => {
                self.pending.push_back(command);
                if self.pending.len() > dyn_.latency_ticks {
                    self.pending.pop_front().unwrap_or(command)
                } else {
                    // Until the first command has waited out the latency, the wheels keep going.
                    self.velocity
                }
            }
        };
        let n = self.config.substeps.max(1);
        let h = dt / n as f64;
        let mut distance = 0.0;
        for _ in 0..n {
            self.velocity = match self.config.dynamics {
                None => target,
                Some(d) => VelocityCommand {
                    linear_mps: approach(self.velocity.linear_mps, target.linear_mps, d.max_linear_accel_mps2 * h),
                    angular_rps: approach(self.velocity.angular_rps, target.angular_rps, d.max_angular_accel_rps2 * h),
                },
            };
            let next = integrate(&self.pose, self.velocity, h);
            if self.config.body.collides(grid, &next) {
                self.collided = true;
                self.velocity = VelocityCommand::STOP;
                return StepOutcome { collided: true, distance_m: distance };
            }
            distance += (self.velocity.linear_mps * h).abs();
            self.pose = next;
        }
        StepOutcome { collided: false, distance_m: distance }
    }
}

/// Moves `current` toward `target` by at most `max_step`.
fn approach(current: f64, target: f64, max_step: f64) -> f64 {
    current + (target - current).clamp(-max_step, max_step)
}

/// Exact integration of a constant (v, w) over `h` seconds (an arc, or a line when w = 0).
pub fn integrate(pose: &Pose, vel: VelocityCommand, h: f64) -> Pose {
    let (v, w) = (vel.linear_mps, vel.angular_rps);
    let theta = pose.theta;
    if w.abs() < 1e-9 {
        return Pose::new(pose.x + v * h * theta.cos(), pose.y + v * h * theta.sin(), theta);
    }
    let theta2 = theta + w * h;
    let r = v / w;
    Pose::new(pose.x + r * (theta2.sin() - theta.sin()), pose.y - r * (theta2.cos() - theta.cos()), wrap_angle(theta2))
}

/// Whether holding `cmd` for `horizon_s` (and then stopping) keeps the footprint of `body`,
/// enlarged by `margin_m` on every side, off every wall. A robot already inside the margin (a
/// tight start pose) is judged by the footprint itself.
pub fn command_is_safe(
    grid: &Grid,
    body: &Body,
    pose: &Pose,
    cmd: VelocityCommand,
    horizon_s: f64,
    margin_m: f64,
) -> bool {
    let margin = if body.collides_with_margin(grid, pose, margin_m) { 0.0 } else { margin_m };
    let steps = (horizon_s / CONTROL_PERIOD_S).ceil() as usize;
    let mut p = *pose;
    for _ in 0..steps {
        for _ in 0..2 {
            p = integrate(&p, cmd, CONTROL_PERIOD_S / 2.0);
            if body.collides_with_margin(grid, &p, margin) {
                return false;
            }
        }
    }
    true
}

/// Whether a `length` x `width` rectangle centred on `pose` (long side along the heading)
/// touches any occupied cell, boundaries included.
pub fn footprint_collides(grid: &Grid, pose: &Pose, length: f64, width: f64) -> bool {
    let centre = pose.position();
    let half = DVec2::new(length / 2.0, width / 2.0);
    // Quick accept: nothing occupied within the rectangle's circumscribed circle.
    if grid.free_radius_at(centre) > half.length() {
        return false;
    }
    let axis_u = DVec2::from_angle(pose.theta);
    let axis_v = axis_u.perp();
    // Half extents of the rotated rectangle along x and y.
    let extent = DVec2::new(
        half.x * axis_u.x.abs() + half.y * axis_v.x.abs(),
        half.x * axis_u.y.abs() + half.y * axis_v.y.abs(),
    );
    let res = grid.resolution();
    let (i0, j0) = grid.cell_of(centre - extent);
    let (i1, j1) = grid.cell_of(centre + extent);
    let cell_half = res / 2.0;
    for j in j0..=j1 {
        for i in i0..=i1 {
            if !grid.is_occupied(i, j) {
                continue;
            }
            // Separating axis test between the cell square and the rectangle: the cell's axes
            // are covered by the bounding box above; remain the rectangle's two axes.
            let d = grid.cell_centre(i, j) - centre;
            let cell_on_u = cell_half * (axis_u.x.abs() + axis_u.y.abs());
            let cell_on_v = cell_half * (axis_v.x.abs() + axis_v.y.abs());
            if d.dot(axis_u).abs() <= half.x + cell_on_u && d.dot(axis_v).abs() <= half.y + cell_on_v {
                // The bounding box test on the cell's own axes must also hold.
                if d.x.abs() <= extent.x + cell_half && d.y.abs() <= extent.y + cell_half {
                    return true;
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;

    fn box_world() -> Grid {
        // Free 4 m x 4 m room around the origin, 1 cm cells.
        let mut c = Canvas::new(DVec2::splat(-2.1), DVec2::splat(2.1), 0.01, true);
        c.rect(DVec2::splat(-2.0), DVec2::splat(2.0), false);
        c.into_grid().unwrap()
    }

    /// The paper's Stage footprint, a rectangle centred on the pose.
    const STAGE: (f64, f64) = (0.455, 0.381);

    #[test]
    fn footprint_touches_wall_exactly_at_half_length() {
        let g = box_world();
        let (l, w) = STAGE;
        // Wall face at x = 2.0; facing it, the front is at x + l/2.
        assert!(!footprint_collides(&g, &Pose::new(2.0 - l / 2.0 - 0.005, 0.0, 0.0), l, w));
        assert!(footprint_collides(&g, &Pose::new(2.0 - l / 2.0 + 0.005, 0.0, 0.0), l, w));
        // Side-on, the half width counts.
        assert!(!footprint_collides(&g, &Pose::new(0.0, 2.0 - w / 2.0 - 0.005, 0.0), l, w));
        assert!(footprint_collides(&g, &Pose::new(0.0, 2.0 - w / 2.0 + 0.005, 0.0), l, w));
        // Rotated 45 degrees into a corner: the corner of the footprint reaches furthest.
        let reach = (l / 2.0 + w / 2.0) * std::f64::consts::FRAC_1_SQRT_2;
        let th = 45f64.to_radians();
        assert!(!footprint_collides(&g, &Pose::new(2.0 - reach - 0.01, 0.0, th), l, w));
        assert!(footprint_collides(&g, &Pose::new(2.0 - reach + 0.01, 0.0, th), l, w));
    }

    #[test]
    fn footprint_matches_point_sampling() {
        // Against a dense sampling of the rectangle on a map with pillars.
        let mut c = Canvas::new(DVec2::splat(-3.0), DVec2::splat(3.0), 0.05, false);
        for k in 0..12 {
            let a = k as f64 * 0.7;
            c.disc(DVec2::new(2.0 * a.cos(), 1.5 * a.sin()), 0.12, true);
        }
        let g = c.into_grid().unwrap();
        let (l, w) = STAGE;
        let mut disagreements = 0;
        for n in 0..2000 {
            let p =
                Pose::new(((n * 37) % 100) as f64 / 20.0 - 2.5, ((n * 53) % 100) as f64 / 20.0 - 2.5, n as f64 * 0.1);
            let exact = footprint_collides(&g, &p, l, w);
            let u = DVec2::from_angle(p.theta);
            let mut sampled = false;
            for a in 0..=40 {
                for b in 0..=40 {
                    let q = p.position() + u * (l * (a as f64 / 40.0 - 0.5)) + u.perp() * (w * (b as f64 / 40.0 - 0.5));
                    sampled |= g.is_occupied_at(q);
                }
            }
            // Sampling can only miss a touch, never invent one.
            assert!(!sampled || exact, "sampled collision missed at {p:?}");
            disagreements += (exact != sampled) as usize;
        }
        assert!(disagreements < 40, "{disagreements} grazing cases");
    }

    #[test]
    fn drives_arcs_and_stops_at_walls() {
        let g = box_world();
        let mut r = Robot::new(RobotConfig::default(), Pose::new(0.0, 0.0, 0.0));
        // A full circle at 0.2 m/s and 0.4 rad/s returns to the start.
        let ticks = (std::f64::consts::TAU / 0.4 / CONTROL_PERIOD_S).round() as usize;
        for _ in 0..ticks {
            assert!(!r.step(&g, VelocityCommand::new(0.2, 0.4), CONTROL_PERIOD_S).collided);
        }
        let back = (std::f64::consts::TAU / 0.4) - ticks as f64 * CONTROL_PERIOD_S;
        assert!(r.pose().position().length() < 0.2 * back.abs() + 1e-6, "{:?}", r.pose());
        // Straight into the wall: collides before the front, 0.210 m ahead of the axle, passes x = 2.
        let front = Body::P3DX.length_front_m;
        let mut crashed = false;
        for _ in 0..200 {
            if r.step(&g, VelocityCommand::new(0.45, 0.0), CONTROL_PERIOD_S).collided {
                crashed = true;
                break;
            }
        }
        assert!(crashed && r.has_collided());
        assert!(r.pose().x + front <= 2.0 + 1e-9);
        assert!(r.pose().x + front > 2.0 - 0.45 * CONTROL_PERIOD_S / 10.0 - 0.011);
    }

    #[test]
    fn dynamics_limit_acceleration_and_delay_commands() {
        let g = box_world();
        let config = RobotConfig { dynamics: Some(ActuatorDynamics::default()), ..Default::default() };
        let mut r = Robot::new(config, Pose::new(-1.0, 0.0, 0.0));
        // First tick: the command waits out one tick of latency.
        r.step(&g, VelocityCommand::new(0.4, 0.0), CONTROL_PERIOD_S);
        assert_eq!(r.velocity().linear_mps, 0.0);
        // Then speed rises by 0.3 m/s² x 0.1 s per tick.
        r.step(&g, VelocityCommand::new(0.4, 0.0), CONTROL_PERIOD_S);
        assert!((r.velocity().linear_mps - 0.03).abs() < 1e-9);
        for _ in 0..20 {
            r.step(&g, VelocityCommand::new(0.4, 0.0), CONTROL_PERIOD_S);
        }
        assert!((r.velocity().linear_mps - 0.4).abs() < 1e-9);
    }
}
