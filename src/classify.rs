//! One transfer function's classification of the blocks, made once per TF from the volume's
//! `blocking::Analysis` and passed down: which are empty, the world box of each one's visible
//! part, and (for marched drawing) its visible parts. Pure CPU.

use crate::blocking::{self, Analysis, BlockGrid};
use crate::scene::View;
use crate::voxel_frame::VoxelFrame;
use glam::DVec3;
use rayon::prelude::*;

/// Marched blocks are drawn in parts of this many occupancy sub-boxes a side
/// (`blocking::OCCUPANCY_CELLS` voxels each).
pub const MARCH_PART: usize = 4;
/// A marched block is drawn in parts only when they hold less than this share of its visible
/// box; otherwise as that one box.
pub const MARCH_SPLIT_SHARE: f64 = 0.5;

/// A visible part of a block: its index in the block's part grid and its world box.
pub type Part = ([i64; 3], DVec3, DVec3);

/// One TF's view of the blocks, by block id.
#[derive(Clone, Default)]
pub struct Classification {
    /// Blocks whose every sample the TF makes transparent: neither resident nor drawn.
    pub empty: Vec<bool>,
    /// The world box of the part of each block that can be visible (what its slices are cut
    /// against), or `None`.
    pub occupied: Vec<Option<(DVec3, DVec3)>>,
    /// Marched drawing: the parts each block is drawn in (one box, or its visible parts where
    /// they skip enough of it); empty otherwise.
    pub parts: Vec<Vec<Part>>,
    /// Marched drawing with leaping (`with_leaps`; empty otherwise): for each part, which of its
    /// `LEAP_CELLS`³ leap cells may be visible (`leap_mask`), so that rays leap over the others.
    pub leaps: Vec<Vec<u64>>,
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
            .par_iter()
            .enumerate()
            .map(|(id, sub)| {
                let b = grid.index(id);
                // The block's range holds every sub-box's: where the TF shows all of it, the
                // whole block is occupied without a look at its sub-boxes.
                let shown = !sub.is_empty()
                    && analysis
                        .ranges
                        .get(id)
                        .is_some_and(|&r| blocking::shows_whole_range(r, &view.tf, view.range));
                let (from, to) = match shown {
                    true => ([0; 3], grid.cells(b)),
                    false => blocking::occupied_cells(grid, b, sub, &view.tf, view.range)?,
                };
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
                .into_par_iter()
                .map(|id| march_parts(grid, id, analysis, view, voxels, occupied[id]))
                .collect(),
            false => Vec::new(),
        };
        Classification {
            empty,
            occupied,
            parts,
            leaps: Vec::new(),
        }
    }

    /// Every block outside `region` made empty: neither resident nor drawn.
    pub fn keep_region(&mut self, grid: &BlockGrid, region: &crate::blocking::split::BlockRegion) {
        for id in 0..self.empty.len() {
            if !region.contains(grid.index(id)) {
                self.empty[id] = true;
                self.occupied[id] = None;
                if let Some(parts) = self.parts.get_mut(id) {
                    parts.clear();
                }
                if let Some(leaps) = self.leaps.get_mut(id) {
                    leaps.clear();
                }
            }
        }
    }

    /// The same with every marched part's leap mask, for leaping (only then worth computing).
    pub fn with_leaps(
        mut self,
        grid: &BlockGrid,
        analysis: &Analysis,
        view: &View,
        voxels: &VoxelFrame,
    ) -> Classification {
        self.leaps = self
            .parts
            .par_iter()
            .enumerate()
            .map(|(id, parts)| {
                let visible = visible_sub_boxes(grid, id, analysis, view, voxels);
                parts
                    .iter()
                    .map(|&(_, lo, hi)| match &visible {
                        Some(visible) => leap_mask((lo, hi), visible, voxels.min_spacing()),
                        None => u64::MAX,
                    })
                    .collect()
            })
            .collect();
        self
    }
}

/// Several channels' classifications (of the visible ones) as one: a block is empty only where
/// every one leaves it empty (so every block is, where none is visible), and its visible box
/// is the smallest that holds each one's. Marched blocks are drawn as that one box; with
/// `leaping` its one part leaps nowhere.
pub fn merged(
    grid: &BlockGrid,
    each: &[Classification],
    marched: bool,
    leaping: bool,
) -> Classification {
    let blocks = grid.len();
    let empty: Vec<bool> = (0..blocks)
        .map(|id| each.iter().all(|c| c.empty[id]))
        .collect();
    let occupied: Vec<Option<(DVec3, DVec3)>> = (0..blocks)
        .map(|id| {
            each.iter()
                .filter(|c| !c.empty[id])
                .filter_map(|c| c.occupied[id])
                .reduce(|(lo, hi), (a, b)| (lo.min(a), hi.max(b)))
        })
        .collect();
    let parts: Vec<Vec<Part>> = match marched {
        true => occupied
            .iter()
            .zip(&empty)
            .map(|(o, &e)| match (o, e) {
                (Some((lo, hi)), false) => vec![([0; 3], *lo, *hi)],
                _ => Vec::new(),
            })
            .collect(),
        false => Vec::new(),
    };
    let leaps = match leaping {
        true => parts.iter().map(|p| vec![u64::MAX; p.len()]).collect(),
        false => Vec::new(),
    };
    Classification {
        empty,
        occupied,
        parts,
        leaps,
    }
}

/// Leap cells per axis of a marched part's box: 4³ = 64, one bit each in its record.
pub const LEAP_CELLS: usize = 4;

/// The world boxes of block `id`'s sub-boxes that the TF may show (the rest hold only values
/// it makes transparent); `None` where the analysis has no sub-boxes.
fn visible_sub_boxes(
    grid: &BlockGrid,
    id: usize,
    analysis: &Analysis,
    view: &View,
    voxels: &VoxelFrame,
) -> Option<Vec<(DVec3, DVec3)>> {
    let b = grid.index(id);
    let sub = analysis.sub_ranges.get(id)?;
    blocking::visible_sub_boxes(grid, b, sub, &view.tf, view.range)
        .map(|(_, from, to)| voxels.cells_box(grid, b, from, to))
        .collect::<Vec<_>>()
        .into()
}

/// Which of the `LEAP_CELLS`³ equal cells of the box `(lo, hi)` may hold a visible sample: bit
/// (z·4 + y)·4 + x is set where a visible sub-box comes within `margin_of` / 20 of cell
/// (x, y, z), so that a sample the shader places a rounding error away from its cell is still
/// covered. A degenerate box leaps nowhere.
pub fn leap_mask((lo, hi): (DVec3, DVec3), visible: &[(DVec3, DVec3)], margin_of: f64) -> u64 {
    let size = (hi - lo) / LEAP_CELLS as f64;
    if size.min_element() <= 0.0 {
        return u64::MAX;
    }
    let margin = DVec3::splat(0.05 * margin_of);
    let last = (LEAP_CELLS - 1) as f64;
    let mut mask = 0u64;
    for &(s_lo, s_hi) in visible {
        let from = ((s_lo - margin - lo) / size)
            .floor()
            .clamp(DVec3::ZERO, DVec3::splat(last));
        let to = ((s_hi + margin - lo) / size)
            .floor()
            .clamp(DVec3::ZERO, DVec3::splat(last));
        if (s_hi + margin - lo).cmplt(DVec3::ZERO).any()
            || (s_lo - margin - hi).cmpgt(DVec3::ZERO).any()
        {
            continue;
        }
        for z in from.z as usize..=to.z as usize {
            for y in from.y as usize..=to.y as usize {
                for x in from.x as usize..=to.x as usize {
                    mask |= 1 << ((z * LEAP_CELLS + y) * LEAP_CELLS + x);
                }
            }
        }
    }
    mask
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leap_masks_mark_the_cells_a_visible_sub_box_reaches() {
        let (lo, hi) = (DVec3::ZERO, DVec3::splat(32.0));
        // Nothing visible: every cell is clear; a degenerate box leaps nowhere.
        assert_eq!(leap_mask((lo, hi), &[], 1.0), 0);
        assert_eq!(
            leap_mask((lo, DVec3::new(32.0, 0.0, 32.0)), &[], 1.0),
            u64::MAX
        );
        // A sub-box inside cell (1, 0, 0) only.
        let inside = (DVec3::new(9.0, 1.0, 1.0), DVec3::new(13.0, 5.0, 5.0));
        assert_eq!(leap_mask((lo, hi), &[inside], 1.0), 1 << 1);
        // One that touches the face x = 16 also reaches cell (2, 0, 0), within the margin.
        let touching = (DVec3::new(12.0, 1.0, 1.0), DVec3::new(16.0, 5.0, 5.0));
        assert_eq!(leap_mask((lo, hi), &[touching], 1.0), 0b110);
        // One wholly outside the box reaches nothing; one over all of it, everything.
        let outside = (DVec3::splat(40.0), DVec3::splat(44.0));
        assert_eq!(leap_mask((lo, hi), &[outside], 1.0), 0);
        assert_eq!(leap_mask((lo, hi), &[(lo, hi)], 1.0), u64::MAX);
        // Cell (3, 3, 3) is bit 63.
        let corner = (DVec3::splat(29.0), DVec3::splat(31.0));
        assert_eq!(leap_mask((lo, hi), &[corner], 1.0), 1 << 63);
    }
}
