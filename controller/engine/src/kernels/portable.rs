//! Plain Rust kernels in 16-lane chunks, which the compiler vectorises for the target.
//!
//! Chunks are fixed-size arrays (`as_chunks`) so the compiler sees whole 16-lane operations
//! without bounds checks and maps them onto the target's vector registers.

use super::LANES;
use crate::f16::finite_f16_to_f32;
use crate::math;

/// A 16-column chunk of stored weights.
pub(super) trait Chunk: Copy {
    /// The chunk's elements in the storage (`[f32; 16]`, `[u16; 16]` or `[u32; 8]`).
    type Stored: Copy;
    fn widen(stored: &Self::Stored) -> [f32; LANES];
}

/// `f32` weights.
#[derive(Clone, Copy)]
pub(super) struct F32;
/// Halves in column order.
#[derive(Clone, Copy)]
pub(super) struct F16;
/// Halves in pairs (see `Store::F16Pairs`).
#[derive(Clone, Copy)]
pub(super) struct F16Pairs;

impl Chunk for F32 {
    type Stored = [f32; LANES];
    #[inline(always)]
    fn widen(stored: &[f32; LANES]) -> [f32; LANES] {
        *stored
    }
}

impl Chunk for F16 {
    type Stored = [u16; LANES];
    #[inline(always)]
    fn widen(stored: &[u16; LANES]) -> [f32; LANES] {
        // `Matrix::build` stores only finite halves.
        let mut out = [0f32; LANES];
        for l in 0..LANES {
            out[l] = finite_f16_to_f32(stored[l]);
        }
        out
    }
}

impl Chunk for F16Pairs {
    type Stored = [u32; LANES / 2];
    #[inline(always)]
    fn widen(w: &[u32; LANES / 2]) -> [f32; LANES] {
        // As in `finite_f16_to_f32`: the bits placed in an f32 are the value times 2^-112,
        // corrected by one exact multiplication. Two loops, one per half of the words, keep
        // every operation a plain 32-bit lane operation.
        let scale = f32::from_bits(0x7780_0000);
        let mut out = [0f32; LANES];
        for k in 0..LANES / 2 {
            let lo = f32::from_bits((w[k] & 0x7fff) << 13) * scale;
            out[k] = f32::from_bits(lo.to_bits() | ((w[k] & 0x8000) << 16));
        }
        for k in 0..LANES / 2 {
            let hi = f32::from_bits((w[k] >> 3) & (0x7fff << 13)) * scale;
            out[k + LANES / 2] = f32::from_bits(hi.to_bits() | (w[k] & 0x8000_0000));
        }
        out
    }
}

/// Adds the 16 lanes as four 4-lane groups, then across.
#[inline(always)]
pub(super) fn sum16(a: &[f32; LANES]) -> f32 {
    let mut s = [0f32; 4];
    for l in 0..4 {
        s[l] = (a[l] + a[l + 4]) + (a[l + 8] + a[l + 12]);
    }
    (s[0] + s[2]) + (s[1] + s[3])
}

/// The 16 lane sums of one row's dot product with `x`.
///
/// Kept out of line: inlined into the row loop, the compiler vectorises it only two lanes
/// wide on x86-64's SSE2 baseline; on its own it uses full registers.
#[inline(never)]
fn row_dot<C: Chunk>(row: &[C::Stored], x: &[[f32; LANES]]) -> [f32; LANES] {
    let mut acc = [0f32; LANES];
    for (wc, xc) in row.iter().zip(x) {
        let wf = C::widen(wc);
        for l in 0..LANES {
            acc[l] += wf[l] * xc[l];
        }
    }
    acc
}

/// `y += xr * row`, out of line for the same reason as [`row_dot`].
#[inline(never)]
fn add_row<C: Chunk>(y: &mut [[f32; LANES]], row: &[C::Stored], xr: f32) {
    for (yc, wc) in y.iter_mut().zip(row) {
        let wf = C::widen(wc);
        for l in 0..LANES {
            yc[l] += xr * wf[l];
        }
    }
}

/// See [`super::gemv`]: `w` holds one row of `stride / 16` chunks per element of `y`, `x` has
/// `stride` elements, `bias` one per row.
pub(super) fn gemv<C: Chunk>(w: &[C::Stored], stride: usize, x: &[f32], bias: &[f32], y: &mut [f32]) {
    let chunks = stride / LANES;
    let (x, _) = x.as_chunks::<LANES>();
    for ((row, y), b) in w.chunks_exact(chunks).zip(y.iter_mut()).zip(bias) {
        *y = *b + sum16(&row_dot::<C>(row, x));
    }
}

/// See [`super::gemv_t`]: `x` has one element per row, `bias` and `y` have `stride`.
pub(super) fn gemv_t<C: Chunk>(w: &[C::Stored], stride: usize, x: &[f32], bias: &[f32], y: &mut [f32]) {
    let chunks = stride / LANES;
    y.copy_from_slice(bias);
    let (y, _) = y.as_chunks_mut::<LANES>();
    for (row, &xr) in w.chunks_exact(chunks).zip(x) {
        add_row::<C>(y, row, xr);
    }
}

pub(super) fn sigmoid(y: &mut [f32]) {
    for v in y {
        *v = math::sigmoid(*v);
    }
}
