//! The slice renderer: turns a `Volume` and a `View` into resident per-block device images and
//! per-frame commands, and reads frames back as images. One renderer, two geometries:
//! image-aligned planes through each block's 3D image, or object-aligned quads from each block's
//! three 2D-array stacks with intermediate slices; the target, blending and TF path are shared.
//! Without blocking the volume is one block at full resolution. Composes the CPU modules
//! (`classify`, `blocking` plan, `slicing` cuts, `voxel_frame` maps) with `vk`; holds no
//! `unsafe`. The files: `create` builds, `resident` keeps the blocks in line with the plan,
//! `frame` draws, `passes` records, `geometry` cuts, `cull` tests, `plan`, `upload`, `images`
//! and `encoding` describe what lives on the device.

mod atlas;
mod blocks;
mod class_cache;
mod create;
mod encoding;
mod frame;
mod images;
mod in_flight;
mod layout;
mod passes;
mod plan;
mod readback;
mod refine;
mod renderer;
mod replan;
pub mod report;
mod resident;
mod series;
mod single_pass;
mod tiles;
mod upload;

pub use crate::config::{
    Compositing, Drawing, EarlyTermination, Order, RenderConfig, Units, DEFAULT_BLOCK_LOG2,
    MAX_GEOMETRY,
};
pub use images::FRAMES_IN_FLIGHT;
pub use readback::PendingImage;
pub use refine::Refinement;
pub use renderer::{BlockSummary, FrameStats, SliceRenderer};
pub use series::{TimeShare, TimeShown};
