//! The resident blocks as the renderer holds them: each one's level, the signature its texels
//! depend on and its images; which of them a plan keeps; and the blocks a rebuild carries over.

use super::images::{images_per_block, Role};
use super::layout::Layout;
use crate::blocking::{self, Analysis, BlockGrid, Level, Plan};
use crate::classify::Classification;
use crate::scene::Mode;
use crate::vk::GpuImage;
use glam::DVec3;
use std::collections::HashMap;

/// One resident block: its level, what its texels depend on, its images (for each scalar role
/// one 3D image or three stacks, then as many gradient images), and its world box.
pub(super) struct ResidentBlock {
    pub(super) id: usize,
    pub(super) level: u32,
    pub(super) signature: Vec<Level>,
    /// The roles of its scalar images, in order (`images::block_images`).
    pub(super) scalars: Vec<Role>,
    pub(super) images: Vec<GpuImage>,
    pub(super) lo: DVec3,
    pub(super) hi: DVec3,
}

/// The images a plan wants each block to hold: its scalar roles, one image of each per axis,
/// and gradients when shaded.
#[derive(Clone, Copy)]
pub(super) struct WantedImages<'a> {
    pub(super) scalars: &'a [Role],
    pub(super) axes: usize,
    pub(super) shaded: bool,
}

impl WantedImages<'_> {
    /// What a block of `layout` holds for the scalar roles `scalars`.
    pub(super) fn new<'a>(layout: &Layout, scalars: &'a [Role]) -> WantedImages<'a> {
        WantedImages {
            scalars,
            axes: layout.draw.axes(),
            shaded: layout.draw.shaded,
        }
    }

    /// What a block in the single pass's atlas holds of its own: nothing.
    pub(super) fn none() -> WantedImages<'static> {
        WantedImages {
            scalars: &[],
            axes: 1,
            shaded: false,
        }
    }

    pub(super) fn per_block(&self) -> usize {
        images_per_block(self.axes, self.shaded, self.scalars)
    }
}

/// The blocks `plan` wants, with their level and signature; frees every block of `blocks` the
/// plan does not keep as it is, and the images a kept block no longer needs (gradients an
/// unshaded renderer does not, a channel now hidden). What a kept block lacks (gradients, a
/// channel shown again) `SliceRenderer::make_resident` adds.
pub(super) fn retain_planned(
    blocks: &mut Vec<ResidentBlock>,
    plan: &Plan,
    images: WantedImages,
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
        keep_wanted_images(b, images);
    }
    wanted
}

/// Frees block `b`'s images of roles `wanted` does not name; its roles become those it holds
/// of `wanted`'s, in `wanted`'s order.
fn keep_wanted_images(b: &mut ResidentBlock, wanted: WantedImages) {
    let axes = wanted.axes;
    let held = b.scalars.len();
    let mut images: Vec<Option<GpuImage>> = std::mem::take(&mut b.images)
        .into_iter()
        .map(Some)
        .collect();
    let mut kept = Vec::with_capacity(wanted.per_block());
    let mut roles = Vec::with_capacity(wanted.scalars.len());
    for role in wanted.scalars {
        if let Some(at) = b.scalars.iter().position(|r| r == role) {
            kept.extend(
                images[at * axes..(at + 1) * axes]
                    .iter_mut()
                    .filter_map(Option::take),
            );
            roles.push(*role);
        }
    }
    if wanted.shaded {
        kept.extend(images.iter_mut().skip(held * axes).filter_map(Option::take));
    }
    b.scalars = roles;
    b.images = kept;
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
