//! The robot simulators' extensions of ARCOS (MobileSim, AMRISim, and SRISim before them): the
//! simulated laser that comes over the robot connection, the true pose, and placing the robot.
//!
//! Commands (ARIA's `ArCommands.h`, the MobileSim documentation):
//!
//! | command | number | argument |
//! |---|---|---|
//! | SIM_SET_POSE | 224 | an argument-type byte, then x mm, y mm, theta degrees as 4-byte little-endian ints |
//! | SIM_LRF_ENABLE | 230 | int: 0 off, 1 on, 2 on with extended packets; then a laser index byte |
//! | SIM_LRF_SET_FOV_START | 231 | int: degrees from the centre (normally -90) |
//! | SIM_LRF_SET_FOV_END | 232 | int: degrees from the centre (normally 90) |
//! | SIM_LRF_SET_RES | 233 | int: degrees between readings |
//! | SIM_STAT | 237 | int: 1 one SIMSTAT packet, 2 one every cycle |
//!
//! SRISim's older numbers 35, 36, 37 and 38 are LRF enable, FOV start, FOV end and resolution.
//!
//! Packets from the simulator (little-endian):
//!
//! | packet | id | layout |
//! |---|---|---|
//! | laser | 0x60 | x, y, theta (3 x 2 bytes, the robot's pose), total readings u16, first reading in this packet u16, readings here u8, then a u16 range in mm per reading |
//! | laser, extended | 0x61 | total u16, first u16, readings here u8, then per reading: range u16 mm, reflectance u8, two flag bytes |
//! | SIMSTAT | 0x62 | two reserved bytes, flags u32, SimInterval u16, RealInterval u16, LastInterval u16 (ms), true x, y, z i32 mm, true theta i32 degrees |
//!
//! A sweep comes in several laser packets; [`SweepAssembler`] puts them together, marks the
//! readings of a lost packet missing, and refuses a sweep of another size than expected.

use super::command::{self, arg_type};
use super::packet::{self, Packet};

/// Command numbers of the simulators.
pub mod id {
    /// Places the robot: x, y (mm), theta (degrees) as 4-byte ints.
    pub const SIM_SET_POSE: u8 = 224;
    /// Int: 0 laser off, 1 on, 2 on with extended packets; a laser index byte follows.
    pub const SIM_LRF_ENABLE: u8 = 230;
    /// Int: first angle of the sweep, degrees from the centre.
    pub const SIM_LRF_SET_FOV_START: u8 = 231;
    /// Int: last angle of the sweep, degrees from the centre.
    pub const SIM_LRF_SET_FOV_END: u8 = 232;
    /// Int: degrees between readings.
    pub const SIM_LRF_SET_RES: u8 = 233;
    /// Int: 1 one SIMSTAT packet, 2 one every cycle.
    pub const SIM_STAT: u8 = 237;
    /// SRISim's SIM_LRF_ENABLE.
    pub const SRISIM_LRF_ENABLE: u8 = 35;
    /// SRISim's SIM_LRF_SET_FOV_START.
    pub const SRISIM_LRF_SET_FOV_START: u8 = 36;
    /// SRISim's SIM_LRF_SET_FOV_END.
    pub const SRISIM_LRF_SET_FOV_END: u8 = 37;
    /// SRISim's SIM_LRF_SET_RES.
    pub const SRISIM_LRF_SET_RES: u8 = 38;
}

/// The robot name the mmae emulator reports in its SYNC2 reply and CONFIGpac; clients (the motor
/// bridge) recognise the emulator by it.
pub const EMULATOR_NAME: &str = "mmae-emulator";

/// Packet type of a laser packet.
pub const TYPE_LASER: u8 = 0x60;
/// Packet type of an extended laser packet.
pub const TYPE_LASER_EXTENDED: u8 = 0x61;
/// Packet type of a SIMSTAT packet.
pub const TYPE_SIMSTAT: u8 = 0x62;

/// A simulator packet that cannot be read, naming the byte (from the packet's first byte,
/// header included, as the other ARCOS errors do).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SimPacketError {
    /// The packet ends inside a field.
    #[error("simulator packet 0x{id:02X}: {field} at byte {byte} is past the end ({len} data bytes)")]
    Truncated {
        /// Packet type.
        id: u8,
        /// The field cut short.
        field: &'static str,
        /// Byte number where it starts.
        byte: usize,
        /// Data bytes present.
        len: usize,
    },
    /// The readings of a laser packet run past the sweep's total.
    #[error("laser packet 0x{id:02X}: readings {first}..{end} run past the sweep's {total}")]
    PastTheSweep {
        /// Packet type.
        id: u8,
        /// First reading.
        first: u16,
        /// One past the last.
        end: u32,
        /// Readings of the sweep.
        total: u16,
    },
    /// Not a simulator packet of the kind asked for.
    #[error("packet 0x{id:02X} is not a {expected}")]
    WrongType {
        /// Packet type found.
        id: u8,
        /// What was expected.
        expected: &'static str,
    },
}

/// Offset of a packet's data in the packet (header and byte count).
const DATA_OFFSET: usize = 3;

struct Reader<'a> {
    id: u8,
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], SimPacketError> {
        let bytes = self.data.get(self.pos..self.pos + n).ok_or(SimPacketError::Truncated {
            id: self.id,
            field,
            byte: DATA_OFFSET + 1 + self.pos,
            len: self.data.len(),
        })?;
        self.pos += n;
        Ok(bytes)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, SimPacketError> {
        Ok(self.take(1, field)?[0])
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, SimPacketError> {
        let b = self.take(2, field)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn i32(&mut self, field: &'static str) -> Result<i32, SimPacketError> {
        let b = self.take(4, field)?;
        Ok(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// One laser packet: a run of readings of a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaserPacket {
    /// Readings in the whole sweep.
    pub total: u16,
    /// Index of the first reading here.
    pub first: u16,
    /// The ranges, mm.
    pub ranges_mm: Vec<u16>,
    /// Whether it was an extended (0x61) packet.
    pub extended: bool,
}

impl LaserPacket {
    /// Whether `id` is a laser packet type.
    pub fn is_laser(id: u8) -> bool {
        id == TYPE_LASER || id == TYPE_LASER_EXTENDED
    }

    /// Decodes a 0x60 or 0x61 packet.
    pub fn decode(packet: Packet<'_>) -> Result<Self, SimPacketError> {
        let extended = match packet.id {
            TYPE_LASER => false,
            TYPE_LASER_EXTENDED => true,
            id => return Err(SimPacketError::WrongType { id, expected: "laser packet (0x60 or 0x61)" }),
        };
        let mut r = Reader { id: packet.id, data: packet.data, pos: 0 };
        if !extended {
            r.take(6, "robot pose")?;
        }
        let total = r.u16("total readings")?;
        let first = r.u16("first reading")?;
        let count = r.u8("readings in the packet")?;
        let end = u32::from(first) + u32::from(count);
        if end > u32::from(total) {
            return Err(SimPacketError::PastTheSweep { id: packet.id, first, end, total });
        }
        let mut ranges_mm = Vec::with_capacity(usize::from(count));
        for _ in 0..count {
            ranges_mm.push(r.u16("range")?);
            if extended {
                r.take(3, "reflectance and flags")?;
            }
        }
        Ok(LaserPacket { total, first, ranges_mm, extended })
    }

    /// Appends the packet to `out` (the pose fields of a 0x60 packet as given); errors when
    /// the readings do not fit one packet.
    pub fn encode(&self, pose: (i16, i16, i16), out: &mut Vec<u8>) -> Result<(), packet::EncodeError> {
        let mut d = Vec::with_capacity(11 + 5 * self.ranges_mm.len());
        let id = if self.extended { TYPE_LASER_EXTENDED } else { TYPE_LASER };
        if !self.extended {
            for v in [pose.0, pose.1, pose.2] {
                d.extend_from_slice(&v.to_le_bytes());
            }
        }
        d.extend_from_slice(&self.total.to_le_bytes());
        d.extend_from_slice(&self.first.to_le_bytes());
        d.push(u8::try_from(self.ranges_mm.len()).unwrap_or(u8::MAX));
        for &r in &self.ranges_mm {
            d.extend_from_slice(&r.to_le_bytes());
            if self.extended {
                d.extend_from_slice(&[0, 0, 0]);
            }
        }
        packet::encode(id, &d, out)
    }

    /// Most readings one packet carries.
    pub fn max_readings(extended: bool) -> usize {
        if extended { (packet::MAX_DATA_LEN - 5) / 5 } else { (packet::MAX_DATA_LEN - 11) / 2 }
    }
}

/// A sweep put together from its packets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AssembledSweep {
    /// The ranges, mm; `None` for a reading whose packet never came.
    pub ranges_mm: Vec<Option<u16>>,
    /// Readings missing.
    pub missing: usize,
}

/// A sweep of another size than the one asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the simulator's laser sends {total} readings a sweep, not {expected} (-90 to +90 degrees at 1 degree); \
     its field of view or resolution is not the one asked for, and sweeps are not resampled"
)]
pub struct WrongSweepSize {
    /// Readings the simulator sends.
    pub total: u16,
    /// Readings expected.
    pub expected: u16,
}

/// Puts a sweep together from its laser packets.
///
/// A sweep ends with the packet that carries its last reading; a packet lost on the way leaves
/// its readings missing. A packet that starts a new sweep before the last one ended (its last
/// packet was lost) ends the last one first. Packets of a sweep of another size than `expected`
/// are refused, one error per sweep.
#[derive(Debug, Clone)]
pub struct SweepAssembler {
    expected: u16,
    ranges: Vec<Option<u16>>,
    /// Readings filled into `ranges` so far; 0 when no sweep is under way.
    filled: usize,
    /// Index after the last reading of the last packet taken.
    next: u16,
    /// A refused sweep is under way (its other packets are dropped silently).
    refusing: Option<u16>,
}

impl SweepAssembler {
    /// An assembler of sweeps of `expected` readings.
    pub fn new(expected: u16) -> Self {
        Self { expected, ranges: vec![None; usize::from(expected)], filled: 0, next: 0, refusing: None }
    }

    /// Takes a packet; `done` gets each sweep it ends (the previous one when this starts a
    /// new sweep, and this one when it carries the last reading).
    pub fn push(&mut self, packet: &LaserPacket, mut done: impl FnMut(Result<AssembledSweep, WrongSweepSize>)) {
        if packet.total != self.expected {
            self.flush(&mut done);
            let new_sweep = self.refusing != Some(packet.total) || packet.first == 0;
            if new_sweep {
                done(Err(WrongSweepSize { total: packet.total, expected: self.expected }));
            }
            self.refusing = Some(packet.total);
            return;
        }
        self.refusing = None;
        // Readings at or before where the last packet ended belong to a new sweep.
        if self.filled > 0 && packet.first < self.next {
            self.flush(&mut done);
        }
        for (i, &r) in packet.ranges_mm.iter().enumerate() {
            self.ranges[usize::from(packet.first) + i] = Some(r);
        }
        self.filled += packet.ranges_mm.len();
        self.next = packet.first + packet.ranges_mm.len() as u16;
        if self.next == self.expected {
            self.flush(&mut done);
        }
    }

    fn flush(&mut self, done: &mut impl FnMut(Result<AssembledSweep, WrongSweepSize>)) {
        if self.filled == 0 {
            return;
        }
        let ranges = std::mem::replace(&mut self.ranges, vec![None; usize::from(self.expected)]);
        let missing = ranges.iter().filter(|r| r.is_none()).count();
        done(Ok(AssembledSweep { ranges_mm: ranges, missing }));
        self.filled = 0;
        self.next = 0;
    }
}

/// The SIMSTAT packet's fields this project reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimStat {
    /// Simulated time of one loop interval, ms.
    pub sim_interval_ms: u16,
    /// Real time one loop interval should take, ms.
    pub real_interval_ms: u16,
    /// Real time the last loop interval took, ms.
    pub last_interval_ms: u16,
    /// True x, mm.
    pub x_mm: i32,
    /// True y, mm.
    pub y_mm: i32,
    /// True z, mm (0 in 2D).
    pub z_mm: i32,
    /// True heading, degrees.
    pub theta_deg: i32,
}

impl SimStat {
    /// Decodes a SIMSTAT packet (fields later versions append are ignored).
    pub fn decode(packet: Packet<'_>) -> Result<Self, SimPacketError> {
        if packet.id != TYPE_SIMSTAT {
            return Err(SimPacketError::WrongType { id: packet.id, expected: "SIMSTAT packet (0x62)" });
        }
        let mut r = Reader { id: packet.id, data: packet.data, pos: 0 };
        r.take(2, "reserved bytes")?;
        r.take(4, "flags")?;
        Ok(SimStat {
            sim_interval_ms: r.u16("SimInterval")?,
            real_interval_ms: r.u16("RealInterval")?,
            last_interval_ms: r.u16("LastInterval")?,
            x_mm: r.i32("true x")?,
            y_mm: r.i32("true y")?,
            z_mm: r.i32("true z")?,
            theta_deg: r.i32("true theta")?,
        })
    }

    /// Appends the packet to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut d = vec![0u8, 0, 0, 0, 0, 0];
        for v in [self.sim_interval_ms, self.real_interval_ms, self.last_interval_ms] {
            d.extend_from_slice(&v.to_le_bytes());
        }
        for v in [self.x_mm, self.y_mm, self.z_mm, self.theta_deg] {
            d.extend_from_slice(&v.to_le_bytes());
        }
        // 28 bytes always fit.
        let _ = packet::encode(TYPE_SIMSTAT, &d, out);
    }
}

/// Appends SIM_SET_POSE (x, y mm, theta degrees) to `out`.
pub fn encode_set_pose(x_mm: i32, y_mm: i32, theta_deg: i32, out: &mut Vec<u8>) {
    let mut d = vec![arg_type::INT];
    for v in [x_mm, y_mm, theta_deg] {
        d.extend_from_slice(&v.to_le_bytes());
    }
    let _ = packet::encode(id::SIM_SET_POSE, &d, out);
}

/// The pose of a SIM_SET_POSE packet: x, y mm, theta degrees.
pub fn decode_set_pose(packet: Packet<'_>) -> Result<(i32, i32, i32), SimPacketError> {
    let mut r = Reader { id: packet.id, data: packet.data, pos: 0 };
    r.u8("argument type")?;
    Ok((r.i32("x")?, r.i32("y")?, r.i32("theta")?))
}

/// Appends SIM_LRF_ENABLE (`mode`: 0 off, 1 on, 2 extended) for laser 0 to `out`.
pub fn encode_laser_enable(mode: i32, out: &mut Vec<u8>) {
    let t = if mode < 0 { arg_type::NEG_INT } else { arg_type::INT };
    let [lo, hi] = (mode.unsigned_abs() as u16).to_le_bytes();
    let _ = packet::encode(id::SIM_LRF_ENABLE, &[t, lo, hi, 0], out);
}

/// Appends the commands that ask a simulator for 181 readings from -90 to +90 degrees at 1
/// degree, then enable its laser (`extended`: 0x61 packets), to `out`.
pub fn encode_laser_setup(extended: bool, out: &mut Vec<u8>) {
    command::encode_int(id::SIM_LRF_SET_FOV_START, -90, out);
    command::encode_int(id::SIM_LRF_SET_FOV_END, 90, out);
    command::encode_int(id::SIM_LRF_SET_RES, 1, out);
    encode_laser_enable(if extended { 2 } else { 1 }, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arcos::packet::PacketParser;

    fn packets(bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
        let mut out = Vec::new();
        PacketParser::new().feed(bytes, |r| {
            if let Ok(p) = r {
                out.push((p.id, p.data.to_vec()));
            }
        });
        out
    }

    fn sweep_packets(extended: bool, total: u16, per_packet: usize) -> Vec<LaserPacket> {
        (0..total)
            .collect::<Vec<_>>()
            .chunks(per_packet)
            .map(|c| LaserPacket { total, first: c[0], ranges_mm: c.iter().map(|i| 1000 + i).collect(), extended })
            .collect()
    }

    #[test]
    fn laser_packets_round_trip_with_their_byte_layout() {
        let p = LaserPacket { total: 181, first: 60, ranges_mm: vec![1500, 2500], extended: false };
        let mut wire = Vec::new();
        p.encode((100, -200, 90), &mut wire).unwrap();
        // Header, count, id, pose (6), total, first, count, two ranges, checksum.
        assert_eq!(&wire[..4], &[0xFA, 0xFB, 1 + 6 + 5 + 4 + 2, 0x60]);
        assert_eq!(&wire[4..10], &[100, 0, 0x38, 0xFF, 90, 0]);
        assert_eq!(&wire[10..15], &[181, 0, 60, 0, 2]);
        assert_eq!(&wire[15..19], &[0xDC, 0x05, 0xC4, 0x09]);
        let (id, data) = &packets(&wire)[0];
        assert_eq!(LaserPacket::decode(Packet { id: *id, data }).unwrap(), p);
        let e = LaserPacket { extended: true, ..p.clone() };
        wire.clear();
        e.encode((0, 0, 0), &mut wire).unwrap();
        let (id, data) = &packets(&wire)[0];
        assert_eq!((*id, data.len()), (0x61, 5 + 2 * 5));
        assert_eq!(LaserPacket::decode(Packet { id: *id, data }).unwrap(), e);
        // Damage names the field and byte.
        let err = LaserPacket::decode(Packet { id: 0x61, data: &data[..8] }).unwrap_err();
        assert_eq!(
            err.to_string(),
            "simulator packet 0x61: reflectance and flags at byte 11 is past the end (8 data bytes)"
        );
        let past = LaserPacket { total: 181, first: 180, ranges_mm: vec![1, 2], extended: false };
        wire.clear();
        past.encode((0, 0, 0), &mut wire).unwrap();
        let (id, data) = &packets(&wire)[0];
        assert!(matches!(LaserPacket::decode(Packet { id: *id, data }), Err(SimPacketError::PastTheSweep { .. })));
        assert!(LaserPacket::max_readings(false) * 2 + 11 <= packet::MAX_DATA_LEN);
    }

    #[test]
    fn a_sweep_split_over_packets_is_put_together() {
        let mut a = SweepAssembler::new(181);
        let mut got = Vec::new();
        for p in sweep_packets(false, 181, 50) {
            a.push(&p, |s| got.push(s));
        }
        assert_eq!(got.len(), 1);
        let s = got.pop().unwrap().unwrap();
        assert_eq!(s.missing, 0);
        assert!(s.ranges_mm.iter().enumerate().all(|(i, r)| *r == Some(1000 + i as u16)));
    }

    #[test]
    fn a_lost_packet_leaves_its_readings_missing_even_the_last() {
        let mut a = SweepAssembler::new(181);
        let mut got = Vec::new();
        // Middle packet lost.
        for (i, p) in sweep_packets(false, 181, 50).into_iter().enumerate() {
            if i != 1 {
                a.push(&p, |s| got.push(s));
            }
        }
        let s = got.remove(0).unwrap();
        assert_eq!(s.missing, 50);
        assert!(s.ranges_mm[50..100].iter().all(Option::is_none) && s.ranges_mm[100] == Some(1100));
        // Last packet lost: the sweep ends when the next begins.
        let sweep = sweep_packets(true, 181, 60);
        for p in &sweep[..2] {
            a.push(p, |s| got.push(s));
        }
        assert!(got.is_empty());
        a.push(&sweep[0], |s| got.push(s));
        let s = got.remove(0).unwrap();
        assert_eq!(s.missing, 61);
    }

    #[test]
    fn a_sweep_of_another_size_is_refused_once() {
        let mut a = SweepAssembler::new(181);
        let mut got = Vec::new();
        for p in sweep_packets(false, 361, 60).iter().chain(&sweep_packets(false, 181, 100)) {
            a.push(p, |s| got.push(s));
        }
        assert_eq!(got.len(), 2, "{got:?}");
        let err = got[0].clone().unwrap_err();
        assert_eq!(err, WrongSweepSize { total: 361, expected: 181 });
        assert!(err.to_string().contains("361 readings"));
        assert_eq!(got[1].clone().unwrap().missing, 0);
    }

    #[test]
    fn simstat_and_set_pose_round_trip() {
        let s = SimStat {
            sim_interval_ms: 100,
            real_interval_ms: 100,
            last_interval_ms: 101,
            x_mm: -12_345,
            y_mm: 6_789,
            z_mm: 0,
            theta_deg: -135,
        };
        let mut wire = Vec::new();
        s.encode(&mut wire);
        let (id, data) = &packets(&wire)[0];
        assert_eq!((*id, data.len()), (0x62, 28));
        assert_eq!(SimStat::decode(Packet { id: *id, data }).unwrap(), s);
        assert!(SimStat::decode(Packet { id: 0x62, data: &data[..20] }).unwrap_err().to_string().contains("true"));
        wire.clear();
        encode_set_pose(1500, -2500, 90, &mut wire);
        let (id, data) = &packets(&wire)[0];
        assert_eq!((*id, data[0]), (224, arg_type::INT));
        assert_eq!(decode_set_pose(Packet { id: *id, data }).unwrap(), (1500, -2500, 90));
        wire.clear();
        encode_laser_setup(false, &mut wire);
        let ids: Vec<u8> = packets(&wire).iter().map(|p| p.0).collect();
        assert_eq!(ids, [231, 232, 233, 230]);
        assert_eq!(packets(&wire)[3].1, [arg_type::INT, 1, 0, 0]);
    }
}
