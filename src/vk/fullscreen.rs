//! A pass that draws one triangle over the whole target (`fullscreen.vert`) with a fragment
//! shader of its own: the early-termination mark (depth only) and the max/min resolve (one
//! colour attachment, written without blending). Its pipeline and its recording.

use super::commands::{Frame, PassBegin};
use super::device::Gpu;
use super::error::GpuError;
use super::graphics::{replace, Depth, GraphicsPipelineDesc};
use super::owned::Owned;
use super::shader::{spirv, Shader};
use ash::vk;
use std::sync::Arc;

/// What a fullscreen pass writes.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Writes {
    /// Depth 0 wherever the fragment shader keeps the fragment (no colour attachment).
    Depth,
    /// The fragment shader's colour into the one colour attachment, replacing it.
    Colour,
}

/// The pipeline of `fragment` over `fullscreen.vert` for `render_pass`.
pub(super) fn fullscreen_pipeline(
    gpu: &Arc<Gpu>,
    fragment: Shader,
    layout: vk::PipelineLayout,
    render_pass: vk::RenderPass,
    writes: Writes,
) -> Result<Owned<vk::Pipeline>, GpuError> {
    GraphicsPipelineDesc {
        vertex: Shader::new(spirv::FULLSCREEN_VERT, "fullscreen.vert"),
        fragment,
        layout,
        render_pass,
        bindings: &[],
        attributes: &[],
        topology: vk::PrimitiveTopology::TRIANGLE_LIST,
        cull: vk::CullModeFlags::NONE,
        blend: match writes {
            Writes::Depth => None,
            Writes::Colour => Some(replace()),
        },
        depth: match writes {
            Writes::Depth => Depth::WriteAlways,
            Writes::Colour => Depth::Absent,
        },
        name: fragment.name,
    }
    .create(gpu)
}

/// One fullscreen pass to record: its render pass and framebuffer over `extent`, what it clears
/// the attachment to (`None`: it loads it), the scissor, and the pipeline with its set and
/// fragment push constants.
pub(super) struct FullscreenDraw<'a> {
    pub render_pass: vk::RenderPass,
    pub framebuffer: vk::Framebuffer,
    pub extent: vk::Extent2D,
    pub clear: Option<[f32; 4]>,
    pub scissor: vk::Rect2D,
    pub pipeline: vk::Pipeline,
    pub layout: vk::PipelineLayout,
    pub set: vk::DescriptorSet,
    /// The set's dynamic offsets, in binding order.
    pub offsets: &'a [u32],
    pub push: &'a [u8],
}

/// Records `draw` into `frame`: the pass, the triangle, the end of the pass.
pub(super) fn record_fullscreen(frame: &mut Frame, draw: &FullscreenDraw) {
    let clear = draw.clear.map(|float32| vk::ClearValue {
        color: vk::ClearColorValue { float32 },
    });
    frame.begin_pass(PassBegin {
        render_pass: draw.render_pass,
        framebuffer: draw.framebuffer,
        extent: draw.extent,
        pipeline: draw.pipeline,
        clears: clear.as_slice(),
        scissor: Some(draw.scissor),
    });
    frame.bind_set(draw.layout, draw.set, draw.offsets);
    frame.push(draw.layout, vk::ShaderStageFlags::FRAGMENT, draw.push);
    frame.draw((3, 1), (0, 0));
    frame.end_pass();
}
