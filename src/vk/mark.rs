//! The early-termination mark pass: a triangle that reads the slices composited so far and, within
//! a scissor (where they were drawn), writes depth 0 into the mask wherever their alpha passed a
//! threshold.

use super::device::Gpu;
use super::fullscreen::{fullscreen_pipeline, record_fullscreen, FullscreenDraw, Writes};
use super::memory::GpuImage;
use super::sampled::SampledSet;
use super::GpuError;
use ash::vk;
use std::sync::Arc;

use super::spirv;

/// Render pass (depth mask only), framebuffer, the target as a texture, and the pipeline.
pub struct MarkPass {
    gpu: Arc<Gpu>,
    render_pass: vk::RenderPass,
    framebuffer: vk::Framebuffer,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    extent: vk::Extent2D,
    threshold: f32,
    /// The target as a texture (dropped after the pipeline, by field order).
    sampled: SampledSet,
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
        let sampled = SampledSet::new(gpu, 1, vk::Filter::NEAREST)?;
        sampled.write(&[target.view]);
        let mut this = MarkPass {
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            framebuffer: vk::Framebuffer::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            extent: vk::Extent2D { width, height },
            threshold,
            sampled,
        };
        // Drop destroys whatever a step made if a later one fails.
        this.create_pass(depth)?;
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

    /// The pipeline layout (the set and the threshold's push constant) and the pipeline.
    fn create_layout_and_pipeline(&mut self) -> Result<(), GpuError> {
        let (gpu, raw) = (&self.gpu, &self.gpu.raw);
        let layouts = [self.sampled.layout];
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
        let threshold = self.threshold.to_ne_bytes();
        let draw = FullscreenDraw {
            render_pass: self.render_pass,
            framebuffer: self.framebuffer,
            extent: self.extent,
            clear: None,
            scissor,
            pipeline: self.pipeline,
            layout: self.layout,
            set: self.sampled.set,
            push: &threshold,
        };
        record_fullscreen(gpu, cmd, &draw);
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
        // SAFETY: see above.
        unsafe { raw.destroy_framebuffer(self.framebuffer, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass, None) };
    }
}
