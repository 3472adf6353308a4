//! Row-major `f32` matrices and the few products training needs, done by `faer`.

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
    let par = if threads == 1 { Par::Seq } else { Par::rayon(threads) };
    let beta = if accumulate { Accum::Add } else { Accum::Replace };
    matmul(c.view_mut(), beta, a_view, b_view, alpha, par);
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
}
