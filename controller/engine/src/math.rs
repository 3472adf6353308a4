//! The exponential and sigmoid, since `core` has no `exp`.

/// `log2(e)`.
pub(crate) const LOG2E: f32 = core::f32::consts::LOG2_E;
/// `ln 2` in two parts so that `n * ln 2` is exact for the reduction (Cody and Waite).
#[allow(clippy::excessive_precision)] // exactly 355/512, written out to show it is exact
pub(crate) const LN2_HI: f32 = 0.693_359_375;
pub(crate) const LN2_LO: f32 = -2.121_944_4e-4;
/// Rounds to the nearest integer when added and subtracted (1.5 * 2^23).
pub(crate) const ROUNDER: f32 = 12_582_912.0;
/// Minimax coefficients of `(e^r - 1 - r) / r^2` on `|r| <= ln2 / 2` (Cephes `expf`).
pub(crate) const P: [f32; 6] = [1.987_569_2e-4, 1.398_2e-3, 8.333_452e-3, 4.166_579_6e-2, 0.166_666_65, 0.5];
/// Inputs are clamped so that `2^n` stays a normal number and the result finite.
pub(crate) const EXP_MIN: f32 = -87.0;
pub(crate) const EXP_MAX: f32 = 88.0;

/// `e^x` within about 2 ulp; NaN stays NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    let x = x.clamp(EXP_MIN, EXP_MAX);
    let n = (x * LOG2E + ROUNDER) - ROUNDER;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = P[0];
    for c in &P[1..] {
        p = p * r + *c;
    }
    let y = p * (r * r) + r + 1.0;
    // `n` is an integer in [-126, 127] for any non-NaN input.
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    y * scale
}

/// `1 / (1 + e^-x)`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn exp_is_accurate() {
        let mut x = -87.0f32;
        while x < 88.0 {
            let e = std::primitive::f64::exp(x as f64);
            let got = exp(x) as f64;
            assert!(((got - e) / e).abs() < 3.0e-7, "exp({x}) = {got}, expected {e}");
            x += 0.0137;
        }
        assert!(exp(f32::NAN).is_nan());
        assert!(exp(1000.0).is_finite());
        assert!(exp(-1000.0) >= 0.0);
    }

    #[test]
    fn sigmoid_matches_std() {
        let mut x = -30.0f32;
        while x < 30.0 {
            let s = 1.0 / (1.0 + std::primitive::f32::exp(-x));
            assert!((sigmoid(x) - s).abs() < 2.5e-7, "{x}: {} vs {s}", sigmoid(x));
            x += 0.001;
        }
        assert_eq!(sigmoid(-200.0), sigmoid(-88.0));
        assert!(sigmoid(-200.0) >= 0.0 && sigmoid(-200.0) < 1e-37);
        assert_eq!(sigmoid(200.0), 1.0);
    }
}
