//! The slice renderer's state, grouped by lifetime (`Layout` fixed; `Analysis` per volume;
//! `Classification` and `Plan` per TF and budget; `Scratch` per frame), what one frame reports,
//! and the accessors the rest of the crate reads it through.

use super::blocks::ResidentBlock;
use super::encoding;
use super::images::Role;
use super::layout::Layout;
use super::tiles::Tiles;
use crate::blocking::{Analysis, Plan};
use crate::classify::Classification;
use crate::config::RenderConfig;
use crate::draw::{BlockRef, CutScratch, DrawList, Slot};
use crate::error::Error;
use crate::scene::Mode;
use crate::vk::{
    Format, Frame, Gpu, GpuBuffer, GpuImage, MarkPass, OutlinePipeline, ResolvePass, Ring,
    SlicePipeline, SourceSets,
};
use std::collections::HashMap;
use std::sync::Arc;

/// What one frame did and how long it took.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameStats {
    /// Slice pieces drawn (a plane cut by several blocks counts once per block).
    pub slices: usize,
    /// Object-aligned mode: the stack drawn (0 = x, 1 = y, 2 = z).
    pub axis: Option<usize>,
    /// Object-aligned mode: slices drawn per stored slice (1 = no intermediate slices).
    pub subdivision: u32,
    pub vertices: u32,
    /// Render passes the frame took (more than one when its slices outgrew the vertex buffer).
    pub passes: usize,
    /// Blocks drawn (resident and in front of the near plane).
    pub blocks_drawn: usize,
    /// Blocks not drawn because the occlusion queries found them behind opaque pixels.
    pub blocks_occluded: usize,
    /// Submissions the frame took for occlusion culling (waves of blocks).
    pub waves: usize,
    /// Device time between the frame's first and last command, where timestamps exist.
    pub gpu_ms: Option<f64>,
    /// Fragment-shader invocations of the frame (slices and mark passes), where the device has
    /// pipeline-statistics queries (lavapipe counts fragments before the early depth test).
    pub fragments: Option<u64>,
    /// Slice fragments that passed the depth test: those shaded and blended.
    pub fragments_shaded: Option<u64>,
    /// CPU time to cut slices, fill the vertex buffer and record commands.
    pub cpu_ms: f64,
    /// Wall time from the start of the frame until it was seen complete (for `render`, which
    /// waits for its frame, when the device finished it).
    pub wall_ms: f64,
    /// The frame's number, counted from 0 by each renderer.
    pub number: u64,
}

/// The plan as the residency report shows it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BlockSummary {
    /// Block side in voxels; `null` without blocking.
    pub block_size: Option<usize>,
    pub blocks: usize,
    /// Resident blocks per level (index = level; the last is full resolution).
    pub per_level: Vec<usize>,
    /// Blocks empty under the TF: neither resident nor drawn.
    pub empty: usize,
    pub resident_images: usize,
    pub resident_bytes: u64,
    /// What the plan counted besides the blocks (target, LUT, geometry, largest staging).
    pub fixed_bytes: u64,
    /// RMS error of the plan against the original, in the data's units.
    pub rms_error: f64,
    /// Milliseconds spent on eq. 10 and the greedy plan.
    pub planner_ms: f64,
}

/// Early termination: the pass that marks the depth mask, and (culling) the host's copy of the
/// mask after each wave.
pub(super) struct EarlyPass {
    pub(super) mark: MarkPass,
    pub(super) readback: Option<GpuBuffer>,
    pub(super) depth: GpuImage,
}

/// Max and min: the image the slices leave each pixel's extreme value in, and the pass that maps
/// it through the LUT into the target.
pub(super) struct Projection {
    pub(super) resolve: ResolvePass,
    pub(super) image: GpuImage,
}

/// The lighting uniform buffer: one slot per frame in flight, each bound by a dynamic offset,
/// so a frame writes its light while the one before still reads its own.
pub(super) struct Lighting {
    pub(super) buffer: GpuBuffer,
    /// Bytes between slots (the lighting's size, aligned for a dynamic offset).
    pub(super) slot: u64,
}

/// A frame submitted and not yet seen complete: its figures so far and its submissions.
pub(super) struct InFlight {
    pub(super) stats: FrameStats,
    pub(super) submissions: Vec<u64>,
    pub(super) started: std::time::Instant,
}

/// Block outlines (B in the viewer): their pipeline, vertices and vertex count.
pub(super) struct Outlines {
    pub(super) pipeline: OutlinePipeline,
    pub(super) lines: GpuBuffer,
    pub(super) count: u32,
}

/// Per-frame storage reused from frame to frame.
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) list: DrawList,
    /// Where `order_by_slab` moves the vertices (swapped with the list's).
    pub(super) reordered: Vec<Slot>,
    pub(super) cut: CutScratch,
    /// The resident blocks as the cutter sees them (id and level), in `blocks`' order.
    pub(super) refs: Vec<BlockRef>,
    /// A summed-area table of the mask's unmarked pixels.
    pub(super) unmarked: Vec<u32>,
}

/// The slice renderer over per-block images. Dropping it waits for nothing: what the frames
/// in flight still use waits on the device's deletion queue.
pub struct SliceRenderer {
    pub(super) outlines: Option<Outlines>,
    pub(super) frame: Frame,
    pub(super) sets: SourceSets,
    pub(super) pipeline: SlicePipeline,
    /// Max and min: where the pipeline draws, resolved into `target` after the frame.
    pub(super) projection: Option<Projection>,
    /// 2^{2N} blocking: the tile images (then `blocks` stays empty).
    pub(super) tiles: Option<Tiles>,
    /// The single pass: the atlas the blocks live in (then they hold no images of their own),
    /// its tables and its pipeline.
    pub(super) single: Option<super::atlas::SinglePass>,
    pub(super) early: Option<EarlyPass>,
    /// The slice vertices (or marched records) of each pass, written while the frame before
    /// is drawn from its own region.
    pub(super) vertices: Ring,
    pub(super) blocks: Vec<ResidentBlock>,
    /// The scalar roles every resident block holds (layout B: the channels shown).
    pub(super) scalars: Vec<Role>,
    pub(super) lighting: Option<Lighting>,
    pub(super) target: GpuImage,
    pub(super) lut: GpuImage,
    pub(super) gpu: Arc<Gpu>,
    pub(super) layout: Layout,
    /// A lower budget the next re-plan applies once it has freed what no longer fits.
    pub(super) pending_budget: Option<u64>,
    pub(super) plan: Plan,
    /// Progressive residency: the plan `refine` raises `plan` towards, until it is reached.
    pub(super) planned: Option<Plan>,
    pub(super) analysis: Analysis,
    pub(super) classes: Classification,
    pub(super) planner_ms: f64,
    pub(super) image_costs: HashMap<(Role, [usize; 3]), u64>,
    pub(super) last_axis: Option<usize>,
    pub(super) scratch: Scratch,
    /// Texel bytes (blocks, gradients, tiles) uploaded since the first renderer of this chain
    /// of rebuilds was made.
    pub(super) uploaded_bytes: u64,
    /// Frames submitted and not yet seen complete, oldest first, and how many were begun.
    pub(super) in_flight: std::collections::VecDeque<InFlight>,
    pub(super) frames_begun: u64,
    /// The time point of a series the blocks hold (0 otherwise), and the next one's blocks
    /// where they were uploaded ahead.
    pub(super) time: usize,
    pub(super) staged: Option<super::blocks::StagedTime>,
    pub(super) class_cache: super::class_cache::ClassCache,
}

impl SliceRenderer {
    /// The render target's format on `gpu`: what anything drawing over a frame is made for.
    pub fn target_format(gpu: &Gpu) -> Result<Format, Error> {
        encoding::choose_target_format(gpu).map(|(format, _)| format)
    }

    /// The images the current plan wants each block to hold.
    pub(super) fn wanted_images(&self) -> super::blocks::WantedImages<'_> {
        super::blocks::WantedImages::new(&self.layout, &self.scalars)
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    pub fn mode(&self) -> Mode {
        self.layout.draw.mode()
    }

    /// Texel bytes (of blocks, gradient images and tiles) uploaded so far, carried across
    /// `rebuild`: what re-planning and rebuilding actually moved to the device.
    pub fn uploaded_bytes(&self) -> u64 {
        self.uploaded_bytes
    }

    /// What the renderer draws with.
    pub fn config(&self) -> &RenderConfig {
        &self.layout.draw.config
    }

    /// The target the last frame was drawn into (in TRANSFER_SRC layout once its submissions
    /// complete), for presenting: a blit submitted after them reads what they drew.
    pub fn target(&self) -> &GpuImage {
        &self.target
    }

    /// Frames submitted and not yet seen complete.
    pub fn frames_in_flight(&self) -> usize {
        self.in_flight.len()
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The plan in figures, for the residency report.
    pub fn block_summary(&self) -> BlockSummary {
        if let Some(t) = &self.tiles {
            let (per_level, empty) = t.per_level();
            return BlockSummary {
                block_size: Some(1 << t.top()),
                blocks: t.levels.len(),
                per_level,
                empty,
                resident_images: t.groups.len(),
                resident_bytes: t.bytes(),
                fixed_bytes: t.fixed_bytes,
                rms_error: t.rms_error(),
                planner_ms: self.planner_ms,
            };
        }
        BlockSummary {
            block_size: (self.plan.grid.len() > 1).then(|| self.plan.grid.side()),
            blocks: self.plan.grid.len(),
            per_level: self.plan.per_level.clone(),
            empty: self.plan.empty,
            resident_images: match &self.single {
                Some(s) => s
                    .atlas
                    .as_ref()
                    .map_or(0, |a| 1 + usize::from(a.gradient.is_some())),
                None => self.blocks.iter().map(|b| b.images.len()).sum(),
            },
            resident_bytes: self.volume_bytes(),
            fixed_bytes: self.plan.fixed.total(),
            rms_error: self.plan.rms_error(),
            planner_ms: self.planner_ms,
        }
    }

    /// Bytes of all block (or tile) images as the device charged them.
    pub fn volume_bytes(&self) -> u64 {
        if let Some(t) = &self.tiles {
            return t.bytes();
        }
        if let Some(bytes) = self.atlas_bytes() {
            return bytes;
        }
        self.blocks
            .iter()
            .flat_map(|b| &b.images)
            .map(|image| image.bytes())
            .sum()
    }
}
