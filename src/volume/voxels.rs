//! `Voxels`: voxel values by index, what block texels, value ranges, eq. 10's errors and
//! gradients are made from, whether the whole volume is in memory (`Volume`) or only the part
//! one block needs (`Brick`, read from a store's level). Pure CPU.

use super::{Volume, VoxelData};

/// Voxel values by index (x, y, z) in the full volume's lattice. Callers clamp `p` into `dims`.
pub trait Voxels: Sync {
    /// The full volume's dims (not a brick's).
    fn dims(&self) -> [usize; 3];
    /// The value at `p`, in the data's units. `p` lies inside `dims`; a brick also requires it to
    /// lie inside the region it was read for.
    fn at(&self, p: [usize; 3]) -> f32;
}

impl Voxels for Volume {
    #[inline]
    fn dims(&self) -> [usize; 3] {
        Volume::dims(self)
    }

    #[inline]
    fn at(&self, p: [usize; 3]) -> f32 {
        self.data().get(self.index(p[0], p[1], p[2]))
    }
}

/// The voxels of one region of a volume, read from one level of a point-sampled pyramid: level
/// `k` holds the full lattice's points `min(i·2^k, dims − 1)` on each axis, so a block planned at
/// a step of 2^k (or coarser) finds every sample it needs here, exactly.
#[derive(Clone, Debug)]
pub struct Brick {
    /// The full volume's dims.
    full: [usize; 3],
    /// log2 of the level's step.
    shift: u32,
    /// The region's first index in the level's lattice, and its size there.
    origin: [usize; 3],
    size: [usize; 3],
    data: VoxelData,
}

/// The dims of pyramid level `shift` of a volume of `full` dims: `ceil((n − 1) / 2^k) + 1` a side,
/// the last index holding the volume's last voxel.
pub fn level_dims(full: [usize; 3], shift: u32) -> [usize; 3] {
    full.map(|n| (n.saturating_sub(1)).div_ceil(1 << shift) + 1)
}

/// The index in pyramid level `shift` of full-lattice index `p` of an axis of `n` voxels, which
/// is a multiple of 2^k or the axis's last voxel.
#[inline]
pub fn level_index(p: usize, n: usize, shift: u32) -> usize {
    if p + 1 >= n {
        (n.saturating_sub(1)).div_ceil(1 << shift)
    } else {
        debug_assert!(
            p.is_multiple_of(1 << shift),
            "{p} is not on level {shift}'s lattice"
        );
        p >> shift
    }
}

impl Brick {
    /// A brick of `data` (x fastest, `size` a side) at `origin` in level `shift` of a volume of
    /// `full` dims.
    pub fn new(
        full: [usize; 3],
        shift: u32,
        origin: [usize; 3],
        size: [usize; 3],
        data: VoxelData,
    ) -> Brick {
        assert_eq!(
            data.len(),
            size.iter().product::<usize>(),
            "brick data and size"
        );
        Brick {
            full,
            shift,
            origin,
            size,
            data,
        }
    }

    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    /// The bytes its voxels take in memory.
    pub fn bytes(&self) -> u64 {
        (self.data.len() * self.data.bytes_per_voxel()) as u64
    }
}

impl Voxels for Brick {
    fn dims(&self) -> [usize; 3] {
        self.full
    }

    #[inline]
    fn at(&self, p: [usize; 3]) -> f32 {
        let l: [usize; 3] =
            std::array::from_fn(|a| level_index(p[a], self.full[a], self.shift) - self.origin[a]);
        debug_assert!(
            (0..3).all(|a| l[a] < self.size[a]),
            "{p:?} outside the brick"
        );
        self.data
            .get(l[0] + self.size[0] * (l[1] + self.size[1] * l[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::ScalarType;

    #[test]
    fn level_lattice_holds_the_last_voxel() {
        assert_eq!(level_dims([41, 42, 1], 1), [21, 22, 1]);
        assert_eq!(level_dims([42, 33, 32], 2), [12, 9, 9]);
        assert_eq!(level_index(40, 41, 1), 20);
        assert_eq!(level_index(41, 42, 1), 21);
        assert_eq!(level_index(40, 42, 2), 10);
        assert_eq!(level_index(41, 42, 2), 11);
    }

    #[test]
    fn a_brick_reads_what_the_volume_holds_on_its_lattice() {
        let dims = [11, 7, 5];
        let values: Vec<f32> = (0..dims.iter().product::<usize>())
            .map(|i| i as f32)
            .collect();
        let volume = Volume::new(
            "v",
            dims,
            [1.0; 3],
            VoxelData::F32(values.into()),
            ScalarType::F32,
        )
        .unwrap();
        // Level 1, region x 2..=5 of the level (full 4, 6, 8, 10), y 0..=3, z 1..=2.
        let (origin, size) = ([2, 0, 1], [4, 4, 2]);
        let mut data = Vec::new();
        for k in 0..size[2] {
            for j in 0..size[1] {
                for i in 0..size[0] {
                    let p: [usize; 3] = std::array::from_fn(|a| ([i, j, k][a] + origin[a]) * 2);
                    let p = std::array::from_fn(|a| p[a].min(dims[a] - 1));
                    data.push(volume.at(p));
                }
            }
        }
        let brick = Brick::new(dims, 1, origin, size, VoxelData::F32(data.into()));
        for p in [[4, 0, 2], [10, 6, 4], [6, 4, 2], [8, 2, 4]] {
            assert_eq!(brick.at(p), volume.at(p), "{p:?}");
        }
    }
}
