//! The robot's body: its footprint about the wheel axle and where its laser sits.
//!
//! A pose is the pose of the point midway between the drive wheels, about which a differential
//! drive turns. The footprint is a rectangle from `length_rear_m` behind that point to
//! `length_front_m` ahead of it, `width_m` wide; the laser sits `laser_ahead_m` ahead of it on the
//! centre line, looking forward. A P3-DX's axle sits well forward, so its tail swings out when it
//! turns on the spot.
//!
//! The models are those of ARIA's robot parameter files (`RobotLengthFront`, `RobotLengthRear`,
//! `RobotWidth`, `LaserX`), and the body of the paper's Stage simulation:
//!
//! | model | front | rear | width | laser ahead |
//! |---|---|---|---|---|
//! | `p3dx` (`p3dx.p`, the default) | 0.210 m | 0.301 m | 0.425 m | 0.018 m |
//! | `p3dx-sh` (`p3dx-sh.p`) | 0.210 m | 0.301 m | 0.425 m | 0.021 m |
//! | `stage` (the paper's Stage P3-DX) | 0.2275 m | 0.2275 m | 0.381 m | 0 |

use crate::geometry::Pose;
use crate::grid::Grid;
use crate::robot::footprint_collides;
use core::fmt;
use core::str::FromStr;
use glam::DVec2;

/// A robot's footprint and laser mounting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// The model's name.
    pub name: &'static str,
    /// From the axle to the front of the robot, metres.
    pub length_front_m: f64,
    /// From the axle to the rear of the robot, metres.
    pub length_rear_m: f64,
    /// Width of the robot, metres.
    pub width_m: f64,
    /// How far the laser sits ahead of the axle, metres.
    pub laser_ahead_m: f64,
}

impl Body {
    /// The Pioneer 3-DX as ARIA's `p3dx.p` has it.
    pub const P3DX: Body =
        Body { name: "p3dx", length_front_m: 0.210, length_rear_m: 0.301, width_m: 0.425, laser_ahead_m: 0.018 };
    /// The Pioneer 3-DX with the SH controller, as ARIA's `p3dx-sh.p` has it.
    pub const P3DX_SH: Body =
        Body { name: "p3dx-sh", length_front_m: 0.210, length_rear_m: 0.301, width_m: 0.425, laser_ahead_m: 0.021 };
    /// The paper's Stage simulation: 0.455 m x 0.381 m centred on the axle, the laser at the
    /// centre (`../shared/worlds/README.md`).
    pub const STAGE: Body =
        Body { name: "stage", length_front_m: 0.2275, length_rear_m: 0.2275, width_m: 0.381, laser_ahead_m: 0.0 };

    /// Every model, the default first.
    pub const ALL: [Body; 3] = [Body::P3DX, Body::P3DX_SH, Body::STAGE];

    /// The model of a name (case-insensitive).
    pub fn by_name(name: &str) -> Option<Body> {
        Body::ALL.into_iter().find(|b| b.name.eq_ignore_ascii_case(name))
    }

    /// Length from rear to front, metres.
    pub fn length_m(&self) -> f64 {
        self.length_front_m + self.length_rear_m
    }

    /// The pose of the footprint's centre for the robot at `pose` (same heading).
    pub fn footprint_centre(&self, pose: &Pose) -> Pose {
        let ahead = (self.length_front_m - self.length_rear_m) / 2.0;
        Pose::new(pose.x + ahead * pose.theta.cos(), pose.y + ahead * pose.theta.sin(), pose.theta)
    }

    /// The pose of the laser for the robot at `pose`.
    pub fn laser_pose(&self, pose: &Pose) -> Pose {
        let d = self.laser_ahead_m;
        Pose::new(pose.x + d * pose.theta.cos(), pose.y + d * pose.theta.sin(), pose.theta)
    }

    /// Whether the footprint at `pose` touches an occupied cell.
    pub fn collides(&self, grid: &Grid, pose: &Pose) -> bool {
        self.collides_with_margin(grid, pose, 0.0)
    }

    /// Whether the footprint at `pose`, enlarged by `margin_m` on every side, touches an
    /// occupied cell.
    pub fn collides_with_margin(&self, grid: &Grid, pose: &Pose, margin_m: f64) -> bool {
        let m = 2.0 * margin_m;
        footprint_collides(grid, &self.footprint_centre(pose), self.length_m() + m, self.width_m + m)
    }

    /// Radius of the circle the footprint sweeps turning on the spot: the axle to the farthest
    /// corner, metres.
    pub fn turning_radius_m(&self) -> f64 {
        self.length_front_m.max(self.length_rear_m).hypot(self.width_m / 2.0)
    }

    /// The footprint's corners for the robot at `pose`, counter-clockwise from the front left.
    pub fn corners(&self, pose: &Pose) -> [DVec2; 4] {
        let u = DVec2::from_angle(pose.theta);
        let v = u.perp() * (self.width_m / 2.0);
        let (front, rear) = (pose.position() + u * self.length_front_m, pose.position() - u * self.length_rear_m);
        [front + v, rear + v, rear - v, front - v]
    }
}

impl Default for Body {
    /// The P3-DX.
    fn default() -> Self {
        Body::P3DX
    }
}

impl fmt::Display for Body {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// The names [`Body::by_name`] knows, for messages.
pub fn model_names() -> String {
    Body::ALL.iter().map(|b| b.name).collect::<Vec<_>>().join(", ")
}

impl FromStr for Body {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Body::by_name(s).ok_or_else(|| format!("unknown robot model {s:?}: expected one of {}", model_names()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;

    #[test]
    fn the_p3dx_footprint_reaches_210_mm_ahead_and_301_mm_behind_the_axle() {
        // A wall whose face is the line x = 1, at 1 cm cells.
        let mut c = Canvas::new(DVec2::splat(-2.0), DVec2::splat(2.0), 0.01, false);
        c.rect(DVec2::new(1.0, -2.0), DVec2::new(2.0, 2.0), true);
        let g = c.into_grid().unwrap();
        let b = Body::P3DX;
        // Facing the wall, the front is 0.210 m ahead; backing into it, the rear 0.301 m behind.
        assert!(!b.collides(&g, &Pose::new(1.0 - 0.210 - 0.006, 0.0, 0.0)));
        assert!(b.collides(&g, &Pose::new(1.0 - 0.210 + 0.004, 0.0, 0.0)));
        assert!(!b.collides(&g, &Pose::from_degrees(1.0 - 0.301 - 0.006, 0.0, 180.0)));
        assert!(b.collides(&g, &Pose::from_degrees(1.0 - 0.301 + 0.004, 0.0, 180.0)));
        // Side-on, half the width; the paper's body is centred and narrower.
        assert!(!b.collides(&g, &Pose::from_degrees(1.0 - 0.2125 - 0.006, 0.0, 90.0)));
        assert!(b.collides(&g, &Pose::from_degrees(1.0 - 0.2125 + 0.004, 0.0, 90.0)));
        assert!(!Body::STAGE.collides(&g, &Pose::from_degrees(1.0 - 0.2275 - 0.006, 0.0, 180.0)));
        // A margin grows every side.
        assert!(b.collides_with_margin(&g, &Pose::new(1.0 - 0.210 - 0.006, 0.0, 0.0), 0.01));
    }

    #[test]
    fn laser_and_footprint_centre_sit_along_the_heading() {
        let p = Pose::from_degrees(1.0, 2.0, 90.0);
        let l = Body::P3DX.laser_pose(&p);
        assert!((l.x - 1.0).abs() < 1e-12 && (l.y - 2.018).abs() < 1e-12 && l.theta == p.theta);
        let c = Body::P3DX.footprint_centre(&p);
        assert!((c.y - (2.0 - 0.0455)).abs() < 1e-12);
        assert_eq!(Body::STAGE.laser_pose(&p), p);
        assert!((Body::P3DX.turning_radius_m() - 0.301f64.hypot(0.2125)).abs() < 1e-12);
        let corners = Body::P3DX.corners(&Pose::new(0.0, 0.0, 0.0));
        assert!((corners[0] - DVec2::new(0.210, 0.2125)).length() < 1e-12);
        assert!((corners[2] - DVec2::new(-0.301, -0.2125)).length() < 1e-12);
    }

    #[test]
    fn models_by_name() {
        assert_eq!("P3DX-SH".parse::<Body>(), Ok(Body::P3DX_SH));
        assert_eq!(Body::by_name("stage"), Some(Body::STAGE));
        let err = "p3at".parse::<Body>().unwrap_err();
        assert!(err.contains("p3dx, p3dx-sh, stage"), "{err}");
        assert_eq!(Body::default(), Body::P3DX);
    }
}
