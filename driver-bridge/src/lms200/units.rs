//! The unit of the scanner's range values: millimetres or centimetres.
//!
//! The LMS200 measures up to 8.191 m in millimetre mode and up to 81.91 m in centimetre mode
//! with the same 13-bit values. The unit is a configuration setting (block E of the 0x77/0x74
//! configuration: `0x00` cm, `0x01` mm, as in sicktoolbox's `sick_lms_2xx_measuring_units_t`)
//! and is repeated in bits 14-15 of the count word of every scan telegram (`00` cm, `01` mm, as
//! Player's `sicklms200` reads it).

use core::fmt;
use core::str::FromStr;

use mmae_ipc::LaserScan;

/// Unit of the range values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// 1 mm per count, at most 8.182 m before the special values.
    #[default]
    Mm,
    /// 1 cm per count, at most 81.82 m before the special values.
    Cm,
}

impl Units {
    /// The byte in the configuration and the status reply.
    pub const fn config_byte(self) -> u8 {
        match self {
            Units::Cm => 0x00,
            Units::Mm => 0x01,
        }
    }

    /// The unit of a configuration or status byte; `None` for any other value.
    pub const fn from_config_byte(byte: u8) -> Option<Units> {
        match byte {
            0x00 => Some(Units::Cm),
            0x01 => Some(Units::Mm),
            _ => None,
        }
    }

    /// Bits 14-15 of a scan's count word.
    pub const fn count_word_bits(self) -> u16 {
        (self.config_byte() as u16) << 14
    }

    /// Metres per count.
    pub const fn metres_per_count(self) -> f32 {
        match self {
            Units::Mm => 0.001,
            Units::Cm => 0.01,
        }
    }

    /// The `range_max_m` a scan in this unit is published with: in mm mode the LMS200's rated
    /// range ([`LaserScan::LMS200_MM_MODE_RANGE_MAX_M`]), in cm mode the largest value it
    /// reports before the special values (8182 cm).
    pub const fn range_max_m(self) -> f32 {
        match self {
            Units::Mm => LaserScan::LMS200_MM_MODE_RANGE_MAX_M,
            Units::Cm => 81.82,
        }
    }

    /// `"mm"` or `"cm"`.
    pub const fn name(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::Cm => "cm",
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Units {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "mm" => Ok(Units::Mm),
            "cm" => Ok(Units::Cm),
            other => Err(format!("units {other:?}: expected \"mm\" or \"cm\"")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_and_bits() {
        for units in [Units::Mm, Units::Cm] {
            assert_eq!(Units::from_config_byte(units.config_byte()), Some(units));
            assert_eq!(units.name().parse::<Units>(), Ok(units));
        }
        assert_eq!(Units::Mm.count_word_bits(), 0x4000);
        assert_eq!(Units::Cm.count_word_bits(), 0);
        assert_eq!(Units::from_config_byte(2), None);
        assert!("m".parse::<Units>().is_err());
    }
}
