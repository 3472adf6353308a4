//! Zero-initialised buffers aligned to a cache line, allocated once at load.

use alloc::vec;
use alloc::vec::Vec;
use core::marker::PhantomData;
use core::mem::size_of;

/// One cache line; the unit of allocation.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u8; 64]);

/// Numbers a buffer may hold: no padding, any bit pattern valid, all-zero bytes is zero.
pub(crate) trait Plain: Copy + 'static {}
impl Plain for f32 {}
impl Plain for u16 {}
impl Plain for u32 {}

/// A fixed-length, 64-byte aligned array of `T`, zeroed.
///
/// Alignment keeps the 16-lane chunks of a row inside as few cache lines as possible.
pub(crate) struct Buf<T: Plain> {
    lines: Vec<Line>,
    len: usize,
    _t: PhantomData<T>,
}

impl<T: Plain> Buf<T> {
    /// `len` zeros.
    pub(crate) fn zeroed(len: usize) -> Self {
        let bytes = len.saturating_mul(size_of::<T>());
        Self { lines: vec![Line([0; 64]); bytes.div_ceil(64)], len, _t: PhantomData }
    }

    /// A copy of `values`.
    pub(crate) fn from_slice(values: &[T]) -> Self {
        let mut b = Self::zeroed(values.len());
        b.as_mut_slice().copy_from_slice(values);
        b
    }

    pub(crate) fn as_slice(&self) -> &[T] {
        // SAFETY: the lines hold at least `len * size_of::<T>()` initialised bytes, aligned to
        // 64 (more than `T` needs), and any bit pattern is a valid `T` (`Plain`).
        unsafe { core::slice::from_raw_parts(self.lines.as_ptr().cast::<T>(), self.len) }
    }

    pub(crate) fn as_mut_slice(&mut self) -> &mut [T] {
        // SAFETY: as in `as_slice`, and `&mut self` makes the borrow unique.
        unsafe { core::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<T>(), self.len) }
    }

    /// The elements as bytes (for measuring how much a step reads).
    pub(crate) fn as_bytes(&self) -> &[u8] {
        // SAFETY: as in `as_slice`; every byte of a `Plain` value is initialised.
        unsafe { core::slice::from_raw_parts(self.lines.as_ptr().cast::<u8>(), self.len * size_of::<T>()) }
    }
}
