//! Client commands: their numbers, argument types and the typed [`Command`].
//!
//! A command packet's body is the command number and an optional argument: an argument type byte
//! (0x3B positive integer, 0x1B negative integer, 0x2B string) followed by the value. Integers
//! are sign-magnitude: the type byte gives the sign, two bytes little-endian the magnitude. A
//! string is a length byte and that many bytes. References: ARIA `ArCommands.h` (numbers),
//! `ArRobotPacketSender::comInt` / `com2Bytes` / `comStrN` (encoding), AMRISim
//! `EmulatePioneer::handleCommand` / `getIntFromPacket` (decoding), Pioneer 3 Operations Manual
//! (ARCOS client commands table).
//!
//! SYNC0, SYNC1 and SYNC2 are the same bytes as PULSE, OPEN and CLOSE (commands 0, 1, 2): the
//! robot tells them apart by whether a connection is open.

use super::packet::{self, Packet};

/// Command numbers (ARIA `ArCommands::Commands`).
pub mod id {
    /// No argument: keeps the connection alive (the firmware watchdog counts any packet).
    pub const PULSE: u8 = 0;
    /// No argument: starts the SIPs and the servers once synchronised.
    pub const OPEN: u8 = 1;
    /// No argument: closes the connection.
    pub const CLOSE: u8 = 2;
    /// First synchronisation packet (same number as PULSE).
    pub const SYNC0: u8 = 0;
    /// Second synchronisation packet (same number as OPEN).
    pub const SYNC1: u8 = 1;
    /// Third synchronisation packet (same number as CLOSE); the robot answers with its name.
    pub const SYNC2: u8 = 2;
    /// String: sonar polling sequence.
    pub const POLLING: u8 = 3;
    /// Int: 1 enables, 0 disables the motors.
    pub const ENABLE: u8 = 4;
    /// Int: translational acceleration (+) or deceleration (-), mm/s².
    pub const SETA: u8 = 5;
    /// Int: maximum translational velocity, mm/s.
    pub const SETV: u8 = 6;
    /// Resets the odometry to 0, 0, 0.
    pub const SETO: u8 = 7;
    /// Int: translational move, mm.
    pub const MOVE: u8 = 8;
    /// Int: rotational velocity, deg/s (duplicate of RVEL).
    pub const ROTATE: u8 = 9;
    /// Int: maximum rotational velocity, deg/s.
    pub const SETRV: u8 = 10;
    /// Int: translational velocity, mm/s.
    pub const VEL: u8 = 11;
    /// Int: absolute heading, degrees.
    pub const HEAD: u8 = 12;
    /// Int: heading change, degrees.
    pub const DHEAD: u8 = 13;
    /// String: sounds.
    pub const SAY: u8 = 15;
    /// Requests a CONFIGpac (0x20).
    pub const CONFIG: u8 = 18;
    /// Int: encoder packets.
    pub const ENCODER: u8 = 19;
    /// Int: rotational velocity, deg/s.
    pub const RVEL: u8 = 21;
    /// Int: rotational acceleration (+) or deceleration (-), deg/s².
    pub const SETRA: u8 = 23;
    /// Int: 1 enables, 0 disables the sonar.
    pub const SONAR: u8 = 28;
    /// Stops the robot (with deceleration).
    pub const STOP: u8 = 29;
    /// Int: independent wheel velocities, high byte left, low byte right, each a signed byte in
    /// units of the model's `Vel2Divisor` (20 mm/s on a P3-DX).
    pub const VEL2: u8 = 32;
    /// Int: host serial rate, 0 = 9600, 1 = 19200, 2 = 38400, 3 = 57600, 4 = 115200.
    pub const HOSTBAUD: u8 = 50;

    /// The host serial rates of HOSTBAUD, by index.
    pub const HOST_BAUD_RATES: [u32; 5] = [9600, 19200, 38400, 57600, 115200];
    /// Emergency stop, overriding the deceleration.
    pub const ESTOP: u8 = 55;

    /// The name of a command number, for logs and errors.
    pub fn name(id: u8) -> &'static str {
        match id {
            PULSE => "PULSE/SYNC0",
            OPEN => "OPEN/SYNC1",
            CLOSE => "CLOSE/SYNC2",
            POLLING => "POLLING",
            ENABLE => "ENABLE",
            SETA => "SETA",
            SETV => "SETV",
            SETO => "SETO",
            MOVE => "MOVE",
            ROTATE => "ROTATE",
            SETRV => "SETRV",
            VEL => "VEL",
            HEAD => "HEAD",
            DHEAD => "DHEAD",
            SAY => "SAY",
            CONFIG => "CONFIG",
            ENCODER => "ENCODER",
            RVEL => "RVEL",
            SETRA => "SETRA",
            SONAR => "SONAR",
            STOP => "STOP",
            VEL2 => "VEL2",
            HOSTBAUD => "HOSTBAUD",
            ESTOP => "ESTOP",
            _ => "unknown",
        }
    }
}

/// Argument type bytes.
pub mod arg_type {
    /// A positive (or zero) integer follows: magnitude, two bytes little-endian.
    pub const INT: u8 = 0x3B;
    /// A negative integer follows: magnitude, two bytes little-endian.
    pub const NEG_INT: u8 = 0x1B;
    /// A string follows: a length byte, then that many bytes.
    pub const STRING: u8 = 0x2B;
}

/// The argument of a command packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Argument<'a> {
    /// No argument bytes.
    None,
    /// An integer, -65535..=65535 (ARCOS itself reads 16-bit signed values).
    Int(i32),
    /// A length-prefixed string.
    Str(&'a [u8]),
    /// Bytes that start with no known argument type.
    Raw(&'a [u8]),
}

/// A command packet whose argument does not fit its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// An integer or string argument is cut short.
    #[error("ARCOS command {command} ({}): the argument needs {needed} bytes from byte 4, the packet has {len}", id::name(*command))]
    Truncated {
        /// Command number.
        command: u8,
        /// Argument bytes needed.
        needed: usize,
        /// Argument bytes present.
        len: usize,
    },
    /// The command takes an integer and got none.
    #[error("ARCOS command {command} ({}): byte 4 must be an integer argument type (0x3B or 0x1B), found {}", id::name(*command), found.map_or("nothing".to_string(), |b| format!("0x{b:02X}")))]
    ExpectedInt {
        /// Command number.
        command: u8,
        /// The byte found instead, `None` if the packet ends there.
        found: Option<u8>,
    },
}

/// Decodes the argument of a command packet.
pub fn decode_argument(packet: Packet<'_>) -> Result<Argument<'_>, CommandError> {
    let data = packet.data;
    let truncated = |needed| CommandError::Truncated { command: packet.id, needed, len: data.len() };
    match data.first() {
        None => Ok(Argument::None),
        Some(&t @ (arg_type::INT | arg_type::NEG_INT)) => {
            // Bytes after the integer are ignored, as AMRISim does (some commands add an index).
            let [lo, hi] = *data.get(1..3).and_then(|b| <&[u8; 2]>::try_from(b).ok()).ok_or_else(|| truncated(3))?;
            let magnitude = i32::from(u16::from_le_bytes([lo, hi]));
            Ok(Argument::Int(if t == arg_type::NEG_INT { -magnitude } else { magnitude }))
        }
        Some(&arg_type::STRING) => {
            let len = *data.get(1).ok_or_else(|| truncated(2))? as usize;
            data.get(2..2 + len).map(Argument::Str).ok_or_else(|| truncated(2 + len))
        }
        Some(_) => Ok(Argument::Raw(data)),
    }
}

/// Appends the packet of `command` with an integer argument. Magnitudes beyond 65535 are
/// saturated (ARCOS reads 16 bits).
pub fn encode_int(command: u8, value: i32, out: &mut Vec<u8>) {
    let t = if value < 0 { arg_type::NEG_INT } else { arg_type::INT };
    let magnitude = value.unsigned_abs().min(u32::from(u16::MAX)) as u16;
    let [lo, hi] = magnitude.to_le_bytes();
    // Three argument bytes always fit.
    let _ = packet::encode(command, &[t, lo, hi], out);
}

/// Appends the packet of `command` without argument.
pub fn encode_bare(command: u8, out: &mut Vec<u8>) {
    let _ = packet::encode(command, &[], out);
}

/// A client command, typed; device units as ARCOS takes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command<'a> {
    /// PULSE or SYNC0 (command 0).
    Pulse,
    /// OPEN or SYNC1 (command 1).
    Open,
    /// CLOSE or SYNC2 (command 2).
    Close,
    /// ENABLE: motors on or off.
    Enable(bool),
    /// SETO: odometry back to the origin.
    SetOrigin,
    /// VEL: translational velocity, mm/s.
    Vel(i32),
    /// RVEL (or ROTATE): rotational velocity, deg/s, counter-clockwise positive.
    RotVel(i32),
    /// VEL2: wheel velocities in `Vel2Divisor` units.
    Vel2 {
        /// Left wheel.
        left: i8,
        /// Right wheel.
        right: i8,
    },
    /// SETV: maximum translational velocity, mm/s.
    SetMaxVel(i32),
    /// SETRV: maximum rotational velocity, deg/s.
    SetMaxRotVel(i32),
    /// SETA: translational acceleration (positive) or deceleration (negative), mm/s².
    SetAccel(i32),
    /// SETRA: rotational acceleration (positive) or deceleration (negative), deg/s².
    SetRotAccel(i32),
    /// MOVE: translate this far (mm, negative backwards), then stop.
    Move(i32),
    /// HEAD: turn to this heading of the odometry frame, degrees.
    Head(i32),
    /// DHEAD: turn by this many degrees from the current heading.
    DeltaHead(i32),
    /// HOSTBAUD: switch the host serial line to a rate index (0 = 9600 .. 4 = 115200).
    HostBaud(i32),
    /// CONFIG: asks for a CONFIGpac.
    Config,
    /// STOP: decelerate to a stop.
    Stop,
    /// ESTOP: stop at once.
    EStop,
    /// Any other command, with its argument.
    Other {
        /// Command number.
        id: u8,
        /// Its argument.
        arg: Argument<'a>,
    },
}

impl<'a> Command<'a> {
    /// Decodes a command packet (one whose checksum was valid).
    pub fn decode(packet: Packet<'a>) -> Result<Self, CommandError> {
        let arg = decode_argument(packet)?;
        let int = || match arg {
            Argument::Int(v) => Ok(v),
            _ => Err(CommandError::ExpectedInt { command: packet.id, found: packet.data.first().copied() }),
        };
        Ok(match packet.id {
            // ARIA sends OPEN and CLOSE with an argument 1, p2os without; both mean the same.
            id::PULSE => Command::Pulse,
            id::OPEN => Command::Open,
            id::CLOSE => Command::Close,
            id::ENABLE => Command::Enable(int()? != 0),
            id::SETO => Command::SetOrigin,
            id::VEL => Command::Vel(int()?),
            id::RVEL | id::ROTATE => Command::RotVel(int()?),
            id::VEL2 => {
                // The 16-bit value carries two signed bytes: left high, right low.
                let bits = int()? as u16;
                Command::Vel2 { left: (bits >> 8) as u8 as i8, right: bits as u8 as i8 }
            }
            id::SETV => Command::SetMaxVel(int()?),
            id::SETRV => Command::SetMaxRotVel(int()?),
            id::SETA => Command::SetAccel(int()?),
            id::SETRA => Command::SetRotAccel(int()?),
            id::MOVE => Command::Move(int()?),
            id::HEAD => Command::Head(int()?),
            id::DHEAD => Command::DeltaHead(int()?),
            id::HOSTBAUD => Command::HostBaud(int()?),
            id::CONFIG => Command::Config,
            id::STOP => Command::Stop,
            id::ESTOP => Command::EStop,
            other => Command::Other { id: other, arg },
        })
    }

    /// The command number.
    pub fn id(&self) -> u8 {
        match self {
            Command::Pulse => id::PULSE,
            Command::Open => id::OPEN,
            Command::Close => id::CLOSE,
            Command::Enable(_) => id::ENABLE,
            Command::SetOrigin => id::SETO,
            Command::Vel(_) => id::VEL,
            Command::RotVel(_) => id::RVEL,
            Command::Vel2 { .. } => id::VEL2,
            Command::SetMaxVel(_) => id::SETV,
            Command::SetMaxRotVel(_) => id::SETRV,
            Command::SetAccel(_) => id::SETA,
            Command::SetRotAccel(_) => id::SETRA,
            Command::Move(_) => id::MOVE,
            Command::Head(_) => id::HEAD,
            Command::DeltaHead(_) => id::DHEAD,
            Command::HostBaud(_) => id::HOSTBAUD,
            Command::Config => id::CONFIG,
            Command::Stop => id::STOP,
            Command::EStop => id::ESTOP,
            Command::Other { id, .. } => *id,
        }
    }

    /// Appends the command's packet to `out`, encoded as ARIA does. Errors only for a string or
    /// raw argument too long for one packet.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), packet::EncodeError> {
        let id = self.id();
        match *self {
            Command::Pulse
            | Command::Open
            | Command::Close
            | Command::SetOrigin
            | Command::Config
            | Command::Stop
            | Command::EStop => encode_bare(id, out),
            Command::Enable(on) => encode_int(id, i32::from(on), out),
            Command::Vel(v)
            | Command::RotVel(v)
            | Command::SetMaxVel(v)
            | Command::SetMaxRotVel(v)
            | Command::SetAccel(v)
            | Command::SetRotAccel(v)
            | Command::Move(v)
            | Command::Head(v)
            | Command::DeltaHead(v)
            | Command::HostBaud(v) => encode_int(id, v, out),
            Command::Vel2 { left, right } => {
                // ARIA com2Bytes: ((high & 0xff) << 8) + (low & 0xff) as a 16-bit signed value.
                let bits = (u16::from(left as u8) << 8 | u16::from(right as u8)) as i16;
                encode_int(id, i32::from(bits), out)
            }
            Command::Other { arg, .. } => match arg {
                Argument::None => encode_bare(id, out),
                Argument::Int(v) => encode_int(id, v, out),
                Argument::Str(s) => {
                    if s.len() > packet::MAX_DATA_LEN - 2 {
                        return Err(packet::EncodeError::TooLong { id, len: s.len() + 2 });
                    }
                    let mut data = [0u8; packet::MAX_DATA_LEN];
                    data[0] = arg_type::STRING;
                    data[1] = s.len() as u8;
                    data[2..2 + s.len()].copy_from_slice(s);
                    packet::encode(id, &data[..2 + s.len()], out)?
                }
                Argument::Raw(bytes) => packet::encode(id, bytes, out)?,
            },
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wire(c: Command<'_>) -> Vec<u8> {
        let mut out = Vec::new();
        c.encode(&mut out).unwrap();
        out
    }

    fn decode(bytes: &[u8]) -> Command<'_> {
        let packet = Packet { id: bytes[3], data: &bytes[4..bytes.len() - 2] };
        Command::decode(packet).unwrap()
    }

    #[test]
    fn known_command_packets() {
        // The manual's example, and the sync packets ARIA's ArRobotPacketSender::com sends.
        assert_eq!(wire(Command::Vel(200)), [0xFA, 0xFB, 0x06, 0x0B, 0x3B, 0xC8, 0x00, 0xD3, 0x3B]);
        assert_eq!(wire(Command::Pulse), [0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00]);
        assert_eq!(wire(Command::Open), [0xFA, 0xFB, 0x03, 0x01, 0x00, 0x01]);
        assert_eq!(wire(Command::Close), [0xFA, 0xFB, 0x03, 0x02, 0x00, 0x02]);
        // ENABLE 1: 0x043B + 0x0100 = 0x053B.
        assert_eq!(wire(Command::Enable(true)), [0xFA, 0xFB, 0x06, 0x04, 0x3B, 0x01, 0x00, 0x05, 0x3B]);
        assert_eq!(wire(Command::Enable(false)), [0xFA, 0xFB, 0x06, 0x04, 0x3B, 0x00, 0x00, 0x04, 0x3B]);
        // RVEL -10: negative type 0x1B, magnitude 10; 0x151B + 0x0A00 = 0x1F1B.
        assert_eq!(wire(Command::RotVel(-10)), [0xFA, 0xFB, 0x06, 0x15, 0x1B, 0x0A, 0x00, 0x1F, 0x1B]);
        // VEL -300: magnitude 0x012C little-endian; 0x0B1B + 0x2C01 = 0x371C.
        assert_eq!(wire(Command::Vel(-300)), [0xFA, 0xFB, 0x06, 0x0B, 0x1B, 0x2C, 0x01, 0x37, 0x1C]);
        // CONFIG: 0x12 alone.
        assert_eq!(wire(Command::Config), [0xFA, 0xFB, 0x03, 0x12, 0x00, 0x12]);
    }

    #[test]
    fn vel2_packs_left_high_right_low_like_aria() {
        // ARIA com2Bytes(VEL2, -10, 10): 0xF60A as a short is -2550, sent as 0x1B, 0x09F6.
        let bytes = wire(Command::Vel2 { left: -10, right: 10 });
        assert_eq!(&bytes[3..7], &[0x20, 0x1B, 0xF6, 0x09]);
        assert_eq!(decode(&bytes), Command::Vel2 { left: -10, right: 10 });
        for (left, right) in [(127, -128), (-128, 0), (0, 0), (10, -10), (-1, -1)] {
            assert_eq!(decode(&wire(Command::Vel2 { left, right })), Command::Vel2 { left, right });
        }
    }

    #[test]
    fn arguments_decode_and_bad_ones_are_named() {
        assert_eq!(decode(&wire(Command::Vel(-300))), Command::Vel(-300));
        assert_eq!(decode(&wire(Command::RotVel(45))), Command::RotVel(45));
        // ARIA's OPEN with argument 1 is still OPEN.
        let mut open1 = Vec::new();
        encode_int(id::OPEN, 1, &mut open1);
        assert_eq!(decode(&open1), Command::Open);
        let err = Command::decode(Packet { id: id::VEL, data: &[] }).unwrap_err();
        assert!(err.to_string().contains("command 11 (VEL): byte 4"), "{err}");
        let err = Command::decode(Packet { id: id::VEL, data: &[0x3B, 0x01] }).unwrap_err();
        assert!(err.to_string().contains("needs 3 bytes from byte 4, the packet has 2"), "{err}");
        let err = Command::decode(Packet { id: id::ENABLE, data: &[0x2B, 0x01, b'x'] }).unwrap_err();
        assert!(err.to_string().contains("found 0x2B"), "{err}");
        let say = Command::Other { id: id::SAY, arg: Argument::Str(&[5, 20]) };
        assert_eq!(decode(&wire(say)), say);
        assert_eq!(
            decode_argument(Packet { id: 3, data: &[0x2B, 5, 1] }),
            Err(CommandError::Truncated { command: 3, needed: 7, len: 3 })
        );
    }
}
