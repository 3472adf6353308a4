//! The standard server information packet (SIP), types 0x32 (motors stopped) and 0x33 (moving),
//! that ARCOS sends every SIP cycle (100 ms) while a connection is open.
//!
//! Layout after the type byte (integers little-endian; byte numbers from the first header byte):
//!
//! | bytes | field | unit |
//! |---|---|---|
//! | 4-5 | XPOS, 15 bits, wrapping | DistConvFactor |
//! | 6-7 | YPOS, 15 bits, wrapping | DistConvFactor |
//! | 8-9 | THPOS, signed | AngleConvFactor (4096 per turn) |
//! | 10-11, 12-13 | L VEL, R VEL, signed | VelConvFactor |
//! | 14 | BATTERY | 0.1 V |
//! | 15-16 | STALL AND BUMPERS: bit 0 left stall, bits 1-7 rear bumpers, bit 8 right stall, bits 9-15 front bumpers | |
//! | 17-18 | CONTROL (legacy heading setpoint) | AngleConvFactor |
//! | 19-20 | FLAGS: bit 0 motors enabled, bits 1-4 sonar arrays, bit 5 (and 6) e-stop | |
//! | 21 | COMPASS | 2 degrees |
//! | 22 | SONAR COUNT n, then n times: disc number (1 byte), range (2 bytes, RangeConvFactor) | |
//!
//! then, each present only if the packet goes on, as ARIA reads them: analog port selected or
//! gripper/timer word (2 bytes), analog (1), digital in (1), digital out (1); BATTERYX10 (2,
//! 0.1 V, the real voltage); CHARGESTATE (1); ROTVEL (2, 0.1 deg/s, signed); FAULTFLAGS (2). Any
//! further bytes are ignored.
//!
//! References: ARIA `ArRobot::processMotorPacket`, `ArRobot.h` (stall, bumper and flag bits),
//! p2os `SIP::ParseStandard`, AMRISim `SIPGenerator::getPacket` (the encoder side), Pioneer 3
//! Operations Manual table "ARCOS standard SIP contents".

use super::packet::{self, Packet};

/// Packet type of a standard SIP while the motors are stopped.
pub const TYPE_STOPPED: u8 = 0x32;
/// Packet type of a standard SIP while the robot moves.
pub const TYPE_MOVING: u8 = 0x33;
/// Most sonar readings one decoded SIP holds (P3-DX discs are numbered 0-31).
pub const MAX_SONAR_READINGS: usize = 32;
/// Mask of the 15-bit position counters.
pub const POSITION_MASK: u16 = 0x7FFF;

/// Whether a packet type is a standard SIP.
pub fn is_standard_sip(id: u8) -> bool {
    id == TYPE_STOPPED || id == TYPE_MOVING
}

/// One sonar reading of a SIP.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SonarReading {
    /// Disc number.
    pub disc: u8,
    /// Range in RangeConvFactor units.
    pub range: u16,
}

/// The optional I/O block after the sonar readings.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SipIo {
    /// Analog port selected (ARIA) or gripper state and timer (p2os), as one word.
    pub analog_selected: u16,
    /// Analog input value.
    pub analog: u8,
    /// Digital inputs.
    pub digin: u8,
    /// Digital outputs.
    pub digout: u8,
}

/// A standard SIP, in device units. Two SIPs are equal when their fields and their sonar
/// readings are; sonar entries beyond `sonar_count` do not count.
#[derive(Debug, Clone, Copy)]
pub struct StandardSip {
    /// Type 0x33 (moving) rather than 0x32 (stopped).
    pub moving: bool,
    /// XPOS, 15 bits.
    pub x: u16,
    /// YPOS, 15 bits.
    pub y: u16,
    /// THPOS.
    pub th: i16,
    /// Left wheel velocity.
    pub left_vel: i16,
    /// Right wheel velocity.
    pub right_vel: i16,
    /// Battery, 0.1 V.
    pub battery_dv: u8,
    /// Stall and bumper bits.
    pub stall_bumpers: u16,
    /// Legacy heading setpoint.
    pub control: i16,
    /// Status flags.
    pub flags: u16,
    /// Compass, 2-degree units.
    pub compass: u8,
    /// Number of valid entries in `sonar`.
    pub sonar_count: u8,
    /// The sonar readings, `sonar_count` of them.
    pub sonar: [SonarReading; MAX_SONAR_READINGS],
    /// Analog and digital I/O, if present.
    pub io: Option<SipIo>,
    /// Real battery voltage, 0.1 V, if present.
    pub battery_x10: Option<u16>,
    /// Charge state, if present.
    pub charge_state: Option<u8>,
    /// Rotational velocity, 0.1 deg/s, if present (newer firmware computes it).
    pub rot_vel_x10: Option<i16>,
    /// Fault flags, if present.
    pub fault_flags: Option<u16>,
}

impl PartialEq for StandardSip {
    fn eq(&self, other: &Self) -> bool {
        let key = |s: &Self| {
            (
                (s.moving, s.x, s.y, s.th, s.left_vel, s.right_vel, s.battery_dv, s.stall_bumpers),
                (s.control, s.flags, s.compass, s.io, s.battery_x10, s.charge_state, s.rot_vel_x10, s.fault_flags),
            )
        };
        key(self) == key(other) && self.sonar_readings() == other.sonar_readings()
    }
}

impl Eq for StandardSip {}

impl Default for StandardSip {
    fn default() -> Self {
        Self {
            moving: false,
            x: 0,
            y: 0,
            th: 0,
            left_vel: 0,
            right_vel: 0,
            battery_dv: 0,
            stall_bumpers: 0,
            control: 0,
            flags: 0,
            compass: 0,
            sonar_count: 0,
            sonar: [SonarReading::default(); MAX_SONAR_READINGS],
            io: None,
            battery_x10: None,
            charge_state: None,
            rot_vel_x10: None,
            fault_flags: None,
        }
    }
}

/// A packet that is not a valid standard SIP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SipError {
    /// The packet type is not 0x32 or 0x33.
    #[error("packet type 0x{id:02X} at byte 3 is not a standard SIP (0x32 or 0x33)")]
    NotASip {
        /// The type found.
        id: u8,
    },
    /// The packet ends inside a field.
    #[error("standard SIP: field {field} at bytes {byte}..{} is past the end of the {len}-byte packet", byte + size)]
    Truncated {
        /// The field's name as in the manual.
        field: &'static str,
        /// Byte number where the field starts.
        byte: usize,
        /// The field's size.
        size: usize,
        /// The packet's length on the wire.
        len: usize,
    },
    /// More sonar readings than a robot has discs.
    #[error("standard SIP: byte {byte} (SONAR COUNT) is {count}, more than {MAX_SONAR_READINGS} readings")]
    TooManySonar {
        /// Byte number of the count.
        byte: usize,
        /// The count found.
        count: u8,
    },
}

/// Reads fields in order; byte numbers are packet bytes (data starts at byte 4).
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], SipError> {
        let bytes = self.data.get(self.pos..self.pos + N).ok_or(SipError::Truncated {
            field,
            byte: self.pos + 4,
            size: N,
            len: self.data.len() + 6,
        })?;
        self.pos += N;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }
    fn u8(&mut self, field: &'static str) -> Result<u8, SipError> {
        Ok(self.take::<1>(field)?[0])
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, SipError> {
        Ok(u16::from_le_bytes(self.take::<2>(field)?))
    }
    fn i16(&mut self, field: &'static str) -> Result<i16, SipError> {
        Ok(i16::from_le_bytes(self.take::<2>(field)?))
    }
    fn left(&self) -> usize {
        self.data.len() - self.pos
    }
}

impl StandardSip {
    /// Decodes a standard SIP.
    pub fn decode(packet: Packet<'_>) -> Result<Self, SipError> {
        if !is_standard_sip(packet.id) {
            return Err(SipError::NotASip { id: packet.id });
        }
        let mut r = Reader { data: packet.data, pos: 0 };
        let mut sip = StandardSip {
            moving: packet.id == TYPE_MOVING,
            x: r.u16("XPOS")? & POSITION_MASK,
            y: r.u16("YPOS")? & POSITION_MASK,
            th: r.i16("THPOS")?,
            left_vel: r.i16("L VEL")?,
            right_vel: r.i16("R VEL")?,
            battery_dv: r.u8("BATTERY")?,
            stall_bumpers: r.u16("STALL AND BUMPERS")?,
            control: r.i16("CONTROL")?,
            flags: r.u16("FLAGS")?,
            compass: r.u8("COMPASS")?,
            ..StandardSip::default()
        };
        let count_byte = r.pos + 4;
        let count = r.u8("SONAR COUNT")?;
        if count as usize > MAX_SONAR_READINGS {
            return Err(SipError::TooManySonar { byte: count_byte, count });
        }
        for reading in &mut sip.sonar[..count as usize] {
            reading.disc = r.u8("sonar NUMBER")?;
            reading.range = r.u16("sonar RANGE")?;
        }
        sip.sonar_count = count;
        // Each later group is read only if the packet goes on, as ARIA does; a group cut short
        // (not sent by any known firmware) is left out, and so is everything after it: a group
        // means what it means by its position, so the bytes of a short one are not the next's.
        if r.left() >= 5 {
            sip.io = Some(SipIo {
                analog_selected: r.u16("TIMER")?,
                analog: r.u8("ANALOG")?,
                digin: r.u8("DIGIN")?,
                digout: r.u8("DIGOUT")?,
            });
        }
        if sip.io.is_some() && r.left() >= 2 {
            sip.battery_x10 = Some(r.u16("BATTERYX10")?);
        }
        if sip.battery_x10.is_some() && r.left() >= 1 {
            sip.charge_state = Some(r.u8("CHARGESTATE")?);
        }
        if sip.charge_state.is_some() && r.left() >= 2 {
            sip.rot_vel_x10 = Some(r.i16("ROTVEL")?);
        }
        if sip.rot_vel_x10.is_some() && r.left() >= 2 {
            sip.fault_flags = Some(r.u16("FAULTFLAGS")?);
        }
        Ok(sip)
    }

    /// Appends the SIP as a packet to `out`. Optional groups are written up to the last one
    /// present (an absent one before it is written as zeros, since position gives meaning).
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut data = [0u8; packet::MAX_DATA_LEN];
        let mut n = 0;
        let mut put = |bytes: &[u8]| {
            data[n..n + bytes.len()].copy_from_slice(bytes);
            n += bytes.len();
        };
        put(&(self.x & POSITION_MASK).to_le_bytes());
        put(&(self.y & POSITION_MASK).to_le_bytes());
        put(&self.th.to_le_bytes());
        put(&self.left_vel.to_le_bytes());
        put(&self.right_vel.to_le_bytes());
        put(&[self.battery_dv]);
        put(&self.stall_bumpers.to_le_bytes());
        put(&self.control.to_le_bytes());
        put(&self.flags.to_le_bytes());
        put(&[self.compass]);
        let count = (self.sonar_count as usize).min(MAX_SONAR_READINGS);
        put(&[count as u8]);
        for s in &self.sonar[..count] {
            put(&[s.disc]);
            put(&s.range.to_le_bytes());
        }
        let last = if self.fault_flags.is_some() {
            5
        } else if self.rot_vel_x10.is_some() {
            4
        } else if self.charge_state.is_some() {
            3
        } else if self.battery_x10.is_some() {
            2
        } else if self.io.is_some() {
            1
        } else {
            0
        };
        if last >= 1 {
            let io = self.io.unwrap_or_default();
            put(&io.analog_selected.to_le_bytes());
            put(&[io.analog, io.digin, io.digout]);
        }
        if last >= 2 {
            put(&self.battery_x10.unwrap_or(0).to_le_bytes());
        }
        if last >= 3 {
            put(&[self.charge_state.unwrap_or(0)]);
        }
        if last >= 4 {
            put(&self.rot_vel_x10.unwrap_or(0).to_le_bytes());
        }
        if last >= 5 {
            put(&self.fault_flags.unwrap_or(0).to_le_bytes());
        }
        let id = if self.moving { TYPE_MOVING } else { TYPE_STOPPED };
        // At most 19 + 3 * 32 + 12 = 127 bytes: always fits.
        let _ = packet::encode(id, &data[..n], out);
    }

    /// The left wheel is stalled (bit 0).
    pub fn stall_left(&self) -> bool {
        self.stall_bumpers & 0x0001 != 0
    }

    /// The right wheel is stalled (bit 8).
    pub fn stall_right(&self) -> bool {
        self.stall_bumpers & 0x0100 != 0
    }

    /// Front bumper segments (bits 9-15), bumper 1 in bit 0.
    pub fn front_bumpers(&self) -> u8 {
        ((self.stall_bumpers >> 9) & 0x7F) as u8
    }

    /// Rear bumper segments (bits 1-7), bumper 1 in bit 0.
    pub fn rear_bumpers(&self) -> u8 {
        ((self.stall_bumpers >> 1) & 0x7F) as u8
    }

    /// The motors are enabled (FLAGS bit 0).
    pub fn motors_enabled(&self) -> bool {
        self.flags & 0x0001 != 0
    }

    /// The e-stop is pressed or not yet relieved (FLAGS bit 5, as ARIA reads it).
    pub fn estop(&self) -> bool {
        self.flags & 0x0020 != 0
    }

    /// The stall and bumper word made from its parts (bumper bits beyond 7 segments are dropped).
    pub fn stall_bumpers_word(stall_left: bool, stall_right: bool, front: u8, rear: u8) -> u16 {
        u16::from(stall_left)
            | (u16::from(rear & 0x7F) << 1)
            | (u16::from(stall_right) << 8)
            | (u16::from(front & 0x7F) << 9)
    }

    /// The sonar readings present.
    pub fn sonar_readings(&self) -> &[SonarReading] {
        &self.sonar[..(self.sonar_count as usize).min(MAX_SONAR_READINGS)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet_of(bytes: &[u8]) -> Packet<'_> {
        Packet { id: bytes[3], data: &bytes[4..bytes.len() - 2] }
    }

    /// A SIP built by hand, field by field, as AMRISim's generator lays it out.
    fn hand_built() -> Vec<u8> {
        let mut data = Vec::new();
        data.extend_from_slice(&0x7FF0u16.to_le_bytes()); // XPOS near the wrap
        data.extend_from_slice(&0x0010u16.to_le_bytes()); // YPOS
        data.extend_from_slice(&(-1024i16).to_le_bytes()); // THPOS: -90 degrees
        data.extend_from_slice(&(-150i16).to_le_bytes()); // L VEL
        data.extend_from_slice(&250i16.to_le_bytes()); // R VEL
        data.push(125); // 12.5 V
        data.extend_from_slice(&0b0000_0100_0000_0101u16.to_le_bytes()); // stalls, bumpers
        data.extend_from_slice(&0i16.to_le_bytes()); // CONTROL
        data.extend_from_slice(&0x0001u16.to_le_bytes()); // FLAGS: motors enabled
        data.push(0); // COMPASS
        data.push(2); // two sonar readings
        data.extend_from_slice(&[3, 0xE8, 0x03, 4, 0xD0, 0x07]);
        data.extend_from_slice(&[0, 0, 0, 0xFF, 0x00]); // I/O
        data.extend_from_slice(&128u16.to_le_bytes()); // BATTERYX10
        data.push(0); // CHARGESTATE
        data.extend_from_slice(&(-300i16).to_le_bytes()); // ROTVEL -30 deg/s
        let mut out = Vec::new();
        packet::encode(TYPE_MOVING, &data, &mut out).unwrap();
        out
    }

    #[test]
    fn decodes_a_hand_built_sip() {
        let bytes = hand_built();
        let sip = StandardSip::decode(packet_of(&bytes)).unwrap();
        assert!(sip.moving);
        assert_eq!((sip.x, sip.y, sip.th), (0x7FF0, 0x0010, -1024));
        assert_eq!((sip.left_vel, sip.right_vel, sip.battery_dv), (-150, 250, 125));
        assert!(sip.stall_left() && !sip.stall_right());
        assert_eq!(sip.rear_bumpers(), 0b10);
        assert_eq!(sip.front_bumpers(), 0b10);
        assert!(sip.motors_enabled() && !sip.estop());
        assert_eq!(
            sip.sonar_readings(),
            &[SonarReading { disc: 3, range: 1000 }, SonarReading { disc: 4, range: 2000 }]
        );
        assert_eq!(sip.io, Some(SipIo { analog_selected: 0, analog: 0, digin: 0xFF, digout: 0 }));
        assert_eq!(
            (sip.battery_x10, sip.charge_state, sip.rot_vel_x10, sip.fault_flags),
            (Some(128), Some(0), Some(-300), None)
        );
        let mut again = Vec::new();
        sip.encode(&mut again);
        assert_eq!(again, bytes);
    }

    #[test]
    fn short_sips_are_named_errors_and_optional_groups_are_optional() {
        let bytes = hand_built();
        // Only the fixed part and no sonar: valid, nothing optional.
        let mut minimal = StandardSip::decode(packet_of(&bytes)).unwrap();
        minimal.sonar_count = 0;
        minimal.io = None;
        minimal.battery_x10 = None;
        minimal.charge_state = None;
        minimal.rot_vel_x10 = None;
        let mut wire = Vec::new();
        minimal.encode(&mut wire);
        assert_eq!(wire.len(), 4 + 19 + 2);
        assert_eq!(StandardSip::decode(packet_of(&wire)).unwrap(), minimal);

        let err = StandardSip::decode(Packet { id: TYPE_STOPPED, data: &bytes[4..10] }).unwrap_err();
        assert_eq!(err.to_string(), "standard SIP: field L VEL at bytes 10..12 is past the end of the 12-byte packet");
        let err = StandardSip::decode(Packet { id: 0x20, data: &[] }).unwrap_err();
        assert!(err.to_string().contains("0x20 at byte 3"));
        let mut many = bytes[4..4 + 19].to_vec();
        many[18] = 40;
        let err = StandardSip::decode(Packet { id: TYPE_STOPPED, data: &many }).unwrap_err();
        assert_eq!(err, SipError::TooManySonar { byte: 22, count: 40 });
        many[18] = 3;
        let err = StandardSip::decode(Packet { id: TYPE_STOPPED, data: &many }).unwrap_err();
        assert!(err.to_string().contains("sonar NUMBER at bytes 23..24"), "{err}");
    }

    #[test]
    fn stall_word_from_parts() {
        let w = StandardSip::stall_bumpers_word(true, true, 0b1_0001, 0b100);
        let sip = StandardSip { stall_bumpers: w, ..StandardSip::default() };
        assert!(sip.stall_left() && sip.stall_right());
        assert_eq!((sip.front_bumpers(), sip.rear_bumpers()), (0b1_0001, 0b100));
    }
}
