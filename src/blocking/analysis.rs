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
#[derive(Clone)]
pub struct Analysis {
    /// Per block and level (index = level), eq. 10's error; ∞ where a level is not a candidate.
    pub errors: Vec<Vec<f64>>,
    /// Per block, the value range of the samples it can produce.
    pub ranges: Vec<(f32, f32)>,
    /// Per block, the value ranges of its sub-boxes.
    pub sub_ranges: Vec<SubRanges>,
    /// Several channels drawn together: each one's own analysis, its errors divided by the
    /// square of its data range's span (so that a 16-bit channel does not outweigh an 8-bit
    /// one); then `errors` is their sum, and `ranges` and `sub_ranges` the union's. Empty for
    /// one channel.
    pub channels: Vec<Analysis>,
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
            channels: Vec::new(),
        }
    }

    /// The analysis of several channels of the same grid drawn together, from each one's own
    /// and the span of its data range (see `channels`).
    pub fn of_channels(mut channels: Vec<Analysis>, spans: &[f64]) -> Analysis {
        for (channel, span) in channels.iter_mut().zip(spans) {
            let scale = 1.0 / (span * span).max(f64::MIN_POSITIVE);
            for error in channel.errors.iter_mut().flatten() {
                *error *= scale;
            }
        }
        let shown = vec![true; channels.len()];
        let errors = summed_errors(&channels, &shown);
        let ranges = (0..channels[0].ranges.len())
            .map(|id| {
                channels
                    .iter()
                    .map(|c| c.ranges[id])
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (a, b)| {
                        (lo.min(a), hi.max(b))
                    })
            })
            .collect();
        Analysis {
            errors,
            ranges,
            // Classification reads each channel's own; the union's are not needed.
            sub_ranges: Vec::new(),
            channels,
        }
    }

    /// Eq. 10's errors for planning: the channels' sum over those `shown` (every one's where
    /// this is one channel).
    pub fn errors_shown(&self, shown: &[bool]) -> std::borrow::Cow<'_, [Vec<f64>]> {
        match self.channels.is_empty() {
            true => std::borrow::Cow::Borrowed(&self.errors),
            false => std::borrow::Cow::Owned(summed_errors(&self.channels, shown)),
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
            channels: Vec::new(),
        }
    }
}

/// Per block and level, the sum of the `shown` channels' errors (0 where none is shown), ∞ where
/// the level is no candidate.
fn summed_errors(channels: &[Analysis], shown: &[bool]) -> Vec<Vec<f64>> {
    let levels = channels[0].errors.first().map_or(0, Vec::len);
    (0..channels[0].errors.len())
        .map(|id| {
            (0..levels)
                .map(|l| {
                    // A level that is no candidate in one channel is none in the union.
                    if channels.iter().any(|c| c.errors[id][l].is_infinite()) {
                        return f64::INFINITY;
                    }
                    channels
                        .iter()
                        .zip(shown)
                        .filter(|(_, &s)| s)
                        .map(|(c, _)| c.errors[id][l])
                        .sum()
                })
                .collect()
        })
        .collect()
}
