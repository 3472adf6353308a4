//! IEEE 754 half precision (binary16), the compact element type of stored weight matrices.
//!
//! Every `f16` is exactly an `f32`, so a matrix stored as halves widens back without loss; an
//! `f32` fits a half only when [`widen`]`(`[`narrow`]`(x)) == x`.

/// The nearest half to `x` (ties to even), as bits. Beyond ±65504 it becomes infinity; NaN stays
/// NaN.
pub fn narrow(x: f32) -> u16 {
    let bits = x.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let exp = ((bits >> 23) & 0xff) as i32;
    let man = bits & 0x007f_ffff;
    if exp == 0xff {
        // Infinity, or a quiet NaN.
        return sign | 0x7c00 | if man != 0 { 0x0200 | (man >> 13) as u16 } else { 0 };
    }
    let e = exp - 127 + 15;
    if e >= 0x1f {
        return sign | 0x7c00;
    }
    if e <= 0 {
        // A subnormal half (or zero): the value is m * 2^-24.
        if e < -10 {
            return sign;
        }
        let m = man | 0x0080_0000;
        let shift = (14 - e) as u32;
        let kept = m >> shift;
        let rem = m & ((1 << shift) - 1);
        let halfway = 1 << (shift - 1);
        let rounded = if rem > halfway || (rem == halfway && kept & 1 == 1) { kept + 1 } else { kept };
        return sign | rounded as u16;
    }
    let kept = ((e as u32) << 10) | (man >> 13);
    let rem = man & 0x1fff;
    // A carry out of the mantissa bumps the exponent, as it should, up to infinity.
    let rounded = if rem > 0x1000 || (rem == 0x1000 && kept & 1 == 1) { kept + 1 } else { kept };
    sign | rounded as u16
}

/// The `f32` equal to the half `h` (exact).
pub fn widen(h: u16) -> f32 {
    let h = u32::from(h);
    let sign = (h & 0x8000) << 16;
    let abs = h & 0x7fff;
    let bits = if abs >= 0x7c00 {
        0x7f80_0000 | ((abs & 0x03ff) << 13)
    } else {
        // The half's bits shifted into an f32 are its value times 2^-112, normal and subnormal
        // alike; multiplying by 2^112 is exact.
        (f32::from_bits(abs << 13) * f32::from_bits(0x7780_0000)).to_bits()
    };
    f32::from_bits(bits | sign)
}

/// `x` rounded to the nearest half, as an `f32`.
pub fn round(x: f32) -> f32 {
    widen(narrow(x))
}

/// Whether `x` is a half exactly (the same bits come back, so `-0.0` counts).
pub fn is_exact(x: f32) -> bool {
    round(x).to_bits() == x.to_bits()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(narrow(1.0), 0x3c00);
        assert_eq!(narrow(-2.0), 0xc000);
        assert_eq!(narrow(65504.0), 0x7bff);
        assert_eq!(narrow(65520.0), 0x7c00, "rounds up to infinity");
        assert_eq!(narrow(5.960_464_5e-8), 0x0001, "smallest subnormal");
        assert_eq!(narrow(2.980_232_2e-8), 0x0000, "half of it ties to even (zero)");
        assert_eq!(narrow(-0.0), 0x8000);
        assert_eq!(widen(0x3555), 0.333_251_95);
        assert_eq!(widen(0x0001), 5.960_464_5e-8);
        assert!(widen(0x7e00).is_nan());
        assert_eq!(widen(0xfc00), f32::NEG_INFINITY);
        assert!(is_exact(0.5) && is_exact(-0.0) && !is_exact(0.1));
    }

    #[test]
    fn every_finite_half_round_trips_and_rounding_is_nearest() {
        for h in 0..=u16::MAX {
            let x = widen(h);
            if x.is_nan() {
                continue;
            }
            assert_eq!(narrow(x), h, "{h:#06x}");
            assert!(is_exact(x));
        }
        // Between two neighbouring halves, the result is the nearer one.
        for h in [0x0001u16, 0x03ff, 0x0400, 0x3c00, 0x3c01, 0x7bfe] {
            let (lo, hi) = (widen(h), widen(h + 1));
            let quarter = lo + (hi - lo) * 0.25;
            let three_quarters = lo + (hi - lo) * 0.75;
            assert_eq!(narrow(quarter), h);
            assert_eq!(narrow(three_quarters), h + 1);
        }
    }
}
