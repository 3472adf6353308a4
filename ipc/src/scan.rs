//! [`LaserScan`]: one sweep of the SICK LMS200.

use core::f32::consts::PI;

use iceoryx2::prelude::ZeroCopySend;

use crate::flags::scan_flags;

/// One laser sweep: 181 ranges over 180 degrees, 1 degree apart, counter-clockwise.
///
/// Beam `i` points at `angle_min_rad + i * angle_increment_rad` in the laser frame
/// (x forward, y left, angles counter-clockwise from x), so beam 0 looks right, beam 90 straight
/// ahead and beam 180 left.
///
/// # What a beam's value means
///
/// One meaning for each value, decided in one place, [`classify`](Self::classify) ([`Beam`]):
///
/// - a finite range within `0.0..=range_max_m`: [`Beam::Range`], a measured distance;
/// - `f32::INFINITY`: [`Beam::NoReturn`], nothing within the measuring range along the beam
///   (the LMS200's "beyond range" value). It is a reading of free space at least `range_max_m`
///   deep, not a fault: a consumer may read it as its own maximum range (the controller does,
///   as its model was trained on a simulator that reports its maximum range for no return);
/// - anything else (NaN for dazzle, a device error code or a beam not filled in;
///   `-INFINITY`; a finite value outside `0.0..=range_max_m`): [`Beam::NoMeasurement`], nothing
///   is known along the beam. [`validate`](Self::validate) refuses a negative finite range.
///
/// Neither kind without a range is a measured distance, so both are counted in
/// [`invalid_beams`](Self::invalid_beams) and flagged by [`scan_flags::INVALID_BEAMS_PRESENT`];
/// [`count_no_measurement`](Self::count_no_measurement) counts the second kind alone. The driver
/// never clamps or invents a value; [`recount_invalid`] keeps `invalid_beams` and the flag in
/// step with the ranges.
///
/// Layout: 760 bytes, alignment 8, no implicit padding; `struct mmae_laser_scan` in
/// `include/mmae_ipc.h` is the same.
///
/// [`recount_invalid`]: Self::recount_invalid
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("mmae::LaserScan")]
pub struct LaserScan {
    /// Time the sweep was measured, CLOCK_MONOTONIC nanoseconds.
    pub stamp_ns: u64,
    /// Sequence number, +1 per scan from the same publisher; a gap means lost scans.
    pub seq: u64,
    /// Angle of beam 0 in the laser frame, radians.
    pub angle_min_rad: f32,
    /// Angle between neighbouring beams, radians (positive: counter-clockwise).
    pub angle_increment_rad: f32,
    /// Largest range the sensor measures in its current mode, metres.
    pub range_max_m: f32,
    /// Ranges in metres, beam 0 first; `INFINITY` is no return, NaN no measurement (see above).
    pub ranges_m: [f32; LaserScan::BEAMS],
    /// Bit set of [`scan_flags`].
    pub flags: u32,
    /// Number of beams in `ranges_m` without a measured range (no return or no measurement).
    pub invalid_beams: u16,
    /// Explicit padding, always zero.
    pub _pad: u16,
}

// Explicit padding only: every byte of the struct is a field, so it can be compared and copied
// as bytes and C sees the same layout.
const _: () = assert!(
    size_of::<LaserScan>() == 8 + 8 + 4 + 4 + 4 + 4 * LaserScan::BEAMS + 4 + 2 + 2 && size_of::<LaserScan>() == 760
);

impl LaserScan {
    /// Number of beams in every scan.
    pub const BEAMS: usize = 181;
    /// Angle of beam 0 of the LMS200 in its 180-degree mode: -90 degrees.
    pub const LMS200_ANGLE_MIN_RAD: f32 = -PI / 2.0;
    /// Beam spacing of the LMS200 at 1-degree resolution.
    pub const LMS200_ANGLE_INCREMENT_RAD: f32 = PI / 180.0;
    /// Measuring range of the LMS200 in millimetre mode (8.191 m, rounded down to what it
    /// reports reliably); set [`range_max_m`](Self::range_max_m) for other modes.
    pub const LMS200_MM_MODE_RANGE_MAX_M: f32 = 8.0;

    /// A scan with the LMS200's geometry and every beam NaN (not measured yet), so a scan that
    /// is published before it is filled in reads as invalid rather than as free space or
    /// obstacles. Fill `ranges_m`, then call [`recount_invalid`](Self::recount_invalid).
    pub const fn new_lms200(stamp_ns: u64, seq: u64) -> Self {
        Self {
            stamp_ns,
            seq,
            angle_min_rad: Self::LMS200_ANGLE_MIN_RAD,
            angle_increment_rad: Self::LMS200_ANGLE_INCREMENT_RAD,
            range_max_m: Self::LMS200_MM_MODE_RANGE_MAX_M,
            ranges_m: [f32::NAN; Self::BEAMS],
            flags: scan_flags::INVALID_BEAMS_PRESENT,
            invalid_beams: Self::BEAMS as u16,
            _pad: 0,
        }
    }

    /// Angle of beam `index` in the laser frame, radians; `None` past the last beam.
    pub fn beam_angle_rad(&self, index: usize) -> Option<f32> {
        (index < Self::BEAMS).then_some(self.angle_min_rad + index as f32 * self.angle_increment_rad)
    }

    /// What the value `range_m` of a beam of this scan means (see [What a beam's value
    /// means](Self#what-a-beams-value-means)).
    pub fn classify(&self, range_m: f32) -> Beam {
        if range_m.is_finite() && (0.0..=self.range_max_m).contains(&range_m) {
            Beam::Range(range_m)
        } else if range_m == f32::INFINITY {
            Beam::NoReturn
        } else {
            Beam::NoMeasurement
        }
    }

    /// Whether a range is a measured distance for this scan's `range_max_m` ([`Beam::Range`]).
    pub fn is_valid_range(&self, range_m: f32) -> bool {
        matches!(self.classify(range_m), Beam::Range(_))
    }

    /// Counts the beams without a measured range (no return or no measurement).
    pub fn count_invalid(&self) -> u16 {
        // At most 181, so the count always fits.
        self.ranges_m.iter().filter(|&&r| !self.is_valid_range(r)).count() as u16
    }

    /// Counts the beams with no measurement ([`Beam::NoMeasurement`]), leaving out those with
    /// no return.
    pub fn count_no_measurement(&self) -> u16 {
        self.ranges_m.iter().filter(|&&r| self.classify(r) == Beam::NoMeasurement).count() as u16
    }

    /// Sets `invalid_beams` and [`scan_flags::INVALID_BEAMS_PRESENT`] from the ranges; returns
    /// the count.
    pub fn recount_invalid(&mut self) -> u16 {
        let n = self.count_invalid();
        self.invalid_beams = n;
        if n > 0 {
            self.flags |= scan_flags::INVALID_BEAMS_PRESENT;
        } else {
            self.flags &= !scan_flags::INVALID_BEAMS_PRESENT;
        }
        n
    }

    /// Checks what a consumer relies on: a usable geometry and range limit, `invalid_beams` and
    /// its flag matching the ranges, zero padding, no unknown flags. Invalid beams themselves are
    /// allowed (they are counted, not errors).
    pub fn validate(&self) -> Result<(), ScanError> {
        if !(self.range_max_m.is_finite() && self.range_max_m > 0.0) {
            return Err(ScanError::RangeMax { value: self.range_max_m });
        }
        if !self.angle_min_rad.is_finite() {
            return Err(ScanError::AngleMin { value: self.angle_min_rad });
        }
        if !(self.angle_increment_rad.is_finite() && self.angle_increment_rad != 0.0) {
            return Err(ScanError::AngleIncrement { value: self.angle_increment_rad });
        }
        if let Some((beam, &value)) = self.ranges_m.iter().enumerate().find(|&(_, &r)| r.is_finite() && r < 0.0) {
            return Err(ScanError::NegativeRange { beam, value });
        }
        let counted = self.count_invalid();
        if counted != self.invalid_beams {
            return Err(ScanError::InvalidCount { field: self.invalid_beams, counted });
        }
        let flagged = self.flags & scan_flags::INVALID_BEAMS_PRESENT != 0;
        if flagged != (counted > 0) {
            return Err(ScanError::InvalidFlag { flagged, counted });
        }
        if self.flags & !scan_flags::ALL != 0 {
            return Err(ScanError::UnknownFlags { bits: self.flags & !scan_flags::ALL });
        }
        if self._pad != 0 {
            return Err(ScanError::Padding);
        }
        Ok(())
    }

    /// The scan as its 760 bytes, for bit-exact comparison, hashing or recording.
    pub fn as_bytes(&self) -> &[u8] {
        crate::bytes_of(self)
    }
}

/// What the value of one beam means; [`LaserScan::classify`] decides it, the one place that does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Beam {
    /// A measured distance, metres, within `0.0..=range_max_m`.
    Range(f32),
    /// `f32::INFINITY`: no return, nothing within the measuring range along the beam; free
    /// space at least `range_max_m` deep, which a consumer may read as its maximum range.
    NoReturn,
    /// NaN, `-INFINITY` or a finite value outside `0.0..=range_max_m`: nothing is known along
    /// the beam.
    NoMeasurement,
}

/// What [`LaserScan::validate`] found wrong, naming the field.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// `range_max_m` is not a positive finite number.
    #[error("laser scan field range_max_m is {value}, expected a positive finite number of metres")]
    RangeMax {
        /// The value found.
        value: f32,
    },
    /// `angle_min_rad` is not finite.
    #[error("laser scan field angle_min_rad is {value}, expected a finite angle")]
    AngleMin {
        /// The value found.
        value: f32,
    },
    /// `angle_increment_rad` is zero or not finite.
    #[error("laser scan field angle_increment_rad is {value}, expected a finite non-zero angle")]
    AngleIncrement {
        /// The value found.
        value: f32,
    },
    /// A beam holds a negative finite range.
    #[error("laser scan beam {beam} has the negative range {value} m")]
    NegativeRange {
        /// Index of the first such beam.
        beam: usize,
        /// The value found.
        value: f32,
    },
    /// `invalid_beams` does not match the ranges.
    #[error("laser scan field invalid_beams is {field} but {counted} beams are invalid")]
    InvalidCount {
        /// The field's value.
        field: u16,
        /// What the ranges give.
        counted: u16,
    },
    /// `INVALID_BEAMS_PRESENT` does not match the ranges.
    #[error("laser scan flag INVALID_BEAMS_PRESENT is {flagged} but {counted} beams are invalid")]
    InvalidFlag {
        /// Whether the flag is set.
        flagged: bool,
        /// What the ranges give.
        counted: u16,
    },
    /// Bits outside [`scan_flags::ALL`] are set.
    #[error("laser scan field flags has unknown bits {bits:#x}")]
    UnknownFlags {
        /// The unknown bits.
        bits: u32,
    },
    /// The padding field is not zero.
    #[error("laser scan field _pad is not zero")]
    Padding,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled() -> LaserScan {
        let mut scan = LaserScan::new_lms200(1, 2);
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = 1.0 + i as f32 * 0.01;
        }
        scan.recount_invalid();
        scan
    }

    #[test]
    fn new_scan_is_all_invalid_and_consistent() {
        let scan = LaserScan::new_lms200(5, 6);
        assert_eq!(scan.invalid_beams, 181);
        assert!(scan.ranges_m.iter().all(|r| r.is_nan()));
        scan.validate().unwrap();
        assert!((scan.beam_angle_rad(90).unwrap()).abs() < 1e-6);
        assert!((scan.beam_angle_rad(180).unwrap() - PI / 2.0).abs() < 1e-5);
        assert_eq!(scan.beam_angle_rad(181), None);
    }

    #[test]
    fn recount_tracks_infinity_nan_and_out_of_range() {
        let mut scan = filled();
        assert_eq!(scan.invalid_beams, 0);
        assert_eq!(scan.flags & scan_flags::INVALID_BEAMS_PRESENT, 0);
        scan.validate().unwrap();
        scan.ranges_m[3] = f32::INFINITY;
        scan.ranges_m[4] = f32::NAN;
        scan.ranges_m[5] = 8.5; // beyond range_max_m
        assert_eq!(scan.recount_invalid(), 3);
        assert_ne!(scan.flags & scan_flags::INVALID_BEAMS_PRESENT, 0);
        scan.validate().unwrap();
    }

    #[test]
    fn each_value_has_one_meaning() {
        let scan = filled();
        assert_eq!(scan.classify(2.5), Beam::Range(2.5));
        assert_eq!(scan.classify(0.0), Beam::Range(0.0));
        assert_eq!(scan.classify(8.0), Beam::Range(8.0));
        assert_eq!(scan.classify(f32::INFINITY), Beam::NoReturn);
        for v in [f32::NAN, f32::NEG_INFINITY, 8.5, -0.5] {
            assert_eq!(scan.classify(v), Beam::NoMeasurement, "{v}");
        }
        let mut scan = filled();
        scan.ranges_m[3] = f32::INFINITY;
        scan.ranges_m[4] = f32::NAN;
        scan.ranges_m[5] = 8.5;
        assert_eq!((scan.count_invalid(), scan.count_no_measurement()), (3, 2));
    }

    #[test]
    fn validate_names_the_problem() {
        let mut scan = filled();
        scan.ranges_m[7] = -0.5;
        assert_eq!(scan.validate(), Err(ScanError::NegativeRange { beam: 7, value: -0.5 }));

        let mut scan = filled();
        scan.ranges_m[0] = f32::NAN;
        assert_eq!(scan.validate(), Err(ScanError::InvalidCount { field: 0, counted: 1 }));

        let mut scan = filled();
        scan.range_max_m = f32::NAN;
        assert!(matches!(scan.validate(), Err(ScanError::RangeMax { .. })));

        let mut scan = filled();
        scan.flags |= 1 << 20;
        assert_eq!(scan.validate(), Err(ScanError::UnknownFlags { bits: 1 << 20 }));
        assert!(scan.validate().unwrap_err().to_string().contains("flags"));
    }

    #[test]
    fn bytes_cover_the_whole_struct() {
        let scan = filled();
        assert_eq!(scan.as_bytes().len(), 760);
        assert_eq!(&scan.as_bytes()[8..16], &2u64.to_ne_bytes());
    }
}
