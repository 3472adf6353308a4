//! Matrix-vector products over weight matrices laid out for them, and the sigmoid.
//!
//! Every matrix row is padded with zeros to a multiple of [`LANES`] columns, so the kernels
//! work in whole 16-lane chunks without tails. Activation vectors are padded the same way and
//! their padding stays zero, so padded columns contribute exactly nothing.
//!
//! Two products cover all layers:
//!
//! - [`gemv`]: `y = W x + b` for `rows` outputs (row-major rows are dot products);
//! - [`gemv_t`]: `y = Wᵀ x + b` over the padded width, by adding `x[r]` times row `r` into `y`,
//!   which serves a tied decoder from its encoder's rows without a transposed copy.
//!
//! Each has a portable implementation and an AVX2 + FMA (+ F16C) one; [`Kernel`] picks which.

use crate::buf::Buf;
use crate::config::{Kernel, Precision};
use crate::f16::f32_to_f16;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(all(feature = "batch", target_arch = "x86_64"))]
mod avx2_batch;
mod portable;
#[cfg(feature = "batch")]
mod portable_batch;

/// Columns per chunk: two AVX2 registers of `f32`.
pub(crate) const LANES: usize = 16;

/// `n` rounded up to whole chunks.
pub(crate) fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// Storage of a weight matrix.
pub(crate) enum Store {
    F32(Buf<f32>),
    /// Halves in column order, for F16C.
    F16(Buf<u16>),
    /// Halves in pairs for the portable kernel: word `k` of each 16-column chunk holds column
    /// `k` in its low and column `k + 8` in its high half, so widening needs only 32-bit
    /// shifts and masks, which vectorise on any SIMD unit.
    F16Pairs(Buf<u32>),
}

/// A weight matrix, row-major with rows padded to `stride`.
pub(crate) struct Matrix {
    pub(crate) rows: usize,
    pub(crate) stride: usize,
    pub(crate) store: Store,
}

/// A weight that does not fit the storage format: (row, column, value).
pub(crate) type Unrepresentable = (usize, usize, f32);

/// The half of `v`, or `None` if it overflows to infinity.
fn half(v: f32) -> Option<u16> {
    let h = f32_to_f16(v);
    (h & 0x7c00 != 0x7c00).then_some(h)
}

impl Matrix {
    /// A `rows × cols` matrix with element `(r, c) = get(r, c)`, laid out for `kernel`.
    pub(crate) fn build(
        rows: usize,
        cols: usize,
        precision: Precision,
        kernel: Kernel,
        get: impl Fn(usize, usize) -> f32,
    ) -> Result<Self, Unrepresentable> {
        let stride = padded(cols);
        let store = match (precision, kernel) {
            (Precision::F32, _) => {
                let mut b = Buf::<f32>::zeroed(rows * stride);
                let s = b.as_mut_slice();
                for r in 0..rows {
                    for c in 0..cols {
                        s[r * stride + c] = get(r, c);
                    }
                }
                Store::F32(b)
            }
            (Precision::F16, Kernel::Avx2(_)) => {
                let mut b = Buf::<u16>::zeroed(rows * stride);
                let s = b.as_mut_slice();
                for r in 0..rows {
                    for c in 0..cols {
                        let v = get(r, c);
                        s[r * stride + c] = half(v).ok_or((r, c, v))?;
                    }
                }
                Store::F16(b)
            }
            (Precision::F16, Kernel::Portable) => {
                let mut b = Buf::<u32>::zeroed(rows * stride / 2);
                let s = b.as_mut_slice();
                for r in 0..rows {
                    for c in 0..cols {
                        let v = get(r, c);
                        let h = u32::from(half(v).ok_or((r, c, v))?);
                        let (chunk, lane) = (c / LANES, c % LANES);
                        let word = &mut s[(r * stride + chunk * LANES) / 2 + lane % 8];
                        *word |= if lane < 8 { h } else { h << 16 };
                    }
                }
                Store::F16Pairs(b)
            }
        };
        Ok(Self { rows, stride, store })
    }

    /// The stored numbers, padding included.
    pub(crate) fn bytes(&self) -> &[u8] {
        match &self.store {
            Store::F32(b) => b.as_bytes(),
            Store::F16(b) => b.as_bytes(),
            Store::F16Pairs(b) => b.as_bytes(),
        }
    }
}

/// `y[r] = bias[r] + Σ_c W[r, c] x[c]` for `r < m.rows`; `y` beyond `m.rows` is untouched.
///
/// `x` must have at least `m.stride` elements, `bias` and `y` at least `m.rows`.
#[inline]
pub(crate) fn gemv(kernel: Kernel, m: &Matrix, x: &[f32], bias: &[f32], y: &mut [f32]) {
    // Shapes are fixed at load; this holds for every call the engine makes.
    assert!(x.len() >= m.stride && bias.len() >= m.rows && y.len() >= m.rows, "gemv shapes");
    let (x, bias, y) = (&x[..m.stride], &bias[..m.rows], &mut y[..m.rows]);
    match (kernel, &m.store) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Kernel::Avx2` holds an `Avx2Cpu`, made only by detecting AVX2, FMA and F16C; the slices
        // have the lengths the kernel reads (checked above, `w` is `rows × stride`).
        (Kernel::Avx2(_), Store::F32(w)) => unsafe { avx2::gemv(w.as_slice(), m.stride, x, bias, y) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        (Kernel::Avx2(_), Store::F16(w)) => unsafe { avx2::gemv(w.as_slice(), m.stride, x, bias, y) },
        (_, Store::F32(w)) => portable::gemv::<portable::F32>(w.as_slice().as_chunks().0, m.stride, x, bias, y),
        (_, Store::F16(w)) => portable::gemv::<portable::F16>(w.as_slice().as_chunks().0, m.stride, x, bias, y),
        (_, Store::F16Pairs(w)) => {
            portable::gemv::<portable::F16Pairs>(w.as_slice().as_chunks().0, m.stride, x, bias, y)
        }
    }
}

/// `y[c] = bias[c] + Σ_r x[r] W[r, c]` for `c < m.stride`.
///
/// `x` must have at least `m.rows` elements, `bias` and `y` at least `m.stride`.
#[inline]
pub(crate) fn gemv_t(kernel: Kernel, m: &Matrix, x: &[f32], bias: &[f32], y: &mut [f32]) {
    assert!(x.len() >= m.rows && bias.len() >= m.stride && y.len() >= m.stride, "gemv_t shapes");
    let (x, bias, y) = (&x[..m.rows], &bias[..m.stride], &mut y[..m.stride]);
    match (kernel, &m.store) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `gemv`.
        (Kernel::Avx2(_), Store::F32(w)) => unsafe { avx2::gemv_t(w.as_slice(), m.stride, x, bias, y) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `gemv`.
        (Kernel::Avx2(_), Store::F16(w)) => unsafe { avx2::gemv_t(w.as_slice(), m.stride, x, bias, y) },
        (_, Store::F32(w)) => portable::gemv_t::<portable::F32>(w.as_slice().as_chunks().0, m.stride, x, bias, y),
        (_, Store::F16(w)) => portable::gemv_t::<portable::F16>(w.as_slice().as_chunks().0, m.stride, x, bias, y),
        (_, Store::F16Pairs(w)) => {
            portable::gemv_t::<portable::F16Pairs>(w.as_slice().as_chunks().0, m.stride, x, bias, y)
        }
    }
}

/// Windows one after another in a buffer: window `k` starts at `k * stride`.
#[cfg(feature = "batch")]
#[derive(Clone, Copy)]
pub(crate) struct Batch<'a> {
    pub(crate) data: &'a [f32],
    pub(crate) stride: usize,
}

/// [`Batch`] for outputs.
#[cfg(feature = "batch")]
pub(crate) struct BatchMut<'a> {
    pub(crate) data: &'a mut [f32],
    pub(crate) stride: usize,
}

/// [`gemv`] for `n` windows at once and the rows `rows` of `m`, each output bit for bit what
/// [`gemv`] gives for its window: `y_k[i] = bias_k[r] + Σ_c W[r, c] x_k[c]` for `r =
/// rows.start + i`, `k < n`. Every output is accumulated on its own, so any split of the rows
/// gives the same bits.
///
/// `x` needs windows of at least `m.stride` elements and `y` of at least `rows.len()`; a
/// `bias` of stride 0 is one bias for every window, else each window has its own.
#[cfg(feature = "batch")]
pub(crate) fn gemm_rows(
    kernel: Kernel,
    m: &Matrix,
    rows: core::ops::Range<usize>,
    n: usize,
    x: Batch<'_>,
    bias: Batch<'_>,
    y: BatchMut<'_>,
) {
    if n == 0 || rows.is_empty() {
        return;
    }
    let len = rows.len();
    let reach = |stride: usize, len: usize| (n - 1) * stride + len;
    // Shapes are fixed at load; this holds for every call the batched engine makes.
    assert!(
        rows.end <= m.rows
            && x.stride >= m.stride
            && x.stride.is_multiple_of(LANES)
            && x.data.len() >= reach(x.stride, m.stride)
            && (bias.stride == 0 || bias.stride >= m.rows)
            && bias.data.len() >= reach(bias.stride, m.rows)
            && y.stride >= len
            && y.data.len() >= reach(y.stride, len),
        "gemm shapes"
    );
    let (xs, bs, ys) = (x.stride, bias.stride, y.stride);
    let bias = &bias.data[rows.start..];
    // Rows `rows` of the matrix, as chunks of 16 values.
    let chunks = m.stride / LANES;
    let (from, to) = (rows.start * chunks, rows.end * chunks);
    match (kernel, &m.store) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Kernel::Avx2` holds an `Avx2Cpu`, made only by detecting AVX2, FMA and F16C; the
        // buffers reach as far as the kernel reads (checked above, `w` is `m.rows × stride` from
        // which rows `rows` are taken), and `y` is borrowed mutably, so it overlaps neither `x`
        // nor `bias`.
        (Kernel::Avx2(_), Store::F32(w)) => unsafe {
            let wp = w.as_slice()[rows.start * m.stride..rows.end * m.stride].as_ptr();
            let (xp, bp, yp) = (x.data.as_ptr(), bias.as_ptr(), y.data.as_mut_ptr());
            avx2_batch::gemm(wp, m.stride, len, n, (xp, xs), (bp, bs), (yp, ys))
        },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        (Kernel::Avx2(_), Store::F16(w)) => unsafe {
            let wp = w.as_slice()[rows.start * m.stride..rows.end * m.stride].as_ptr();
            let (xp, bp, yp) = (x.data.as_ptr(), bias.as_ptr(), y.data.as_mut_ptr());
            avx2_batch::gemm(wp, m.stride, len, n, (xp, xs), (bp, bs), (yp, ys))
        },
        (_, Store::F32(w)) => portable_batch::gemm::<portable::F32>(
            &w.as_slice().as_chunks().0[from..to],
            m.stride,
            n,
            (x.data, xs),
            (bias, bs),
            (y.data, ys),
        ),
        (_, Store::F16(w)) => portable_batch::gemm::<portable::F16>(
            &w.as_slice().as_chunks().0[from..to],
            m.stride,
            n,
            (x.data, xs),
            (bias, bs),
            (y.data, ys),
        ),
        (_, Store::F16Pairs(w)) => portable_batch::gemm::<portable::F16Pairs>(
            &w.as_slice().as_chunks().0[from..to],
            m.stride,
            n,
            (x.data, xs),
            (bias, bs),
            (y.data, ys),
        ),
    }
}

/// [`gemv_t`] for `n` windows at once and the columns of the 16-column chunks `chunks`, each
/// output bit for bit what [`gemv_t`] gives: `y_k[i] = bias[c] + Σ_r x_k[r] W[r, c]` for `c =
/// 16 * chunks.start + i`, `k < n`. Every column is accumulated on its own.
///
/// `x` needs windows of at least `m.rows` elements, `y` of at least `16 * chunks.len()`, and
/// `bias` `m.stride` elements.
#[cfg(feature = "batch")]
pub(crate) fn gemm_t_chunks(
    kernel: Kernel,
    m: &Matrix,
    chunks: core::ops::Range<usize>,
    n: usize,
    x: Batch<'_>,
    bias: &[f32],
    y: BatchMut<'_>,
) {
    if n == 0 || chunks.is_empty() {
        return;
    }
    let len = chunks.len() * LANES;
    let reach = |stride: usize, len: usize| (n - 1) * stride + len;
    assert!(
        chunks.end * LANES <= m.stride
            && x.stride >= m.rows
            && x.data.len() >= reach(x.stride, m.rows)
            && bias.len() >= m.stride
            && y.stride >= len
            && y.stride.is_multiple_of(LANES)
            && y.data.len() >= reach(y.stride, len),
        "gemm_t shapes"
    );
    let (xs, ys) = (x.stride, y.stride);
    let span = (chunks.start, chunks.end);
    match (kernel, &m.store) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `gemm_rows`.
        (Kernel::Avx2(_), Store::F32(w)) => unsafe {
            let (xp, yp) = (x.data.as_ptr(), y.data.as_mut_ptr());
            avx2_batch::gemm_t(w.as_slice().as_ptr(), m.stride, m.rows, n, (xp, xs), bias.as_ptr(), span, (yp, ys))
        },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `gemm_rows`.
        (Kernel::Avx2(_), Store::F16(w)) => unsafe {
            let (xp, yp) = (x.data.as_ptr(), y.data.as_mut_ptr());
            avx2_batch::gemm_t(w.as_slice().as_ptr(), m.stride, m.rows, n, (xp, xs), bias.as_ptr(), span, (yp, ys))
        },
        (_, Store::F32(w)) => portable_batch::gemm_t::<portable::F32>(
            w.as_slice().as_chunks().0,
            m.stride,
            m.rows,
            n,
            (x.data, xs),
            bias,
            span,
            (y.data, ys),
        ),
        (_, Store::F16(w)) => portable_batch::gemm_t::<portable::F16>(
            w.as_slice().as_chunks().0,
            m.stride,
            m.rows,
            n,
            (x.data, xs),
            bias,
            span,
            (y.data, ys),
        ),
        (_, Store::F16Pairs(w)) => portable_batch::gemm_t::<portable::F16Pairs>(
            w.as_slice().as_chunks().0,
            m.stride,
            m.rows,
            n,
            (x.data, xs),
            bias,
            span,
            (y.data, ys),
        ),
    }
}

/// `y = sigmoid(y)` element-wise.
#[inline]
pub(crate) fn sigmoid(kernel: Kernel, y: &mut [f32]) {
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Kernel::Avx2` holds an `Avx2Cpu`, made only by detecting AVX2, FMA and F16C.
        Kernel::Avx2(_) => unsafe { avx2::sigmoid(y) },
        _ => portable::sigmoid(y),
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    fn kernels() -> Vec<Kernel> {
        let mut k = std::vec![Kernel::Portable];
        k.extend(crate::config::Avx2Cpu::detect().map(Kernel::Avx2));
        k
    }

    fn layouts() -> Vec<(Precision, Kernel)> {
        let mut l = std::vec![];
        for k in kernels() {
            l.push((Precision::F32, k));
            l.push((Precision::F16, k));
        }
        l
    }

    fn value(seed: usize) -> f32 {
        let h = (seed as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
        (h as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    #[test]
    fn products_match_a_naive_loop_for_odd_shapes() {
        for (rows, cols) in [(1, 1), (3, 17), (4, 16), (5, 33), (7, 905), (13, 30), (9, 2082)] {
            for (precision, kernel) in layouts() {
                let m = Matrix::build(rows, cols, precision, kernel, |r, c| value(r * 7919 + c)).unwrap();
                let w = |r: usize, c: usize| {
                    let v = value(r * 7919 + c);
                    if precision == Precision::F16 { crate::f16::f16_to_f32(f32_to_f16(v)) } else { v }
                };
                let mut x: Vec<f32> = (0..padded(cols)).map(|c| value(c + 99)).collect();
                x[cols..].iter_mut().for_each(|v| *v = 0.0);
                let bias: Vec<f32> = (0..padded(rows.max(cols))).map(|r| value(r + 5)).collect();
                let xt: Vec<f32> = (0..rows).map(|r| value(r + 3)).collect();
                // Every kernel can read every layout; the engine pairs each with its own.
                for kernel in kernels() {
                    let mut y = std::vec![f32::NAN; rows];
                    gemv(kernel, &m, &x, &bias, &mut y);
                    for r in 0..rows {
                        let e: f64 = bias[r] as f64 + (0..cols).map(|c| w(r, c) as f64 * x[c] as f64).sum::<f64>();
                        assert!((y[r] as f64 - e).abs() < 1e-4, "{kernel:?} {rows}x{cols} row {r}");
                    }
                    let mut yt = std::vec![f32::NAN; padded(cols)];
                    gemv_t(kernel, &m, &xt, &bias, &mut yt);
                    for c in 0..padded(cols) {
                        let e: f64 = bias[c] as f64
                            + (0..rows)
                                .map(|r| if c < cols { w(r, c) as f64 * xt[r] as f64 } else { 0.0 })
                                .sum::<f64>();
                        assert!((yt[c] as f64 - e).abs() < 1e-4, "{kernel:?} {rows}x{cols} col {c}");
                    }
                }
            }
        }
    }

    #[test]
    fn sigmoid_kernels_agree() {
        let xs: Vec<f32> = (0..1000).map(|i| (i as f32 - 500.0) * 0.05).chain([f32::NAN, 1e9, -1e9]).collect();
        for kernel in kernels() {
            let mut y = xs.clone();
            sigmoid(kernel, &mut y);
            for (x, y) in xs.iter().zip(&y) {
                let e = crate::math::sigmoid(*x);
                assert!((e.is_nan() && y.is_nan()) || (e - y).abs() < 2.5e-7, "{kernel:?} {x}: {y} vs {e}");
            }
        }
    }
}
