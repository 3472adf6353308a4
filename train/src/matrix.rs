//! Row-major `f32` matrices and the few products training needs, done by `faer`.
//!
//! A product on several threads is split into as many blocks of the output (columns, or rows
//! when there are more rows), each a sequential faer product on one thread of the pool. Each
//! output element is accumulated exactly as in one sequential product, so the result does not
//! depend on the thread count. At the training's shapes (100 x 905 x 1358 and the like) the
//! blocks ran 1.1 to 2 times faster on the 2-core machine than faer's own parallel product in
//! isolation; in a whole PCD update the two measure the same within the machine's noise.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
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

    /// Adds `bias` to every row.
    pub fn add_row_vector(&mut self, bias: &[f32]) {
        debug_assert_eq!(bias.len(), self.cols);
        for row in self.data.chunks_exact_mut(self.cols) {
            for (x, b) in row.iter_mut().zip(bias) {
                *x += b;
            }
        }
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

    /// Applies the logistic sigmoid to every element.
    pub fn sigmoid_in_place(&mut self) {
        for x in &mut self.data {
            *x = sigmoid(*x);
        }
    }
}

/// The logistic sigmoid.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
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
fn sequential(c: MatMut<'_, f32>, beta: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>, alpha: f32) {
    matmul(c, beta, a, b, alpha, Par::Seq);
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
        assert_eq!(a.transposed().transposed(), a);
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
