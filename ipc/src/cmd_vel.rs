//! [`VelocityCommand`]: what the motors should do, and who decided it.

use iceoryx2::prelude::ZeroCopySend;

use crate::UnknownValue;
use crate::flags::cmd_flags;

/// Who generated a [`VelocityCommand`]; stored as `u8` in [`VelocityCommand::mode`].
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlMode {
    /// MMAE with zero command input (MMAE-ZCI).
    Zci = 0,
    /// MMAE with the previously generated commands fed back (MMAE-PGCI).
    Pgci = 1,
    /// The laser-only autoencoder (SMAE).
    Smae = 2,
    /// A human with a joystick or keyboard.
    Teleop = 3,
    /// Any other outside client (planner, test harness).
    External = 4,
}

impl ControlMode {
    /// Every mode, in wire-value order.
    pub const ALL: [ControlMode; 5] =
        [ControlMode::Zci, ControlMode::Pgci, ControlMode::Smae, ControlMode::Teleop, ControlMode::External];

    /// Short lowercase name, as used on command lines and in logs.
    pub const fn name(self) -> &'static str {
        match self {
            ControlMode::Zci => "zci",
            ControlMode::Pgci => "pgci",
            ControlMode::Smae => "smae",
            ControlMode::Teleop => "teleop",
            ControlMode::External => "external",
        }
    }
}

impl TryFrom<u8> for ControlMode {
    type Error = UnknownValue;

    fn try_from(value: u8) -> Result<Self, Self::Error> {
        ControlMode::ALL
            .get(value as usize)
            .copied()
            .ok_or(UnknownValue { field: "VelocityCommand::mode", value: value as u64 })
    }
}

/// A velocity command for a differential-drive base, SI units.
///
/// Layout: 48 bytes, alignment 8, no implicit padding; `struct mmae_velocity_command` in C.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("mmae::VelocityCommand")]
pub struct VelocityCommand {
    /// Time the command was generated, CLOCK_MONOTONIC nanoseconds.
    pub stamp_ns: u64,
    /// Sequence number, +1 per command from the same publisher.
    pub seq: u64,
    /// `stamp_ns` of the newest input (scan) the command was computed from, 0 if none; the
    /// difference to `stamp_ns` is the generator's latency.
    pub input_stamp_ns: u64,
    /// Forward velocity, metres per second (negative: backwards).
    pub linear_mps: f32,
    /// Rotational velocity, radians per second, counter-clockwise positive.
    pub angular_rps: f32,
    /// Generator's confidence in 0..=1; NaN if it computes none.
    pub confidence: f32,
    /// Bit set of [`cmd_flags`].
    pub flags: u32,
    /// [`ControlMode`] as `u8`.
    pub mode: u8,
    /// Explicit padding, always zero.
    pub _pad: [u8; 7],
}

const _: () = assert!(size_of::<VelocityCommand>() == 8 * 3 + 4 * 4 + 1 + 7 && size_of::<VelocityCommand>() == 48);

impl VelocityCommand {
    /// A command with no flags, no input stamp and no confidence (NaN).
    pub const fn new(stamp_ns: u64, seq: u64, linear_mps: f32, angular_rps: f32, mode: ControlMode) -> Self {
        Self {
            stamp_ns,
            seq,
            input_stamp_ns: 0,
            linear_mps,
            angular_rps,
            confidence: f32::NAN,
            flags: 0,
            mode: mode as u8,
            _pad: [0; 7],
        }
    }

    /// A deliberate stop: zero velocities and [`cmd_flags::STOP`].
    pub const fn stop(stamp_ns: u64, seq: u64, mode: ControlMode) -> Self {
        let mut cmd = Self::new(stamp_ns, seq, 0.0, 0.0, mode);
        cmd.flags = cmd_flags::STOP;
        cmd
    }

    /// The mode, or which value was not a [`ControlMode`].
    pub fn mode(&self) -> Result<ControlMode, UnknownValue> {
        ControlMode::try_from(self.mode)
    }

    /// Whether the receiver must bring the motors to a stop: [`cmd_flags::STOP`] or
    /// [`cmd_flags::STOPPED_NO_DATA`] set, or a velocity that is not finite.
    pub fn demands_stop(&self) -> bool {
        self.flags & (cmd_flags::STOP | cmd_flags::STOPPED_NO_DATA) != 0
            || !self.linear_mps.is_finite()
            || !self.angular_rps.is_finite()
    }

    /// The command as its 48 bytes.
    pub fn as_bytes(&self) -> &[u8] {
        crate::bytes_of(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_round_trip_and_unknown_is_an_error() {
        for mode in ControlMode::ALL {
            assert_eq!(ControlMode::try_from(mode as u8), Ok(mode));
        }
        let err = ControlMode::try_from(9).unwrap_err();
        assert_eq!(err.value, 9);
        assert!(err.to_string().contains("VelocityCommand::mode"));
    }

    #[test]
    fn stop_and_nan_demand_a_stop() {
        let stop = VelocityCommand::stop(1, 2, ControlMode::Zci);
        assert!(stop.demands_stop());
        assert_eq!(stop.mode(), Ok(ControlMode::Zci));
        let mut cmd = VelocityCommand::new(1, 2, 0.3, -0.1, ControlMode::Smae);
        assert!(!cmd.demands_stop());
        assert!(cmd.confidence.is_nan());
        cmd.angular_rps = f32::NAN;
        assert!(cmd.demands_stop());
    }
}
