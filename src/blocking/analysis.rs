//! What the planner needs of a volume whatever the TF, analysed once: per-block value ranges,
//! sub-box ranges and eq. 10's level errors.

use super::{block_ranges, level_errors, sub_ranges, BlockGrid, SubRanges, OCCUPANCY_CELLS};
use crate::volume::Volume;

/// What planning keeps per block besides its analysis: its level (8 bytes) and greedy-heap entry
/// (24), and its classification: the empty flag, the visible box (56), its marched parts (24 and
/// 72 a part) and their leap masks (24 and 8 a part); about 290 bytes for a block of one part,
/// rounded up to leave room for several.
pub const PLANNING_BYTES_PER_BLOCK: u64 = 512;

/// What the planner needs of the volume, whatever the TF.
pub struct Analysis {
    /// Per block and level (index = level), eq. 10's error; ∞ where a level is not a candidate.
    pub errors: Vec<Vec<f64>>,
    /// Per block, the value range of the samples it can produce.
    pub ranges: Vec<(f32, f32)>,
    /// Per block, the value ranges of its sub-boxes.
    pub sub_ranges: Vec<SubRanges>,
}

impl Analysis {
    /// Analyses `volume` over `grid`. Without `decimate` every block stays at full resolution:
    /// its lower levels are never candidates, so their errors are not computed.
    pub fn new(volume: &Volume, grid: &BlockGrid, decimate: bool) -> Analysis {
        let errors = if decimate {
            level_errors(volume, grid)
        } else {
            let mut e = vec![f64::INFINITY; grid.log2() as usize + 1];
            e[grid.log2() as usize] = 0.0;
            vec![e; grid.len()]
        };
        Analysis {
            errors,
            ranges: block_ranges(volume, grid),
            sub_ranges: sub_ranges(volume, grid),
        }
    }

    /// The most host memory an analysis of `grid` holds for data of `value_bytes` a voxel (1, 2
    /// or 4: sub-box ranges are kept in the narrowest type that holds them), and planning over it
    /// keeps per block (`PLANNING_BYTES_PER_BLOCK`). A streamed store checks it against the host
    /// limit before it reads or computes statistics, whose size its metadata alone decides.
    pub fn host_bytes(grid: &BlockGrid, value_bytes: usize) -> u64 {
        let levels = grid.log2() as usize + 1;
        let sub_boxes = grid.side().div_ceil(OCCUPANCY_CELLS).pow(3);
        let per_block = std::mem::size_of::<Vec<f64>>()
            + levels * std::mem::size_of::<f64>()
            + std::mem::size_of::<(f32, f32)>()
            + std::mem::size_of::<SubRanges>()
            + sub_boxes * 2 * value_bytes.clamp(1, 4);
        grid.len() as u64 * (per_block as u64 + PLANNING_BYTES_PER_BLOCK)
    }

    /// What it holds, in bytes (its vectors' lengths; `host_bytes` bounds it).
    pub fn held_bytes(&self) -> u64 {
        let errors: usize = self
            .errors
            .iter()
            .map(|e| std::mem::size_of::<Vec<f64>>() + std::mem::size_of_val(e.as_slice()))
            .sum();
        let sub: usize = self
            .sub_ranges
            .iter()
            .map(|s| std::mem::size_of::<SubRanges>() + s.heap_bytes())
            .sum();
        (errors + std::mem::size_of_val(self.ranges.as_slice()) + sub) as u64
    }

    /// Nothing to analyse (2^{2N} tiles analyse their own way).
    pub fn none() -> Analysis {
        Analysis {
            errors: Vec::new(),
            ranges: Vec::new(),
            sub_ranges: Vec::new(),
        }
    }
}
