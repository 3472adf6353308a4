//! IEEE 754 half precision without hardware support: the weights format's conversions
//! ([`mmae_weights::half`]) and the engine's branch-free widening of checked weights.

/// The nearest `f16` (ties to even), as bits. Values beyond the range become infinity, NaN
/// stays NaN. The weights format's conversion, so a matrix halved at load and one stored as
/// halves hold the same bits.
#[inline]
pub fn f32_to_f16(x: f32) -> u16 {
    mmae_weights::half::narrow(x)
}

/// The `f32` of an `f16` (exact).
#[inline(always)]
pub fn f16_to_f32(h: u16) -> f32 {
    mmae_weights::half::widen(h)
}

/// [`f16_to_f32`] for finite halves only (no infinity or NaN), without the branch, so that
/// loops over weights checked at load vectorise.
#[inline(always)]
pub(crate) fn finite_f16_to_f32(h: u16) -> f32 {
    let h = u32::from(h);
    let scaled = (f32::from_bits((h & 0x7fff) << 13) * f32::from_bits(0x7780_0000)).to_bits();
    f32::from_bits(scaled | ((h & 0x8000) << 16))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(f32_to_f16(1.0), 0x3c00);
        assert_eq!(f32_to_f16(-2.0), 0xc000);
        assert_eq!(f32_to_f16(65504.0), 0x7bff);
        assert_eq!(f32_to_f16(65520.0), 0x7c00);
        assert_eq!(f32_to_f16(5.960_464_5e-8), 0x0001);
        assert_eq!(f32_to_f16(2.980_232_2e-8), 0x0000, "half the smallest subnormal ties to even");
        assert_eq!(f32_to_f16(0.0), 0);
        assert_eq!(f32_to_f16(-0.0), 0x8000);
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x0001), 5.960_464_5e-8);
        assert_eq!(f16_to_f32(0x7c00), f32::INFINITY);
        assert!(f16_to_f32(0x7e00).is_nan());
    }

    #[test]
    fn every_finite_half_round_trips() {
        for h in 0..=u16::MAX {
            let x = f16_to_f32(h);
            if x.is_nan() {
                continue;
            }
            assert_eq!(f32_to_f16(x), h, "{h:#06x}");
            if x.is_finite() {
                assert_eq!(finite_f16_to_f32(h).to_bits(), x.to_bits(), "{h:#06x}");
            }
        }
    }

    #[test]
    fn rounding_is_to_nearest() {
        // Between consecutive halves, every f32 goes to the nearer one.
        let mut x = 1.0e-9f32;
        while x < 60000.0 {
            for s in [x, -x] {
                let h = f32_to_f16(s);
                let v = f16_to_f32(h);
                let up = f16_to_f32(h + 1);
                let down = if h & 0x7fff == 0 { v } else { f16_to_f32(h - 1) };
                assert!((v - s).abs() <= (up - s).abs() && (v - s).abs() <= (down - s).abs(), "{s}");
            }
            x *= 1.000_37;
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn agrees_with_f16c() {
        if !crate::cpu::avx2_fma_f16c() {
            return;
        }
        use core::arch::x86_64::*;
        // SAFETY: F16C was detected.
        #[target_feature(enable = "f16c,avx")]
        unsafe fn hw(x: [f32; 8]) -> [u16; 8] {
            let mut out = [0u16; 8];
            // SAFETY: both arrays hold 8 lanes.
            unsafe {
                let v = _mm256_cvtps_ph::<_MM_FROUND_TO_NEAREST_INT>(_mm256_loadu_ps(x.as_ptr()));
                _mm_storeu_si128(out.as_mut_ptr().cast(), v);
            }
            out
        }
        let mut state = 0x1234_5678_9abc_def0u64;
        for _ in 0..200_000 {
            let mut x = [0f32; 8];
            for v in &mut x {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                *v = f32::from_bits(state as u32);
            }
            let expected = unsafe { hw(x) };
            for (v, e) in x.iter().zip(expected) {
                if v.is_nan() {
                    continue;
                }
                assert_eq!(f32_to_f16(*v), e, "{v:e}");
            }
        }
    }
}
