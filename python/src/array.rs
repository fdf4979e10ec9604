//! A numpy array's memory as a volume's voxels, read in place: a reference to the array keeps
//! its memory alive, and numpy refuses to resize an array that others refer to.

use numpy::{Element, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use std::ops::Range;
use std::ptr::NonNull;
use volslice::volume::SharedVoxels;

/// One channel's voxels within a C-contiguous numpy array.
pub struct ArrayVoxels<T: Element> {
    /// The array, held so that its memory stays.
    _array: Py<PyAny>,
    first: NonNull<T>,
    len: usize,
}

// SAFETY: the pointer is into memory the held array keeps alive; this type only reads it, and
// a `Py` may be sent and shared between threads.
unsafe impl<T: Element> Send for ArrayVoxels<T> {}
// SAFETY: as for Send: shared reads of memory that outlives every reference handed out.
unsafe impl<T: Element> Sync for ArrayVoxels<T> {}

impl<T: Element> ArrayVoxels<T> {
    /// Items `part` of `array`, which must be a C-contiguous array of `T`; `None` where the
    /// part lies outside it.
    pub fn new(array: &Bound<'_, PyAny>, part: Range<usize>) -> PyResult<Option<Self>> {
        let typed = array.cast::<PyArrayDyn<T>>()?;
        let readonly = typed.try_readonly()?;
        let all = readonly.as_slice()?;
        let Some(voxels) = all.get(part) else {
            return Ok(None);
        };
        Ok(Some(ArrayVoxels {
            _array: array.clone().unbind(),
            first: NonNull::from(voxels).cast(),
            len: voxels.len(),
        }))
    }
}

impl<T: Element> SharedVoxels<T> for ArrayVoxels<T> {
    fn voxels(&self) -> &[T] {
        // SAFETY: `first` and `len` came from a slice of the array's C-contiguous memory,
        // which lives as long as the array does, and `self` holds the array. numpy refuses to
        // resize an array with other references. Python code may still write the array while
        // it renders: a race the docs name (the voxels read are then a mix of old and new
        // values, as with any reader of shared memory).
        unsafe { std::slice::from_raw_parts(self.first.as_ptr(), self.len) }
    }
}
