//! The blend state of a slice pipeline (composite in an order, or MAX for max/min projections),
//! and what block outlines are drawn into after a frame.

use super::pipeline::Order;
use ash::vk;

/// How a slice pipeline's fragments meet what the target holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliceBlend {
    /// Premultiplied colour composited in this order (eq. 7, or "under").
    Composite(Order),
    /// Max and min: the fragments write projected values (`PROJECT` shaders), and the target
    /// keeps the largest (VK_BLEND_OP_MAX; min is the max of 1 − v), in any order.
    Max,
}

impl SliceBlend {
    pub(super) fn state(self) -> vk::PipelineColorBlendAttachmentState {
        let (src, dst, op) = match self {
            SliceBlend::Composite(Order::BackToFront) => (
                vk::BlendFactor::ONE,
                vk::BlendFactor::ONE_MINUS_SRC_ALPHA,
                vk::BlendOp::ADD,
            ),
            SliceBlend::Composite(Order::FrontToBack) => (
                vk::BlendFactor::ONE_MINUS_DST_ALPHA,
                vk::BlendFactor::ONE,
                vk::BlendOp::ADD,
            ),
            // The factors are ignored by MAX.
            SliceBlend::Max => (vk::BlendFactor::ONE, vk::BlendFactor::ONE, vk::BlendOp::MAX),
        };
        vk::PipelineColorBlendAttachmentState::default()
            .blend_enable(true)
            .src_color_blend_factor(src)
            .dst_color_blend_factor(dst)
            .color_blend_op(op)
            .src_alpha_blend_factor(src)
            .dst_alpha_blend_factor(dst)
            .alpha_blend_op(op)
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    }
}

/// What block outlines are drawn into after the frame: a render pass that keeps the target,
/// the target's framebuffer and its extent.
pub trait KeepsTarget {
    fn keep_target(&self) -> (vk::RenderPass, vk::Framebuffer, vk::Extent2D);
}

impl KeepsTarget for super::pipeline::SlicePipeline {
    fn keep_target(&self) -> (vk::RenderPass, vk::Framebuffer, vk::Extent2D) {
        (self.render_pass_load, self.framebuffer, self.extent)
    }
}

impl KeepsTarget for super::resolve::ResolvePass {
    fn keep_target(&self) -> (vk::RenderPass, vk::Framebuffer, vk::Extent2D) {
        super::resolve::ResolvePass::keep_target(self)
    }
}
