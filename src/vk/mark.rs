//! The early-termination mark pass: a triangle that reads the slices composited so far and,
//! within a scissor (where they were drawn), writes depth 0 into the mask wherever their alpha
//! passed a threshold; and its recording between slice passes.

use super::commands::Frame;
use super::conv::ImageUse;
use super::device::Gpu;
use super::error::GpuError;
use super::fullscreen::{fullscreen_pipeline, record_fullscreen, FullscreenDraw, Writes};
use super::graphics::pipeline_layout;
use super::memory::GpuImage;
use super::owned::Owned;
use super::render_pass::{framebuffer, RenderPassDesc};
use super::sampled::SampledSet;
use super::shader::{spirv, Shader};
use ash::vk;
use std::sync::Arc;

/// Render pass (depth mask only), framebuffer, the target as a texture, and the pipeline.
pub struct MarkPass {
    render_pass: Owned<vk::RenderPass>,
    framebuffer: Owned<vk::Framebuffer>,
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
    extent: vk::Extent2D,
    threshold: f32,
    /// The target as a texture.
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
        let extent = vk::Extent2D { width, height };
        let sampled = SampledSet::new(gpu, 1, vk::Filter::NEAREST)?;
        sampled.write(&[target.view]);
        let render_pass = RenderPassDesc {
            colour: None,
            depth: Some(depth.desc().format),
            load: true,
        }
        .create(gpu)?;
        let framebuffer = framebuffer(gpu, render_pass.raw(), &[depth.view], extent)?;
        let layout = pipeline_layout(
            gpu,
            &[sampled.layout()],
            (vk::ShaderStageFlags::FRAGMENT, 4),
        )?;
        let pipeline = fullscreen_pipeline(
            gpu,
            Shader::new(spirv::MARK_FRAG, "mark.frag"),
            layout.raw(),
            render_pass.raw(),
            Writes::Depth,
        )?;
        Ok(MarkPass {
            render_pass,
            framebuffer,
            layout,
            pipeline,
            extent,
            threshold,
            sampled,
        })
    }

    /// Marks every pixel of `target` (in TRANSFER_SRC layout after a slice pass) within
    /// `scissor` (x, y, width, height) whose alpha has reached the threshold in the depth mask,
    /// and leaves the target in TRANSFER_SRC layout again, ready to be blended over.
    pub fn record(&self, frame: &mut Frame, target: &GpuImage, scissor: [u32; 4]) {
        let [x, y, width, height] = scissor;
        let scissor = vk::Rect2D {
            offset: vk::Offset2D {
                x: x as i32,
                y: y as i32,
            },
            extent: vk::Extent2D { width, height },
        };
        frame.transition(target, ImageUse::Drawn, ImageUse::Sampled);
        let threshold = self.threshold.to_ne_bytes();
        let draw = FullscreenDraw {
            render_pass: self.render_pass.raw(),
            framebuffer: self.framebuffer.raw(),
            extent: self.extent,
            clear: None,
            scissor,
            pipeline: self.pipeline.raw(),
            layout: self.layout.raw(),
            set: self.sampled.set,
            offsets: &[],
            push: &threshold,
        };
        record_fullscreen(frame, &draw);
        frame.transition(target, ImageUse::Sampled, ImageUse::DrawnAgain);
    }
}
