//! The early-termination mark pass: a triangle that reads the slices composited so far and, within
//! a scissor (where they were drawn), writes depth 0 into the mask wherever their alpha passed a
//! threshold.

use super::device::Gpu;
use super::fullscreen::{fullscreen_pipeline, Writes};
use super::memory::GpuImage;
use super::GpuError;
use ash::vk;
use std::sync::Arc;

use super::spirv;

/// Render pass (depth mask only), framebuffer, the target as a texture, and the pipeline.
pub struct MarkPass {
    gpu: Arc<Gpu>,
    render_pass: vk::RenderPass,
    framebuffer: vk::Framebuffer,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    extent: vk::Extent2D,
    threshold: f32,
}

impl MarkPass {
    /// For `target` (sampled while in SHADER_READ_ONLY layout) and its depth mask `depth` (kept
    /// in DEPTH_STENCIL_ATTACHMENT layout).
    pub fn new(
        gpu: &Arc<Gpu>,
        target: &GpuImage,
        depth: &GpuImage,
        threshold: f32,
    ) -> Result<MarkPass, GpuError> {
        let [width, height, _] = target.desc().extent;
        let mut this = MarkPass {
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            framebuffer: vk::Framebuffer::null(),
            sampler: vk::Sampler::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            extent: vk::Extent2D { width, height },
            threshold,
        };
        // Drop destroys whatever a step made if a later one fails.
        this.create_pass(depth)?;
        this.create_descriptors(target)?;
        this.create_layout_and_pipeline()?;
        Ok(this)
    }

    /// The render pass over the depth mask alone, and its framebuffer.
    fn create_pass(&mut self, depth: &GpuImage) -> Result<(), GpuError> {
        let raw = &self.gpu.raw;
        let attachment = [vk::AttachmentDescription::default()
            .format(depth.desc().format)
            .samples(vk::SampleCountFlags::TYPE_1)
            .load_op(vk::AttachmentLoadOp::LOAD)
            .store_op(vk::AttachmentStoreOp::STORE)
            .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
            .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
            .initial_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
            .final_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)];
        let depth_ref = vk::AttachmentReference {
            attachment: 0,
            layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        };
        let subpass = [vk::SubpassDescription::default()
            .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
            .depth_stencil_attachment(&depth_ref)];
        let tests = vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
            | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS;
        let depth_rw = vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ
            | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE;
        // The slice pass's depth tests before the mark's writes, and the mark's writes before
        // the next slice pass's tests.
        let dependencies = [
            vk::SubpassDependency {
                src_subpass: vk::SUBPASS_EXTERNAL,
                dst_subpass: 0,
                src_stage_mask: tests,
                dst_stage_mask: tests,
                src_access_mask: depth_rw,
                dst_access_mask: depth_rw,
                dependency_flags: vk::DependencyFlags::empty(),
            },
            vk::SubpassDependency {
                src_subpass: 0,
                dst_subpass: vk::SUBPASS_EXTERNAL,
                src_stage_mask: tests,
                dst_stage_mask: tests,
                src_access_mask: depth_rw,
                dst_access_mask: depth_rw,
                dependency_flags: vk::DependencyFlags::empty(),
            },
        ];
        let pass_info = vk::RenderPassCreateInfo::default()
            .attachments(&attachment)
            .subpasses(&subpass)
            .dependencies(&dependencies);
        // SAFETY: `pass_info` borrows locals that outlive the call.
        self.render_pass = unsafe { raw.create_render_pass(&pass_info, None) }
            .map_err(GpuError::vk("vkCreateRenderPass"))?;
        let views = [depth.view];
        let fb_info = vk::FramebufferCreateInfo::default()
            .render_pass(self.render_pass)
            .attachments(&views)
            .width(self.extent.width)
            .height(self.extent.height)
            .layers(1);
        // SAFETY: the render pass and the depth view are alive.
        self.framebuffer = unsafe { raw.create_framebuffer(&fb_info, None) }
            .map_err(GpuError::vk("vkCreateFramebuffer"))?;
        Ok(())
    }

    /// The nearest-filtering sampler and the one descriptor set that samples `target`.
    fn create_descriptors(&mut self, target: &GpuImage) -> Result<(), GpuError> {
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
        let bindings = [vk::DescriptorSetLayoutBinding::default()
            .binding(0)
            .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
            .descriptor_count(1)
            .stage_flags(vk::ShaderStageFlags::FRAGMENT)];
        let set_layout_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: `bindings` outlives the call.
        self.set_layout = unsafe { raw.create_descriptor_set_layout(&set_layout_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorSetLayout"))?;
        let pool_sizes = [vk::DescriptorPoolSize {
            ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
            descriptor_count: 1,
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
        let image_info = [vk::DescriptorImageInfo {
            sampler: self.sampler,
            image_view: target.view,
            image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        }];
        let write = [vk::WriteDescriptorSet::default()
            .dst_set(self.set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
            .image_info(&image_info)];
        // SAFETY: the set, sampler and view are alive; no submission uses the set yet.
        unsafe { raw.update_descriptor_sets(&write, &[]) };
        Ok(())
    }

    /// The pipeline layout (the set and the threshold's push constant) and the pipeline.
    fn create_layout_and_pipeline(&mut self) -> Result<(), GpuError> {
        let (gpu, raw) = (&self.gpu, &self.gpu.raw);
        let layouts = [self.set_layout];
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::FRAGMENT,
            offset: 0,
            size: 4,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: the set layout is alive.
        self.layout = unsafe { raw.create_pipeline_layout(&layout_info, None) }
            .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
        self.pipeline = fullscreen_pipeline(
            gpu,
            (spirv::MARK_FRAG, "mark.frag"),
            self.layout,
            self.render_pass,
            Writes::Depth,
        )?;
        gpu.name_object(self.pipeline, "mark pipeline");
        Ok(())
    }

    /// Records the pass into `cmd` (the target must be in SHADER_READ_ONLY layout), marking only
    /// within `scissor`.
    pub(crate) fn record(&self, gpu: &Gpu, cmd: vk::CommandBuffer, scissor: vk::Rect2D) {
        let raw = &gpu.raw;
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: self.extent,
        };
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(self.render_pass)
            .framebuffer(self.framebuffer)
            .render_area(area);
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
        unsafe { raw.cmd_set_scissor(cmd, 0, &[scissor]) };
        // SAFETY: recording; the set matches the layout and the target is in SHADER_READ_ONLY layout.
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
        // SAFETY: recording; 4 bytes within the layout's push-constant range.
        unsafe {
            raw.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::FRAGMENT,
                0,
                &self.threshold.to_ne_bytes(),
            )
        };
        // SAFETY: recording with a bound pipeline that takes no vertex input.
        unsafe { raw.cmd_draw(cmd, 3, 1, 0, 0) };
        // SAFETY: recording inside the render pass begun above.
        unsafe { raw.cmd_end_render_pass(cmd) };
    }
}

impl Drop for MarkPass {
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
    }
}
