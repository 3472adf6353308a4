//! A standard SIP to the [`Odometry`] message: pose, velocities, battery, stalls, bumpers and
//! flags in SI units.

use mmae_ipc::{Odometry, odom_flags};

use crate::arcos::{ConversionFactors, OdometryIntegrator, StandardSip};

/// What the bridge knows besides the SIP when it publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomContext {
    /// Receive time, CLOCK_MONOTONIC ns.
    pub stamp_ns: u64,
    /// Message sequence number.
    pub seq: u64,
    /// The watchdog holds the robot stopped.
    pub watchdog_stopped: bool,
    /// The robot is the emulator or a simulator.
    pub emulated: bool,
    /// LOW_BATTERY below this voltage.
    pub low_battery_v: f32,
}

/// Builds the odometry message of one SIP, advancing the pose integrator.
pub fn odometry_from_sip(
    sip: &StandardSip,
    integrator: &mut OdometryIntegrator,
    factors: &ConversionFactors,
    ctx: &OdomContext,
) -> Odometry {
    let (pose, reset) = integrator.update(sip);
    let left = factors.wheel_mps(f64::from(sip.left_vel));
    let right = factors.wheel_mps(f64::from(sip.right_vel));
    // Newer firmware reports the rotational velocity itself; else ARIA's estimate from the wheels.
    let angular = match sip.rot_vel_x10 {
        Some(dps_x10) => (f64::from(dps_x10) / 10.0).to_radians(),
        None => factors.angular_from_wheels_rps(left, right),
    };
    let battery_v = match sip.battery_x10 {
        Some(dv) if dv > 0 => f32::from(dv) / 10.0,
        _ => f32::from(sip.battery_dv) / 10.0,
    };
    let mut flags = 0;
    let mut set = |on: bool, bit: u32| {
        if on {
            flags |= bit;
        }
    };
    set(sip.stall_left(), odom_flags::STALL_LEFT);
    set(sip.stall_right(), odom_flags::STALL_RIGHT);
    set(sip.front_bumpers() != 0, odom_flags::BUMPER_FRONT);
    set(sip.rear_bumpers() != 0, odom_flags::BUMPER_REAR);
    set(sip.motors_enabled(), odom_flags::MOTORS_ENABLED);
    set(ctx.watchdog_stopped, odom_flags::WATCHDOG_STOPPED);
    set(battery_v < ctx.low_battery_v, odom_flags::LOW_BATTERY);
    set(reset, odom_flags::POSE_RESET);
    set(ctx.emulated, odom_flags::FROM_EMULATOR);
    let mut m = Odometry::new(ctx.stamp_ns, ctx.seq);
    m.x_m = pose.x_m;
    m.y_m = pose.y_m;
    m.theta_rad = pose.theta_rad;
    m.linear_mps = ((left + right) / 2.0) as f32;
    m.angular_rps = angular as f32;
    m.left_wheel_mps = left as f32;
    m.right_wheel_mps = right as f32;
    m.battery_v = battery_v;
    m.flags = flags;
    m.bumpers = u16::from(sip.front_bumpers()) | u16::from(sip.rear_bumpers()) << 8;
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arcos::RobotModel;

    #[test]
    fn converts_units_and_sets_flags() {
        let f = RobotModel::P3dx.factors();
        let mut odo = OdometryIntegrator::new(f);
        let ctx = OdomContext { stamp_ns: 5, seq: 1, watchdog_stopped: true, emulated: true, low_battery_v: 11.5 };
        let mut sip = StandardSip {
            x: 100,
            left_vel: 200,
            right_vel: 400,
            battery_dv: 110,
            stall_bumpers: StandardSip::stall_bumpers_word(false, true, 0b100, 0),
            flags: 1,
            ..StandardSip::default()
        };
        let first = odometry_from_sip(&sip, &mut odo, &f, &ctx);
        let want = odom_flags::STALL_RIGHT
            | odom_flags::BUMPER_FRONT
            | odom_flags::MOTORS_ENABLED
            | odom_flags::WATCHDOG_STOPPED
            | odom_flags::LOW_BATTERY
            | odom_flags::POSE_RESET
            | odom_flags::FROM_EMULATOR;
        assert_eq!(odom_flags::display(first.flags).to_string(), odom_flags::display(want).to_string());
        assert_eq!((first.x_m, first.linear_mps, first.bumpers), (0.0, 0.3, 0b100));
        assert!((first.angular_rps - 0.56).abs() < 1e-6, "{}", first.angular_rps);
        assert!((first.battery_v - 11.0).abs() < 1e-6);
        sip.x = 300;
        sip.rot_vel_x10 = Some(-450);
        sip.battery_x10 = Some(128);
        let second = odometry_from_sip(&sip, &mut odo, &f, &OdomContext { watchdog_stopped: false, ..ctx });
        assert!((second.x_m - 200.0 * 0.485e-3).abs() < 1e-12);
        assert!((second.angular_rps + 45f32.to_radians()).abs() < 1e-6);
        assert!((second.battery_v - 12.8).abs() < 1e-6);
        assert_eq!(second.flags & (odom_flags::POSE_RESET | odom_flags::LOW_BATTERY | odom_flags::WATCHDOG_STOPPED), 0);
    }
}
