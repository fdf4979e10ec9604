//! The resident blocks as the renderer holds them: each one's level, the signature its texels
//! depend on and its images; which of them a plan keeps; and the blocks a rebuild carries over.

use crate::blocking::{self, Analysis, BlockGrid, Level, Plan};
use crate::classify::Classification;
use crate::scene::Mode;
use crate::vk::GpuImage;
use glam::DVec3;
use std::collections::HashMap;

/// One resident block: its level, what its texels depend on, its images (one 3D image, or three
/// stacks, then as many gradient images), and its world box.
pub(super) struct ResidentBlock {
    pub(super) id: usize,
    pub(super) level: u32,
    pub(super) signature: Vec<Level>,
    pub(super) images: Vec<GpuImage>,
    pub(super) lo: DVec3,
    pub(super) hi: DVec3,
}

/// The blocks `plan` wants, with their level and signature; frees every block of `blocks` the
/// plan does not keep as it is, and the images past `per_block` (gradients an unshaded
/// renderer does not need).
pub(super) fn retain_planned(
    blocks: &mut Vec<ResidentBlock>,
    plan: &Plan,
    per_block: usize,
) -> Vec<(usize, u32, Vec<Level>)> {
    let grid = &plan.grid;
    let wanted: Vec<(usize, u32, Vec<Level>)> = (0..grid.len())
        .filter_map(|id| {
            let level = plan.levels[id]?;
            Some((id, level, blocking::signature(plan, grid.index(id))))
        })
        .collect();
    let keep: HashMap<usize, &Vec<Level>> = wanted.iter().map(|(id, _, s)| (*id, s)).collect();
    blocks.retain(|b| keep.get(&b.id).is_some_and(|s| **s == b.signature));
    for b in blocks.iter_mut() {
        b.images.truncate(per_block);
    }
    wanted
}

/// A time point's blocks, uploaded before it is shown.
pub(super) struct StagedTime {
    pub(super) time: usize,
    pub(super) plan: Plan,
    pub(super) analysis: Analysis,
    pub(super) classes: Classification,
    pub(super) blocks: Vec<ResidentBlock>,
}

/// Blocks carried from one renderer into the next (`SliceRenderer::rebuild`): kept where the
/// new plan keeps them, over the same grid and mode.
pub(super) struct Adopted {
    pub(super) grid: BlockGrid,
    pub(super) mode: Mode,
    pub(super) blocks: Vec<ResidentBlock>,
    pub(super) uploaded_bytes: u64,
    /// The time point the blocks hold, and the classifications made so far.
    pub(super) time: usize,
    pub(super) class_cache: super::class_cache::ClassCache,
}
