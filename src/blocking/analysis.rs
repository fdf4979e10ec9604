//! What the planner needs of a volume whatever the TF, analysed once: per-block value ranges,
//! sub-box ranges and eq. 10's level errors.

use super::{block_ranges, level_errors, sub_ranges, BlockGrid, SubRanges};
use crate::volume::Volume;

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

    /// Nothing to analyse (2^{2N} tiles analyse their own way).
    pub fn none() -> Analysis {
        Analysis {
            errors: Vec::new(),
            ranges: Vec::new(),
            sub_ranges: Vec::new(),
        }
    }
}
