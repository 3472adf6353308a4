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
//! tile, which halves the accumulators a tile needs; and a chain may stop after any chunk and
//! go on later from where it stopped, so `gemm` runs the columns in passes of `DEPTH` chunks
//! whose weights stay in L1 while all windows pass, carrying the chains in between.

use core::arch::x86_64::*;

use super::LANES;
use super::avx2::{Weight, hsum4};

/// Rows of a `gemm` tile.
const ROWS: usize = 6;
/// Windows of a `gemm` tile: 6 x 2 accumulators, 2 inputs and a weight fill 15 of the 16
/// registers, and each weight load serves two FMAs, each input load six.
const WINDOWS: usize = 2;
/// Windows whose partial sums a row tile keeps (on the stack, 24 KiB).
const GROUP: usize = 64;
/// Chunks of columns per pass: a row tile's weights for one pass (6 rows x 32 chunks, 12 KiB
/// in f32) stay in L1 while every window of the group passes.
const DEPTH: usize = 32;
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
    let chunks = stride / LANES;
    let zero = _mm256_setzero_ps();
    // The two FMA chains (low and high lanes) of each (row, window) of a row tile, carried
    // from one pass over `DEPTH` chunks to the next.
    let mut part = [[zero; 2]; ROWS * GROUP];
    for g in (0..n).step_by(GROUP) {
        let ng = (n - g).min(GROUP);
        let mut r = 0;
        while r < rows {
            let rr = (rows - r).min(ROWS);
            for c0 in (0..chunks).step_by(DEPTH) {
                let c1 = (c0 + DEPTH).min(chunks);
                let mut k = 0;
                while k < ng {
                    let kk = (ng - k).min(WINDOWS);
                    // SAFETY: rows `r..r + rr`, windows `g + k..g + k + kk` and chunks
                    // `c0..c1` are inside the shapes the caller guarantees; `part` holds
                    // `rr * ng` entries, row-major by window.
                    unsafe {
                        let t = Tile {
                            w: w.add(r * stride),
                            stride,
                            x: x.add((g + k) * xs),
                            xs,
                            chunks: (c0, c1),
                            part: part.as_mut_ptr().add(k),
                            part_stride: ng,
                        };
                        macro_rules! run {
                            ($($r:literal),*) => {
                                match (rr, kk) {
                                    $(($r, 2) => tile::<T, $r, 2>(t), ($r, _) => tile::<T, $r, 1>(t),)*
                                    _ => unreachable!(),
                                }
                            };
                        }
                        run!(1, 2, 3, 4, 5, 6);
                    }
                    k += kk;
                }
            }
            // Low + high, the horizontal sum and the bias, as the single kernel ends; four
            // windows of a row share each horizontal sum.
            let flat = |i: usize| {
                let [lo, hi] = part[i];
                _mm256_add_ps(lo, hi)
            };
            let mut out = [0f32; 4];
            for i in 0..rr {
                let row = r + i;
                for k in (0..ng).step_by(4) {
                    let v = |t: usize| if k + t < ng { flat(i * ng + k + t) } else { zero };
                    // SAFETY: `out` holds four values.
                    unsafe { _mm_storeu_ps(out.as_mut_ptr(), hsum4(v(0), v(1), v(2), v(3))) };
                    for (t, s) in out.iter().enumerate().take(ng - k) {
                        let window = g + k + t;
                        // SAFETY: `row < rows` and `window < n`.
                        unsafe { *y.add(window * ys + row) = *s + *bias.add(window * bs + row) };
                    }
                }
            }
            r += rr;
        }
    }
}

/// One pass of [`gemm`]: `R` rows by `K` windows over chunks `chunks.0..chunks.1`.
#[derive(Clone, Copy)]
struct Tile<T> {
    /// The first row's weights.
    w: *const T,
    stride: usize,
    /// The first window's input.
    x: *const f32,
    xs: usize,
    chunks: (usize, usize),
    /// The partial sums of row 0, window 0; row `i`, window `k` at `i * part_stride + k`.
    part: *mut [__m256; 2],
    part_stride: usize,
}

/// # Safety
/// As [`gemm`], for `R` rows and `K` windows from the tile's pointers.
#[inline]
#[target_feature(enable = "avx2,fma,f16c")]
unsafe fn tile<T: Weight, const R: usize, const K: usize>(t: Tile<T>) {
    let zero = _mm256_setzero_ps();
    // SAFETY: offsets stay inside rows `< R`, windows `< K` and the tile's chunks.
    unsafe {
        for half in 0..2 {
            // The first pass starts the chains; later ones go on from the partial sums.
            let mut acc = [[zero; K]; R];
            if t.chunks.0 > 0 {
                for (i, acc) in acc.iter_mut().enumerate() {
                    for (k, a) in acc.iter_mut().enumerate() {
                        *a = (*t.part.add(i * t.part_stride + k))[half];
                    }
                }
            }
            for c in t.chunks.0..t.chunks.1 {
                let o = c * LANES + half * (LANES / 2);
                let mut xv = [zero; K];
                for (k, v) in xv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(t.x.add(k * t.xs + o));
                }
                for (i, acc) in acc.iter_mut().enumerate() {
                    let wv = T::load8(t.w.add(i * t.stride + o));
                    for (a, xv) in acc.iter_mut().zip(xv) {
                        *a = _mm256_fmadd_ps(wv, xv, *a);
                    }
                }
            }
            for (i, acc) in acc.iter().enumerate() {
                for (k, a) in acc.iter().enumerate() {
                    (*t.part.add(i * t.part_stride + k))[half] = *a;
                }
            }
        }
    }
}

/// For windows `k < n` and the columns `c` of the chunks `c0..c1` (`16 * c0 <= c < 16 * c1`):
/// `y[k * ys + c - 16 * c0] = bias[c] + Σ_r x[k * xs + r] W[r, c]`, rows in order.
///
/// # Safety
/// The CPU must have AVX2, FMA and F16C; `stride` a multiple of [`LANES`] and `16 * c1 <=
/// stride`; `w` holds `rows × stride` values; `x` reaches `(n - 1) * xs + rows`, `bias`
/// `stride` and `y` `(n - 1) * ys + 16 * (c1 - c0)` elements; `y` does not overlap `x` or
/// `bias`.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma,f16c")]
pub(super) unsafe fn gemm_t<T: Weight>(
    w: *const T,
    stride: usize,
    rows: usize,
    n: usize,
    (x, xs): (*const f32, usize),
    bias: *const f32,
    (c0, c1): (usize, usize),
    (y, ys): (*mut f32, usize),
) {
    // One chunk of columns at a time: its weights over all rows (64 bytes a row) stay in L2
    // while every tile of windows passes.
    for o in (c0 * LANES..c1 * LANES).step_by(LANES) {
        let mut k = 0;
        while k < n {
            let kk = (n - k).min(WINDOWS_T);
            // SAFETY: windows `k..k + kk` and columns `o..o + 16` are inside the shapes.
            unsafe {
                let t = (w.add(o), stride, rows, x.add(k * xs), xs, bias.add(o), y.add(k * ys + o - c0 * LANES), ys);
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
