//! Adaptive 2^{3N} blocking (paper §4, eq. 9–10): the block grid, per-block levels and their
//! errors, empty space under a TF, the greedy plan under a byte budget, and the crack-free texels
//! each block uploads. Pure CPU (rayon for the per-block work); no Vulkan.
//!
//! **Layout.** Blocks tile the *cells* between voxel centres: block b along an axis covers voxel
//! indices [b·S, b·S + c] with c = min(S, n − 1 − b·S) cells (S = 2^N; the last block is partial).
//! Level m of a block keeps the samples at indices b·S + j·S/2^m, j = 0 ..= ⌈c·2^m/S⌉ (indices past
//! the volume read its last voxel, as clamp-to-edge does), so neighbours share their face samples
//! and all level-m samples lie on one lattice of spacing S/2^m across the volume. Level N is the
//! original. Every voxel is *owned* by exactly one block (the first c samples of each block, and
//! the last voxel by the last block); the shared face is the apron trilinear filtering needs.
//!
//! **No cracks.** A sample on a face, edge or corner shared by blocks at different levels takes
//! the value the coarsest of them gives it: the interpolation, on that block's lattice, of the
//! (recursively constrained) lattice values around it. Two blocks then agree on every point of
//! their shared face, so trilinear sampling is continuous across blocks at any mix of levels.
//!
//! **Errors.** R_m^B (eq. 10) is the sum over the voxels B owns of the squared difference between
//! the original and its trilinear reconstruction from level m (eq. 9), in the data's units.
//!
//! **Plan.** All non-empty blocks start at level N; while the bytes exceed the budget, the block
//! whose next level down adds the least error per byte saved is lowered (ties by block index, so
//! the plan is the same on every machine); blocks with ΔR = 0 go first, losslessly.

use crate::transfer::TransferFunction;
use crate::volume::{Volume, Voxels};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

mod analysis;
mod atlas;
mod plan;
mod ranges;
pub mod split;
mod texels;
mod tiles;

pub use analysis::{Analysis, PLANNING_BYTES_PER_BLOCK};
pub use atlas::*;
pub use plan::*;
pub use ranges::*;
pub use texels::*;
pub use tiles::*;

/// The smallest and largest block side exponent N (blocks of 8 to 128 voxels).
pub const MIN_LOG2: u32 = 3;
pub const MAX_LOG2: u32 = 7;

/// The block grid over a volume.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockGrid {
    dims: [usize; 3],
    log2: u32,
    counts: [usize; 3],
}

/// One block's place: its index in each axis.
pub type BlockIndex = [usize; 3];

impl BlockGrid {
    /// Blocks of side 2^log2 over `dims`. A volume thinner than two voxels along an axis has one
    /// block of zero cells there.
    pub fn new(dims: [usize; 3], log2: u32) -> BlockGrid {
        let side = 1usize << log2;
        let counts = dims.map(|n| (n.saturating_sub(1)).div_ceil(side).max(1));
        BlockGrid { dims, log2, counts }
    }

    /// The grid of a single block holding the whole volume at full resolution (no blocking).
    pub fn single(dims: [usize; 3]) -> BlockGrid {
        let cells = dims
            .iter()
            .map(|n| n.saturating_sub(1))
            .max()
            .unwrap_or(1)
            .max(1);
        let log2 = usize::BITS - (cells - 1).leading_zeros();
        BlockGrid {
            dims,
            log2,
            counts: [1, 1, 1],
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn log2(&self) -> u32 {
        self.log2
    }
    pub fn side(&self) -> usize {
        1 << self.log2
    }
    pub fn counts(&self) -> [usize; 3] {
        self.counts
    }
    pub fn len(&self) -> usize {
        self.counts.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn index(&self, id: usize) -> BlockIndex {
        let [cx, cy, _] = self.counts;
        [id % cx, (id / cx) % cy, id / (cx * cy)]
    }
    pub fn id(&self, b: BlockIndex) -> usize {
        b[0] + self.counts[0] * (b[1] + self.counts[1] * b[2])
    }

    /// The first voxel index of block `b` on each axis.
    pub fn origin(&self, b: BlockIndex) -> [usize; 3] {
        b.map(|i| i << self.log2)
    }

    /// Cells of block `b` on each axis (S, or fewer for the last block).
    pub fn cells(&self, b: BlockIndex) -> [usize; 3] {
        std::array::from_fn(|a| {
            let o = b[a] << self.log2;
            (self.dims[a].saturating_sub(1) - o.min(self.dims[a].saturating_sub(1)))
                .min(self.side())
        })
    }

    /// The distance between level-`level` samples, in voxels.
    pub fn step(&self, level: u32) -> usize {
        1 << (self.log2 - level)
    }

    /// Samples of block `b` at `level` on each axis.
    pub fn extent(&self, b: BlockIndex, level: u32) -> [usize; 3] {
        let step = self.step(level);
        self.cells(b).map(|c| c.div_ceil(step) + 1)
    }

    /// The voxel range block `b` owns on each axis (half-open).
    pub fn owned(&self, b: BlockIndex) -> [std::ops::Range<usize>; 3] {
        std::array::from_fn(|a| {
            let o = b[a] << self.log2;
            let end = if b[a] + 1 == self.counts[a] {
                self.dims[a]
            } else {
                o + self.side()
            };
            o..end.min(self.dims[a])
        })
    }

    /// The block that owns voxel `v`.
    pub fn owner(&self, v: [usize; 3]) -> BlockIndex {
        std::array::from_fn(|a| (v[a] >> self.log2).min(self.counts[a] - 1))
    }

    /// Blocks whose closed sample range contains lattice point `p` on every axis: one to eight.
    fn containing(&self, p: [usize; 3], mut visit: impl FnMut(BlockIndex)) {
        let per_axis: [[Option<usize>; 2]; 3] = std::array::from_fn(|a| {
            let own = (p[a] >> self.log2).min(self.counts[a] - 1);
            let below = (p[a].is_multiple_of(self.side()) && p[a] > 0 && own == p[a] >> self.log2)
                .then(|| own - 1);
            [Some(own), below]
        });
        for x in per_axis[0].iter().flatten() {
            for y in per_axis[1].iter().flatten() {
                for z in per_axis[2].iter().flatten() {
                    visit([*x, *y, *z]);
                }
            }
        }
    }
}

/// A visibility order of `ids` for an eye at voxel-index position `eye`: farthest first.
/// For a rectilinear grid, a block can only occlude blocks whose index is farther from the eye's
/// block on every axis, so decreasing Manhattan distance of block indices is back to front.
pub fn back_to_front(grid: &BlockGrid, ids: &mut [usize], eye: [f64; 3]) {
    let side = grid.side() as f64;
    let eye_block: [i64; 3] = std::array::from_fn(|a| {
        let cell = (eye[a] / side).floor();
        cell.clamp(-1.0, grid.counts()[a] as f64) as i64
    });
    let distance = |id: usize| -> i64 {
        let b = grid.index(id);
        (0..3).map(|a| (b[a] as i64 - eye_block[a]).abs()).sum()
    };
    ids.sort_by(|&x, &y| distance(y).cmp(&distance(x)).then(x.cmp(&y)));
}

#[cfg(test)]
mod tests;
