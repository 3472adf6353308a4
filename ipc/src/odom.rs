//! [`Odometry`]: what the P3-DX reports in its server information packets (SIPs).

use iceoryx2::prelude::ZeroCopySend;

/// Pose, velocities and base state of the P3-DX, converted from one SIP to SI units.
///
/// The pose is integrated by the motor bridge from the SIP's wrapping position counters, so `x_m`
/// and `y_m` do not wrap; it starts at zero when the bridge (re)connects, and
/// [`odom_flags::POSE_RESET`](crate::odom_flags::POSE_RESET) marks that first message.
///
/// Layout: 72 bytes, alignment 8, no implicit padding; `struct mmae_odometry` in C.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("mmae::Odometry")]
pub struct Odometry {
    /// Time the SIP was received, CLOCK_MONOTONIC nanoseconds.
    pub stamp_ns: u64,
    /// Sequence number, +1 per message from the same publisher.
    pub seq: u64,
    /// Position along the odometry frame's x axis, metres.
    pub x_m: f64,
    /// Position along the odometry frame's y axis, metres.
    pub y_m: f64,
    /// Heading, radians, counter-clockwise from x, normalised to (-pi, pi].
    pub theta_rad: f64,
    /// Forward velocity of the base, metres per second.
    pub linear_mps: f32,
    /// Rotational velocity of the base, radians per second, counter-clockwise positive.
    pub angular_rps: f32,
    /// Left wheel velocity, metres per second.
    pub left_wheel_mps: f32,
    /// Right wheel velocity, metres per second.
    pub right_wheel_mps: f32,
    /// Battery voltage, volts.
    pub battery_v: f32,
    /// Bit set of [`odom_flags`](crate::odom_flags).
    pub flags: u32,
    /// Pressed bumper segments: bits 0..=7 front (bit 0 leftmost), bits 8..=15 rear.
    pub bumpers: u16,
    /// Explicit padding, always zero.
    pub _pad: [u8; 6],
}

const _: () = assert!(size_of::<Odometry>() == 8 * 5 + 4 * 6 + 2 + 6 && size_of::<Odometry>() == 72);

impl Odometry {
    /// Bits of [`bumpers`](Self::bumpers) that belong to the front bumper.
    pub const BUMPERS_FRONT_MASK: u16 = 0x00ff;
    /// Bits of [`bumpers`](Self::bumpers) that belong to the rear bumper.
    pub const BUMPERS_REAR_MASK: u16 = 0xff00;

    /// A message at the origin, at rest, with no flags and no voltage (NaN until measured).
    pub const fn new(stamp_ns: u64, seq: u64) -> Self {
        Self {
            stamp_ns,
            seq,
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            linear_mps: 0.0,
            angular_rps: 0.0,
            left_wheel_mps: 0.0,
            right_wheel_mps: 0.0,
            battery_v: f32::NAN,
            flags: 0,
            bumpers: 0,
            _pad: [0; 6],
        }
    }

    /// The message as its 72 bytes.
    pub fn as_bytes(&self) -> &[u8] {
        crate::bytes_of(self)
    }
}
