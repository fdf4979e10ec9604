//! `Frame`: command buffers recorded and submitted one after another without waiting, each with
//! its own timestamp, fragment-count and samples-passed queries, reused once the timeline says
//! its submission is complete; and the commands every pass shares (barriers, copies, the render
//! pass bracket, viewport and scissor). It knows no pass: each pass records itself into it.

use super::conv::{image_barrier, ImageUse};
use super::device::Gpu;
use super::error::GpuError;
use super::memory::{GpuBuffer, GpuImage, ImageKind};
use super::owned::Owned;
use ash::vk;
use std::sync::Arc;

/// GPU time and counts of one submission, where the device has the queries.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameTiming {
    pub gpu_ms: Option<f64>,
    /// Fragment-shader invocations, where the device has pipeline-statistics queries.
    pub fragments: Option<u64>,
    /// Slice samples that passed the depth test (the fragments actually shaded and blended;
    /// early termination rejects the others), from occlusion queries around each slice pass.
    pub samples_passed: Option<u64>,
}

impl FrameTiming {
    /// The sum of two submissions' figures (a figure missing from both stays missing).
    pub fn plus(self, other: FrameTiming) -> FrameTiming {
        let sum = |a: Option<u64>, b: Option<u64>| match (a, b) {
            (None, None) => None,
            _ => Some(a.unwrap_or(0) + b.unwrap_or(0)),
        };
        FrameTiming {
            gpu_ms: match (self.gpu_ms, other.gpu_ms) {
                (None, None) => None,
                (a, b) => Some(a.unwrap_or(0.0) + b.unwrap_or(0.0)),
            },
            fragments: sum(self.fragments, other.fragments),
            samples_passed: sum(self.samples_passed, other.samples_passed),
        }
    }
}

/// Slice passes one submission can count samples for.
const SAMPLE_QUERIES: u32 = 1024;
/// Command buffers a `Frame` keeps before it waits for the oldest to be free again.
const MAX_BUFFERS: usize = 64;

/// One command buffer's queries.
struct Queries {
    timestamps: Option<Owned<vk::QueryPool>>,
    statistics: Option<Owned<vk::QueryPool>>,
    samples: Owned<vk::QueryPool>,
}

/// What a submitted buffer's queries hold for its submission.
#[derive(Clone, Copy)]
struct Timed {
    value: u64,
    /// begin_timing … end_timing were recorded.
    timed: bool,
    samples_used: u32,
}

struct Buffer {
    cmd: vk::CommandBuffer,
    queries: Queries,
    /// Its last submission, until its timing is read.
    submitted: Option<Timed>,
    /// The timeline value of its last submission (0: never submitted).
    last: u64,
}

/// The recording state of the buffer being recorded.
#[derive(Default)]
struct Recording {
    buffer: usize,
    samples_used: u32,
    /// Between begin_timing and end_timing (the sample queries are reset and may be used).
    timing_active: bool,
    timing_recorded: bool,
}

/// Command buffers from one pool, recorded one at a time and submitted without waiting.
pub struct Frame {
    pub(super) gpu: Arc<Gpu>,
    buffers: Vec<Buffer>,
    recording: Option<Recording>,
    /// Timings of completed submissions not yet asked for, by timeline value.
    finished: Vec<(u64, FrameTiming)>,
    /// Destroying the pool frees its buffers; dropped last.
    pool: Owned<vk::CommandPool>,
}

impl Frame {
    pub fn new(gpu: &Arc<Gpu>) -> Result<Frame, GpuError> {
        let info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(gpu.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is alive.
        let pool = unsafe { gpu.raw.create_command_pool(&info, None) }
            .map_err(GpuError::vk("vkCreateCommandPool"))?;
        Ok(Frame {
            gpu: gpu.clone(),
            buffers: Vec::new(),
            recording: None,
            finished: Vec::new(),
            pool: Owned::new(gpu, pool),
        })
    }

    /// The buffer being recorded.
    pub(super) fn cmd(&self) -> vk::CommandBuffer {
        let at = self
            .recording
            .as_ref()
            .expect("a command buffer is being recorded");
        self.buffers[at.buffer].cmd
    }

    /// Starts recording into a command buffer whose last submission is complete (a new one if
    /// none is, waiting for the oldest once `MAX_BUFFERS` exist). A recording left open by an
    /// error is abandoned first.
    pub fn begin(&mut self) -> Result<(), GpuError> {
        self.abandon();
        self.harvest()?;
        let completed = self.gpu.completed()?;
        let free = self
            .buffers
            .iter()
            .position(|b| b.last <= completed && b.submitted.is_none());
        let index = match free {
            Some(i) => i,
            None if self.buffers.len() < MAX_BUFFERS => self.add_buffer()?,
            None => {
                let oldest = (0..self.buffers.len())
                    .min_by_key(|&i| self.buffers[i].last)
                    .expect("buffers exist");
                self.gpu.wait_for(self.buffers[oldest].last)?;
                self.harvest()?;
                oldest
            }
        };
        let cmd = self.buffers[index].cmd;
        // SAFETY: the buffer's last submission is complete and its pool allows reset.
        unsafe {
            self.gpu
                .raw
                .reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())
        }
        .map_err(GpuError::vk("vkResetCommandBuffer"))?;
        let info = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is in the initial state.
        unsafe { self.gpu.raw.begin_command_buffer(cmd, &info) }
            .map_err(GpuError::vk("vkBeginCommandBuffer"))?;
        self.gpu.recording_opened();
        self.recording = Some(Recording {
            buffer: index,
            ..Recording::default()
        });
        Ok(())
    }

    /// A command buffer and its queries, added to the pool's.
    fn add_buffer(&mut self) -> Result<usize, GpuError> {
        let gpu = &self.gpu;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool.raw())
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is alive.
        let cmd = unsafe { gpu.raw.allocate_command_buffers(&alloc) }
            .map_err(GpuError::vk("vkAllocateCommandBuffers"))?[0];
        let pool = |info: vk::QueryPoolCreateInfo| -> Result<Owned<vk::QueryPool>, GpuError> {
            // SAFETY: the device is alive (statistics queries only where the feature is on).
            let raw = unsafe { gpu.raw.create_query_pool(&info, None) }
                .map_err(GpuError::vk("vkCreateQueryPool"))?;
            Ok(Owned::new(gpu, raw))
        };
        let timestamps = match gpu.info().timestamps {
            true => Some(pool(
                vk::QueryPoolCreateInfo::default()
                    .query_type(vk::QueryType::TIMESTAMP)
                    .query_count(2),
            )?),
            false => None,
        };
        let statistics = match gpu.info().pipeline_statistics {
            true => Some(pool(
                vk::QueryPoolCreateInfo::default()
                    .query_type(vk::QueryType::PIPELINE_STATISTICS)
                    .query_count(1)
                    .pipeline_statistics(
                        vk::QueryPipelineStatisticFlags::FRAGMENT_SHADER_INVOCATIONS,
                    ),
            )?),
            false => None,
        };
        let samples = pool(
            vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::OCCLUSION)
                .query_count(SAMPLE_QUERIES),
        )?;
        self.buffers.push(Buffer {
            cmd,
            queries: Queries {
                timestamps,
                statistics,
                samples,
            },
            submitted: None,
            last: 0,
        });
        Ok(self.buffers.len() - 1)
    }

    /// Ends a recording left open (by an error between `begin` and a submit): its buffer is
    /// reset by the next `begin` that takes it.
    fn abandon(&mut self) {
        if let Some(at) = self.recording.take() {
            let cmd = self.buffers[at.buffer].cmd;
            // SAFETY: the buffer is recording; ending it leaves it executable but unsubmitted.
            let _ = unsafe { self.gpu.raw.end_command_buffer(cmd) };
            self.gpu.recording_closed(None);
        }
    }

    /// Brackets what follows (until `end_timing`, outside any render pass) with timestamps and
    /// a fragment count, where the device has them.
    pub fn begin_timing(&mut self) {
        let cmd = self.cmd();
        let raw = &self.gpu.raw;
        let at = self.recording.as_mut().expect("recording");
        let queries = &self.buffers[at.buffer].queries;
        // SAFETY: recording, outside a render pass; the range is the pool's.
        unsafe { raw.cmd_reset_query_pool(cmd, queries.samples.raw(), 0, SAMPLE_QUERIES) };
        at.samples_used = 0;
        at.timing_active = true;
        if let Some(statistics) = &queries.statistics {
            // SAFETY: recording, outside a render pass; the pool has one query.
            unsafe { raw.cmd_reset_query_pool(cmd, statistics.raw(), 0, 1) };
            // SAFETY: recording; the query was just reset.
            unsafe {
                raw.cmd_begin_query(cmd, statistics.raw(), 0, vk::QueryControlFlags::empty())
            };
        }
        at.timing_recorded = queries.statistics.is_some();
        if let Some(timestamps) = &queries.timestamps {
            // SAFETY: recording; the pool has two queries.
            unsafe { raw.cmd_reset_query_pool(cmd, timestamps.raw(), 0, 2) };
            // SAFETY: recording; query 0 was just reset.
            unsafe {
                raw.cmd_write_timestamp(
                    cmd,
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    timestamps.raw(),
                    0,
                )
            };
        }
    }

    pub fn end_timing(&mut self) {
        let cmd = self.cmd();
        let raw = &self.gpu.raw;
        let at = self.recording.as_mut().expect("recording");
        at.timing_active = false;
        let queries = &self.buffers[at.buffer].queries;
        if let Some(statistics) = &queries.statistics {
            // SAFETY: recording; the query was begun in begin_timing, outside a render pass.
            unsafe { raw.cmd_end_query(cmd, statistics.raw(), 0) };
        }
        if let Some(timestamps) = &queries.timestamps {
            // SAFETY: recording; query 1 was reset in begin_timing.
            unsafe {
                raw.cmd_write_timestamp(
                    cmd,
                    vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                    timestamps.raw(),
                    1,
                )
            };
            at.timing_recorded = true;
        }
    }

    /// Begins a samples-passed query (inside a render pass) where timing is on and a query is
    /// left; returns whether it did.
    pub(super) fn begin_sample_query(&mut self) -> bool {
        let cmd = self.cmd();
        let at = self.recording.as_ref().expect("recording");
        if !(at.timing_active && at.samples_used < SAMPLE_QUERIES) {
            return false;
        }
        let samples = self.buffers[at.buffer].queries.samples.raw();
        // SAFETY: recording inside a render pass; the query was reset in begin_timing.
        unsafe {
            self.gpu.raw.cmd_begin_query(
                cmd,
                samples,
                at.samples_used,
                vk::QueryControlFlags::empty(),
            )
        };
        true
    }

    /// Ends the query `begin_sample_query` began.
    pub(super) fn end_sample_query(&mut self) {
        let cmd = self.cmd();
        let at = self.recording.as_mut().expect("recording");
        let samples = self.buffers[at.buffer].queries.samples.raw();
        // SAFETY: the query was begun in this subpass by begin_sample_query.
        unsafe { self.gpu.raw.cmd_end_query(cmd, samples, at.samples_used) };
        at.samples_used += 1;
    }

    /// Ends recording and submits, without waiting; returns the submission's timeline value.
    pub fn submit(&mut self) -> Result<u64, GpuError> {
        self.submit_with(&[], &[], |_| ()).map(|(value, ())| value)
    }

    /// `submit`, waiting on and signalling binary semaphores, with `then` run under the queue
    /// lock right after (a present).
    pub(super) fn submit_with<R>(
        &mut self,
        waits: &[(vk::Semaphore, vk::PipelineStageFlags)],
        signals: &[vk::Semaphore],
        then: impl FnOnce(vk::Queue) -> R,
    ) -> Result<(u64, R), GpuError> {
        let at = self
            .recording
            .take()
            .expect("a command buffer is being recorded");
        let cmd = self.buffers[at.buffer].cmd;
        // SAFETY: the buffer is recording.
        let ended = unsafe { self.gpu.raw.end_command_buffer(cmd) };
        let submitted = ended
            .map_err(GpuError::vk("vkEndCommandBuffer"))
            .and_then(|()| self.gpu.submit(cmd, waits, signals, then));
        let (value, after) = match submitted {
            Ok(done) => done,
            Err(e) => {
                self.gpu.recording_closed(None);
                return Err(e);
            }
        };
        self.gpu.recording_closed(Some(value));
        let buffer = &mut self.buffers[at.buffer];
        buffer.last = value;
        buffer.submitted = Some(Timed {
            value,
            timed: at.timing_recorded,
            samples_used: at.samples_used,
        });
        Ok((value, after))
    }

    /// Submits and waits until the device has finished; the submission's timing.
    pub fn submit_and_wait(&mut self) -> Result<FrameTiming, GpuError> {
        let value = self.submit()?;
        self.gpu.wait_for(value)?;
        Ok(self.timing(value)?.unwrap_or_default())
    }

    /// The timing of submission `value` once it is complete (`None` before, or if it was not
    /// timed); each is given once.
    pub fn timing(&mut self, value: u64) -> Result<Option<FrameTiming>, GpuError> {
        self.harvest()?;
        let found = self.finished.iter().position(|(v, _)| *v == value);
        Ok(found.map(|i| self.finished.swap_remove(i).1))
    }

    /// Reads the queries of every submitted buffer the device has completed.
    fn harvest(&mut self) -> Result<(), GpuError> {
        let completed = self.gpu.completed()?;
        for i in 0..self.buffers.len() {
            let Some(timed) = self.buffers[i].submitted.filter(|t| t.value <= completed) else {
                continue;
            };
            self.buffers[i].submitted = None;
            if timed.timed {
                let timing = self.read_queries(&self.buffers[i].queries, timed);
                self.finished.push((timed.value, timing));
            }
        }
        Ok(())
    }

    fn read_queries(&self, queries: &Queries, timed: Timed) -> FrameTiming {
        let raw = &self.gpu.raw;
        let flags = vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT;
        let mut timing = FrameTiming::default();
        if timed.samples_used > 0 {
            let mut counts = vec![0u64; timed.samples_used as usize];
            // SAFETY: queries 0..samples_used were begun and ended in the completed submission.
            let got =
                unsafe { raw.get_query_pool_results(queries.samples.raw(), 0, &mut counts, flags) };
            if got.is_ok() {
                timing.samples_passed = Some(counts.iter().sum());
            }
        }
        if let Some(statistics) = &queries.statistics {
            let mut count = [0u64; 1];
            // SAFETY: the query was ended in the completed submission.
            let got = unsafe { raw.get_query_pool_results(statistics.raw(), 0, &mut count, flags) };
            if got.is_ok() {
                timing.fragments = Some(count[0]);
            }
        }
        if let Some(timestamps) = &queries.timestamps {
            let mut ticks = [0u64; 2];
            // SAFETY: both queries were written by the completed submission.
            let got = unsafe { raw.get_query_pool_results(timestamps.raw(), 0, &mut ticks, flags) };
            if got.is_ok() {
                let period = self.gpu.info().timestamp_period as f64;
                timing.gpu_ms = Some(ticks[1].wrapping_sub(ticks[0]) as f64 * period / 1e6);
            }
        }
        timing
    }

    /// A barrier taking the whole of `image` from one use to the next.
    pub(super) fn transition(&self, image: &GpuImage, from: ImageUse, to: ImageUse) {
        let desc = image.desc();
        self.transition_raw(image.raw, desc.format, desc.layers, (from, to));
    }

    /// `transition` for an image the layer does not own (a swapchain image).
    pub(super) fn transition_raw(
        &self,
        image: vk::Image,
        format: vk::Format,
        layers: u32,
        uses: (ImageUse, ImageUse),
    ) {
        let (src, dst, barrier) = image_barrier(image, format, layers, uses);
        // SAFETY: recording; the image is alive.
        unsafe {
            self.gpu.raw.cmd_pipeline_barrier(
                self.cmd(),
                src,
                dst,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier],
            )
        };
    }

    /// Makes `image` writable by copies (its old contents are discarded).
    pub fn prepare_upload(&mut self, image: &GpuImage) {
        self.transition(image, ImageUse::Discarded, ImageUse::CopyDst);
    }

    /// Copies `depth` full layers from `staging` at byte `offset` into `image` at z offset `z0`
    /// (or array layer `z0` for 2D arrays).
    pub fn copy_to_image(
        &mut self,
        staging: &GpuBuffer,
        offset: u64,
        image: &GpuImage,
        z0: u32,
        depth: u32,
    ) {
        let [width, height, _] = image.desc().extent;
        let (offset_z, extent_depth, layers) = match image.desc().kind {
            ImageKind::D2Array => (0, 1, (z0, depth)),
            ImageKind::D3 => (z0, depth, (0, 1)),
            ImageKind::D1 | ImageKind::D2 => (0, 1, (0, 1)),
        };
        self.copy_buffer_region(
            (staging, offset),
            image,
            layers,
            ([0, 0, offset_z], [width, height, extent_depth]),
        );
    }

    /// Makes a new image that is written a region at a time (the single pass's atlas) ready to
    /// sample before its first region is: its texels undefined until written.
    pub fn make_sampled(&mut self, image: &GpuImage) {
        self.transition(image, ImageUse::Discarded, ImageUse::Sampled);
    }

    /// Readies a sampled image for copies into some of its regions, keeping the rest: what the
    /// frames before sampled is written only after they are done (the barrier's first scope).
    pub fn prepare_update(&mut self, image: &GpuImage) {
        self.transition(image, ImageUse::Sampled, ImageUse::CopyDst);
    }

    /// Copies `extent` texels (x, y, z) from `staging` at byte `offset`, rows packed, into the
    /// 3D `image` at texel `origin` (in TRANSFER_DST layout after `prepare_update`).
    pub fn copy_to_region(
        &mut self,
        staging: &GpuBuffer,
        offset: u64,
        image: &GpuImage,
        origin: [u32; 3],
        extent: [u32; 3],
    ) {
        self.copy_buffer_region((staging, offset), image, (0, 1), (origin, extent));
    }

    /// Copies texels from `staging` at byte `offset` (rows packed) into array layers
    /// (first, count) of `image`, the texels `extent` from `origin`.
    fn copy_buffer_region(
        &mut self,
        (staging, offset): (&GpuBuffer, u64),
        image: &GpuImage,
        (layer, layers): (u32, u32),
        (origin, extent): ([u32; 3], [u32; 3]),
    ) {
        let region = vk::BufferImageCopy::default()
            .buffer_offset(offset)
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: layer,
                layer_count: layers,
            })
            .image_offset(vk::Offset3D {
                x: origin[0] as i32,
                y: origin[1] as i32,
                z: origin[2] as i32,
            })
            .image_extent(vk::Extent3D {
                width: extent[0],
                height: extent[1],
                depth: extent[2],
            });
        // SAFETY: recording; the buffer holds the region's bytes and the region lies inside the
        // image (the callers size both), which is in TRANSFER_DST layout (prepare_upload or
        // prepare_update).
        unsafe {
            self.gpu.raw.cmd_copy_buffer_to_image(
                self.cmd(),
                staging.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            )
        };
    }

    /// Makes an uploaded image readable by the fragment shader.
    pub fn finish_upload(&mut self, image: &GpuImage) {
        self.transition(image, ImageUse::CopyDst, ImageUse::Sampled);
    }

    /// Copies the early-termination mask `depth` (kept in DEPTH_STENCIL_ATTACHMENT layout,
    /// written by the last mark) into `buffer` for the host to read, and gives it back to the
    /// next slice pass's depth tests.
    pub fn copy_mask_to_buffer(&mut self, depth: &GpuImage, buffer: &GpuBuffer) {
        self.transition(depth, ImageUse::DepthMask, ImageUse::CopySrc);
        self.copy_whole(depth, buffer);
        self.transition(depth, ImageUse::CopySrc, ImageUse::DepthMask);
        self.host_read_barrier(buffer);
    }

    /// Records a copy of all of `image` (layer 0, in TRANSFER_SRC layout) into `buffer`, rows
    /// packed; the caller makes sure the buffer is large enough.
    fn copy_whole(&self, image: &GpuImage, buffer: &GpuBuffer) {
        let [width, height, depth] = image.desc().extent;
        let region = vk::BufferImageCopy::default()
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: super::conv::aspect_of(image.desc().format),
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            })
            .image_extent(vk::Extent3D {
                width,
                height,
                depth,
            });
        // SAFETY: recording; the image is in TRANSFER_SRC layout and the buffer holds all of it.
        unsafe {
            self.gpu.raw.cmd_copy_image_to_buffer(
                self.cmd(),
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.raw,
                &[region],
            )
        };
    }

    /// Copies the whole of `image`, a colour target a render pass left for sampling (max/min's
    /// projection), into `buffer` for the host to read, and gives it back to the sampling.
    pub fn copy_projected_to_buffer(&mut self, image: &GpuImage, buffer: &GpuBuffer) {
        self.transition(image, ImageUse::Projected, ImageUse::CopySrc);
        self.copy_whole(image, buffer);
        self.transition(image, ImageUse::CopySrc, ImageUse::Sampled);
        self.host_read_barrier(buffer);
    }

    /// Copies the whole of `image` (in TRANSFER_SRC layout) into `buffer`, for the host to read.
    pub fn copy_to_buffer(&mut self, image: &GpuImage, buffer: &GpuBuffer) {
        self.copy_whole(image, buffer);
        self.host_read_barrier(buffer);
    }

    /// Makes a copy's writes into `buffer` visible to the host.
    fn host_read_barrier(&self, buffer: &GpuBuffer) {
        let barrier = vk::BufferMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::HOST_READ)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .buffer(buffer.raw)
            .offset(0)
            .size(vk::WHOLE_SIZE);
        // SAFETY: recording; the buffer is alive.
        unsafe {
            self.gpu.raw.cmd_pipeline_barrier(
                self.cmd(),
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &[],
                &[barrier],
                &[],
            )
        };
    }

    /// Begins `pass` over `framebuffer` on all of `extent`, clearing to `clears` (one value per
    /// attachment the pass clears; none when it keeps them), and sets the viewport to the
    /// extent and the scissor to `scissor` (all of it when `None`).
    pub(super) fn begin_pass(&self, pass: PassBegin) {
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: pass.extent,
        };
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(pass.render_pass)
            .framebuffer(pass.framebuffer)
            .render_area(area)
            .clear_values(pass.clears);
        let cmd = self.cmd();
        let raw = &self.gpu.raw;
        // SAFETY: recording; the render pass and framebuffer are alive and compatible.
        unsafe { raw.cmd_begin_render_pass(cmd, &begin, vk::SubpassContents::INLINE) };
        // SAFETY: recording inside the render pass the pipeline was made for.
        unsafe { raw.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pass.pipeline) };
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: pass.extent.width as f32,
            height: pass.extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; viewport and scissor are dynamic states of every pipeline.
        unsafe { raw.cmd_set_viewport(cmd, 0, &[viewport]) };
        // SAFETY: as above.
        unsafe { raw.cmd_set_scissor(cmd, 0, &[pass.scissor.unwrap_or(area)]) };
    }

    /// Sets the scissor inside a pass.
    pub(super) fn set_scissor(&self, scissor: vk::Rect2D) {
        // SAFETY: recording inside a pass whose pipeline has a dynamic scissor.
        unsafe { self.gpu.raw.cmd_set_scissor(self.cmd(), 0, &[scissor]) };
    }

    /// Pushes `bytes` at offset 0 of `layout`'s range for `stages`.
    pub(super) fn push(
        &self,
        layout: vk::PipelineLayout,
        stages: vk::ShaderStageFlags,
        bytes: &[u8],
    ) {
        // SAFETY: recording; the bytes lie within the layout's push-constant range.
        unsafe {
            self.gpu
                .raw
                .cmd_push_constants(self.cmd(), layout, stages, 0, bytes)
        };
    }

    /// Binds descriptor set `set` of `layout`, with `offsets` for its dynamic buffers.
    pub(super) fn bind_set(
        &self,
        layout: vk::PipelineLayout,
        set: vk::DescriptorSet,
        offsets: &[u32],
    ) {
        // SAFETY: recording; the set matches the layout, the images it names are in the layout
        // it says (the callers' barriers) and `offsets` match its dynamic bindings.
        unsafe {
            self.gpu.raw.cmd_bind_descriptor_sets(
                self.cmd(),
                vk::PipelineBindPoint::GRAPHICS,
                layout,
                0,
                &[set],
                offsets,
            )
        };
    }

    /// Binds `buffer` at byte `offset` as vertex buffer 0.
    pub(super) fn bind_vertices(&self, buffer: &GpuBuffer, offset: u64) {
        // SAFETY: recording; the buffer is alive and holds the vertices from `offset` on.
        unsafe {
            self.gpu
                .raw
                .cmd_bind_vertex_buffers(self.cmd(), 0, &[buffer.raw], &[offset])
        };
    }

    /// Draws `vertices` vertices of `instances` instances.
    pub(super) fn draw(
        &self,
        (vertices, instances): (u32, u32),
        (first_vertex, first_instance): (u32, u32),
    ) {
        // SAFETY: recording inside a pass, with a bound pipeline and the vertex buffer and set
        // it reads.
        unsafe {
            self.gpu.raw.cmd_draw(
                self.cmd(),
                vertices,
                instances,
                first_vertex,
                first_instance,
            )
        };
    }

    /// Binds `buffer` at byte `offset` as the index buffer (32-bit indices).
    pub(super) fn bind_indices(&self, buffer: &GpuBuffer, offset: u64) {
        // SAFETY: recording; the buffer is alive, made with INDEX_BUFFER usage, and holds the
        // indices from `offset` on.
        unsafe {
            self.gpu.raw.cmd_bind_index_buffer(
                self.cmd(),
                buffer.raw,
                offset,
                vk::IndexType::UINT32,
            )
        };
    }

    /// Draws `count` indices from `first`, each plus `vertex_offset`.
    pub(super) fn draw_indexed(&self, (first, count): (u32, u32), vertex_offset: i32) {
        // SAFETY: recording inside a pass with a bound pipeline, vertex and index buffers that
        // hold these indices and the vertices they name.
        unsafe {
            self.gpu
                .raw
                .cmd_draw_indexed(self.cmd(), count, 1, first, vertex_offset, 0)
        };
    }

    pub(super) fn end_pass(&self) {
        // SAFETY: recording inside the render pass begun by begin_pass.
        unsafe { self.gpu.raw.cmd_end_render_pass(self.cmd()) };
    }
}

/// A render pass to begin: its pass, framebuffer and extent, the pipeline to bind, the clear
/// values and the scissor.
pub(super) struct PassBegin<'a> {
    pub render_pass: vk::RenderPass,
    pub framebuffer: vk::Framebuffer,
    pub extent: vk::Extent2D,
    pub pipeline: vk::Pipeline,
    pub clears: &'a [vk::ClearValue],
    pub scissor: Option<vk::Rect2D>,
}

impl Drop for Frame {
    fn drop(&mut self) {
        // The pool (and with it every buffer) is queued: the device may still run them.
        self.abandon();
    }
}
