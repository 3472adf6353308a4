//! Scan telegrams (`0xB0`): decoding into metres with flagged invalid beams, and encoding for
//! the emulator.
//!
//! Payload of a `0xB0` telegram (sicktoolbox `_parseSickScanProfileB0`, Player's
//! `ReadLaserData`):
//!
//! | bytes | content |
//! |---|---|
//! | 1 | command `0xB0` |
//! | 2 | count word, little-endian: bits 0-9 number of values, bits 11-12 partial scan index (0.25 degree interlacing), bits 14-15 units (`00` cm, `01` mm) |
//! | 2 per value | value word, little-endian: bits 0-12 range in the units, bits 13-15 field flags (measuring mode 0: fields A, B, dazzle) |
//! | 0 or 1 | real-time scan index, when enabled in the availability setting |
//! | 1 | status |
//!
//! Range values 8183 to 8191 are not ranges but codes (LMS2xx telegram listing, p. 124, as
//! sicktoolbox_wrapper's `sicklms` maps them): 8183 measured value beyond the maximum (no
//! object within range), 8186 error reading channel 1, 8187 signal-to-noise ratio too small,
//! 8189 operation overflow, 8190 dazzled, 8191 measured value not valid; 8184, 8185 and 8188 are
//! not listed and are treated as not valid. Beyond range becomes `f32::INFINITY`, every other
//! code NaN, as [`LaserScan`] defines invalid beams.

use mmae_ipc::{LaserScan, scan_flags};

use super::telegram::{ADDRESS_FROM_SCANNER, encode_telegram, telegram_len};
use super::units::Units;

/// Command byte of a scan telegram.
pub const SCAN_COMMAND: u8 = 0xB0;
/// Values in a scan at 180 degrees and 1 degree.
pub const BEAMS: usize = LaserScan::BEAMS;
/// Bits of a value word that hold the range (measuring mode 0).
pub const VALUE_MASK: u16 = 0x1FFF;
/// Bits of the count word that hold the number of values.
pub const COUNT_MASK: u16 = 0x03FF;
/// Smallest value that is a code, not a range.
pub const FIRST_CODE: u16 = 8183;
/// Payload bytes of a 181-value scan without real-time index.
pub const SCAN_PAYLOAD_LEN: usize = 1 + 2 + 2 * BEAMS + 1;
/// Bytes on the wire of a 181-value scan telegram: 372.
pub const SCAN_TELEGRAM_LEN: usize = telegram_len(SCAN_PAYLOAD_LEN);

/// A value of 8183 or more: why there is no range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Code {
    /// 8183: measured value beyond the maximum; nothing within range.
    BeyondRange,
    /// 8186: error reading channel 1.
    ChannelError,
    /// 8187: signal-to-noise ratio too small.
    LowSignalToNoise,
    /// 8189: operation overflow.
    Overflow,
    /// 8190: dazzled.
    Dazzled,
    /// 8191: measured value not valid.
    NotValid,
    /// 8184, 8185, 8188: not listed; treated as not valid.
    Unlisted(u16),
}

impl Code {
    /// The code of a 13-bit value, `None` for a range.
    pub const fn of(value: u16) -> Option<Code> {
        Some(match value {
            0..FIRST_CODE => return None,
            8183 => Code::BeyondRange,
            8186 => Code::ChannelError,
            8187 => Code::LowSignalToNoise,
            8189 => Code::Overflow,
            8190 => Code::Dazzled,
            8191 => Code::NotValid,
            other => Code::Unlisted(other),
        })
    }

    /// The value on the wire.
    pub const fn value(self) -> u16 {
        match self {
            Code::BeyondRange => 8183,
            Code::ChannelError => 8186,
            Code::LowSignalToNoise => 8187,
            Code::Overflow => 8189,
            Code::Dazzled => 8190,
            Code::NotValid => 8191,
            Code::Unlisted(value) => value,
        }
    }

    /// The range a [`LaserScan`] carries for it: INFINITY beyond range, NaN otherwise.
    pub const fn range_m(self) -> f32 {
        match self {
            Code::BeyondRange => f32::INFINITY,
            _ => f32::NAN,
        }
    }
}

/// A scan telegram that cannot be decoded, naming the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ScanError {
    /// Not a `0xB0` telegram.
    #[error("telegram command {command:#04x} is not a scan (0xb0)")]
    NotAScan {
        /// The command byte.
        command: u8,
    },
    /// Too short for the count word and the status.
    #[error("scan payload of {len} bytes is too short for command, count word and status")]
    TooShort {
        /// Payload length.
        len: usize,
    },
    /// The count word's number of values is not 181.
    #[error("scan count word {word:#06x} gives {count} values; expected 181 (180 degrees at 1 degree)")]
    Count {
        /// The count word.
        word: u16,
        /// Values it announces.
        count: u16,
    },
    /// The count word's unit bits are `10` or `11`.
    #[error("scan count word {word:#06x} has unit bits {bits:#04b}; expected 00 (cm) or 01 (mm)")]
    UnitBits {
        /// The count word.
        word: u16,
        /// Bits 14-15.
        bits: u8,
    },
    /// The payload length does not fit the count.
    #[error("scan payload is {len} bytes; 181 values need {expected} (or one more with a real-time index)")]
    Length {
        /// Payload length.
        len: usize,
        /// Length without real-time index.
        expected: usize,
    },
}

/// A decoded scan telegram: raw values in device units.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scan {
    /// Unit of the values (from the count word).
    pub units: Units,
    /// Partial scan index (count word bits 11-12); 0 at 1 degree resolution.
    pub partial_scan_index: u8,
    /// The value words; [`value`](Self::value) masks off the field flags.
    pub words: [u16; BEAMS],
    /// Real-time scan index, when the scanner sends one.
    pub real_time_index: Option<u8>,
    /// The status byte.
    pub status: u8,
}

impl Scan {
    /// Decodes a whole `0xB0` payload (command to status).
    pub fn decode(payload: &[u8]) -> Result<Scan, ScanError> {
        let Some(&command) = payload.first() else { return Err(ScanError::TooShort { len: 0 }) };
        if command != SCAN_COMMAND {
            return Err(ScanError::NotAScan { command });
        }
        if payload.len() < 4 {
            return Err(ScanError::TooShort { len: payload.len() });
        }
        let word = u16::from_le_bytes([payload[1], payload[2]]);
        let count = word & COUNT_MASK;
        if usize::from(count) != BEAMS {
            return Err(ScanError::Count { word, count });
        }
        let units = match word >> 14 {
            0 => Units::Cm,
            1 => Units::Mm,
            bits => return Err(ScanError::UnitBits { word, bits: bits as u8 }),
        };
        let real_time_index = match payload.len() {
            SCAN_PAYLOAD_LEN => None,
            len if len == SCAN_PAYLOAD_LEN + 1 => Some(payload[SCAN_PAYLOAD_LEN - 1]),
            len => return Err(ScanError::Length { len, expected: SCAN_PAYLOAD_LEN }),
        };
        let mut words = [0u16; BEAMS];
        for (i, w) in words.iter_mut().enumerate() {
            *w = u16::from_le_bytes([payload[3 + 2 * i], payload[4 + 2 * i]]);
        }
        Ok(Scan {
            units,
            partial_scan_index: ((word >> 11) & 0x3) as u8,
            words,
            real_time_index,
            status: payload[payload.len() - 1],
        })
    }

    /// The 13-bit value of beam `i` (field flags masked off).
    pub fn value(&self, i: usize) -> u16 {
        self.words[i] & VALUE_MASK
    }

    /// Beam `i` in metres; INFINITY beyond range, NaN for the other codes.
    pub fn range_m(&self, i: usize) -> f32 {
        let value = self.value(i);
        match Code::of(value) {
            Some(code) => code.range_m(),
            None => f32::from(value) * self.units.metres_per_count(),
        }
    }

    /// Every beam in metres.
    pub fn ranges_m(&self) -> [f32; BEAMS] {
        core::array::from_fn(|i| self.range_m(i))
    }

    /// The scan as a [`LaserScan`]: the LMS200's geometry, `range_max_m` of its units, invalid
    /// beams counted, `flags` added to the invalid-beam flag.
    pub fn to_laser_scan(&self, stamp_ns: u64, seq: u64, flags: u32) -> LaserScan {
        let mut scan = LaserScan::new_lms200(stamp_ns, seq);
        scan.range_max_m = self.units.range_max_m();
        scan.ranges_m = self.ranges_m();
        scan.flags = flags & !scan_flags::INVALID_BEAMS_PRESENT;
        scan.recount_invalid();
        scan
    }
}

/// The value the scanner sends for a range in metres: INFINITY and ranges at or past 8183
/// counts become 8183 (beyond range), NaN and negative ranges 8191 (not valid), others are
/// rounded to the nearest count.
pub fn device_value(range_m: f32, units: Units) -> u16 {
    if range_m.is_nan() || range_m < 0.0 {
        return Code::NotValid.value();
    }
    let counts = (range_m / units.metres_per_count()).round();
    if counts >= f32::from(FIRST_CODE) { Code::BeyondRange.value() } else { counts as u16 }
}

/// The payload of a scan telegram for `ranges_m` (metres, beam 0 first).
pub fn scan_payload(ranges_m: &[f32; BEAMS], units: Units, status: u8) -> [u8; SCAN_PAYLOAD_LEN] {
    let mut p = [0u8; SCAN_PAYLOAD_LEN];
    p[0] = SCAN_COMMAND;
    let word = BEAMS as u16 | units.count_word_bits();
    p[1..3].copy_from_slice(&word.to_le_bytes());
    for (i, &r) in ranges_m.iter().enumerate() {
        p[3 + 2 * i..5 + 2 * i].copy_from_slice(&device_value(r, units).to_le_bytes());
    }
    p[SCAN_PAYLOAD_LEN - 1] = status;
    p
}

/// Writes the whole scan telegram for `ranges_m` to `out`.
pub fn encode_scan(ranges_m: &[f32; BEAMS], units: Units, status: u8, out: &mut Vec<u8>) {
    // The payload is SCAN_PAYLOAD_LEN bytes, well within the limit.
    let _ = encode_telegram(ADDRESS_FROM_SCANNER, &scan_payload(ranges_m, units, status), out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_a_hand_built_scan() {
        let mut payload = vec![0xB0, 181, 0x40]; // 181 values, mm
        for i in 0..BEAMS as u16 {
            let word: u16 = match i {
                0 => 8183,
                1 => 8190,
                2 => 8191 | 0x2000, // field A flag set on an invalid value
                3 => 1234 | 0x4000, // field B flag on a range
                _ => 1000 + i,
            };
            payload.extend_from_slice(&word.to_le_bytes());
        }
        payload.push(0x10);
        let scan = Scan::decode(&payload).unwrap();
        assert_eq!(scan.units, Units::Mm);
        assert_eq!(scan.status, 0x10);
        assert_eq!(scan.real_time_index, None);
        assert_eq!(scan.range_m(0), f32::INFINITY);
        assert!(scan.range_m(1).is_nan() && scan.range_m(2).is_nan());
        assert!((scan.range_m(3) - 1.234).abs() < 1e-6);
        assert!((scan.range_m(180) - 1.180).abs() < 1e-6);
        let laser = scan.to_laser_scan(5, 6, scan_flags::FROM_EMULATOR);
        assert_eq!(laser.invalid_beams, 3);
        assert_eq!(laser.flags, scan_flags::FROM_EMULATOR | scan_flags::INVALID_BEAMS_PRESENT);
        assert_eq!(laser.range_max_m, LaserScan::LMS200_MM_MODE_RANGE_MAX_M);
        laser.validate().unwrap();

        // Centimetres and a real-time index.
        payload[2] = 0x00;
        payload.insert(payload.len() - 1, 77);
        let scan = Scan::decode(&payload).unwrap();
        assert_eq!(scan.units, Units::Cm);
        assert_eq!(scan.real_time_index, Some(77));
        assert!((scan.range_m(3) - 12.34).abs() < 1e-5);
    }

    #[test]
    fn errors_name_the_field() {
        let good = scan_payload(&[1.0; BEAMS], Units::Mm, 0);
        assert!(Scan::decode(&good).is_ok());
        let mut bad = good;
        bad[2] |= 0x80;
        assert_eq!(Scan::decode(&bad), Err(ScanError::UnitBits { word: 0xC0B5, bits: 0b11 }));
        let mut bad = good;
        bad[1] = 180;
        assert!(matches!(Scan::decode(&bad), Err(ScanError::Count { count: 180, .. })));
        assert_eq!(Scan::decode(&good[..100]), Err(ScanError::Length { len: 100, expected: SCAN_PAYLOAD_LEN }));
        assert_eq!(Scan::decode(&[0xB1, 0, 0, 0]), Err(ScanError::NotAScan { command: 0xB1 }));
        assert_eq!(Scan::decode(&[0xB0, 0]), Err(ScanError::TooShort { len: 2 }));
        assert!(ScanError::Count { word: 5, count: 5 }.to_string().contains("181"));
    }

    #[test]
    fn codes() {
        assert_eq!(Code::of(8182), None);
        for value in FIRST_CODE..=VALUE_MASK {
            let code = Code::of(value).unwrap();
            assert_eq!(code.value(), value);
            assert_eq!(code.range_m().is_infinite(), value == 8183);
        }
    }

    #[test]
    fn device_values() {
        assert_eq!(device_value(f32::INFINITY, Units::Mm), 8183);
        assert_eq!(device_value(9.5, Units::Mm), 8183);
        assert_eq!(device_value(8.1824, Units::Mm), 8182);
        assert_eq!(device_value(f32::NAN, Units::Cm), 8191);
        assert_eq!(device_value(-1.0, Units::Cm), 8191);
        assert_eq!(device_value(12.346, Units::Cm), 1235);
        assert_eq!(SCAN_TELEGRAM_LEN, 372);
    }
}
