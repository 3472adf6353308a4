//! [`GroundTruth`]: where the simulated robot really is, from the device emulator.

use iceoryx2::prelude::ZeroCopySend;

use crate::text::{read_text, write_text};

/// The true state of the robot the device emulator simulates, in the world's frame (`map`):
/// what odometry estimates and a real robot never knows. Viewers draw it against the odometry,
/// and tests check the stack against it.
///
/// `world` names the world the emulator runs (a built-in name or the absolute path of a
/// map_server YAML file), so a viewer can load and draw the same map.
///
/// Layout: 328 bytes, alignment 8, no implicit padding; `struct mmae_ground_truth` in C.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("mmae::GroundTruth")]
pub struct GroundTruth {
    /// Time of the state, CLOCK_MONOTONIC nanoseconds.
    pub stamp_ns: u64,
    /// Sequence number, +1 per message from the same publisher.
    pub seq: u64,
    /// Position along the world's x axis, metres.
    pub x_m: f64,
    /// Position along the world's y axis, metres.
    pub y_m: f64,
    /// Heading in the world, radians, counter-clockwise from x.
    pub theta_rad: f64,
    /// Distance driven since the emulator started, metres.
    pub distance_m: f64,
    /// Collisions since the emulator started (each new contact of the footprint with a wall).
    pub collisions: u64,
    /// Forward velocity, metres per second.
    pub linear_mps: f32,
    /// Rotational velocity, radians per second, counter-clockwise positive.
    pub angular_rps: f32,
    /// Bit set of [`truth_flags`](crate::truth_flags).
    pub flags: u32,
    /// Explicit padding, always zero.
    pub _pad: u32,
    /// The world: UTF-8, NUL-padded, not terminated when full.
    pub world: [u8; GroundTruth::WORLD_LEN],
}

const _: () =
    assert!(size_of::<GroundTruth>() == 8 * 7 + 4 * 4 + GroundTruth::WORLD_LEN && size_of::<GroundTruth>() == 328);

impl GroundTruth {
    /// Capacity of [`world`](Self::world), bytes.
    pub const WORLD_LEN: usize = 256;

    /// A state at the origin, at rest, in `world` (cut at a character boundary to 256 bytes).
    pub fn new(stamp_ns: u64, seq: u64, world: &str) -> Self {
        let mut truth = Self {
            stamp_ns,
            seq,
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
            distance_m: 0.0,
            collisions: 0,
            linear_mps: 0.0,
            angular_rps: 0.0,
            flags: 0,
            _pad: 0,
            world: [0; Self::WORLD_LEN],
        };
        truth.set_world_spec(world);
        truth
    }

    /// The world: text up to the first NUL, cut before any invalid UTF-8.
    pub fn world_spec(&self) -> &str {
        read_text(&self.world)
    }

    /// Sets the world; returns `false` if it had to be cut (a path longer than 256 bytes).
    pub fn set_world_spec(&mut self, world: &str) -> bool {
        write_text(&mut self.world, world)
    }

    /// Whether the footprint touches a wall now.
    pub fn in_contact(&self) -> bool {
        self.flags & crate::truth_flags::IN_CONTACT != 0
    }

    /// The message as its 328 bytes.
    pub fn as_bytes(&self) -> &[u8] {
        crate::bytes_of(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_world_is_nul_padded_and_cut_at_a_character_boundary() {
        let mut truth = GroundTruth::new(1, 2, "short");
        assert_eq!(truth.world_spec(), "short");
        assert_eq!(truth.world[5], 0);
        let long = format!("/{}é", "m".repeat(254));
        assert!(!truth.set_world_spec(&long));
        assert_eq!(truth.world_spec(), format!("/{}", "m".repeat(254)));
        assert!(!truth.in_contact());
        truth.flags = crate::truth_flags::IN_CONTACT;
        assert!(truth.in_contact());
        assert_eq!(truth.as_bytes().len(), 328);
    }
}
