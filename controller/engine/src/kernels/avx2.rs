//! AVX2 + FMA kernels; half-precision weights are widened with F16C.
//!
//! Every function here requires AVX2, FMA and F16C; the caller checks them once at load.

use core::arch::x86_64::*;

use super::LANES;
use crate::math::{EXP_MAX, EXP_MIN, LN2_HI, LN2_LO, LOG2E, P};

/// Loading eight stored weights as `f32`.
pub(super) trait Weight: Copy {
    /// # Safety
    /// `p` must point at 8 readable values; the CPU must have AVX2 and F16C.
    unsafe fn load8(p: *const Self) -> __m256;
}

impl Weight for f32 {
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn load8(p: *const f32) -> __m256 {
        // SAFETY: the caller guarantees 8 readable values.
        unsafe { _mm256_loadu_ps(p) }
    }
}

impl Weight for u16 {
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn load8(p: *const u16) -> __m256 {
        // SAFETY: the caller guarantees 8 readable values (16 bytes).
        unsafe { _mm256_cvtph_ps(_mm_loadu_si128(p.cast())) }
    }
}

/// The four horizontal sums of `a`, `b`, `c`, `d` in one register.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) fn hsum4(a: __m256, b: __m256, c: __m256, d: __m256) -> __m128 {
    let ab = _mm256_hadd_ps(a, b);
    let cd = _mm256_hadd_ps(c, d);
    let abcd = _mm256_hadd_ps(ab, cd);
    _mm_add_ps(_mm256_castps256_ps128(abcd), _mm256_extractf128_ps::<1>(abcd))
}

/// See [`super::gemv`]: `w` is `y.len() × stride`, `x` has `stride` elements, `bias` as `y`.
///
/// Four rows at a time share each load of `x` and keep eight independent FMA chains busy.
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C; `stride` a multiple of [`LANES`] with
/// `w.len() >= y.len() * stride`, `x.len() >= stride` and `bias.len() >= y.len()`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(super) unsafe fn gemv<T: Weight>(w: &[T], stride: usize, x: &[f32], bias: &[f32], y: &mut [f32]) {
    let rows = y.len();
    let chunks = stride / LANES;
    let (w, x) = (w.as_ptr(), x.as_ptr());
    let mut r = 0;
    // SAFETY (all pointer arithmetic below): rows `r..r + 4` (or `r`) are below `rows`, and
    // offsets within a row stay below `stride`, so every read lies inside `w` and `x`.
    unsafe {
        while r + 4 <= rows {
            let p0 = w.add(r * stride);
            let (p1, p2, p3) = (p0.add(stride), p0.add(2 * stride), p0.add(3 * stride));
            let (mut a0, mut a1, mut a2, mut a3) =
                (_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps());
            let (mut b0, mut b1, mut b2, mut b3) =
                (_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps());
            for c in 0..chunks {
                let o = c * LANES;
                let xl = _mm256_loadu_ps(x.add(o));
                let xh = _mm256_loadu_ps(x.add(o + 8));
                a0 = _mm256_fmadd_ps(T::load8(p0.add(o)), xl, a0);
                b0 = _mm256_fmadd_ps(T::load8(p0.add(o + 8)), xh, b0);
                a1 = _mm256_fmadd_ps(T::load8(p1.add(o)), xl, a1);
                b1 = _mm256_fmadd_ps(T::load8(p1.add(o + 8)), xh, b1);
                a2 = _mm256_fmadd_ps(T::load8(p2.add(o)), xl, a2);
                b2 = _mm256_fmadd_ps(T::load8(p2.add(o + 8)), xh, b2);
                a3 = _mm256_fmadd_ps(T::load8(p3.add(o)), xl, a3);
                b3 = _mm256_fmadd_ps(T::load8(p3.add(o + 8)), xh, b3);
            }
            let s = hsum4(_mm256_add_ps(a0, b0), _mm256_add_ps(a1, b1), _mm256_add_ps(a2, b2), _mm256_add_ps(a3, b3));
            _mm_storeu_ps(y.as_mut_ptr().add(r), _mm_add_ps(s, _mm_loadu_ps(bias.as_ptr().add(r))));
            r += 4;
        }
        while r < rows {
            let p = w.add(r * stride);
            let (mut a, mut b) = (_mm256_setzero_ps(), _mm256_setzero_ps());
            for c in 0..chunks {
                let o = c * LANES;
                a = _mm256_fmadd_ps(T::load8(p.add(o)), _mm256_loadu_ps(x.add(o)), a);
                b = _mm256_fmadd_ps(T::load8(p.add(o + 8)), _mm256_loadu_ps(x.add(o + 8)), b);
            }
            let z = _mm256_setzero_ps();
            let s = hsum4(_mm256_add_ps(a, b), z, z, z);
            y[r] = _mm_cvtss_f32(s) + bias[r];
            r += 1;
        }
    }
}

/// See [`super::gemv_t`]: `w` is `x.len() × stride`, `bias` and `y` have `stride` elements.
///
/// Four rows are added into each chunk of `y` per pass, so `y` (a few KiB, in L1) is loaded
/// and stored a quarter as often as row by row.
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C; `stride` a multiple of [`LANES`] with
/// `w.len() >= x.len() * stride` and `bias.len() == y.len() == stride`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(super) unsafe fn gemv_t<T: Weight>(w: &[T], stride: usize, x: &[f32], bias: &[f32], y: &mut [f32]) {
    y.copy_from_slice(bias);
    let rows = x.len();
    let chunks = stride / LANES;
    let (w, yp) = (w.as_ptr(), y.as_mut_ptr());
    let mut r = 0;
    // SAFETY: as in `gemv`; `y` has `stride` elements.
    unsafe {
        while r + 4 <= rows {
            let p0 = w.add(r * stride);
            let (p1, p2, p3) = (p0.add(stride), p0.add(2 * stride), p0.add(3 * stride));
            let (x0, x1, x2, x3) =
                (_mm256_set1_ps(x[r]), _mm256_set1_ps(x[r + 1]), _mm256_set1_ps(x[r + 2]), _mm256_set1_ps(x[r + 3]));
            for c in 0..chunks {
                for half in [0, 8] {
                    let o = c * LANES + half;
                    let mut acc = _mm256_loadu_ps(yp.add(o));
                    acc = _mm256_fmadd_ps(T::load8(p0.add(o)), x0, acc);
                    acc = _mm256_fmadd_ps(T::load8(p1.add(o)), x1, acc);
                    acc = _mm256_fmadd_ps(T::load8(p2.add(o)), x2, acc);
                    acc = _mm256_fmadd_ps(T::load8(p3.add(o)), x3, acc);
                    _mm256_storeu_ps(yp.add(o), acc);
                }
            }
            r += 4;
        }
        while r < rows {
            let p = w.add(r * stride);
            let xr = _mm256_set1_ps(x[r]);
            for o in (0..stride).step_by(8) {
                let acc = _mm256_fmadd_ps(T::load8(p.add(o)), xr, _mm256_loadu_ps(yp.add(o)));
                _mm256_storeu_ps(yp.add(o), acc);
            }
            r += 1;
        }
    }
}

/// Eight sigmoids, the same algorithm as [`crate::math::sigmoid`].
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sigmoid8(x: __m256) -> __m256 {
    let x = _mm256_sub_ps(_mm256_setzero_ps(), x);
    // min/max return their second operand when one is NaN; with `x` second, NaN passes
    // through as in `f32::clamp`.
    let x = _mm256_min_ps(_mm256_set1_ps(EXP_MAX), _mm256_max_ps(_mm256_set1_ps(EXP_MIN), x));
    let n =
        _mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(_mm256_mul_ps(x, _mm256_set1_ps(LOG2E)));
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(LN2_HI), x);
    let r = _mm256_fnmadd_ps(n, _mm256_set1_ps(LN2_LO), r);
    let mut p = _mm256_set1_ps(P[0]);
    for c in &P[1..] {
        p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(*c));
    }
    let y = _mm256_add_ps(_mm256_fmadd_ps(p, _mm256_mul_ps(r, r), r), _mm256_set1_ps(1.0));
    let scale =
        _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127))));
    let e = _mm256_mul_ps(y, scale);
    let one = _mm256_set1_ps(1.0);
    _mm256_div_ps(one, _mm256_add_ps(one, e))
}

/// `y = sigmoid(y)`.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn sigmoid(y: &mut [f32]) {
    let mut chunks = y.chunks_exact_mut(8);
    for c in &mut chunks {
        // SAFETY: `c` has 8 elements.
        unsafe { _mm256_storeu_ps(c.as_mut_ptr(), sigmoid8(_mm256_loadu_ps(c.as_ptr()))) };
    }
    let rest = chunks.into_remainder();
    if !rest.is_empty() {
        let mut tmp = [0f32; 8];
        tmp[..rest.len()].copy_from_slice(rest);
        // SAFETY: `tmp` has 8 elements.
        unsafe { _mm256_storeu_ps(tmp.as_mut_ptr(), sigmoid8(_mm256_loadu_ps(tmp.as_ptr()))) };
        rest.copy_from_slice(&tmp[..rest.len()]);
    }
}
