//! SIP pose counters to a continuous pose in metres and radians.
//!
//! XPOS and YPOS are 15-bit counters that wrap; each SIP's change is taken as the shortest
//! signed 15-bit difference to the previous one and added up, as ARIA's
//! `ArRobot::processMotorPacket` does (it folds differences beyond ±0x1000 by 0x8000, which
//! agrees for every change a robot can make in one 100 ms SIP cycle). The heading is THPOS
//! itself. The pose starts at zero at the first SIP after [`reset`](OdometryIntegrator::reset):
//! the frame is the robot's pose then, x forward, y to the left.

use super::model::ConversionFactors;
use super::sip::StandardSip;

/// Change of a 15-bit wrapping counter from `from` to `to`, in -0x4000..0x4000.
pub fn position_delta(from: u16, to: u16) -> i32 {
    let d = (i32::from(to & 0x7FFF) - i32::from(from & 0x7FFF)).rem_euclid(0x8000);
    if d >= 0x4000 { d - 0x8000 } else { d }
}

/// An angle normalised to (-π, π].
pub fn normalize_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let r = a.rem_euclid(TAU);
    if r > PI { r - TAU } else { r }
}

/// A pose in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Metres along the frame's x axis.
    pub x_m: f64,
    /// Metres along the frame's y axis.
    pub y_m: f64,
    /// Heading, radians in (-π, π].
    pub theta_rad: f64,
}

/// The raw counters at the start of the frame and the sums since.
#[derive(Debug, Clone, Copy)]
struct Origin {
    last_x: u16,
    last_y: u16,
    th0: i16,
    sum_x: i64,
    sum_y: i64,
}

/// Integrates SIP counters into a pose.
#[derive(Debug, Clone)]
pub struct OdometryIntegrator {
    factors: ConversionFactors,
    origin: Option<Origin>,
}

impl OdometryIntegrator {
    /// An integrator that starts at the next SIP.
    pub fn new(factors: ConversionFactors) -> Self {
        Self { factors, origin: None }
    }

    /// Starts a new frame at the next SIP (after a reconnect).
    pub fn reset(&mut self) {
        self.origin = None;
    }

    /// Adds one SIP; returns the pose and whether it is the first of a new frame.
    pub fn update(&mut self, sip: &StandardSip) -> (Pose, bool) {
        let first = self.origin.is_none();
        let o = self.origin.get_or_insert(Origin { last_x: sip.x, last_y: sip.y, th0: sip.th, sum_x: 0, sum_y: 0 });
        o.sum_x += i64::from(position_delta(o.last_x, sip.x));
        o.sum_y += i64::from(position_delta(o.last_y, sip.y));
        o.last_x = sip.x;
        o.last_y = sip.y;
        // The counters run in the robot's own frame; turn them into the frame at the origin.
        let th0 = self.factors.angle_rad(f64::from(o.th0));
        let (s, c) = th0.sin_cos();
        let dx = self.factors.position_m(o.sum_x as f64);
        let dy = self.factors.position_m(o.sum_y as f64);
        let theta = normalize_angle(self.factors.angle_rad(f64::from(sip.th) - f64::from(o.th0)));
        (Pose { x_m: c * dx + s * dy, y_m: -s * dx + c * dy, theta_rad: theta }, first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arcos::model::RobotModel;

    fn sip(x: u16, y: u16, th: i16) -> StandardSip {
        StandardSip { x, y, th, ..StandardSip::default() }
    }

    #[test]
    fn deltas_wrap_at_15_bits() {
        assert_eq!(position_delta(0x7FF0, 0x0010), 0x20);
        assert_eq!(position_delta(0x0010, 0x7FF0), -0x20);
        assert_eq!(position_delta(100, 100), 0);
        assert_eq!(position_delta(0, 0x3FFF), 0x3FFF);
        assert_eq!(position_delta(0, 0x4000), -0x4000);
    }

    #[test]
    fn integrates_across_the_wrap_from_a_zero_start() {
        let f = RobotModel::P3dxSh.factors();
        let mut odo = OdometryIntegrator::new(f);
        let (p, first) = odo.update(&sip(0x7F00, 5, 0));
        assert!(first && p.x_m == 0.0 && p.y_m == 0.0);
        let (p, first) = odo.update(&sip(0x0100, 5, 0));
        assert!(!first);
        assert!((p.x_m - 0.512).abs() < 1e-12, "{p:?}");
        odo.reset();
        assert!(odo.update(&sip(3, 3, 100)).1);
    }

    #[test]
    fn frame_starts_at_the_first_heading() {
        let f = RobotModel::P3dx.factors();
        let mut odo = OdometryIntegrator::new(f);
        // Robot facing +y in its own counters (1024 units = 90 degrees).
        odo.update(&sip(1000, 1000, 1024));
        let (p, _) = odo.update(&sip(1000, 1000 + 2000, 1024 + 512));
        // Moving along its heading: +x in the new frame; turned 45 degrees left.
        assert!((p.x_m - 2000.0 * 0.485e-3).abs() < 1e-3, "{p:?}");
        assert!(p.y_m.abs() < 1e-3, "{p:?}");
        assert!((p.theta_rad - f.angle_rad(512.0)).abs() < 1e-9);
        assert!((normalize_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
