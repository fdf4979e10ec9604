//! One command buffer with its fence and timestamp queries, and the few commands the renderer
//! records: layout transitions, buffer→image and image→buffer copies, and a slice pass.

use super::blend::KeepsTarget;
use super::device::Gpu;
use super::mark::MarkPass;
use super::memory::{GpuBuffer, GpuImage, ImageKind};
use super::outline::OutlinePipeline;
use super::pipeline::{SlicePass, SlicePipeline, MARCH_BOX_VERTICES};
use super::GpuError;
use crate::draw::MARCH_RECORD_SLOTS;
use ash::vk;
use std::sync::Arc;

/// GPU time of the last submission, where the device has timestamps.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameTiming {
    pub gpu_ms: Option<f64>,
    /// Fragment-shader invocations, where the device has pipeline-statistics queries.
    pub fragments: Option<u64>,
    /// Slice samples that passed the depth test (the fragments actually shaded and blended;
    /// early termination rejects the others), from occlusion queries around each slice pass.
    pub samples_passed: Option<u64>,
}

/// Slice passes one submission can count samples for.
const SAMPLE_QUERIES: u32 = 1024;

/// A command pool, one primary command buffer, a fence and two timestamp queries. Submissions
/// are waited for before the next `begin`, so resources used by a finished frame may be freed.
pub struct Frame {
    pub(super) gpu: Arc<Gpu>,
    pool: vk::CommandPool,
    pub(super) cmd: vk::CommandBuffer,
    fence: vk::Fence,
    queries: vk::QueryPool,
    statistics: vk::QueryPool,
    /// Occlusion queries, one per slice pass of the submission, and how many are used.
    samples: vk::QueryPool,
    samples_used: u32,
    /// Between begin_timing and end_timing (the sample queries are reset and may be used).
    timing_active: bool,
    timing_recorded: bool,
}

impl Frame {
    pub fn new(gpu: &Arc<Gpu>) -> Result<Frame, GpuError> {
        let mut frame = Frame {
            gpu: gpu.clone(),
            pool: vk::CommandPool::null(),
            cmd: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            queries: vk::QueryPool::null(),
            statistics: vk::QueryPool::null(),
            samples: vk::QueryPool::null(),
            samples_used: 0,
            timing_active: false,
            timing_recorded: false,
        };
        let raw = &gpu.raw;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(gpu.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is alive; on a later failure Drop destroys what exists.
        frame.pool = unsafe { raw.create_command_pool(&pool_info, None) }
            .map_err(GpuError::vk("vkCreateCommandPool"))?;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(frame.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is alive.
        frame.cmd = unsafe { raw.allocate_command_buffers(&alloc) }
            .map_err(GpuError::vk("vkAllocateCommandBuffers"))?[0];
        // SAFETY: the device is alive.
        frame.fence = unsafe { raw.create_fence(&vk::FenceCreateInfo::default(), None) }
            .map_err(GpuError::vk("vkCreateFence"))?;
        if gpu.info().timestamps {
            let query_info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(2);
            // SAFETY: the device is alive.
            frame.queries = unsafe { raw.create_query_pool(&query_info, None) }
                .map_err(GpuError::vk("vkCreateQueryPool"))?;
        }
        if gpu.info().pipeline_statistics {
            let query_info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::PIPELINE_STATISTICS)
                .query_count(1)
                .pipeline_statistics(vk::QueryPipelineStatisticFlags::FRAGMENT_SHADER_INVOCATIONS);
            // SAFETY: the device is alive and pipelineStatisticsQuery is enabled.
            frame.statistics = unsafe { raw.create_query_pool(&query_info, None) }
                .map_err(GpuError::vk("vkCreateQueryPool"))?;
        }
        let query_info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::OCCLUSION)
            .query_count(SAMPLE_QUERIES);
        // SAFETY: the device is alive; occlusion queries are core Vulkan.
        frame.samples = unsafe { raw.create_query_pool(&query_info, None) }
            .map_err(GpuError::vk("vkCreateQueryPool"))?;
        Ok(frame)
    }

    /// Starts recording (the previous submission has been waited for).
    pub fn begin(&mut self) -> Result<(), GpuError> {
        let raw = &self.gpu.raw;
        // SAFETY: the buffer is not pending (every submit is waited for) and its pool allows reset.
        unsafe { raw.reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty()) }
            .map_err(GpuError::vk("vkResetCommandBuffer"))?;
        let info = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is in the initial state.
        unsafe { raw.begin_command_buffer(self.cmd, &info) }
            .map_err(GpuError::vk("vkBeginCommandBuffer"))?;
        self.timing_recorded = false;
        self.timing_active = false;
        self.samples_used = 0;
        Ok(())
    }

    /// Brackets what follows (until `end_timing`, outside any render pass) with timestamps and
    /// a fragment count, where the device has them.
    pub fn begin_timing(&mut self) {
        // SAFETY: recording, outside a render pass; the range is the pool's.
        unsafe {
            self.gpu
                .raw
                .cmd_reset_query_pool(self.cmd, self.samples, 0, SAMPLE_QUERIES)
        };
        self.samples_used = 0;
        self.timing_active = true;
        if self.statistics != vk::QueryPool::null() {
            // SAFETY: recording, outside a render pass; the pool has one query.
            unsafe {
                self.gpu
                    .raw
                    .cmd_reset_query_pool(self.cmd, self.statistics, 0, 1)
            };
            // SAFETY: recording; the query was just reset.
            unsafe {
                self.gpu.raw.cmd_begin_query(
                    self.cmd,
                    self.statistics,
                    0,
                    vk::QueryControlFlags::empty(),
                )
            };
        }
        if self.queries == vk::QueryPool::null() {
            self.timing_recorded = self.statistics != vk::QueryPool::null();
            return;
        }
        // SAFETY: recording; the pool has two queries.
        unsafe {
            self.gpu
                .raw
                .cmd_reset_query_pool(self.cmd, self.queries, 0, 2)
        };
        // SAFETY: recording; query 0 was just reset.
        unsafe {
            self.gpu.raw.cmd_write_timestamp(
                self.cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                self.queries,
                0,
            )
        };
    }

    pub fn end_timing(&mut self) {
        self.timing_active = false;
        if self.statistics != vk::QueryPool::null() {
            // SAFETY: recording; the query was begun in begin_timing, outside a render pass.
            unsafe { self.gpu.raw.cmd_end_query(self.cmd, self.statistics, 0) };
        }
        if self.queries == vk::QueryPool::null() {
            return;
        }
        // SAFETY: recording; query 1 was reset in begin_timing.
        unsafe {
            self.gpu.raw.cmd_write_timestamp(
                self.cmd,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                self.queries,
                1,
            )
        };
        self.timing_recorded = true;
    }

    pub(super) fn barrier(
        &self,
        image: &GpuImage,
        from: (vk::ImageLayout, vk::PipelineStageFlags, vk::AccessFlags),
        to: (vk::ImageLayout, vk::PipelineStageFlags, vk::AccessFlags),
    ) {
        let barrier = vk::ImageMemoryBarrier::default()
            .old_layout(from.0)
            .new_layout(to.0)
            .src_access_mask(from.2)
            .dst_access_mask(to.2)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image.raw)
            .subresource_range(vk::ImageSubresourceRange {
                aspect_mask: aspect_of(image.desc().format),
                base_mip_level: 0,
                level_count: 1,
                base_array_layer: 0,
                layer_count: image.desc().layers,
            });
        // SAFETY: recording; the image is alive.
        unsafe {
            self.gpu.raw.cmd_pipeline_barrier(
                self.cmd,
                from.1,
                to.1,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier],
            )
        };
    }

    /// Makes `image` writable by copies (its old contents are discarded).
    pub fn prepare_upload(&mut self, image: &GpuImage) {
        self.barrier(
            image,
            (
                vk::ImageLayout::UNDEFINED,
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::AccessFlags::empty(),
            ),
            (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_WRITE,
            ),
        );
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
        let (offset_z, extent_depth, layer, layers) = match image.desc().kind {
            ImageKind::D2Array => (0, 1, z0, depth),
            ImageKind::D3 => (z0 as i32, depth, 0, 1),
            ImageKind::D1 | ImageKind::D2 => (0, 1, 0, 1),
        };
        let region = vk::BufferImageCopy::default()
            .buffer_offset(offset)
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: layer,
                layer_count: layers,
            })
            .image_offset(vk::Offset3D {
                x: 0,
                y: 0,
                z: offset_z,
            })
            .image_extent(vk::Extent3D {
                width,
                height,
                depth: extent_depth,
            });
        // SAFETY: recording; the buffer holds at least the region's bytes (the caller sized it)
        // and the image is in TRANSFER_DST layout after prepare_upload.
        unsafe {
            self.gpu.raw.cmd_copy_buffer_to_image(
                self.cmd,
                staging.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            )
        };
    }

    /// Makes an uploaded image readable by the fragment shader.
    pub fn finish_upload(&mut self, image: &GpuImage) {
        self.barrier(
            image,
            (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_WRITE,
            ),
            (
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::AccessFlags::SHADER_READ,
            ),
        );
    }

    /// Draws, in order, each (set, first vertex, vertex count) of `draws` from the pass's
    /// vertices into the pipeline's target, after clearing it (`first`) or onto what the
    /// previous pass left. The target ends in TRANSFER_SRC layout.
    pub fn draw_slices(&mut self, pass: &SlicePass, draws: &[(usize, u32, u32)]) {
        let counted = self.begin_slice_pass(pass);
        let (raw, pipeline) = (&self.gpu.raw, pass.pipeline);
        if !draws.is_empty() {
            // SAFETY: recording; the buffer is alive.
            unsafe { raw.cmd_bind_vertex_buffers(self.cmd, 0, &[pass.vertices.raw], &[0]) };
        }
        for &(set, first, count) in draws {
            // SAFETY: recording; the set matches the pipeline layout and its image is uploaded.
            unsafe {
                raw.cmd_bind_descriptor_sets(
                    self.cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    pipeline.layout,
                    0,
                    &[pass.sets.sets[set]],
                    &[],
                )
            };
            // A marched draw's `first` and `count` are in slice-vertex slots, a record's worth each.
            let slots = MARCH_RECORD_SLOTS as u32;
            let (vertices, instances, first_vertex, first_instance) = if pipeline.shader().marched()
            {
                (MARCH_BOX_VERTICES, count / slots, 0, first / slots)
            } else {
                (count, 1, first, 0)
            };
            // SAFETY: recording with a bound pipeline, set and vertex buffer holding these
            // vertices (or instance records).
            unsafe { raw.cmd_draw(self.cmd, vertices, instances, first_vertex, first_instance) };
        }
        if counted {
            // SAFETY: the query was begun in this subpass by begin_slice_pass.
            unsafe { raw.cmd_end_query(self.cmd, self.samples, self.samples_used) };
            self.samples_used += 1;
        }
        // SAFETY: recording inside the render pass begun by begin_slice_pass.
        unsafe { raw.cmd_end_render_pass(self.cmd) };
    }

    /// Begins the slice render pass (clearing or keeping the target), binds the pipeline, sets
    /// viewport, scissor and push constants, and begins a samples-passed query where timing is
    /// on. Returns whether it did.
    fn begin_slice_pass(&mut self, pass: &SlicePass) -> bool {
        let (raw, pipeline) = (&self.gpu.raw, pass.pipeline);
        // The caller's colour, and (with early termination) a mask that rejects nothing.
        let clear = [
            vk::ClearValue {
                color: vk::ClearColorValue {
                    float32: pass.clear,
                },
            },
            vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            },
        ];
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: pipeline.extent,
        };
        let render_pass = match pass.first {
            true => pipeline.render_pass,
            false => pipeline.render_pass_load,
        };
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(render_pass)
            .framebuffer(pipeline.framebuffer)
            .render_area(area)
            .clear_values(&clear);
        // SAFETY: recording; render pass and framebuffer are alive and compatible.
        unsafe { raw.cmd_begin_render_pass(self.cmd, &begin, vk::SubpassContents::INLINE) };
        // SAFETY: recording inside the render pass the pipeline was made for.
        unsafe {
            raw.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, pipeline.pipeline)
        };
        // Counted only between begin_timing and end_timing, which reset the queries.
        let counted = self.timing_active && self.samples_used < SAMPLE_QUERIES;
        if counted {
            // SAFETY: recording inside a render pass; the query was reset in begin_timing.
            unsafe {
                raw.cmd_begin_query(
                    self.cmd,
                    self.samples,
                    self.samples_used,
                    vk::QueryControlFlags::empty(),
                )
            };
        }
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: pipeline.extent.width as f32,
            height: pipeline.extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; viewport and scissor are dynamic states of the pipeline.
        unsafe { raw.cmd_set_viewport(self.cmd, 0, &[viewport]) };
        // SAFETY: as above.
        unsafe { raw.cmd_set_scissor(self.cmd, 0, &[area]) };
        // SAFETY: recording; the range matches the layout's push-constant range.
        unsafe {
            raw.cmd_push_constants(
                self.cmd,
                pipeline.layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                SlicePipeline::push_bytes(pass.push),
            )
        };
        counted
    }

    /// Draws `count` line vertices from `vertices` onto the slice target (kept, blended over).
    pub fn draw_outlines(
        &mut self,
        target: &impl KeepsTarget,
        outlines: &OutlinePipeline,
        vertices: &GpuBuffer,
        count: u32,
        view_proj: &[[f32; 4]; 4],
    ) {
        let raw = &self.gpu.raw;
        let (render_pass, framebuffer, extent) = target.keep_target();
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent,
        };
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(render_pass)
            .framebuffer(framebuffer)
            .render_area(area);
        // SAFETY: recording; the keep-the-target pass is compatible with the framebuffer.
        unsafe { raw.cmd_begin_render_pass(self.cmd, &begin, vk::SubpassContents::INLINE) };
        // SAFETY: recording inside the render pass the pipeline was made for.
        unsafe {
            raw.cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, outlines.pipeline)
        };
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: extent.width as f32,
            height: extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; dynamic states of the pipeline.
        unsafe { raw.cmd_set_viewport(self.cmd, 0, &[viewport]) };
        // SAFETY: as above.
        unsafe { raw.cmd_set_scissor(self.cmd, 0, &[area]) };
        // SAFETY: recording; 64 bytes within the layout's vertex push-constant range.
        unsafe {
            raw.cmd_push_constants(
                self.cmd,
                outlines.layout(),
                vk::ShaderStageFlags::VERTEX,
                0,
                bytemuck::cast_slice(view_proj),
            )
        };
        if count > 0 {
            // SAFETY: recording; the buffer is alive and holds `count` vertices.
            unsafe { raw.cmd_bind_vertex_buffers(self.cmd, 0, &[vertices.raw], &[0]) };
            // SAFETY: recording with a bound pipeline and vertex buffer.
            unsafe { raw.cmd_draw(self.cmd, count, 1, 0, 0) };
        }
        // SAFETY: recording inside the render pass begun above.
        unsafe { raw.cmd_end_render_pass(self.cmd) };
    }

    /// Early termination: marks every pixel of `target` (in TRANSFER_SRC layout after a slice
    /// pass) within `scissor` (x, y, width, height) whose alpha has reached the mark pass's
    /// threshold in the depth mask, and leaves the target in TRANSFER_SRC layout again.
    pub fn mark_opaque(&mut self, pass: &MarkPass, target: &GpuImage, scissor: [u32; 4]) {
        let [x, y, width, height] = scissor;
        let scissor = vk::Rect2D {
            offset: vk::Offset2D {
                x: x as i32,
                y: y as i32,
            },
            extent: vk::Extent2D { width, height },
        };
        let sampling = (
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            vk::PipelineStageFlags::FRAGMENT_SHADER,
            vk::AccessFlags::SHADER_READ,
        );
        self.barrier(
            target,
            (
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            ),
            sampling,
        );
        pass.record(&self.gpu, self.cmd, scissor);
        self.barrier(
            target,
            sampling,
            (
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags::COLOR_ATTACHMENT_READ | vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            ),
        );
    }

    /// Copies the early-termination mask `depth` (kept in DEPTH_STENCIL_ATTACHMENT layout,
    /// written by the last mark) into `buffer` for the host to read, and gives it back to the
    /// next slice pass's depth tests.
    pub fn copy_mask_to_buffer(&mut self, depth: &GpuImage, buffer: &GpuBuffer) {
        let tests = vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
            | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS;
        let depth_rw = vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ
            | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE;
        let attachment = (
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            tests,
            depth_rw,
        );
        let source = (
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_READ,
        );
        self.barrier(depth, attachment, source);
        self.copy_whole(depth, buffer);
        self.barrier(depth, source, attachment);
        self.host_read_barrier(buffer);
    }

    /// Records a copy of all of `image` (layer 0, in TRANSFER_SRC layout) into `buffer`, rows
    /// packed; the caller makes sure the buffer is large enough.
    fn copy_whole(&self, image: &GpuImage, buffer: &GpuBuffer) {
        let [width, height, depth] = image.desc().extent;
        let region = vk::BufferImageCopy::default()
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: aspect_of(image.desc().format),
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
                self.cmd,
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.raw,
                &[region],
            )
        };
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
                self.cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &[],
                &[barrier],
                &[],
            )
        };
    }

    /// Ends recording, submits, and waits until the device has finished.
    pub fn submit_and_wait(&mut self) -> Result<FrameTiming, GpuError> {
        let raw = &self.gpu.raw;
        // SAFETY: the buffer is recording.
        unsafe { raw.end_command_buffer(self.cmd) }.map_err(GpuError::vk("vkEndCommandBuffer"))?;
        self.gpu.count_submission()?;
        let cmds = [self.cmd];
        let submit = vk::SubmitInfo::default().command_buffers(&cmds);
        {
            let queue = self.gpu.queue();
            // SAFETY: the queue lock is held; the buffer is executable; the fence is unsignalled.
            unsafe { raw.queue_submit(*queue, &[submit], self.fence) }
                .map_err(GpuError::vk("vkQueueSubmit"))?;
        }
        // SAFETY: the fence was just submitted.
        unsafe { raw.wait_for_fences(&[self.fence], true, u64::MAX) }
            .map_err(GpuError::vk("vkWaitForFences"))?;
        // SAFETY: the fence is signalled and not in use.
        unsafe { raw.reset_fences(&[self.fence]) }.map_err(GpuError::vk("vkResetFences"))?;
        let mut timing = FrameTiming::default();
        if self.timing_recorded && self.samples_used > 0 {
            let mut counts = vec![0u64; self.samples_used as usize];
            // SAFETY: queries 0..samples_used were begun and ended in the finished submission.
            let got = unsafe {
                raw.get_query_pool_results(
                    self.samples,
                    0,
                    &mut counts,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            };
            if got.is_ok() {
                timing.samples_passed = Some(counts.iter().sum());
            }
        }
        if self.timing_recorded && self.statistics != vk::QueryPool::null() {
            let mut count = [0u64; 1];
            // SAFETY: the query was ended in the finished submission.
            let got = unsafe {
                raw.get_query_pool_results(
                    self.statistics,
                    0,
                    &mut count,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            };
            if got.is_ok() {
                timing.fragments = Some(count[0]);
            }
        }
        if self.timing_recorded && self.queries != vk::QueryPool::null() {
            let mut ticks = [0u64; 2];
            // SAFETY: both queries were written by the finished submission.
            let got = unsafe {
                raw.get_query_pool_results(
                    self.queries,
                    0,
                    &mut ticks,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            };
            if got.is_ok() {
                let period = self.gpu.info().timestamp_period as f64;
                timing.gpu_ms = Some(ticks[1].wrapping_sub(ticks[0]) as f64 * period / 1e6);
            }
        }
        Ok(timing)
    }
}

/// The aspect of the whole of an image of `format` (the renderer's only depth format is D16).
fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        _ => vk::ImageAspectFlags::COLOR,
    }
}

impl Drop for Frame {
    fn drop(&mut self) {
        let raw = &self.gpu.raw;
        // SAFETY: no submission is pending (each is waited for); null handles are ignored.
        unsafe { raw.destroy_query_pool(self.queries, None) };
        // SAFETY: as above.
        unsafe { raw.destroy_query_pool(self.statistics, None) };
        // SAFETY: as above.
        unsafe { raw.destroy_query_pool(self.samples, None) };
        // SAFETY: as above.
        unsafe { raw.destroy_fence(self.fence, None) };
        // SAFETY: as above; destroying the pool frees its command buffer.
        unsafe { raw.destroy_command_pool(self.pool, None) };
    }
}
