//! The robot's two serial devices and their daemons.
//!
//! - [`lms200`]: the SICK LMS200 telegram protocol (framing, CRC-16, commands, 0xB0 scans);
//!   [`laser_driver`]: the `mmae-laser-driver` daemon that publishes scans.
//! - [`arcos`]: the Pioneer P3-DX ARCOS protocol (packets, checksum, commands, SIPs);
//!   [`motor_bridge`]: the `mmae-motor-bridge` daemon with its watchdog.
//! - [`link`]: the byte transport the daemons open (a serial device or TCP), and [`backoff`]
//!   for reconnecting to it.
//!
//! The device emulators (`mmae emulate`) live in the `mmae-emulator` crate, so these daemons do
//! not link the simulator.
//!
//! Device units (mm, mm/s, degrees, ARCOS angle units) appear only inside [`lms200`] and
//! [`arcos`]; everything they hand out is SI.

pub mod arcos;
pub mod backoff;
#[cfg(test)]
mod config_keys;
pub mod laser_driver;
pub mod link;
pub mod lms200;
pub mod motor_bridge;
