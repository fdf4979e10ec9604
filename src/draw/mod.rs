//! A frame's drawing as plain data, computed without a device: the frame's setup from its view
//! (planes, stack, slabs, pixel rays, push constants), the proxy geometry the cutter writes for
//! each resident block (by id and level), the vertex types the shaders mirror, where a run of
//! draws reaches on screen, and the most vertices any view needs. `render` records what this
//! decides; `vk::vertices` maps the vertex types. Pure CPU.

mod capacity;
mod cutter;
mod footprint;
mod pages;
mod setup;
mod vertices;

#[cfg(test)]
mod tests;

pub use capacity::{vertex_capacity, BOX_FACE_VERTICES};
pub use cutter::{BlockRef, CutScratch, Cutter, DrawList, VERTICES_PER_QUAD, VERTICES_PER_SLICE};
pub use footprint::{footprint, volume_scissor, Screen};
pub use pages::{
    PageCells, PageSources, PageTables, SinglePassFrame, SlotRef, BLOCK_ENTRY_BYTES, BOX_BYTES,
    PAGE_BYTES,
};
pub use setup::{
    lighting, FrameSetup, MarchPlanes, SetupInputs, SlicePushConstants, SliceSetup,
    SLABS_PER_FRAME, STACK_HYSTERESIS,
};
pub use vertices::{
    slot_position, MarchRecord, OutlineVertex, SliceVertex, Slot, TileVertex, MARCH_RECORD_SLOTS,
    SLOT_BYTES,
};

use crate::config::{Order, RenderConfig};
use crate::scene::{Mode, TfClassification};
use crate::voxel_frame::VoxelFrame;

/// What a renderer draws with, fixed for its life, as the CPU side of drawing needs it.
#[derive(Clone, Debug)]
pub struct DrawLayout {
    pub config: RenderConfig,
    pub order: Order,
    /// Marched blocks: the opacity a front-to-back ray stops at inside a block (1: only when
    /// fully opaque), or above 1 for back to front (march.vert's `in_tex_scale.w`).
    pub march_stop: Option<f32>,
    pub voxels: VoxelFrame,
    pub size: [u32; 2],
    pub shaded: bool,
    /// The value range the gradient images were made for.
    pub gradient_range: (f64, f64),
}

impl DrawLayout {
    pub fn mode(&self) -> Mode {
        self.config.mode
    }

    pub fn marched(&self) -> bool {
        self.march_stop.is_some()
    }

    /// Whether the blocks are marched in one pass through the atlas (no records, no marks).
    pub fn single_pass(&self) -> bool {
        self.config.single_pass()
    }

    /// Whether the LUT binding holds the pre-integration table.
    pub fn preintegrated(&self) -> bool {
        self.config.classification == TfClassification::PreIntegrated
    }

    /// Images of one kind per block: one 3D image, or three stacks.
    pub fn axes(&self) -> usize {
        match self.mode() {
            Mode::ImageAligned => 1,
            Mode::ObjectAligned => 3,
        }
    }
}
