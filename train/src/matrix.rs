//! Row-major `f32` matrices and the few products training needs, done by the `gemm` crate
//! (faer's dense kernels) on faer's matrix views.
//!
//! A product on several threads is split into as many blocks of the output (columns, or rows
//! when there are more rows), each a sequential product on one thread of the pool. Each
//! output element is accumulated exactly as in one sequential product, so the result does not
//! depend on the thread count. At the training's shapes (100 x 905 x 1358 and the like) the
//! blocks ran 1.1 to 2 times faster on the 2-core machine than faer's own parallel product in
//! isolation, and `gemm`'s kernels called directly 3 to 18 % faster than faer's `matmul`.

use faer::{Accum, MatMut, MatRef};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A dense row-major matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mat {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// `rows * cols` values, row after row.
    pub data: Vec<f32>,
}

/// Whether an operand is used as it is or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// As stored.
    N,
    /// Transposed.
    T,
}

impl Default for Mat {
    fn default() -> Self {
        Mat::zeros(0, 0)
    }
}

impl Mat {
    /// A matrix of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, data: vec![0.0; rows * cols] }
    }

    /// A matrix from row-major data.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), rows * cols, "matrix data does not fit {rows} x {cols}");
        Self { rows, cols, data }
    }

    /// Row `r`.
    pub fn row(&self, r: usize) -> &[f32] {
        &self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// Row `r`, mutable.
    pub fn row_mut(&mut self, r: usize) -> &mut [f32] {
        &mut self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// Resizes to `rows` x `cols` keeping the allocation where it can (contents unspecified).
    pub fn resize(&mut self, rows: usize, cols: usize) {
        self.rows = rows;
        self.cols = cols;
        self.data.resize(rows * cols, 0.0);
    }

    /// The transpose, as a new matrix.
    pub fn transposed(&self) -> Mat {
        let mut t = Mat::zeros(self.cols, self.rows);
        for r in 0..self.rows {
            for c in 0..self.cols {
                t.data[c * self.rows + r] = self.data[r * self.cols + c];
            }
        }
        t
    }

    fn view(&self) -> MatRef<'_, f32> {
        MatRef::from_row_major_slice(&self.data, self.rows, self.cols)
    }

    fn view_mut(&mut self) -> MatMut<'_, f32> {
        MatMut::from_row_major_slice_mut(&mut self.data, self.rows, self.cols)
    }

    /// Column sums, scaled by `alpha`, added into `out`.
    pub fn add_column_sums_into(&self, alpha: f32, out: &mut [f32]) {
        debug_assert_eq!(out.len(), self.cols);
        for row in self.data.chunks_exact(self.cols) {
            for (o, x) in out.iter_mut().zip(row) {
                *o += alpha * x;
            }
        }
    }

    /// Calls `f(r, row)` for every row `r`, on the thread pool unless `threads` is 1 or the
    /// matrix is small. Between the products this keeps the pool's threads busy (and awake: a
    /// product after a long single-threaded pass ran up to a fifth slower).
    pub fn for_each_row(&mut self, threads: usize, f: impl Fn(usize, &mut [f32]) + Sync + Send) {
        let cols = self.cols.max(1);
        self.for_each_row_block(threads, ROWS_PER_TASK, |k, block| {
            for (i, row) in block.chunks_exact_mut(cols).enumerate() {
                f(k * ROWS_PER_TASK + i, row);
            }
        });
    }

    /// Calls `f(k, block)` for every block `k` of `rows_per_block` rows (the last may be
    /// shorter), on the thread pool unless `threads` is 1 or the matrix is small.
    pub fn for_each_row_block(
        &mut self,
        threads: usize,
        rows_per_block: usize,
        f: impl Fn(usize, &mut [f32]) + Sync + Send,
    ) {
        let len = (self.cols * rows_per_block).max(1);
        if threads == 1 || self.data.len() < PARALLEL_MIN_ELEMENTS {
            self.data.chunks_mut(len).enumerate().for_each(|(k, block)| f(k, block));
        } else {
            self.data.par_chunks_mut(len).enumerate().for_each(|(k, block)| f(k, block));
        }
    }

    /// As [`Mat::for_each_row`], with the same row of `other` (of the same shape) beside each.
    pub fn for_each_row_with(
        &mut self,
        other: &mut Mat,
        threads: usize,
        f: impl Fn(usize, &mut [f32], &mut [f32]) + Sync + Send,
    ) {
        assert_eq!((self.rows, self.cols), (other.rows, other.cols), "shapes differ");
        let cols = self.cols.max(1);
        if threads == 1 || self.data.len() < PARALLEL_MIN_ELEMENTS {
            let rows = self.data.chunks_exact_mut(cols).zip(other.data.chunks_exact_mut(cols));
            rows.enumerate().for_each(|(r, (a, b))| f(r, a, b));
        } else {
            let rows = self.data.par_chunks_exact_mut(cols).zip(other.data.par_chunks_exact_mut(cols));
            rows.enumerate().with_min_len(ROWS_PER_TASK).for_each(|(r, (a, b))| f(r, a, b));
        }
    }
}

/// Element-wise passes over fewer elements than this stay on the calling thread.
const PARALLEL_MIN_ELEMENTS: usize = 1 << 14;
/// Rows of an element-wise task.
const ROWS_PER_TASK: usize = 4;

/// The logistic sigmoid.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `e^x` to within 2 ulp, for `x` below 88.7 (and 0 below -87.3), with no branch or call:
/// a loop of sigmoids compiles to vector instructions, where the library's `exp` is one call
/// per element. `x = n ln 2 + r` with `|r| <= ln 2 / 2`, a degree-6 polynomial for `e^r`
/// (Cephes' `expf`), and `2^n` built in the exponent bits.
#[inline]
fn exp(x: f32) -> f32 {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    // ln 2 in two parts, so that `n * LN2_HI` is exact.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding and taking away 1.5 * 2^23 rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.3, 88.7);
    let n = (x * LOG2_E + ROUND) - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.987_569_1e-4;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 0.166_666_65;
    let p = p * r + 0.5;
    let e_r = p * r * r + r + 1.0;
    // n is in -126..=128: 2^n from its biased exponent (n = 128 only near 88.7, where e_r < 1).
    let n = n as i32;
    let half = n / 2;
    e_r * f32::from_bits(((half + 127) as u32) << 23) * f32::from_bits(((n - half + 127) as u32) << 23)
}

/// `c = alpha * op(a) * op(b) (+ c if accumulate)`, computed on `threads` threads (0: all).
pub fn gemm(c: &mut Mat, accumulate: bool, a: &Mat, op_a: Op, b: &Mat, op_b: Op, alpha: f32, threads: usize) {
    let a_view = match op_a {
        Op::N => a.view(),
        Op::T => a.view().transpose(),
    };
    let b_view = match op_b {
        Op::N => b.view(),
        Op::T => b.view().transpose(),
    };
    let (m, n) = (a_view.nrows(), b_view.ncols());
    assert_eq!(a_view.ncols(), b_view.nrows(), "inner dimensions differ");
    if !accumulate {
        c.resize(m, n);
    }
    assert_eq!((c.rows, c.cols), (m, n), "output shape differs");
    let beta = if accumulate { Accum::Add } else { Accum::Replace };
    let threads = if threads == 0 { rayon::current_num_threads() } else { threads };
    let macs = m * n * a_view.ncols();
    if threads <= 1 || macs < SPLIT_MIN_MACS {
        sequential(c.view_mut(), beta, a_view, b_view, alpha);
    } else {
        split_product(c.view_mut(), beta, a_view, b_view, alpha, threads);
    }
}

/// Clears the upper halves of the AVX registers after a product on this thread (VZEROUPPER).
/// faer's kernels leave them dirty, and the SSE code after them on the same thread (the
/// sigmoid's `exp`, the sampling) then ran many times slower: on one thread, a PCD update of
/// the command RBM took 3 ms instead of 0.16.
fn clear_upper_registers() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { std::arch::x86_64::_mm256_zeroupper() }
    }
}

/// Products smaller than this many multiply-adds run on one thread: a split costs more.
const SPLIT_MIN_MACS: usize = 1 << 20;
/// Blocks are whole multiples of this many columns or rows (the products' register tiles).
const SPLIT_ALIGN: usize = 16;

/// `c = alpha * a * b (+ c)` in `parts` blocks of `c`'s columns or rows, one per task.
fn split_product(c: MatMut<'_, f32>, beta: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>, alpha: f32, parts: usize) {
    let by_columns = c.ncols() >= c.nrows();
    let len = if by_columns { c.ncols() } else { c.nrows() };
    let block = len.div_ceil(parts).next_multiple_of(SPLIT_ALIGN).max(SPLIT_ALIGN);
    rayon::scope(|s| {
        let (mut c, mut a, mut b) = (c, a, b);
        while (if by_columns { c.ncols() } else { c.nrows() }) > block {
            let (c0, a0, b0);
            if by_columns {
                ((c0, c), (b0, b)) = (c.split_at_col_mut(block), b.split_at_col(block));
                a0 = a;
            } else {
                ((c0, c), (a0, a)) = (c.split_at_row_mut(block), a.split_at_row(block));
                b0 = b;
            }
            s.spawn(move |_| sequential(c0, beta, a0, b0, alpha));
        }
        sequential(c, beta, a, b, alpha);
    });
}

/// `c = alpha * a * b (+ c)` on this thread, its AVX registers cleared after.
fn sequential(mut c: MatMut<'_, f32>, beta: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>, alpha: f32) {
    let (m, n, k) = (c.nrows(), c.ncols(), a.ncols());
    let read_dst = matches!(beta, Accum::Add);
    if k == 0 {
        // An empty sum: nothing to add, or zeros.
        if !read_dst {
            c.fill(0.0);
        }
        return;
    }
    // SAFETY: the pointers and strides are those of views that hold m x k, k x n and m x n
    // elements, and the output view is borrowed mutably for the call.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_ptr_mut(),
            c.col_stride(),
            c.row_stride(),
            read_dst,
            a.as_ptr(),
            a.col_stride(),
            a.row_stride(),
            b.as_ptr(),
            b.col_stride(),
            b.row_stride(),
            1.0,
            alpha,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
    clear_upper_registers();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_naive_loops() {
        let a = Mat::from_vec(2, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let b = Mat::from_vec(3, 2, vec![7.0, 8.0, 9.0, 10.0, 11.0, 12.0]);
        let mut c = Mat::zeros(0, 0);
        gemm(&mut c, false, &a, Op::N, &b, Op::N, 1.0, 1);
        assert_eq!(c.data, vec![58.0, 64.0, 139.0, 154.0]);
        // a^T a^T... (3x2)(2x3) = 3x3 via a^T * b^T.
        gemm(&mut c, false, &a, Op::T, &b, Op::T, 1.0, 2);
        let want = [
            1.0 * 7.0 + 4.0 * 8.0,
            1.0 * 9.0 + 4.0 * 10.0,
            1.0 * 11.0 + 4.0 * 12.0,
            2.0 * 7.0 + 5.0 * 8.0,
            2.0 * 9.0 + 5.0 * 10.0,
            2.0 * 11.0 + 5.0 * 12.0,
            3.0 * 7.0 + 6.0 * 8.0,
            3.0 * 9.0 + 6.0 * 10.0,
            3.0 * 11.0 + 6.0 * 12.0,
        ];
        assert_eq!(c.data, want);
        gemm(&mut c, true, &a, Op::T, &b, Op::T, -1.0, 1);
        assert!(c.data.iter().all(|&x| x == 0.0));
        // An inner dimension of 0 gives zeros, or leaves what it adds to.
        let (empty_a, empty_b) = (Mat::zeros(2, 0), Mat::zeros(0, 3));
        gemm(&mut c, false, &empty_a, Op::N, &empty_b, Op::N, 1.0, 1);
        assert_eq!((c.rows, c.cols, c.data.clone()), (2, 3, vec![0.0; 6]));
        c.data.fill(4.0);
        gemm(&mut c, true, &empty_a, Op::N, &empty_b, Op::N, 1.0, 1);
        assert_eq!(c.data, vec![4.0; 6]);
        assert_eq!(a.transposed().transposed(), a);
    }

    /// The branch-free `exp` is within 2 ulp of the exact value over the whole range the
    /// sigmoid meets, and the sigmoid saturates cleanly.
    #[test]
    fn exp_and_sigmoid_are_accurate() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let exact = (x as f64).exp();
            let ulp = (exact as f32).to_bits();
            let got = exp(x).to_bits();
            worst = worst.max((got as f64 - ulp as f64).abs());
            x += 0.000_37;
        }
        assert!(worst <= 2.0, "{worst} ulp");
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(200.0), 1.0);
        assert!(sigmoid(-200.0) < 1e-38);
        assert!(sigmoid(f32::NAN).is_nan());
        assert!((sigmoid(-30.0) as f64 - 1.0 / (1.0 + 30f64.exp())).abs() < 1e-19);
        assert!(sigmoid(f32::MAX) == 1.0 && sigmoid(f32::MIN) < 1e-38);
    }

    /// Split over threads, a product is the same bits as on one thread, for shapes split by
    /// columns and by rows, into blocks that are and are not whole register tiles.
    #[test]
    fn split_products_are_the_sequential_bits() {
        let value = |i: usize| ((i * 2_654_435_761) % 1999) as f32 / 999.0 - 1.0;
        let mat = |r, c, seed| Mat::from_vec(r, c, (0..r * c).map(|i| value(i + seed)).collect());
        for (m, k, n, op_a, op_b) in [
            (100, 905, 130, Op::N, Op::N),
            (37, 300, 517, Op::N, Op::T),
            (905, 100, 258, Op::T, Op::N),
            (601, 33, 70, Op::N, Op::N),
        ] {
            let a = if op_a == Op::N { mat(m, k, 1) } else { mat(k, m, 1) };
            let b = if op_b == Op::N { mat(k, n, 7) } else { mat(n, k, 7) };
            let mut one = mat(m, n, 3);
            gemm(&mut one, true, &a, op_a, &b, op_b, 0.5, 1);
            for threads in [2, 3, 5] {
                let mut split = mat(m, n, 3);
                gemm(&mut split, true, &a, op_a, &b, op_b, 0.5, threads);
                assert!(
                    one.data.iter().zip(&split.data).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{m}x{k}x{n} on {threads} threads"
                );
            }
        }
    }
}
