//! Bit flags carried in the `flags: u32` field of the messages.
//!
//! The fields stay plain `u32` so the layout is the same in C; each message has a module of
//! `pub const` bits here, with the same values as the `MMAE_*_FLAG_*` defines in
//! `include/mmae_ipc.h`.

use core::fmt;

/// Defines a module of `u32` flag constants, plus `ALL` and `NAMES` for checks and printing.
macro_rules! flag_set {
    (
        $(#[$meta:meta])*
        pub mod $module:ident {
            $( $(#[$flag_meta:meta])* $flag:ident = $bit:literal; )+
        }
    ) => {
        $(#[$meta])*
        pub mod $module {
            $( $(#[$flag_meta])* pub const $flag: u32 = 1 << $bit; )+

            /// Every flag defined in this module; any other bit set is unknown.
            pub const ALL: u32 = 0 $( | $flag )+;

            /// Each flag with its name, lowest bit first.
            pub const NAMES: &[(u32, &str)] = &[ $( ($flag, stringify!($flag)) ),+ ];

            /// Writes the set flags as `NAME|NAME`, unknown bits as hex, nothing set as `-`.
            pub fn display(bits: u32) -> super::FlagsDisplay {
                super::FlagsDisplay { bits, names: NAMES }
            }
        }
    };
}

flag_set! {
    /// Flags of [`LaserScan::flags`](crate::LaserScan::flags).
    pub mod scan_flags {
        /// At least one beam is invalid (`invalid_beams > 0`): see [`LaserScan`](crate::LaserScan).
        INVALID_BEAMS_PRESENT = 0;
        /// The scan was replayed from a recording, not measured now.
        FROM_REPLAY = 1;
        /// The scan came from the device emulator, not from a real LMS200.
        FROM_EMULATOR = 2;
        /// The scan is a robot simulator's laser (MobileSim, AMRISim), published by the motor
        /// bridge from the simulator's laser packets.
        SIMULATED = 3;
    }
}

flag_set! {
    /// Flags of [`VelocityCommand::flags`](crate::VelocityCommand::flags).
    pub mod cmd_flags {
        /// The command was computed from an incomplete input window (frames dropped or substituted).
        DEGRADED = 0;
        /// No input arrived in time; the command is a stop because of missing data.
        STOPPED_NO_DATA = 1;
        /// The generator's confidence was below its threshold.
        LOW_CONFIDENCE = 2;
        /// The velocities were limited to the configured bounds.
        CLAMPED = 3;
        /// A deliberate stop (shutdown, operator request); the receiver must stop the motors.
        STOP = 4;
        /// The controller's safety governor lowered the linear velocity so that the robot could
        /// stop before the nearest laser return in its path, or slowed a turn on the spot so
        /// that its tail clears the returns it has passed.
        SAFETY_LIMITED = 5;
    }
}

flag_set! {
    /// Flags of [`Odometry::flags`](crate::Odometry::flags).
    pub mod odom_flags {
        /// The left wheel is stalled (SIP stall bit).
        STALL_LEFT = 0;
        /// The right wheel is stalled (SIP stall bit).
        STALL_RIGHT = 1;
        /// At least one front bumper segment is pressed; see [`Odometry::bumpers`](crate::Odometry::bumpers).
        BUMPER_FRONT = 2;
        /// At least one rear bumper segment is pressed.
        BUMPER_REAR = 3;
        /// The motors are enabled (SIP status).
        MOTORS_ENABLED = 4;
        /// The bridge's command watchdog stopped the motors (no fresh command in time).
        WATCHDOG_STOPPED = 5;
        /// The battery is below the bridge's low-battery threshold.
        LOW_BATTERY = 6;
        /// The pose was reset (bridge start or reconnect); integrate from here again.
        POSE_RESET = 7;
        /// The data came from the device emulator, not from a real P3-DX.
        FROM_EMULATOR = 8;
    }
}

flag_set! {
    /// Flags of [`NodeStatus::flags`](crate::NodeStatus::flags).
    pub mod status_flags {
        /// The node's device (serial port) is open and answering.
        DEVICE_CONNECTED = 0;
        /// The node's input is stale (deadline missed on its last wait).
        INPUT_STALE = 1;
        /// The node holds its output in a safe state (motors stopped, zero command).
        OUTPUT_SAFE_STOP = 2;
        /// The node runs against the device emulator.
        EMULATED = 3;
    }
}

flag_set! {
    /// Flags of [`GroundTruth::flags`](crate::GroundTruth::flags).
    pub mod truth_flags {
        /// The footprint touches a wall now.
        IN_CONTACT = 0;
    }
}

/// Prints a `flags` value by name; made by each flag module's `display`.
#[derive(Clone, Copy)]
pub struct FlagsDisplay {
    bits: u32,
    names: &'static [(u32, &'static str)],
}

impl fmt::Display for FlagsDisplay {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut rest = self.bits;
        let mut first = true;
        for &(bit, name) in self.names {
            if rest & bit != 0 {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                rest &= !bit;
                first = false;
            }
        }
        if rest != 0 {
            if !first {
                f.write_str("|")?;
            }
            write!(f, "{rest:#x}")?;
            first = false;
        }
        if first {
            f.write_str("-")?;
        }
        Ok(())
    }
}

impl fmt::Debug for FlagsDisplay {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_known_and_unknown_bits() {
        assert_eq!(scan_flags::display(0).to_string(), "-");
        assert_eq!(
            scan_flags::display(scan_flags::INVALID_BEAMS_PRESENT | scan_flags::FROM_EMULATOR).to_string(),
            "INVALID_BEAMS_PRESENT|FROM_EMULATOR"
        );
        assert_eq!(scan_flags::display(scan_flags::FROM_REPLAY | 0x100).to_string(), "FROM_REPLAY|0x100");
        assert_eq!(cmd_flags::display(0x8000_0000).to_string(), "0x80000000");
    }

    #[test]
    fn bits_are_distinct() {
        for names in [scan_flags::NAMES, cmd_flags::NAMES, odom_flags::NAMES, status_flags::NAMES, truth_flags::NAMES] {
            let mut seen = 0u32;
            for &(bit, _) in names {
                assert_eq!(bit.count_ones(), 1);
                assert_eq!(seen & bit, 0);
                seen |= bit;
            }
        }
    }
}
