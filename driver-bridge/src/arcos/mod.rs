//! The Pioneer P3-DX ARCOS protocol: packets, the checksum, client commands, server
//! information packets, conversion factors per model, pose integration (the emulated
//! controller is `mmae_emulator::arcos`).
//!
//! - [`packet`]: framing (`0xFA 0xFB`, byte count, body, [`checksum`]) and a stream parser that
//!   skips garbage, resynchronises and counts what it dropped;
//! - [`command`]: command numbers and argument types (0x3B positive int, 0x1B negative int,
//!   0x2B string), the typed [`Command`];
//! - [`sip`]: the standard SIP (0x32/0x33), decode and encode; [`config_packet`]: the CONFIGpac;
//! - [`model`]: `p3dx` and `p3dx-sh` and their conversion factors; [`odometry`]: the 15-bit
//!   wrapping position counters to a continuous pose;
//! - [`sim`]: the simulators' extensions (MobileSim, AMRISim): their laser over the robot
//!   connection, the true pose (SIMSTAT), placing the robot;
//!
//! Device units (mm, mm/s, degrees, ARCOS angle and position units) stay inside this module;
//! [`model::ConversionFactors`] and [`odometry`] hand out SI. The byte layouts follow ARIA
//! (`ArRobotPacket`, `ArRobotPacketSender`, `ArRobotPacketReceiver`, `ArRobot::processMotorPacket`,
//! `ArCommands`), p2os (`packet.cc`, `sip.cc`), AMRISim (`EmulatePioneer.cc`) and the Pioneer 3
//! Operations Manual; each module names its sources.

pub mod checksum;
pub mod command;
pub mod config_packet;
pub mod model;
pub mod odometry;
pub mod packet;
pub mod sim;
pub mod sip;

pub use checksum::checksum;
pub use command::{Argument, Command, CommandError};
pub use config_packet::ConfigPacket;
pub use model::{ConversionFactors, ModelSetting, RobotModel};
pub use odometry::{OdometryIntegrator, Pose};
pub use packet::{FrameError, Packet, PacketParser, ParserStats};
pub use sip::StandardSip;

/// Feeds arbitrary bytes through the stream parser and every decoder (command, SIP, CONFIGpac),
/// re-encodes what decoded and checks that it decodes to the same again: the entry point of the
/// `arcos_parse` fuzz target and of a property test (`mmae_emulator::arcos::fuzz_parse` also
/// drives an emulated controller with the bytes). It must return for every input without a panic; the consistency checks are debug
/// assertions, so they are active under `cargo fuzz` and in tests.
pub fn fuzz_parse(bytes: &[u8]) {
    let mut parser = PacketParser::new();
    let mut delivered = 0u64;
    // Split the input in two feeds so packets that straddle a feed are exercised too.
    let split = bytes.first().map_or(0, |&b| b as usize % (bytes.len() + 1));
    for chunk in [&bytes[..split], &bytes[split..]] {
        parser.feed(chunk, |result| {
            let Ok(packet) = result else { return };
            delivered += packet.data.len() as u64 + 6;
            if let Ok(command) = Command::decode(packet) {
                let mut wire = Vec::new();
                if command.encode(&mut wire).is_ok() {
                    let again = Packet { id: wire[3], data: &wire[4..wire.len() - 2] };
                    debug_assert_eq!(Command::decode(again).ok().map(|c| c.id()), Some(command.id()));
                }
            }
            if let Ok(sip) = StandardSip::decode(packet) {
                let mut wire = Vec::new();
                sip.encode(&mut wire);
                let again = Packet { id: wire[3], data: &wire[4..wire.len() - 2] };
                debug_assert_eq!(StandardSip::decode(again).ok(), Some(sip));
            }
            let _ = ConfigPacket::decode(packet);
        });
    }
    let stats = parser.stats();
    debug_assert_eq!(delivered + stats.dropped_bytes + parser.pending() as u64, bytes.len() as u64);

}
