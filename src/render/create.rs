//! Building a renderer: the layout it is made for, the plan under the GPU's budget (known
//! before anything is allocated), then every resource, or none.

use super::blocks::{retain_planned, Adopted, WantedImages};
use super::encoding::{choose_encoding, choose_target_format};
use super::images::Role;
use super::images::{
    lighting_desc, lighting_slot, mask_readback_desc, vertex_buffer_desc, FixedImages,
};
use super::layout::Layout;
use super::plan::{image_allocations_allowed, PlanRequest};
use super::renderer::{EarlyPass, Lighting, Projection, Scratch, SliceRenderer};
use super::{tiles, upload};
use crate::blocking::Analysis;
use crate::blocking::{self, BlockGrid, Plan};
use crate::classify::Classification;
use crate::config::{ChannelLayout, Compositing, RenderConfig, Units};
use crate::draw::vertex_capacity;
use crate::draw::DrawLayout;
use crate::error::Error;
use crate::scene::View;
use crate::slicing;
use crate::source::VolumeSource;
use crate::vk::{
    Frame, Gpu, GpuImage, MarkPass, ResolvePass, Ring, SinglePassPipeline, SinglePassShader,
    SlicePipeline, SliceShader,
};
use crate::voxel_frame::VoxelFrame;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// What one attempt at building a renderer gave.
enum Built {
    Renderer(Box<SliceRenderer>),
    /// The plan needs more block images than the device allows allocations.
    TooManyImages {
        larger: Units,
    },
}

/// The plan and what it was made from.
struct Planned {
    plan: Plan,
    analysis: Analysis,
    classes: Classification,
    tiles: Option<tiles::Tiles>,
    image_costs: HashMap<(Role, [usize; 3]), u64>,
    planner_ms: f64,
}

impl SliceRenderer {
    /// Plans the blocks under the GPU's budget and makes every resource the scene needs, or
    /// none: a budget that cannot hold the coarsest plan is an error naming its minimum, known
    /// before anything is allocated. An impossible configuration is an error before that.
    pub fn new(
        gpu: &Arc<Gpu>,
        volume: &dyn VolumeSource,
        view: &View,
        config: RenderConfig,
    ) -> Result<SliceRenderer, Error> {
        Self::build(gpu, volume, view, config, None)
    }

    /// Makes the renderer again for a new image size, shading or configuration of the same
    /// volume, keeping every resident block that the new plan keeps as it is: only what
    /// changed is uploaded (nothing for a resize the budget has room for; only the gradient
    /// images when shading comes on). The old renderer's other resources are freed first, so
    /// the budget holds throughout. On an error nothing of either renderer is left.
    pub fn rebuild(
        mut self,
        volume: &dyn VolumeSource,
        view: &View,
        config: RenderConfig,
    ) -> Result<SliceRenderer, Error> {
        let gpu = self.gpu.clone();
        // Blocks in the single pass's atlas hold no images of their own: none is carried over.
        if self.single.is_some() {
            self.blocks.clear();
        }
        let adopted = Adopted {
            grid: self.plan.grid.clone(),
            mode: self.mode(),
            blocks: std::mem::take(&mut self.blocks),
            uploaded_bytes: self.uploaded_bytes,
            time: self.time,
            class_cache: std::mem::take(&mut self.class_cache),
        };
        drop(self);
        Self::build(&gpu, volume, view, config, Some(adopted))
    }

    fn build(
        gpu: &Arc<Gpu>,
        volume: &dyn VolumeSource,
        view: &View,
        config: RenderConfig,
        mut adopted: Option<Adopted>,
    ) -> Result<SliceRenderer, Error> {
        config.validate(view.shading.enabled)?;
        if config.tiles() && (view.clip_box.is_some() || view.clip_plane.is_some()) {
            return Err(Error::Scene(
                "a crop box or clip plane (\"clip\") cuts 3D blocks: 2^{2N} tiles (--blocking 2n) are drawn uncut".into(),
            ));
        }
        check_channels(volume, view, &config)?;
        slicing::check_plane_count(volume.extent(), volume.spacing(), view.step_voxels)
            .map_err(Error::Scene)?;
        let (w, h, max) = (
            view.camera.width,
            view.camera.height,
            gpu.info().max_image_dimension_2d,
        );
        if w > max || h > max {
            return Err(Error::Scene(format!(
                "image {w}×{h} is over the largest 2D image {} makes ({max} pixels a side)",
                gpu.info().name
            )));
        }
        let (lo, hi) = view.range;
        crate::scene::check_range(lo, hi)
            .map_err(|e| Error::Scene(format!("value range {e}: give --range")))?;
        // Dedicated allocations are capped by the device (4096 on many GPUs): a plan that needs
        // more block images moves to the next block size, before anything is allocated.
        let mut config = config;
        loop {
            match Self::with_config(gpu, volume, view, config, &mut adopted)? {
                Built::Renderer(r) => return Ok(*r),
                Built::TooManyImages { larger } => config.units = larger,
            }
        }
    }

    fn with_config(
        gpu: &Arc<Gpu>,
        volume: &dyn VolumeSource,
        view: &View,
        config: RenderConfig,
        adopted: &mut Option<Adopted>,
    ) -> Result<Built, Error> {
        let (target_format, target_bytes_per_pixel) = choose_target_format(gpu)?;
        let separate =
            volume.channel_count() > 1 && config.channel_layout == ChannelLayout::Separate;
        let layout = Layout {
            draw: DrawLayout {
                config,
                order: config.compositing.order(),
                march_stop: config.marched().then(|| match config.compositing {
                    Compositing::BackToFront => 2.0,
                    Compositing::FrontToBack { early } => early.map_or(1.0, |e| e.threshold),
                }),
                voxels: VoxelFrame::new(volume.dims(), volume.spacing()),
                size: [view.camera.width, view.camera.height],
                shaded: view.shading.enabled,
                gradient_range: view.range,
            },
            encoding: choose_encoding(gpu, volume, separate)?,
            target_bytes_per_pixel,
            channels: volume.channel_count(),
            separate,
        };
        let images = layout.fixed_images(target_format);
        let planned = plan_for(gpu, &layout, volume, view, &images)?;
        if let Some(larger) = too_many_images(gpu, &layout, &planned.plan, view) {
            return Ok(Built::TooManyImages { larger });
        }
        let plan = &planned.plan;
        log::info!(
            "plan: {} blocks, per level {:?}, {} empty, {} bytes of blocks, {:.0} ms",
            plan.grid.len(),
            plan.per_level,
            plan.empty,
            plan.block_bytes,
            planned.planner_ms
        );
        // Blocks of another grid or mode are no use: they go, but the upload count stays.
        let adopted = adopted.take().map(|mut a| {
            if a.grid != planned.plan.grid
                || a.mode != layout.draw.mode()
                || layout.draw.single_pass()
            {
                a.blocks.clear();
            }
            a
        });
        let renderer = Self::allocate(gpu, layout, images, planned, adopted, (volume, view))?;
        Ok(Built::Renderer(Box::new(renderer)))
    }

    /// Makes every resource of the plan and uploads the blocks (keeping the adopted ones the
    /// plan keeps, freed of what it does not before anything is made); on an error everything
    /// made so far is dropped.
    fn allocate(
        gpu: &Arc<Gpu>,
        layout: Layout,
        images: FixedImages,
        planned: Planned,
        adopted: Option<Adopted>,
        (volume, view): (&dyn VolumeSource, &View),
    ) -> Result<SliceRenderer, Error> {
        let (mut blocks, uploaded_bytes, time, class_cache) = match adopted {
            Some(a) => (a.blocks, a.uploaded_bytes, a.time, a.class_cache),
            None => (Vec::new(), 0, 0, Default::default()),
        };
        let scalars = layout.scalar_roles(view);
        retain_planned(
            &mut blocks,
            &planned.plan,
            WantedImages::new(&layout, &scalars),
        );
        let target = gpu.create_image(images.target.clone())?;
        let depth = images
            .depth
            .clone()
            .map(|d| gpu.create_image(d))
            .transpose()?;
        let lut = gpu.create_image(images.lut.clone())?;
        let capacity = match &planned.tiles {
            Some(t) => t.vertex_capacity(layout.draw.config.max_geometry_bytes),
            None => vertex_capacity(
                &planned.plan.grid,
                &planned.classes.empty,
                &layout.draw,
                view.step_voxels * layout.draw.voxels.min_spacing(),
            ),
        };
        let vertices = Ring::new(gpu, vertex_buffer_desc(capacity))?;
        let mut frame = Frame::new(gpu)?;
        upload::upload_lut(gpu, &mut frame, &lut, view)?;
        let alignment = gpu.info().min_uniform_buffer_offset_alignment;
        let lighting = match layout.draw.shaded {
            true => Some(Lighting {
                buffer: gpu.create_buffer(lighting_desc(alignment))?,
                slot: lighting_slot(alignment),
            }),
            false => None,
        };
        let shader = layout.shader(planned.tiles.is_some());
        let draws_into = DrawsInto {
            target: &target,
            lut: &lut,
            depth: depth.as_ref(),
            view,
        };
        let (pipeline, projection) = slice_pipeline(gpu, &layout, &images, shader, draws_into)?;
        let early = early_pass(gpu, &layout, &target, depth)?;
        let sets = pipeline.make_sets(&[], &lut, lighting.as_ref().map(|l| (&l.buffer, l.slot)))?;
        let single = match layout.draw.single_pass() {
            true => {
                let into = projection.as_ref().map_or(&target, |p| &p.image);
                let shader = SinglePassShader {
                    shaded: layout.draw.shaded,
                    preintegrated: layout.draw.preintegrated(),
                    projects: layout.draw.config.blend.projects(),
                    channels: layout.channels > 1,
                };
                let pipeline = SinglePassPipeline::new(gpu, into, shader)?;
                Some(super::atlas::SinglePass::new(
                    gpu,
                    pipeline,
                    &planned.plan.grid,
                )?)
            }
            false => None,
        };
        let mut renderer = SliceRenderer {
            outlines: None,
            frame,
            sets,
            pipeline,
            projection,
            tiles: planned.tiles,
            single,
            early,
            vertices,
            blocks,
            scalars,
            lighting,
            target,
            lut,
            gpu: gpu.clone(),
            layout,
            pending_budget: None,
            plan: planned.plan,
            planned: None,
            analysis: planned.analysis,
            classes: planned.classes,
            planner_ms: planned.planner_ms,
            image_costs: planned.image_costs,
            last_axis: None,
            scratch: Scratch::default(),
            uploaded_bytes,
            in_flight: std::collections::VecDeque::new(),
            frames_begun: 0,
            time,
            staged: None,
            class_cache,
        };
        if renderer.layout.draw.config.progressive && renderer.tiles.is_none() {
            renderer.start_progressive();
        }
        renderer.make_resident(volume)?;
        Ok(renderer)
    }
}

/// Several channels are drawn post-classified and unshaded, from 2^{3N} blocks or one whole
/// block, with one channel of the view for each of the volume's.
fn check_channels(
    volume: &dyn VolumeSource,
    view: &View,
    config: &RenderConfig,
) -> Result<(), Error> {
    let count = volume.channel_count();
    if count == 1 {
        return match view.channels.len() {
            0 => Ok(()),
            n => Err(Error::Scene(format!(
                "the view has {n} channels and {} one",
                volume.label()
            ))),
        };
    }
    if view.channels.len() != count {
        return Err(Error::Scene(format!(
            "{} holds {count} channels and the view has {}: one entry per channel",
            volume.label(),
            view.channels.len()
        )));
    }
    if config.single_pass() && config.channel_layout == ChannelLayout::Separate {
        return Err(Error::Scene(format!(
            "{} draws {count} channels together: the single pass (--drawing single-pass) holds them packed in one atlas (--channel-layout packed); layout B needs --drawing marched",
            volume.label()
        )));
    }
    let refused = if config.tiles() {
        Some("2^{2N} tiles (--blocking 2n)")
    } else if view.shading.enabled {
        Some("shading (--shading)")
    } else if config.preintegrated() {
        Some("pre-integration (--classification pre-integrated)")
    } else {
        None
    };
    match refused {
        Some(what) => Err(Error::Scene(format!(
            "{} draws {count} channels together, post-classified and unshaded in 2^{{3N}} blocks; {what} draws one channel: choose it with --channel C",
            volume.label()
        ))),
        None => Ok(()),
    }
}

/// Analyses the volume, classifies it under the TF and plans the blocks (or 2^{2N} tiles).
fn plan_for(
    gpu: &Arc<Gpu>,
    layout: &Layout,
    volume: &dyn VolumeSource,
    view: &View,
    images: &FixedImages,
) -> Result<Planned, Error> {
    let started = Instant::now();
    let units = layout.draw.config.units;
    let grid = match units.log2() {
        Some(n) => BlockGrid::new(volume.dims(), n),
        None => BlockGrid::single(volume.dims()),
    };
    let budget = gpu.memory_stats().budget;
    let mut image_costs = HashMap::new();
    let (plan, analysis, classes, tiles) = match units {
        Units::Tiles2n { log2, decimate } => {
            let whole = volume.in_memory().ok_or_else(|| {
                Error::Scene(format!(
                    "2^{{2N}} tiles (--blocking 2n) are made from the whole volume in memory; {} is streamed: draw 2^{{3N}} blocks",
                    volume.label()
                ))
            })?;
            let mut t = tiles::Tiles::analyse(whole, log2, decimate);
            let geometry = layout.draw.config.max_geometry_bytes;
            // (No mask readback here: `validate` refuses block culling over tiles.)
            t.plan(gpu, view, &layout.encoding, images, geometry, budget)?;
            let plan = Plan::nothing(&grid);
            (plan, Analysis::none(), Classification::default(), Some(t))
        }
        Units::Whole | Units::Blocks3n { .. } => {
            let analysis = volume.analysis(&grid, units.log2().is_some() && units.decimate())?;
            let classes = layout.classify(&grid, &analysis, view);
            let request = PlanRequest {
                gpu,
                layout,
                analysis: &analysis,
                empty: &classes.empty,
                view,
                images,
            };
            let plan = request.plan(grid, &mut image_costs, budget)?;
            (plan, analysis, classes, None)
        }
    };
    Ok(Planned {
        plan,
        analysis,
        classes,
        tiles,
        image_costs,
        planner_ms: started.elapsed().as_secs_f64() * 1e3,
    })
}

/// The next block size when the plan needs more block images than the device allows
/// allocations (and a larger one exists).
fn too_many_images(gpu: &Gpu, layout: &Layout, plan: &Plan, view: &View) -> Option<Units> {
    let per_block = WantedImages::new(layout, &layout.scalar_roles(view)).per_block();
    let resident_images = plan.levels.iter().flatten().count() * per_block;
    let allowed = image_allocations_allowed(gpu);
    match layout.draw.config.units {
        Units::Blocks3n { log2: n, .. } if resident_images > allowed && n < blocking::MAX_LOG2 => {
            log::warn!(
                "{resident_images} block images exceed the {allowed} allocations {} allows: using {}³ blocks instead of {}³",
                gpu.info().name,
                1 << (n + 1),
                1 << n
            );
            Some(layout.draw.config.units.with_log2(n + 1))
        }
        _ => None,
    }
}

/// What the slice pipeline draws into and with.
struct DrawsInto<'a> {
    target: &'a GpuImage,
    lut: &'a GpuImage,
    depth: Option<&'a GpuImage>,
    view: &'a View,
}

/// The slice pipeline: into the target, or for max and min into a projection image of its own
/// that the resolve pass then maps through the LUT into the target.
fn slice_pipeline(
    gpu: &Arc<Gpu>,
    layout: &Layout,
    images: &FixedImages,
    shader: SliceShader,
    into: DrawsInto,
) -> Result<(SlicePipeline, Option<Projection>), Error> {
    let projection = images
        .projection
        .clone()
        .map(|p| gpu.create_image(p))
        .transpose()?;
    let pipeline = layout.slice_pipeline(
        gpu,
        (projection.as_ref().unwrap_or(into.target), into.depth),
        shader,
        layout.channel_reads(into.view),
    )?;
    let projection = match projection {
        Some(image) => Some(Projection {
            resolve: ResolvePass::new(gpu, &image, into.lut, into.target, layout.channels > 1)?,
            image,
        }),
        None => None,
    };
    Ok((pipeline, projection))
}

/// The early-termination mark pass over `depth`, and (culling) the mask's host copy.
fn early_pass(
    gpu: &Arc<Gpu>,
    layout: &Layout,
    target: &GpuImage,
    depth: Option<GpuImage>,
) -> Result<Option<EarlyPass>, Error> {
    let (Some(depth), Some(threshold)) = (depth, layout.draw.config.early_termination()) else {
        return Ok(None);
    };
    let mark = MarkPass::new(gpu, target, &depth, threshold)?;
    let readback = match layout.draw.config.cull_blocks() {
        true => {
            Some(gpu.create_buffer(mask_readback_desc(layout.draw.size[0], layout.draw.size[1]))?)
        }
        false => None,
    };
    Ok(Some(EarlyPass {
        mark,
        readback,
        depth,
    }))
}
