//! `VoxelBuffer`: the storage behind `VoxelData`, either a `Vec` the volume owns or memory it
//! shares with another owner (a numpy array handed in from Python) and reads in place. Pure CPU.
//!
//! Sharing is what lets a 1 GiB array render without a second 1 GiB copy on the host. Shared
//! memory is never written: the first mutable access copies it into an owned `Vec`
//! (copy-on-write), so that a reader's in-place fix (non-finite values, a flip) never reaches
//! the owner's array.

use std::fmt;
use std::ops::{Deref, DerefMut};
use std::sync::Arc;

/// Memory another owner keeps alive and unchanged for as long as this value lives.
pub trait SharedVoxels<T>: Send + Sync {
    fn voxels(&self) -> &[T];
}

/// Voxels of one type, x fastest: owned, or shared and read in place.
pub struct VoxelBuffer<T: 'static> {
    storage: Storage<T>,
}

enum Storage<T: 'static> {
    Owned(Vec<T>),
    Shared(Arc<dyn SharedVoxels<T>>),
}

impl<T: Clone + 'static> VoxelBuffer<T> {
    /// Voxels read in place from `owner`'s memory.
    pub fn shared(owner: Arc<dyn SharedVoxels<T>>) -> Self {
        VoxelBuffer {
            storage: Storage::Shared(owner),
        }
    }

    /// Whether the voxels are another owner's memory, read in place.
    pub fn is_shared(&self) -> bool {
        matches!(self.storage, Storage::Shared(_))
    }

    /// The voxels as a `Vec` this buffer owns, copying shared memory once.
    pub fn to_mut_vec(&mut self) -> &mut Vec<T> {
        if let Storage::Shared(owner) = &self.storage {
            self.storage = Storage::Owned(owner.voxels().to_vec());
        }
        match &mut self.storage {
            Storage::Owned(v) => v,
            Storage::Shared(_) => unreachable!("made owned above"),
        }
    }

    /// Reserves room for `more` voxels, failing rather than aborting where memory is short.
    pub fn try_reserve(&mut self, more: usize) -> Result<(), std::collections::TryReserveError> {
        self.to_mut_vec().try_reserve(more)
    }

    /// The voxels as an owned `Vec` (a copy where they were shared).
    pub fn into_vec(self) -> Vec<T> {
        match self.storage {
            Storage::Owned(v) => v,
            Storage::Shared(owner) => owner.voxels().to_vec(),
        }
    }
}

impl<T: 'static> From<Vec<T>> for VoxelBuffer<T> {
    fn from(v: Vec<T>) -> Self {
        VoxelBuffer {
            storage: Storage::Owned(v),
        }
    }
}

impl<T: 'static> FromIterator<T> for VoxelBuffer<T> {
    fn from_iter<I: IntoIterator<Item = T>>(iter: I) -> Self {
        Vec::from_iter(iter).into()
    }
}

impl<T: Clone + 'static> Extend<T> for VoxelBuffer<T> {
    fn extend<I: IntoIterator<Item = T>>(&mut self, iter: I) {
        self.to_mut_vec().extend(iter)
    }
}

impl<T: 'static> Deref for VoxelBuffer<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.storage {
            Storage::Owned(v) => v,
            Storage::Shared(owner) => owner.voxels(),
        }
    }
}

impl<T: Clone + 'static> DerefMut for VoxelBuffer<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        self.to_mut_vec()
    }
}

/// A clone of shared voxels shares them too: they are never written.
impl<T: Clone + 'static> Clone for VoxelBuffer<T> {
    fn clone(&self) -> Self {
        VoxelBuffer {
            storage: match &self.storage {
                Storage::Owned(v) => Storage::Owned(v.clone()),
                Storage::Shared(owner) => Storage::Shared(owner.clone()),
            },
        }
    }
}

impl<T: PartialEq + 'static> PartialEq for VoxelBuffer<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: fmt::Debug + 'static> fmt::Debug for VoxelBuffer<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.storage {
            Storage::Owned(_) => "owned",
            Storage::Shared(_) => "shared",
        };
        write!(f, "VoxelBuffer({kind}, {} voxels)", self.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Counted(Vec<u16>);
    impl SharedVoxels<u16> for Counted {
        fn voxels(&self) -> &[u16] {
            &self.0
        }
    }

    #[test]
    fn shared_voxels_are_read_in_place_and_copied_only_when_written() {
        let owner = Arc::new(Counted(vec![1, 2, 3]));
        let mut buffer = VoxelBuffer::shared(owner.clone());
        assert!(buffer.is_shared());
        assert_eq!(buffer.as_ptr(), owner.0.as_ptr(), "read in place");
        let copy = buffer.clone();
        assert_eq!(copy.as_ptr(), owner.0.as_ptr(), "a clone shares too");
        buffer[0] = 9;
        assert!(!buffer.is_shared());
        assert_eq!(&*buffer, &[9, 2, 3]);
        assert_eq!(
            owner.0,
            vec![1, 2, 3],
            "the owner's memory is never written"
        );
        assert_eq!(copy, VoxelBuffer::from(vec![1, 2, 3]));
    }
}
