//! The blend state of a slice pipeline: composite in an order, or MAX for max/min projections.

use super::graphics::blend_state;
use crate::config::Order;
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
        use vk::BlendFactor as F;
        match self {
            SliceBlend::Composite(Order::BackToFront) => {
                blend_state(F::ONE, F::ONE_MINUS_SRC_ALPHA, vk::BlendOp::ADD)
            }
            SliceBlend::Composite(Order::FrontToBack) => {
                blend_state(F::ONE_MINUS_DST_ALPHA, F::ONE, vk::BlendOp::ADD)
            }
            // The factors are ignored by MAX.
            SliceBlend::Max => blend_state(F::ONE, F::ONE, vk::BlendOp::MAX),
        }
    }
}
