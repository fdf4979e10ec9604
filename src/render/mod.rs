//! The slice renderer: turns a `Volume` and a `View` into resident per-block device images and
//! per-frame commands, and reads frames back as images. One renderer, two geometries:
//! image-aligned planes through each block's 3D image, or object-aligned quads from each block's
//! three 2D-array stacks with intermediate slices; the target, blending and TF path are shared.
//! Without blocking the volume is one block at full resolution. Composes the CPU modules
//! (`classify`, `blocking` plan, `slicing` cuts, `voxel_frame` maps) with `vk`; holds no
//! `unsafe`. The files: `create` builds, `resident` keeps the blocks in line with the plan,
//! `frame` draws, `passes` records, `geometry` cuts, `cull` tests, `plan`, `upload`, `images`
//! and `encoding` describe what lives on the device.

mod create;
mod cull;
mod encoding;
mod frame;
mod geometry;
mod images;
mod passes;
mod plan;
pub mod report;
pub use refine::Refinement;
mod refine;
mod resident;
mod tiles;
mod upload;

pub use crate::config::{
    Compositing, Drawing, EarlyTermination, Order, RenderConfig, Units, DEFAULT_BLOCK_LOG2,
    MAX_GEOMETRY,
};

use crate::blocking::Analysis;
use crate::blocking::Plan;
use crate::classify::Classification;
use crate::error::Error;
use crate::scene::{Mode, TfClassification, View};
use crate::source::VolumeSource;
use crate::vk::{
    Format, Frame, Gpu, GpuBuffer, GpuImage, MarkPass, OutlinePipeline, ResolvePass, SlicePipeline,
    Slot, SourceSets,
};
use crate::voxel_frame::VoxelFrame;
use encoding::Encoding;
use image::RgbImage;
use images::{readback_desc, Role};
use resident::ResidentBlock;
use std::collections::HashMap;
use std::sync::Arc;

/// How much more parallel another axis must be before object-aligned mode switches stacks.
pub const STACK_HYSTERESIS: f64 = 0.05;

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
    /// Wall time from the start of the frame until its fence signalled.
    pub wall_ms: f64,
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

/// What the renderer was made for: fixed for its life.
struct Layout {
    config: RenderConfig,
    order: Order,
    /// Marched blocks: the opacity a front-to-back ray stops at inside a block (1: only when
    /// fully opaque), or above 1 for back to front (march.vert's `in_tex_scale.w`).
    march_stop: Option<f32>,
    encoding: Encoding,
    target_bytes_per_pixel: usize,
    voxels: VoxelFrame,
    size: [u32; 2],
    shaded: bool,
    /// The value range the gradient images were made for.
    gradient_range: (f64, f64),
}

impl Layout {
    fn mode(&self) -> Mode {
        self.config.mode
    }

    fn marched(&self) -> bool {
        self.march_stop.is_some()
    }

    /// Whether the LUT binding holds the pre-integration table.
    fn preintegrated(&self) -> bool {
        self.config.classification == TfClassification::PreIntegrated
    }

    /// Images of one kind per block: one 3D image, or three stacks.
    fn axes(&self) -> usize {
        match self.mode() {
            Mode::ImageAligned => 1,
            Mode::ObjectAligned => 3,
        }
    }

    fn images_per_block(&self) -> usize {
        self.axes() * if self.shaded { 2 } else { 1 }
    }
}

/// Early termination: the pass that marks the depth mask, and (culling) the host's copy of the
/// mask after each wave. Field order is drop order: the mark pass's framebuffer names the mask.
struct EarlyPass {
    mark: MarkPass,
    readback: Option<GpuBuffer>,
    depth: GpuImage,
}

/// Max and min: the image the slices leave each pixel's extreme value in, and the pass that maps
/// it through the LUT into the target.
struct Projection {
    resolve: ResolvePass,
    image: Arc<GpuImage>,
}

/// Block outlines (B in the viewer): their pipeline, vertices and vertex count.
struct Outlines {
    pipeline: OutlinePipeline,
    lines: GpuBuffer,
    count: u32,
}

/// Per-frame storage reused from frame to frame.
#[derive(Default)]
struct Scratch {
    list: geometry::DrawList,
    /// Where `order_by_slab` moves the vertices (swapped with the list's).
    reordered: Vec<Slot>,
    cut: geometry::CutScratch,
    /// A summed-area table of the mask's unmarked pixels.
    unmarked: Vec<u32>,
}

/// The slice renderer over per-block images.
///
/// Field order is drop order: descriptor sets and the pipeline (whose framebuffer names the
/// target) go first.
pub struct SliceRenderer {
    outlines: Option<Outlines>,
    frame: Frame,
    sets: SourceSets,
    pipeline: SlicePipeline,
    /// Max and min: where the pipeline draws, resolved into `target` after the frame.
    projection: Option<Projection>,
    /// 2^{2N} blocking: the tile images (then `blocks` stays empty).
    tiles: Option<tiles::Tiles>,
    early: Option<EarlyPass>,
    vertices: GpuBuffer,
    blocks: Vec<ResidentBlock>,
    lighting: Option<GpuBuffer>,
    /// Shared with the swapchain, which holds it until the frames presenting it are done.
    target: Arc<GpuImage>,
    lut: Arc<GpuImage>,
    gpu: Arc<Gpu>,
    layout: Layout,
    /// A lower budget the next re-plan applies once it has freed what no longer fits.
    pending_budget: Option<u64>,
    plan: Plan,
    /// Progressive residency: the plan `refine` raises `plan` towards, until it is reached.
    planned: Option<Plan>,
    analysis: Analysis,
    classes: Classification,
    planner_ms: f64,
    image_costs: HashMap<(Role, [usize; 3]), u64>,
    last_axis: Option<usize>,
    scratch: Scratch,
    /// Texel bytes (blocks, gradients, tiles) uploaded since the first renderer of this chain
    /// of rebuilds was made.
    uploaded_bytes: u64,
}

impl SliceRenderer {
    /// The render target's format on `gpu`: what anything drawing over a frame is made for.
    pub fn target_format(gpu: &Gpu) -> Result<Format, Error> {
        encoding::choose_target_format(gpu).map(|(format, _)| format)
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    pub fn mode(&self) -> Mode {
        self.layout.mode()
    }

    /// Texel bytes (of blocks, gradient images and tiles) uploaded so far, carried across
    /// `rebuild`: what re-planning and rebuilding actually moved to the device.
    pub fn uploaded_bytes(&self) -> u64 {
        self.uploaded_bytes
    }

    /// What the renderer draws with.
    pub fn config(&self) -> &RenderConfig {
        &self.layout.config
    }

    /// The target the last frame was drawn into (in TRANSFER_SRC layout), for presenting.
    pub fn target(&self) -> &Arc<GpuImage> {
        &self.target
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
            resident_images: self.blocks.iter().map(|b| b.images.len()).sum(),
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
        self.blocks
            .iter()
            .flat_map(|b| &b.images)
            .map(|image| image.bytes())
            .sum()
    }

    /// Sets the GPU's budget and re-plans under it, uploading only the blocks whose texels
    /// change. A larger budget applies at once; a smaller one once the blocks it has no room
    /// for are freed, before anything new is allocated, so no allocation ever passes it.
    /// Returns how many blocks (or tile images) were uploaded.
    pub fn set_budget(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
        budget: u64,
    ) -> Result<usize, Error> {
        let current = self.gpu.memory_stats().budget;
        if budget >= current {
            self.gpu.set_budget(budget);
        } else {
            self.pending_budget = Some(budget);
        }
        let result = self.set_transfer_function(volume, view);
        // Still pending only if the re-plan failed before it freed anything: the budget stays.
        self.pending_budget = None;
        result
    }

    /// The budget the next plan is made for.
    fn planning_budget(&self) -> u64 {
        self.pending_budget
            .unwrap_or(self.gpu.memory_stats().budget)
    }

    fn apply_pending_budget(&mut self) -> Result<(), Error> {
        if let Some(budget) = self.pending_budget.take() {
            if !self.gpu.set_budget(budget) {
                let held = self.gpu.memory_stats().held;
                return Err(Error::BudgetTooSmall {
                    budget,
                    minimum: held,
                    detail: "what stays resident after the re-plan".into(),
                });
            }
        }
        Ok(())
    }

    /// Re-bakes the LUT from `view.tf`, classifies the blocks under it and re-plans (blocks
    /// empty under the new TF are dropped, their bytes go to the others), and uploads only the
    /// blocks whose texels changed. Returns how many blocks were uploaded.
    pub fn set_transfer_function(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
    ) -> Result<usize, Error> {
        upload::upload_lut(&self.gpu, &mut self.frame, &self.lut, view)?;
        let budget = self.planning_budget();
        if let Some(t) = self.tiles.as_mut() {
            let images = create::fixed_images(
                &self.target,
                &self.lut,
                self.early.as_ref(),
                self.projection.as_ref(),
            );
            t.plan(
                &self.gpu,
                view,
                &self.layout.encoding,
                &images,
                self.layout.config.max_geometry_bytes,
                budget,
            )?;
            return self.make_resident(volume);
        }
        self.classes = self.layout.classify(&self.plan.grid, &self.analysis, view);
        let images = create::fixed_images(
            &self.target,
            &self.lut,
            self.early.as_ref(),
            self.projection.as_ref(),
        );
        let request = plan::PlanRequest {
            gpu: &self.gpu,
            layout: &self.layout,
            analysis: &self.analysis,
            empty: &self.classes.empty,
            view,
            images: &images,
        };
        self.plan = request.plan(self.plan.grid.clone(), &mut self.image_costs, budget)?;
        // A re-plan is made resident whole: progressive residency is for the first plan.
        self.planned = None;
        self.resize_vertices(view)?;
        self.make_resident(volume)
    }

    /// Makes the vertex buffer as large as the new plan counted, freeing the old one first.
    fn resize_vertices(&mut self, view: &View) -> Result<(), Error> {
        let capacity = plan::vertex_capacity(
            &self.plan.grid,
            &self.classes.empty,
            &self.layout,
            view.step_voxels * self.layout.voxels.min_spacing(),
        );
        if capacity * images::VERTEX_BYTES != self.vertices.size() {
            self.vertices = self.gpu.create_buffer(images::vertex_buffer_desc(1))?;
            self.vertices = self
                .gpu
                .create_buffer(images::vertex_buffer_desc(capacity))?;
        }
        Ok(())
    }

    /// Reads the last frame back and composites it over `background`: rgb = C + (1 − A)·bg.
    /// The readback buffer exists only during this call.
    pub fn read_back(&mut self, background: [f64; 3]) -> Result<RgbImage, Error> {
        let [width, height] = self.layout.size;
        let bpp = self.layout.target_bytes_per_pixel;
        let mut buffer = self.gpu.create_buffer(readback_desc(width, height, bpp))?;
        self.frame.begin()?;
        self.frame.copy_to_buffer(&self.target, &buffer);
        self.frame.submit_and_wait()?;
        let bytes = buffer.mapped_mut();
        let format = self.target.desc().format;
        let mut out = RgbImage::new(width, height);
        for (i, pixel) in out.pixels_mut().enumerate() {
            let [r, g, b, a] = target_texel(format, &bytes[i * bpp..(i + 1) * bpp]);
            let a = a.clamp(0.0, 1.0) as f64;
            let rgb = [r, g, b];
            pixel.0 = std::array::from_fn(|c| {
                let v = rgb[c] as f64 + (1.0 - a) * background[c];
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            });
        }
        Ok(out)
    }
}

/// One texel of the render target as it was read back.
fn target_texel(format: Format, b: &[u8]) -> [f32; 4] {
    std::array::from_fn(|c| match format {
        Format::R32G32B32A32_SFLOAT => {
            f32::from_ne_bytes(b[c * 4..c * 4 + 4].try_into().expect("4 bytes"))
        }
        Format::R16G16B16A16_UNORM => u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]]) as f32 / 65535.0,
        _ => half::f16::from_bits(u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]])).to_f32(),
    })
}
