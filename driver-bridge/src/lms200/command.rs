//! The requests the driver sends and the replies it reads, with their byte layouts.
//!
//! Layouts follow the LMS2xx telegram listing as implemented by sicktoolbox (`SickLMS2xx.cc`:
//! `_setSessionBaud`, `_switchSickOperatingMode`, `_getSickStatus`, `_getSickType`,
//! `SetSickVariant`, `_getSickConfig`, `_setSickConfig`, `_parseSickConfigProfile`) and Player's
//! `sicklms200.cc` (`SetLaserSpeed`, `RequestLaserStopStream`, `RequestLaserData`,
//! `SetLaserMode`, `SetLaserRes`, `SetLaserConfig`). "Data" below is the payload after the
//! command byte and, in replies, before the status byte.
//!
//! | request | data | reply | reply data |
//! |---|---|---|---|
//! | `0x20` operating mode | mode, (installation: 8-byte password) | `0xA0` | `0x00` accepted, else refused |
//! | `0x31` status | - | `0xB1` | 152 bytes, see [`StatusReply`] |
//! | `0x32` errors | - | `0xB2` | pairs of error type and number |
//! | `0x3A` type | - | `0xBA` | ASCII type string, e.g. `LMS200;30106` |
//! | `0x3B` variant | angle (u16 deg), resolution (u16, 1/100 deg) | `0xBB` | `0x01` accepted, angle, resolution |
//! | `0x74` read configuration | - | `0xF4` | 34-byte [`Config`] |
//! | `0x77` write configuration | 34-byte [`Config`] | `0xF7` | `0x01` accepted, 34-byte [`Config`] |
//!
//! Operating modes used here: `0x00` installation (needed before `0x77`), `0x24` continuous
//! output of all values, `0x25` values on request only (stops continuous output), and the rate
//! changes `0x40` 38400, `0x41` 19200, `0x42` 9600, `0x48` 500000 baud (the reply comes at the
//! old rate, then the scanner switches).

use core::fmt;

use super::units::Units;

/// Command byte of a reply to `request`: the request's plus `0x80`.
pub const fn reply_command(request: u8) -> u8 {
    request.wrapping_add(0x80)
}

/// Reply the scanner sends to a command it does not know (Player's `sicklms200` treats it as
/// "request denied").
pub const UNKNOWN_COMMAND_REPLY: u8 = 0x92;

/// What a driver looks for in the type string (`0x3A`) to know it talks to the mmae emulator.
pub const EMULATOR_MARK: &str = "(mmae emulator)";

/// The password of installation mode (sicktoolbox `DEFAULT_SICK_LMS_2XX_SICK_PASSWORD`).
pub const INSTALLATION_PASSWORD: [u8; 8] = *b"SICK_LMS";

/// Data bytes of a status reply (`0xB1`) as the emulator sends it; sicktoolbox reads fields up
/// to payload byte 152.
pub const STATUS_DATA_LEN: usize = 152;

/// Bytes of the configuration block of `0x74`/`0x77` (blocks A to A4).
pub const CONFIG_LEN: usize = 34;

/// The measuring modes of configuration block D (and status byte 101), after sicktoolbox's
/// `sick_lms_2xx_measuring_mode_t`. The mode decides how many bits of a value word are range:
/// 13 in the 8 m modes, 14 in the 16 m modes, 15 in the 32 m modes, all 16 in the immediate
/// mode, and the reflectivity mode sends no ranges at all. The driver decodes 13-bit ranges, so
/// it uses (and sets) [`STANDARD`](measuring_mode::STANDARD) only.
pub mod measuring_mode {
    /// 8 m / 80 m, fields A, B and dazzle: the factory setting and the mode the driver uses.
    pub const STANDARD: u8 = 0x00;

    /// What the mode byte means, for messages.
    pub fn describe(mode: u8) -> &'static str {
        match mode {
            0x00 => "8 m / 80 m, fields A, B and dazzle",
            0x01 => "8 m / 80 m, reflector bits in 8 levels",
            0x02 => "8 m / 80 m, fields A, B and C",
            0x03 => "16 m / 160 m, reflector bits in 4 levels",
            0x04 => "16 m / 160 m, fields A and B",
            0x05 => "32 m / 320 m, reflector bits in 2 levels",
            0x06 => "32 m / 320 m, field A",
            0x0F => "32 m / 320 m, immediate",
            0x3F => "reflectivity values, no ranges",
            _ => "not a mode of the LMS2xx telegram listing",
        }
    }
}

/// A serial line rate the LMS200 supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BaudRate {
    /// 9600 baud: the rate after power-on.
    B9600,
    /// 19200 baud.
    B19200,
    /// 38400 baud: 181 values at about 10 Hz.
    B38400,
    /// 500000 baud, RS-422 only.
    B500k,
}

impl BaudRate {
    /// Every rate, in the order the driver probes them.
    pub const ALL: [BaudRate; 4] = [BaudRate::B9600, BaudRate::B19200, BaudRate::B38400, BaudRate::B500k];

    /// Bits per second.
    pub const fn bits_per_second(self) -> u32 {
        match self {
            BaudRate::B9600 => 9600,
            BaudRate::B19200 => 19200,
            BaudRate::B38400 => 38400,
            BaudRate::B500k => 500_000,
        }
    }

    /// The rate of `bits_per_second`, if the LMS200 has it.
    pub fn from_bits_per_second(bits_per_second: u32) -> Option<BaudRate> {
        BaudRate::ALL.into_iter().find(|b| b.bits_per_second() == bits_per_second)
    }

    /// The operating-mode byte of `0x20` that switches to this rate.
    pub const fn mode_byte(self) -> u8 {
        match self {
            BaudRate::B38400 => 0x40,
            BaudRate::B19200 => 0x41,
            BaudRate::B9600 => 0x42,
            BaudRate::B500k => 0x48,
        }
    }

    /// The rate a `0x20` mode byte switches to.
    pub fn from_mode_byte(byte: u8) -> Option<BaudRate> {
        BaudRate::ALL.into_iter().find(|b| b.mode_byte() == byte)
    }

    /// Seconds the line needs for `bytes` bytes at this rate (8N1: 10 bits a byte).
    pub fn line_time_s(self, bytes: usize) -> f64 {
        bytes as f64 * 10.0 / f64::from(self.bits_per_second())
    }
}

impl fmt::Display for BaudRate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} baud", self.bits_per_second())
    }
}

/// An operating mode selected with `0x20`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatingMode {
    /// Installation mode (`0x00`), entered with the password; configuration may be written.
    Installation {
        /// The 8-byte password, normally [`INSTALLATION_PASSWORD`].
        password: [u8; 8],
    },
    /// Continuous output of all measured values (`0x24`): a `0xB0` telegram per scan.
    ContinuousAll,
    /// Measured values on request only (`0x25`); ends continuous output.
    OnRequest,
    /// Change of the line rate.
    Baud(BaudRate),
}

impl OperatingMode {
    /// Installation mode with the standard password.
    pub const INSTALLATION: OperatingMode = OperatingMode::Installation { password: INSTALLATION_PASSWORD };

    /// The mode byte.
    pub const fn byte(self) -> u8 {
        match self {
            OperatingMode::Installation { .. } => 0x00,
            OperatingMode::ContinuousAll => 0x24,
            OperatingMode::OnRequest => 0x25,
            OperatingMode::Baud(baud) => baud.mode_byte(),
        }
    }
}

/// A request from the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// `0x20`: select an operating mode or line rate.
    SwitchMode(OperatingMode),
    /// `0x31`: the sensor status.
    Status,
    /// `0x32`: the error list.
    Errors,
    /// `0x3A`: the type string.
    Type,
    /// `0x3B`: the scan angle and angular resolution.
    Variant {
        /// Scan angle, degrees (100 or 180).
        angle_deg: u16,
        /// Angular resolution, hundredths of a degree (25, 50 or 100).
        resolution_cdeg: u16,
    },
    /// `0x74`: read the configuration.
    ReadConfig,
    /// `0x77`: write the configuration (installation mode only).
    WriteConfig(Config),
}

impl Request {
    /// 180 degrees at 1 degree: the 181-beam scan the system uses.
    pub const VARIANT_180_1: Request = Request::Variant { angle_deg: 180, resolution_cdeg: 100 };

    /// The command byte.
    pub const fn command(&self) -> u8 {
        match self {
            Request::SwitchMode(_) => 0x20,
            Request::Status => 0x31,
            Request::Errors => 0x32,
            Request::Type => 0x3A,
            Request::Variant { .. } => 0x3B,
            Request::ReadConfig => 0x74,
            Request::WriteConfig(_) => 0x77,
        }
    }

    /// The command byte of the reply.
    pub const fn reply_command(&self) -> u8 {
        reply_command(self.command())
    }

    /// Command and data, as the telegram carries them.
    pub fn payload(&self) -> Vec<u8> {
        let mut p = vec![self.command()];
        match self {
            Request::SwitchMode(mode) => {
                p.push(mode.byte());
                if let OperatingMode::Installation { password } = mode {
                    p.extend_from_slice(password);
                }
            }
            Request::Variant { angle_deg, resolution_cdeg } => {
                p.extend_from_slice(&angle_deg.to_le_bytes());
                p.extend_from_slice(&resolution_cdeg.to_le_bytes());
            }
            Request::WriteConfig(config) => p.extend_from_slice(&config.0),
            Request::Status | Request::Errors | Request::Type | Request::ReadConfig => {}
        }
        p
    }

    /// The request a payload from the host holds (the emulator's side).
    pub fn decode(payload: &[u8]) -> Result<Request, RequestError> {
        let (&command, data) = payload.split_first().ok_or(RequestError::Empty)?;
        let need = |needed: usize, field: &'static str| {
            if data.len() < needed {
                Err(RequestError::TooShort { command, field, needed, found: data.len() })
            } else {
                Ok(())
            }
        };
        Ok(match command {
            0x20 => {
                need(1, "operating mode")?;
                let mode = match data[0] {
                    0x00 => {
                        need(9, "installation password")?;
                        let mut password = [0u8; 8];
                        password.copy_from_slice(&data[1..9]);
                        OperatingMode::Installation { password }
                    }
                    0x24 => OperatingMode::ContinuousAll,
                    0x25 => OperatingMode::OnRequest,
                    byte => OperatingMode::Baud(
                        BaudRate::from_mode_byte(byte).ok_or(RequestError::UnknownMode { mode: byte })?,
                    ),
                };
                Request::SwitchMode(mode)
            }
            0x31 => Request::Status,
            0x32 => Request::Errors,
            0x3A => Request::Type,
            0x3B => {
                need(4, "angle and resolution")?;
                Request::Variant {
                    angle_deg: u16::from_le_bytes([data[0], data[1]]),
                    resolution_cdeg: u16::from_le_bytes([data[2], data[3]]),
                }
            }
            0x74 => Request::ReadConfig,
            0x77 => {
                need(CONFIG_LEN, "configuration")?;
                let mut config = [0u8; CONFIG_LEN];
                config.copy_from_slice(&data[..CONFIG_LEN]);
                Request::WriteConfig(Config(config))
            }
            command => return Err(RequestError::UnknownCommand { command }),
        })
    }
}

impl fmt::Display for Request {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Request::SwitchMode(OperatingMode::Baud(baud)) => {
                write!(f, "switch to {baud} (0x20 {:#04x})", baud.mode_byte())
            }
            Request::SwitchMode(OperatingMode::Installation { .. }) => f.write_str("installation mode (0x20 0x00)"),
            Request::SwitchMode(OperatingMode::ContinuousAll) => f.write_str("continuous output (0x20 0x24)"),
            Request::SwitchMode(OperatingMode::OnRequest) => f.write_str("stop continuous output (0x20 0x25)"),
            Request::Status => f.write_str("status request (0x31)"),
            Request::Errors => f.write_str("error request (0x32)"),
            Request::Type => f.write_str("type request (0x3A)"),
            Request::Variant { angle_deg, resolution_cdeg } => {
                write!(f, "variant {angle_deg} deg / {:.2} deg (0x3B)", f32::from(*resolution_cdeg) / 100.0)
            }
            Request::ReadConfig => f.write_str("configuration request (0x74)"),
            Request::WriteConfig(config) => write!(f, "configuration with units {:?} (0x77)", config.units()),
        }
    }
}

/// A request payload the emulator cannot take, naming the byte or field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// No command byte.
    #[error("request payload is empty")]
    Empty,
    /// A command this module does not know.
    #[error("unknown command byte {command:#04x}")]
    UnknownCommand {
        /// The command byte.
        command: u8,
    },
    /// A `0x20` mode byte this module does not know.
    #[error("unknown operating mode byte {mode:#04x} in 0x20")]
    UnknownMode {
        /// The mode byte.
        mode: u8,
    },
    /// The data is shorter than the field needs.
    #[error("request {command:#04x}: {field} needs {needed} data bytes, found {found}")]
    TooShort {
        /// The command byte.
        command: u8,
        /// The field that is cut short.
        field: &'static str,
        /// Data bytes needed.
        needed: usize,
        /// Data bytes found.
        found: usize,
    },
}

/// A reply from the scanner that cannot be read, naming the byte or field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// The payload has no status byte.
    #[error("reply {command:#04x} has no status byte (payload of {len} bytes)")]
    NoStatus {
        /// The command byte.
        command: u8,
        /// Payload length.
        len: usize,
    },
    /// The data is shorter than the field needs.
    #[error("reply {command:#04x}: {field} needs {needed} data bytes, found {found}")]
    TooShort {
        /// The command byte.
        command: u8,
        /// The field that is cut short.
        field: &'static str,
        /// Data bytes needed.
        needed: usize,
        /// Data bytes found.
        found: usize,
    },
    /// A units byte other than `0x00` (cm) and `0x01` (mm).
    #[error("reply {command:#04x}: units byte at data offset {offset} is {byte:#04x}, expected 0x00 (cm) or 0x01 (mm)")]
    UnknownUnits {
        /// The command byte.
        command: u8,
        /// Offset of the byte in the data.
        offset: usize,
        /// The byte.
        byte: u8,
    },
}

/// A reply telegram split into its parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply<'a> {
    /// The command byte (request + 0x80).
    pub command: u8,
    /// The data between command and status.
    pub data: &'a [u8],
    /// The status byte.
    pub status: u8,
}

impl<'a> Reply<'a> {
    /// Splits a payload from the scanner.
    pub fn split(payload: &'a [u8]) -> Result<Reply<'a>, ReplyError> {
        match payload {
            [command, data @ .., status] => Ok(Reply { command: *command, data, status: *status }),
            _ => Err(ReplyError::NoStatus { command: payload.first().copied().unwrap_or(0), len: payload.len() }),
        }
    }

    fn need(&self, needed: usize, field: &'static str) -> Result<(), ReplyError> {
        if self.data.len() < needed {
            Err(ReplyError::TooShort { command: self.command, field, needed, found: self.data.len() })
        } else {
            Ok(())
        }
    }

    /// `0xA0`: whether the mode switch was accepted (first data byte `0x00`).
    pub fn mode_accepted(&self) -> Result<bool, ReplyError> {
        self.need(1, "mode switch result")?;
        Ok(self.data[0] == 0x00)
    }

    /// `0xBA`: the type string, without trailing NULs or spaces.
    pub fn type_string(&self) -> String {
        String::from_utf8_lossy(self.data).trim_end_matches(['\0', ' ']).to_owned()
    }

    /// `0xB1`: the status fields the driver uses.
    pub fn status_reply(&self) -> Result<StatusReply, ReplyError> {
        self.need(StatusReply::MIN_DATA_LEN, "status block")?;
        let d = self.data;
        let units_byte = d[StatusReply::UNITS];
        let units = Units::from_config_byte(units_byte).ok_or(ReplyError::UnknownUnits {
            command: self.command,
            offset: StatusReply::UNITS,
            byte: units_byte,
        })?;
        Ok(StatusReply {
            software_version: String::from_utf8_lossy(&d[StatusReply::SOFTWARE_VERSION])
                .trim_end_matches(['\0', ' '])
                .to_owned(),
            operating_mode: d[StatusReply::OPERATING_MODE],
            device_error: d[StatusReply::DEVICE_STATUS] != 0,
            measuring_mode: d[StatusReply::MEASURING_MODE],
            angle_deg: u16::from_le_bytes([d[StatusReply::ANGLE], d[StatusReply::ANGLE + 1]]),
            resolution_cdeg: u16::from_le_bytes([d[StatusReply::RESOLUTION], d[StatusReply::RESOLUTION + 1]]),
            units,
        })
    }

    /// `0xBB`: the variant reply.
    pub fn variant_reply(&self) -> Result<VariantReply, ReplyError> {
        self.need(5, "variant result, angle and resolution")?;
        let d = self.data;
        Ok(VariantReply {
            accepted: d[0] == 0x01,
            angle_deg: u16::from_le_bytes([d[1], d[2]]),
            resolution_cdeg: u16::from_le_bytes([d[3], d[4]]),
        })
    }

    /// `0xF4`: the configuration.
    pub fn config(&self) -> Result<Config, ReplyError> {
        self.need(CONFIG_LEN, "configuration")?;
        let mut c = [0u8; CONFIG_LEN];
        c.copy_from_slice(&self.data[..CONFIG_LEN]);
        Ok(Config(c))
    }

    /// `0xF7`: whether the configuration was written, and the configuration now in force.
    pub fn config_written(&self) -> Result<(bool, Config), ReplyError> {
        self.need(1 + CONFIG_LEN, "configuration result and configuration")?;
        let mut c = [0u8; CONFIG_LEN];
        c.copy_from_slice(&self.data[1..1 + CONFIG_LEN]);
        Ok((self.data[0] == 0x01, Config(c)))
    }
}

/// The fields of a status reply (`0xB1`) the driver reads.
///
/// Offsets are into the reply data (sicktoolbox's `_getSickStatus` payload offsets minus the
/// command byte).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusReply {
    /// The system software version (7 ASCII characters).
    pub software_version: String,
    /// The operating mode (the `0x20` mode byte).
    pub operating_mode: u8,
    /// The device reports an error.
    pub device_error: bool,
    /// The measuring mode (`0x00`: 8 m/80 m with fields A, B and dazzle).
    pub measuring_mode: u8,
    /// Scan angle, degrees.
    pub angle_deg: u16,
    /// Angular resolution, hundredths of a degree.
    pub resolution_cdeg: u16,
    /// Unit of the range values.
    pub units: Units,
}

impl StatusReply {
    /// Software version, 7 bytes.
    pub const SOFTWARE_VERSION: core::ops::Range<usize> = 0..7;
    /// Operating mode.
    pub const OPERATING_MODE: usize = 7;
    /// Device status: 0 is OK.
    pub const DEVICE_STATUS: usize = 8;
    /// Variant type.
    pub const VARIANT: usize = 17;
    /// Measuring mode.
    pub const MEASURING_MODE: usize = 101;
    /// Scan angle, u16 little-endian.
    pub const ANGLE: usize = 106;
    /// Angular resolution, u16 little-endian.
    pub const RESOLUTION: usize = 108;
    /// Scanner address.
    pub const ADDRESS: usize = 119;
    /// Units byte.
    pub const UNITS: usize = 121;
    /// Laser switched on.
    pub const LASER_ON: usize = 122;
    /// Data bytes up to the last field read.
    pub const MIN_DATA_LEN: usize = Self::LASER_ON + 1;
}

/// The reply to a variant request (`0xBB`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VariantReply {
    /// The scanner took the new variant.
    pub accepted: bool,
    /// Scan angle now in force, degrees.
    pub angle_deg: u16,
    /// Angular resolution now in force, hundredths of a degree.
    pub resolution_cdeg: u16,
}

/// The configuration block of `0x74`/`0x77`: blocks A (blanking, u16) to A4, 34 bytes, laid out
/// as sicktoolbox's `_parseSickConfigProfile` reads them. Only the units are changed by the
/// driver; everything else is written back as read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config(pub [u8; CONFIG_LEN]);

impl Config {
    /// Offset of block D, the measuring mode.
    pub const MEASURING_MODE: usize = 5;
    /// Offset of block E, the units.
    pub const UNITS: usize = 6;

    /// The factory configuration the emulator starts with: measuring mode `0x00` (8 m/80 m,
    /// fields A, B, dazzle), millimetres, everything else zero.
    pub fn emulator_default() -> Config {
        let mut c = [0u8; CONFIG_LEN];
        c[Self::UNITS] = Units::Mm.config_byte();
        Config(c)
    }

    /// The units, `None` for a byte that is neither cm nor mm.
    pub fn units(&self) -> Option<Units> {
        Units::from_config_byte(self.0[Self::UNITS])
    }

    /// The same configuration with other units.
    pub fn with_units(mut self, units: Units) -> Config {
        self.0[Self::UNITS] = units.config_byte();
        self
    }

    /// The measuring mode byte.
    pub fn measuring_mode(&self) -> u8 {
        self.0[Self::MEASURING_MODE]
    }

    /// The same configuration with another measuring mode.
    pub fn with_measuring_mode(mut self, mode: u8) -> Config {
        self.0[Self::MEASURING_MODE] = mode;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lms200::telegram::{ADDRESS_TO_SCANNER, encode_telegram};

    fn wire(request: Request) -> Vec<u8> {
        let mut out = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut out).unwrap();
        out
    }

    #[test]
    fn request_bytes_match_the_references() {
        assert_eq!(
            wire(Request::SwitchMode(OperatingMode::ContinuousAll)),
            [0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08]
        );
        assert_eq!(wire(Request::Status), [0x02, 0x00, 0x01, 0x00, 0x31, 0x15, 0x12]);
        assert_eq!(Request::VARIANT_180_1.payload(), [0x3B, 0xB4, 0x00, 0x64, 0x00]);
        let install = Request::SwitchMode(OperatingMode::INSTALLATION).payload();
        assert_eq!(install, b"\x20\x00SICK_LMS");
        assert_eq!(Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)).payload(), [0x20, 0x40]);
        assert_eq!(Request::SwitchMode(OperatingMode::Baud(BaudRate::B500k)).payload(), [0x20, 0x48]);
        assert_eq!(Request::Status.reply_command(), 0xB1);
    }

    #[test]
    fn requests_round_trip_through_decode() {
        let config = Config::emulator_default().with_units(Units::Cm);
        let all = [
            Request::SwitchMode(OperatingMode::INSTALLATION),
            Request::SwitchMode(OperatingMode::ContinuousAll),
            Request::SwitchMode(OperatingMode::OnRequest),
            Request::SwitchMode(OperatingMode::Baud(BaudRate::B19200)),
            Request::Status,
            Request::Errors,
            Request::Type,
            Request::VARIANT_180_1,
            Request::ReadConfig,
            Request::WriteConfig(config),
        ];
        for request in all {
            assert_eq!(Request::decode(&request.payload()), Ok(request), "{request}");
        }
        assert_eq!(Request::decode(&[0x99]), Err(RequestError::UnknownCommand { command: 0x99 }));
        assert_eq!(Request::decode(&[0x20, 0x77]), Err(RequestError::UnknownMode { mode: 0x77 }));
        assert!(matches!(Request::decode(&[0x3B, 1]), Err(RequestError::TooShort { command: 0x3B, .. })));
        assert_eq!(Request::decode(&[]), Err(RequestError::Empty));
    }

    #[test]
    fn baud_rates() {
        for baud in BaudRate::ALL {
            assert_eq!(BaudRate::from_mode_byte(baud.mode_byte()), Some(baud));
            assert_eq!(BaudRate::from_bits_per_second(baud.bits_per_second()), Some(baud));
        }
        assert_eq!(BaudRate::from_bits_per_second(57600), None);
        assert!((BaudRate::B38400.line_time_s(372) - 0.096875).abs() < 1e-9);
    }

    #[test]
    fn replies_name_short_fields() {
        let reply = Reply::split(&[0xB1, 0x00, 0x10]).unwrap();
        assert_eq!(reply.data, [0x00]);
        assert_eq!(reply.status, 0x10);
        let err = reply.status_reply().unwrap_err();
        assert!(err.to_string().contains("status block"), "{err}");
        assert!(Reply::split(&[0xA0]).is_err());
        let variant = Reply::split(&[0xBB, 0x01, 0xB4, 0x00, 0x64, 0x00, 0x10]).unwrap().variant_reply().unwrap();
        assert_eq!(variant, VariantReply { accepted: true, angle_deg: 180, resolution_cdeg: 100 });
        assert_eq!(Reply::split(b"\xBALMS200;30106\0\0\x10").unwrap().type_string(), "LMS200;30106");
    }
}
