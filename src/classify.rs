//! What the volume holds for the planner, analysed once (per-block value ranges, sub-box ranges
//! and eq. 10's level errors), and one transfer function's classification of the blocks, made
//! once per TF and passed down: which are empty, the world box of each one's visible part, and
//! (for marched drawing) its visible parts. Pure CPU.

use crate::blocking::{self, BlockGrid, SubRanges};
use crate::scene::View;
use crate::volume::Volume;
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;

/// Marched blocks are drawn in parts of this many occupancy sub-boxes a side
/// (`blocking::OCCUPANCY_CELLS` voxels each).
pub const MARCH_PART: usize = 4;
/// A marched block is drawn in parts only when they hold less than this share of its visible
/// box; otherwise as that one box.
pub const MARCH_SPLIT_SHARE: f64 = 0.5;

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
            blocking::level_errors(volume, grid)
        } else {
            let mut e = vec![f64::INFINITY; grid.log2() as usize + 1];
            e[grid.log2() as usize] = 0.0;
            vec![e; grid.len()]
        };
        Analysis {
            errors,
            ranges: blocking::block_ranges(volume, grid),
            sub_ranges: blocking::sub_ranges(volume, grid),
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

/// A visible part of a block: its index in the block's part grid and its world box.
pub type Part = ([i64; 3], DVec3, DVec3);

/// One TF's view of the blocks, by block id.
#[derive(Default)]
pub struct Classification {
    /// Blocks whose every sample the TF makes transparent: neither resident nor drawn.
    pub empty: Vec<bool>,
    /// The world box of the part of each block that can be visible (what its slices are cut
    /// against), or `None`.
    pub occupied: Vec<Option<(DVec3, DVec3)>>,
    /// Marched drawing: the parts each block is drawn in (one box, or its visible parts where
    /// they skip enough of it); empty otherwise.
    pub parts: Vec<Vec<Part>>,
}

impl Classification {
    pub fn new(
        grid: &BlockGrid,
        analysis: &Analysis,
        view: &View,
        voxels: &VoxelFrame,
        marched: bool,
    ) -> Classification {
        let mut empty = blocking::empty_blocks(&analysis.ranges, &view.tf, view.range);
        let occupied: Vec<_> = analysis
            .sub_ranges
            .iter()
            .enumerate()
            .map(|(id, sub)| {
                let b = grid.index(id);
                let (from, to) = blocking::occupied_cells(grid, b, sub, &view.tf, view.range)?;
                clipped(voxels.cells_box(grid, b, from, to), view.clip_box)
            })
            .collect();
        // A block wholly outside the crop box draws nothing, so it is not resident either.
        for (id, e) in empty.iter_mut().enumerate() {
            *e |= view.clip_box.is_some()
                && clipped(voxels.block_box(grid, grid.index(id)), view.clip_box).is_none();
        }
        let parts = match marched {
            true => (0..occupied.len())
                .map(|id| march_parts(grid, id, analysis, view, voxels, occupied[id]))
                .collect(),
            false => Vec::new(),
        };
        Classification {
            empty,
            occupied,
            parts,
        }
    }
}

/// The world box cut to the crop box, or `None` where nothing of it is left.
fn clipped((lo, hi): (DVec3, DVec3), clip: Option<(DVec3, DVec3)>) -> Option<(DVec3, DVec3)> {
    let Some((c_lo, c_hi)) = clip else {
        return Some((lo, hi));
    };
    let (lo, hi) = (lo.max(c_lo), hi.min(c_hi));
    (lo.cmplt(hi).all()).then_some((lo, hi))
}

/// The parts block `id` is marched in: its visible parts, or its visible box as one part where
/// the parts would not skip enough (each part costs a fragment per pixel).
fn march_parts(
    grid: &BlockGrid,
    id: usize,
    analysis: &Analysis,
    view: &View,
    voxels: &VoxelFrame,
    occupied: Option<(DVec3, DVec3)>,
) -> Vec<Part> {
    let Some((lo, hi)) = occupied else {
        return Vec::new();
    };
    let b = grid.index(id);
    let sub = &analysis.sub_ranges[id];
    let parts: Vec<Part> = blocking::occupied_parts(grid, b, sub, &view.tf, view.range, MARCH_PART)
        .into_iter()
        .filter_map(|(part, from, to)| {
            let (lo, hi) = clipped(voxels.cells_box(grid, b, from, to), view.clip_box)?;
            Some((part.map(|p| p as i64), lo, hi))
        })
        .collect();
    let volume = |lo: DVec3, hi: DVec3| (hi - lo).element_product();
    let in_parts: f64 = parts.iter().map(|&(_, lo, hi)| volume(lo, hi)).sum();
    if in_parts > MARCH_SPLIT_SHARE * volume(lo, hi) {
        vec![([0; 3], lo, hi)]
    } else {
        parts
    }
}
