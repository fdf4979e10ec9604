//! The max/min resolve pass: the slices (or marched blocks) of a maximum- or minimum-intensity
//! projection leave each pixel's most extreme value in the projection image; this pass maps it
//! through the LUT into the render target, which is then read back or presented like any frame.

use super::commands::Frame;
use super::device::Gpu;
use super::fullscreen::{fullscreen_pipeline, Writes};
use super::memory::GpuImage;
use super::pipeline::make_render_pass;
use super::spirv;
use super::GpuError;
use ash::vk;
use std::sync::Arc;

/// Mirrors `Resolve` in shaders-glsl/resolve.frag.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ResolvePush {
    /// x: 1 for min (the image holds 1 − v), 0 for max; zw: LUT entry = int(v·z + w).
    pub map: [f32; 4],
}

/// Render passes over the target (one writing all of it, one keeping it for the outlines), its
/// framebuffer, the projection image and LUT as textures, and the pipeline.
pub struct ResolvePass {
    gpu: Arc<Gpu>,
    render_pass: vk::RenderPass,
    render_pass_load: vk::RenderPass,
    framebuffer: vk::Framebuffer,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    extent: vk::Extent2D,
    /// What the framebuffer and the set name: they live at least as long.
    images: [Arc<GpuImage>; 3],
}

impl ResolvePass {
    /// For `projection` (sampled in SHADER_READ_ONLY layout), `lut` (the 1D LUT) and `target`
    /// (written as a colour attachment, left in TRANSFER_SRC layout).
    pub fn new(
        gpu: &Arc<Gpu>,
        projection: &Arc<GpuImage>,
        lut: &Arc<GpuImage>,
        target: &Arc<GpuImage>,
    ) -> Result<ResolvePass, GpuError> {
        let [width, height, _] = target.desc().extent;
        let mut this = ResolvePass {
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            render_pass_load: vk::RenderPass::null(),
            framebuffer: vk::Framebuffer::null(),
            sampler: vk::Sampler::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            extent: vk::Extent2D { width, height },
            images: [projection.clone(), lut.clone(), target.clone()],
        };
        // Drop destroys whatever a step made if a later one fails.
        this.create_passes()?;
        this.create_descriptors()?;
        this.create_layout_and_pipeline()?;
        Ok(this)
    }

    fn create_passes(&mut self) -> Result<(), GpuError> {
        let target = &self.images[2];
        let format = target.desc().format;
        self.render_pass = make_render_pass(&self.gpu, format, None, false)?;
        self.render_pass_load = make_render_pass(&self.gpu, format, None, true)?;
        let views = [target.view];
        let fb_info = vk::FramebufferCreateInfo::default()
            .render_pass(self.render_pass)
            .attachments(&views)
            .width(self.extent.width)
            .height(self.extent.height)
            .layers(1);
        // SAFETY: the render pass and the target's view are alive.
        self.framebuffer = unsafe { self.gpu.raw.create_framebuffer(&fb_info, None) }
            .map_err(GpuError::vk("vkCreateFramebuffer"))?;
        Ok(())
    }

    /// The nearest sampler and the one set: binding 0 the projection, binding 1 the LUT.
    fn create_descriptors(&mut self) -> Result<(), GpuError> {
        let raw = &self.gpu.raw;
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::NEAREST)
            .min_filter(vk::Filter::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE);
        // SAFETY: the device is alive.
        self.sampler = unsafe { raw.create_sampler(&sampler_info, None) }
            .map_err(GpuError::vk("vkCreateSampler"))?;
        let binding = |b: u32| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(b)
                .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)
        };
        let bindings = [binding(0), binding(1)];
        let set_layout_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: `bindings` outlives the call.
        self.set_layout = unsafe { raw.create_descriptor_set_layout(&set_layout_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorSetLayout"))?;
        let pool_sizes = [vk::DescriptorPoolSize {
            ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
            descriptor_count: 2,
        }];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&pool_sizes);
        // SAFETY: the device is alive.
        self.pool = unsafe { raw.create_descriptor_pool(&pool_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorPool"))?;
        let layouts = [self.set_layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.pool)
            .set_layouts(&layouts);
        // SAFETY: the pool has room for this one set.
        self.set = unsafe { raw.allocate_descriptor_sets(&alloc) }
            .map_err(GpuError::vk("vkAllocateDescriptorSets"))?[0];
        let infos = [0, 1].map(|i| {
            [vk::DescriptorImageInfo {
                sampler: self.sampler,
                image_view: self.images[i].view,
                image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            }]
        });
        let writes = [0, 1].map(|i| {
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(i as u32)
                .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .image_info(&infos[i])
        });
        // SAFETY: the set, sampler and views are alive; no submission uses the set yet.
        unsafe { raw.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    fn create_layout_and_pipeline(&mut self) -> Result<(), GpuError> {
        let layouts = [self.set_layout];
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::FRAGMENT,
            offset: 0,
            size: std::mem::size_of::<ResolvePush>() as u32,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: the set layout is alive.
        self.layout = unsafe { self.gpu.raw.create_pipeline_layout(&layout_info, None) }
            .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
        self.pipeline = fullscreen_pipeline(
            &self.gpu,
            (spirv::RESOLVE_FRAG, "resolve.frag"),
            self.layout,
            self.render_pass,
            Writes::Colour,
        )?;
        self.gpu
            .name_object(self.pipeline, "max/min resolve pipeline");
        Ok(())
    }

    /// The pass that keeps the target, its framebuffer and extent: what the outlines draw in.
    pub(crate) fn keep_target(&self) -> (vk::RenderPass, vk::Framebuffer, vk::Extent2D) {
        (self.render_pass_load, self.framebuffer, self.extent)
    }

    fn record(&self, cmd: vk::CommandBuffer, push: &ResolvePush) {
        let raw = &self.gpu.raw;
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: self.extent,
        };
        let clear = [vk::ClearValue {
            color: vk::ClearColorValue { float32: [0.0; 4] },
        }];
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(self.render_pass)
            .framebuffer(self.framebuffer)
            .render_area(area)
            .clear_values(&clear);
        // SAFETY: recording; the render pass and framebuffer are alive and compatible.
        unsafe { raw.cmd_begin_render_pass(cmd, &begin, vk::SubpassContents::INLINE) };
        // SAFETY: recording inside the render pass the pipeline was made for.
        unsafe { raw.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.pipeline) };
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: self.extent.width as f32,
            height: self.extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; viewport and scissor are dynamic states of the pipeline.
        unsafe { raw.cmd_set_viewport(cmd, 0, &[viewport]) };
        // SAFETY: as above.
        unsafe { raw.cmd_set_scissor(cmd, 0, &[area]) };
        // SAFETY: recording; the set matches the layout and its images are in SHADER_READ_ONLY layout.
        unsafe {
            raw.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.layout,
                0,
                &[self.set],
                &[],
            )
        };
        // SAFETY: recording; the bytes fill the layout's push-constant range.
        unsafe {
            raw.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::FRAGMENT,
                0,
                bytemuck::bytes_of(push),
            )
        };
        // SAFETY: recording with a bound pipeline that takes no vertex input.
        unsafe { raw.cmd_draw(cmd, 3, 1, 0, 0) };
        // SAFETY: recording inside the render pass begun above.
        unsafe { raw.cmd_end_render_pass(cmd) };
    }
}

impl Frame {
    /// Max and min: hands the projection image (in TRANSFER_SRC layout after the slice passes)
    /// to the resolve pass, which writes the whole target and leaves it in TRANSFER_SRC layout.
    /// The projection stays in SHADER_READ_ONLY layout; the next frame's first pass clears it.
    pub fn resolve_projection(&mut self, pass: &ResolvePass, push: &ResolvePush) {
        self.barrier(
            &pass.images[0],
            (
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            ),
            (
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::AccessFlags::SHADER_READ,
            ),
        );
        pass.record(self.cmd, push);
    }
}

impl Drop for ResolvePass {
    fn drop(&mut self) {
        let raw = &self.gpu.raw;
        // Each object was made from this device, is destroyed once, and no pending submission
        // uses it. Null handles are ignored.
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline(self.pipeline, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline_layout(self.layout, None) };
        // SAFETY: see above; destroying the pool frees its set.
        unsafe { raw.destroy_descriptor_pool(self.pool, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_descriptor_set_layout(self.set_layout, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_sampler(self.sampler, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_framebuffer(self.framebuffer, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass_load, None) };
    }
}
