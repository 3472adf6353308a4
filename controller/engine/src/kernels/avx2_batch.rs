//! The AVX2 products of [`super::avx2`] for several windows at once.
//!
//! Each chunk of weights is loaded once per tile of windows and applied to all of them, so a
//! batch reads its weights from memory once. Every output is accumulated exactly as the
//! single-window kernel accumulates it, so the results are the same bits:
//!
//! - `gemm`: per (row, window), one FMA chain over the low 8 lanes of every chunk and one
//!   over the high 8, in chunk order; then low + high, the horizontal sum of `hsum4` (whose
//!   lanes do not mix, so any four (row, window) pairs may share a call) and the bias.
//! - `gemm_t`: per output column, the bias, then one FMA per row in row order.
//!
//! The two halves of a chunk are independent chains, so `gemm` runs them in two passes over a
//! tile; that halves the accumulators a tile needs and lets a tile of 3 rows by 3 windows
//! stay in the 16 registers.

use core::arch::x86_64::*;

use super::LANES;
use super::avx2::{Weight, hsum4};

/// Rows of a `gemm` tile: their weights stay in L1 while every window passes.
const ROWS: usize = 3;
/// Windows of a `gemm` tile.
const WINDOWS: usize = 3;
/// Windows of a `gemm_t` tile (one 16-column chunk each).
const WINDOWS_T: usize = 4;

/// For windows `k < n` and rows `r < rows`:
/// `y[k * ys + r] = sum(W[r, ..] · x[k * xs ..]) + bias[k * bs + r]` (`bs = 0`: one bias for
/// all windows).
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C; `stride` a multiple of [`LANES`]; `w` holds
/// `rows × stride` values; `x` reaches `(n - 1) * xs + stride`, `bias` `(n - 1) * bs + rows`
/// and `y` `(n - 1) * ys + rows` elements; `y` does not overlap `x` or `bias`.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma,f16c")]
pub(super) unsafe fn gemm<T: Weight>(
    w: *const T,
    stride: usize,
    rows: usize,
    n: usize,
    (x, xs): (*const f32, usize),
    (bias, bs): (*const f32, usize),
    (y, ys): (*mut f32, usize),
) {
    let mut r = 0;
    while r < rows {
        let rr = (rows - r).min(ROWS);
        let mut k = 0;
        while k < n {
            let kk = (n - k).min(WINDOWS);
            // SAFETY: rows `r..r + rr` and windows `k..k + kk` are inside the shapes the
            // caller guarantees.
            unsafe {
                let (w, x, b, y) = (w.add(r * stride), x.add(k * xs), bias.add(k * bs + r), y.add(k * ys + r));
                let t = (w, stride, (x, xs), (b, bs), (y, ys));
                match (rr, kk) {
                    (3, 3) => tile::<T, 3, 3>(t),
                    (3, 2) => tile::<T, 3, 2>(t),
                    (3, _) => tile::<T, 3, 1>(t),
                    (2, 3) => tile::<T, 2, 3>(t),
                    (2, 2) => tile::<T, 2, 2>(t),
                    (2, _) => tile::<T, 2, 1>(t),
                    (_, 3) => tile::<T, 1, 3>(t),
                    (_, 2) => tile::<T, 1, 2>(t),
                    _ => tile::<T, 1, 1>(t),
                }
            }
            k += kk;
        }
        r += rr;
    }
}

/// Weights, stride, windows, biases and outputs of one tile.
type Tile<T> = (*const T, usize, (*const f32, usize), (*const f32, usize), (*mut f32, usize));

/// `R` rows by `K` windows of [`gemm`].
///
/// # Safety
/// As [`gemm`], for `R` rows and `K` windows from the given pointers.
#[inline]
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn tile<T: Weight, const R: usize, const K: usize>((w, stride, (x, xs), (b, bs), (y, ys)): Tile<T>) {
    let chunks = stride / LANES;
    let zero = _mm256_setzero_ps();
    let mut sums = [[zero; K]; R];
    // SAFETY: offsets stay below `stride` within rows `< R` and windows `< K`.
    unsafe {
        for half in [0, LANES / 2] {
            let mut acc = [[zero; K]; R];
            for c in 0..chunks {
                let o = c * LANES + half;
                let mut xv = [zero; K];
                for (k, v) in xv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(x.add(k * xs + o));
                }
                for (i, acc) in acc.iter_mut().enumerate() {
                    let wv = T::load8(w.add(i * stride + o));
                    for (a, xv) in acc.iter_mut().zip(xv) {
                        *a = _mm256_fmadd_ps(wv, xv, *a);
                    }
                }
            }
            for (s, a) in sums.as_flattened_mut().iter_mut().zip(acc.as_flattened()) {
                // The low half's chain plus the high half's, as `_mm256_add_ps(a, b)` there.
                *s = if half == 0 { *a } else { _mm256_add_ps(*s, *a) };
            }
        }
        let flat = sums.as_flattened();
        let mut out = [0f32; 4];
        for g in (0..R * K).step_by(4) {
            let v = |i: usize| if g + i < R * K { flat[g + i] } else { zero };
            _mm_storeu_ps(out.as_mut_ptr(), hsum4(v(0), v(1), v(2), v(3)));
            for (i, s) in out.iter().enumerate().take((R * K - g).min(4)) {
                let (row, k) = ((g + i) / K, (g + i) % K);
                *y.add(k * ys + row) = *s + *b.add(k * bs + row);
            }
        }
    }
}

/// For windows `k < n` and columns `c < stride`:
/// `y[k * ys + c] = bias[c] + Σ_r x[k * xs + r] W[r, c]`, rows in order.
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C; `stride` a multiple of [`LANES`]; `w` holds
/// `rows × stride` values; `x` reaches `(n - 1) * xs + rows`, `bias` `stride` and `y`
/// `(n - 1) * ys + stride` elements; `y` does not overlap `x` or `bias`.
#[target_feature(enable = "avx2,fma,f16c")]
pub(super) unsafe fn gemm_t<T: Weight>(
    w: *const T,
    stride: usize,
    rows: usize,
    n: usize,
    (x, xs): (*const f32, usize),
    bias: *const f32,
    (y, ys): (*mut f32, usize),
) {
    // One chunk of columns at a time: its weights over all rows (64 bytes a row) stay in L2
    // while every tile of windows passes.
    for o in (0..stride).step_by(LANES) {
        let mut k = 0;
        while k < n {
            let kk = (n - k).min(WINDOWS_T);
            // SAFETY: windows `k..k + kk` and columns `o..o + 16` are inside the shapes.
            unsafe {
                let t = (w.add(o), stride, rows, x.add(k * xs), xs, bias.add(o), y.add(k * ys + o), ys);
                match kk {
                    4 => tile_t::<T, 4>(t),
                    3 => tile_t::<T, 3>(t),
                    2 => tile_t::<T, 2>(t),
                    _ => tile_t::<T, 1>(t),
                }
            }
            k += kk;
        }
    }
}

/// Weights at the chunk, stride, rows, windows, window stride, biases, outputs, output stride.
type TileT<T> = (*const T, usize, usize, *const f32, usize, *const f32, *mut f32, usize);

/// One 16-column chunk of [`gemm_t`] for `K` windows.
///
/// # Safety
/// As [`gemm_t`], for `K` windows and 16 columns from the given pointers.
#[inline]
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn tile_t<T: Weight, const K: usize>((w, stride, rows, x, xs, bias, y, ys): TileT<T>) {
    // SAFETY: rows `< rows`, windows `< K`, 16 columns from each pointer.
    unsafe {
        let (bl, bh) = (_mm256_loadu_ps(bias), _mm256_loadu_ps(bias.add(8)));
        let mut lo = [bl; K];
        let mut hi = [bh; K];
        for r in 0..rows {
            let p = w.add(r * stride);
            let (wl, wh) = (T::load8(p), T::load8(p.add(8)));
            for k in 0..K {
                let xr = _mm256_set1_ps(*x.add(k * xs + r));
                lo[k] = _mm256_fmadd_ps(wl, xr, lo[k]);
                hi[k] = _mm256_fmadd_ps(wh, xr, hi[k]);
            }
        }
        for k in 0..K {
            _mm256_storeu_ps(y.add(k * ys), lo[k]);
            _mm256_storeu_ps(y.add(k * ys + 8), hi[k]);
        }
    }
}
