//! The portable products of [`super::portable`] for several windows at once.
//!
//! Each weight chunk is widened once per tile of windows and applied to all of them; every
//! output is accumulated exactly as the single-window kernel does it (16 lane sums over the
//! chunks in order, then `sum16` and the bias; or, transposed, the bias and one row after the
//! other), so the results are the same bits.

use super::LANES;
use super::portable::{Chunk, sum16};

/// Windows of a tile.
const WINDOWS: usize = 4;

/// See `avx2_batch::gemm`: `w` holds `rows` rows of `stride / 16` chunks; window `k`'s input
/// is `x[k * xs..][..stride]`, its biases `bias[k * bs..][..rows]` (`bs = 0`: shared), its
/// outputs `y[k * ys..][..rows]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn gemm<C: Chunk>(
    w: &[C::Stored],
    stride: usize,
    n: usize,
    (x, xs): (&[f32], usize),
    (bias, bs): (&[f32], usize),
    (y, ys): (&mut [f32], usize),
) {
    let chunks = stride / LANES;
    let mut k = 0;
    while k < n {
        let kk = (n - k).min(WINDOWS);
        let inputs: [&[[f32; LANES]]; WINDOWS] =
            core::array::from_fn(|i| if i < kk { x[(k + i) * xs..][..stride].as_chunks().0 } else { &[] });
        for (r, row) in w.chunks_exact(chunks).enumerate() {
            let sums = match kk {
                4 => row_dots::<C, 4>(row, &inputs),
                3 => row_dots::<C, 3>(row, &inputs),
                2 => row_dots::<C, 2>(row, &inputs),
                _ => row_dots::<C, 1>(row, &inputs),
            };
            for (i, s) in sums.iter().enumerate().take(kk) {
                y[(k + i) * ys + r] = bias[(k + i) * bs + r] + sum16(s);
            }
        }
        k += kk;
    }
}

/// The 16 lane sums of one row's dot product with each of the first `K` inputs.
///
/// Out of line, like `portable::row_dot`, so that it vectorises with full registers.
#[inline(never)]
fn row_dots<C: Chunk, const K: usize>(row: &[C::Stored], x: &[&[[f32; LANES]]; WINDOWS]) -> [[f32; LANES]; WINDOWS] {
    let mut acc = [[0f32; LANES]; WINDOWS];
    for (c, wc) in row.iter().enumerate() {
        let wf = C::widen(wc);
        for k in 0..K {
            let xc = &x[k][c];
            for l in 0..LANES {
                acc[k][l] += wf[l] * xc[l];
            }
        }
    }
    acc
}

/// See `avx2_batch::gemm_t`: window `k`'s input is `x[k * xs..][..rows]`, its outputs for
/// the chunks `c0..c1` of columns `y[k * ys..][..16 * (c1 - c0)]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn gemm_t<C: Chunk>(
    w: &[C::Stored],
    stride: usize,
    rows: usize,
    n: usize,
    (x, xs): (&[f32], usize),
    bias: &[f32],
    (c0, c1): (usize, usize),
    (y, ys): (&mut [f32], usize),
) {
    let chunks = stride / LANES;
    let (bias, _) = bias[..stride].as_chunks::<LANES>();
    for c in c0..c1 {
        let mut k = 0;
        while k < n {
            let kk = (n - k).min(WINDOWS);
            let inputs: [&[f32]; WINDOWS] =
                core::array::from_fn(|i| if i < kk { &x[(k + i) * xs..][..rows] } else { &[] });
            let column = match kk {
                4 => column::<C, 4>(w, chunks, c, &bias[c], &inputs),
                3 => column::<C, 3>(w, chunks, c, &bias[c], &inputs),
                2 => column::<C, 2>(w, chunks, c, &bias[c], &inputs),
                _ => column::<C, 1>(w, chunks, c, &bias[c], &inputs),
            };
            for (i, out) in column.iter().enumerate().take(kk) {
                y[(k + i) * ys + (c - c0) * LANES..][..LANES].copy_from_slice(out);
            }
            k += kk;
        }
    }
}

/// Chunk `c` of `bias + Σ_r x[r] W[r, ..]` for each of the first `K` inputs, rows in order.
#[inline(never)]
fn column<C: Chunk, const K: usize>(
    w: &[C::Stored],
    chunks: usize,
    c: usize,
    bias: &[f32; LANES],
    x: &[&[f32]; WINDOWS],
) -> [[f32; LANES]; WINDOWS] {
    let mut acc = [*bias; WINDOWS];
    let rows = x[0].len();
    for r in 0..rows {
        let wf = C::widen(&w[r * chunks + c]);
        for k in 0..K {
            let xr = x[k][r];
            for l in 0..LANES {
                acc[k][l] += xr * wf[l];
            }
        }
    }
    acc
}
