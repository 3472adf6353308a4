//! The robot's two serial devices and their emulators.
//!
//! - [`lms200`]: the SICK LMS200 telegram protocol (framing, CRC-16, commands, 0xB0 scans) and
//!   an emulated scanner; [`laser_driver`]: the `mmae-laser-driver` daemon that publishes scans.
//! - [`arcos`]: the Pioneer P3-DX ARCOS protocol (packets, checksum, commands, SIPs) and an
//!   emulated robot server; [`motor_bridge`]: the `mmae-motor-bridge` daemon with its watchdog.
//! - [`link`]: the byte transport the daemons open (a serial device or TCP), and [`backoff`]
//!   for reconnecting to it.
//! - [`emulator`]: `mmae emulate`, one process that runs a simulated world in real time behind
//!   the emulated devices on pseudo-terminals and TCP.
//!
//! Device units (mm, mm/s, degrees, ARCOS angle units) appear only inside [`lms200`] and
//! [`arcos`]; everything they hand out is SI.

pub mod arcos;
pub mod backoff;
#[cfg(test)]
mod config_keys;
pub mod emulator;
pub mod laser_driver;
pub mod link;
pub mod lms200;
pub mod motor_bridge;
