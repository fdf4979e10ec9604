//! The max/min resolve pass: the slices (or marched blocks) of a maximum- or minimum-intensity
//! projection leave each pixel's most extreme value in the projection image; this pass maps it
//! through the LUT into the render target, which is then read back or presented like any frame.

use super::commands::Frame;
use super::conv::ImageUse;
use super::device::Gpu;
use super::error::GpuError;
use super::fullscreen::{fullscreen_pipeline, record_fullscreen, FullscreenDraw, Writes};
use super::graphics::pipeline_layout;
use super::memory::GpuImage;
use super::owned::Owned;
use super::render_pass::{KeptTarget, TargetPasses};
use super::sampled::SampledSet;
use super::shader::{spirv, Shader};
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
    passes: TargetPasses,
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
    /// The projection and the LUT as textures.
    sampled: SampledSet,
}

impl ResolvePass {
    /// For `projection` (sampled in SHADER_READ_ONLY layout), `lut` (the 1D LUT) and `target`
    /// (written as a colour attachment, left in TRANSFER_SRC layout).
    pub fn new(
        gpu: &Arc<Gpu>,
        projection: &GpuImage,
        lut: &GpuImage,
        target: &GpuImage,
        channels: bool,
    ) -> Result<ResolvePass, GpuError> {
        let [width, height, _] = target.desc().extent;
        let extent = vk::Extent2D { width, height };
        let sampled = SampledSet::new(gpu, 2, vk::Filter::NEAREST)?;
        sampled.write(&[projection.view, lut.view]);
        let passes = TargetPasses::new(gpu, (target.desc().format, None), &[target.view], extent)?;
        let push = std::mem::size_of::<ResolvePush>() as u32;
        let layout = pipeline_layout(
            gpu,
            &[sampled.layout()],
            (vk::ShaderStageFlags::FRAGMENT, push),
        )?;
        let pipeline = fullscreen_pipeline(
            gpu,
            match channels {
                // One LUT row per channel, their colours added.
                true => Shader::new(spirv::RESOLVE_CHANNELS_FRAG, "resolve_channels.frag"),
                false => Shader::new(spirv::RESOLVE_FRAG, "resolve.frag"),
            },
            layout.raw(),
            passes.clearing(),
            Writes::Colour,
        )?;
        Ok(ResolvePass {
            passes,
            layout,
            pipeline,
            sampled,
        })
    }

    /// The pass that keeps the target, its framebuffer and extent: what the outlines draw in.
    pub fn kept_target(&self) -> KeptTarget {
        self.passes.kept()
    }

    /// Hands `projection` (in TRANSFER_SRC layout after the slice passes) to the resolve, which
    /// writes the whole target and leaves it in TRANSFER_SRC layout. The projection stays in
    /// SHADER_READ_ONLY layout; the next frame's first pass clears it.
    pub fn record(&self, frame: &mut Frame, projection: &GpuImage, push: &ResolvePush) {
        frame.transition(projection, ImageUse::Drawn, ImageUse::Sampled);
        let (render_pass, framebuffer, extent) = self.passes.begin(true);
        let draw = FullscreenDraw {
            render_pass,
            framebuffer,
            extent,
            clear: Some([0.0; 4]),
            scissor: vk::Rect2D {
                offset: vk::Offset2D { x: 0, y: 0 },
                extent,
            },
            pipeline: self.pipeline.raw(),
            layout: self.layout.raw(),
            set: self.sampled.set,
            offsets: &[],
            push: bytemuck::bytes_of(push),
        };
        record_fullscreen(frame, &draw);
    }
}
