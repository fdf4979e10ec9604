//! The max/min resolve pass: the slices (or marched blocks) of a maximum- or minimum-intensity
//! projection leave each pixel's most extreme value in the projection image; this pass maps it
//! through the LUT into the render target, which is then read back or presented like any frame.

use super::commands::Frame;
use super::device::Gpu;
use super::fullscreen::{fullscreen_pipeline, record_fullscreen, FullscreenDraw, Writes};
use super::memory::GpuImage;
use super::pipeline::make_render_pass;
use super::sampled::SampledSet;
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
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    extent: vk::Extent2D,
    /// The projection and the LUT as textures (dropped after the pipeline, by field order).
    sampled: SampledSet,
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
        let sampled = SampledSet::new(gpu, 2, vk::Filter::NEAREST)?;
        sampled.write(&[projection.view, lut.view]);
        let mut this = ResolvePass {
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            render_pass_load: vk::RenderPass::null(),
            framebuffer: vk::Framebuffer::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            extent: vk::Extent2D { width, height },
            sampled,
            images: [projection.clone(), lut.clone(), target.clone()],
        };
        // Drop destroys whatever a step made if a later one fails.
        this.create_passes()?;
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

    fn create_layout_and_pipeline(&mut self) -> Result<(), GpuError> {
        let layouts = [self.sampled.layout];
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
        let extent = self.extent;
        let draw = FullscreenDraw {
            render_pass: self.render_pass,
            framebuffer: self.framebuffer,
            extent,
            clear: Some([0.0; 4]),
            scissor: vk::Rect2D {
                offset: vk::Offset2D { x: 0, y: 0 },
                extent,
            },
            pipeline: self.pipeline,
            layout: self.layout,
            set: self.sampled.set,
            push: bytemuck::bytes_of(push),
        };
        record_fullscreen(&self.gpu, cmd, &draw);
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
        // SAFETY: see above.
        unsafe { raw.destroy_framebuffer(self.framebuffer, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass_load, None) };
    }
}
