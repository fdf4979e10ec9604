//! Every render pass from one description (`RenderPassDesc`): a colour target and or the
//! early-termination mask, cleared or kept, left in the layouts the next use expects; and the
//! framebuffers over them.

use super::device::Gpu;
use super::error::GpuError;
use super::owned::Owned;
use ash::vk;
use std::sync::Arc;

/// One single-subpass render pass. A colour target is left in TRANSFER_SRC layout (for the
/// readback, the blit or the next pass); the mask in DEPTH_STENCIL_ATTACHMENT layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct RenderPassDesc {
    pub colour: Option<vk::Format>,
    pub depth: Option<vk::Format>,
    /// Keep what the attachments hold (true), or clear them (false: their old contents are
    /// discarded).
    pub load: bool,
}

impl RenderPassDesc {
    pub(super) fn create(&self, gpu: &Arc<Gpu>) -> Result<Owned<vk::RenderPass>, GpuError> {
        let (load_op, colour_initial, depth_initial) = match self.load {
            true => (
                vk::AttachmentLoadOp::LOAD,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            ),
            false => (
                vk::AttachmentLoadOp::CLEAR,
                vk::ImageLayout::UNDEFINED,
                vk::ImageLayout::UNDEFINED,
            ),
        };
        let attachment = |format, initial, last| {
            vk::AttachmentDescription::default()
                .format(format)
                .samples(vk::SampleCountFlags::TYPE_1)
                .load_op(load_op)
                .store_op(vk::AttachmentStoreOp::STORE)
                .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                .initial_layout(initial)
                .final_layout(last)
        };
        let mut attachments = Vec::new();
        if let Some(format) = self.colour {
            let last = vk::ImageLayout::TRANSFER_SRC_OPTIMAL;
            attachments.push(attachment(format, colour_initial, last));
        }
        if let Some(format) = self.depth {
            let last = vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
            attachments.push(attachment(format, depth_initial, last));
        }
        let colour_ref = [vk::AttachmentReference {
            attachment: 0,
            layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        }];
        let depth_ref = vk::AttachmentReference {
            attachment: u32::from(self.colour.is_some()),
            layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        };
        let mut subpass =
            vk::SubpassDescription::default().pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS);
        if self.colour.is_some() {
            subpass = subpass.color_attachments(&colour_ref);
        }
        if self.depth.is_some() {
            subpass = subpass.depth_stencil_attachment(&depth_ref);
        }
        let subpasses = [subpass];
        let dependencies = dependencies();
        let info = vk::RenderPassCreateInfo::default()
            .attachments(&attachments)
            .subpasses(&subpasses)
            .dependencies(&dependencies);
        // SAFETY: `info` borrows locals that outlive the call.
        let pass = unsafe { gpu.raw.create_render_pass(&info, None) }
            .map_err(GpuError::vk("vkCreateRenderPass"))?;
        Ok(Owned::new(gpu, pass))
    }
}

/// What orders a pass against what came before it and what comes after: the previous frame's
/// readback copy or blit, the previous pass's blending, the mark's depth writes and the
/// resolve's sampling, each way.
fn dependencies() -> [vk::SubpassDependency; 2] {
    use vk::{AccessFlags as A, PipelineStageFlags as S};
    let tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
    let stages = S::TRANSFER | S::COLOR_ATTACHMENT_OUTPUT | S::FRAGMENT_SHADER | tests;
    let attachment_rw = A::COLOR_ATTACHMENT_READ
        | A::COLOR_ATTACHMENT_WRITE
        | A::DEPTH_STENCIL_ATTACHMENT_READ
        | A::DEPTH_STENCIL_ATTACHMENT_WRITE;
    [
        vk::SubpassDependency {
            src_subpass: vk::SUBPASS_EXTERNAL,
            dst_subpass: 0,
            src_stage_mask: stages,
            dst_stage_mask: S::COLOR_ATTACHMENT_OUTPUT | tests,
            src_access_mask: A::TRANSFER_READ
                | A::COLOR_ATTACHMENT_WRITE
                | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dst_access_mask: attachment_rw,
            dependency_flags: vk::DependencyFlags::empty(),
        },
        vk::SubpassDependency {
            src_subpass: 0,
            dst_subpass: vk::SUBPASS_EXTERNAL,
            src_stage_mask: S::COLOR_ATTACHMENT_OUTPUT | tests,
            dst_stage_mask: stages,
            src_access_mask: A::COLOR_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dst_access_mask: A::TRANSFER_READ | A::SHADER_READ | attachment_rw,
            dependency_flags: vk::DependencyFlags::empty(),
        },
    ]
}

/// A framebuffer over `views` (colour first, then the mask) for passes compatible with `pass`.
pub(super) fn framebuffer(
    gpu: &Arc<Gpu>,
    pass: vk::RenderPass,
    views: &[vk::ImageView],
    extent: vk::Extent2D,
) -> Result<Owned<vk::Framebuffer>, GpuError> {
    let info = vk::FramebufferCreateInfo::default()
        .render_pass(pass)
        .attachments(views)
        .width(extent.width)
        .height(extent.height)
        .layers(1);
    // SAFETY: the render pass and the views are alive and match in count and format.
    let framebuffer = unsafe { gpu.raw.create_framebuffer(&info, None) }
        .map_err(GpuError::vk("vkCreateFramebuffer"))?;
    Ok(Owned::new(gpu, framebuffer))
}

/// What an overlay (block outlines) draws into after a frame: a pass that keeps the target,
/// the target's framebuffer and its extent.
#[derive(Clone, Copy, Debug)]
pub struct KeptTarget {
    pub(super) render_pass: vk::RenderPass,
    pub(super) framebuffer: vk::Framebuffer,
    pub(super) extent: vk::Extent2D,
    /// The pass holds the early-termination mask (an overlay pipeline must say so).
    pub(super) depth: bool,
}

/// The two passes over one target (and, with early termination, its mask): one that clears it
/// (a frame's first) and one that keeps it (later passes, overlays), with their framebuffer.
pub(super) struct TargetPasses {
    clear: Owned<vk::RenderPass>,
    keep: Owned<vk::RenderPass>,
    framebuffer: Owned<vk::Framebuffer>,
    extent: vk::Extent2D,
    depth: bool,
}

impl TargetPasses {
    /// For a colour target of `format` (and a mask of `depth`), over `views` (colour first).
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        (format, depth): (vk::Format, Option<vk::Format>),
        views: &[vk::ImageView],
        extent: vk::Extent2D,
    ) -> Result<TargetPasses, GpuError> {
        let desc = RenderPassDesc {
            colour: Some(format),
            depth,
            load: false,
        };
        let clear = desc.create(gpu)?;
        let keep = RenderPassDesc { load: true, ..desc }.create(gpu)?;
        let framebuffer = framebuffer(gpu, clear.raw(), views, extent)?;
        Ok(TargetPasses {
            clear,
            keep,
            framebuffer,
            extent,
            depth: depth.is_some(),
        })
    }

    /// The clearing pass (pipelines are made for it; the keeping pass is compatible).
    pub(super) fn clearing(&self) -> vk::RenderPass {
        self.clear.raw()
    }

    /// The pass that clears (`first`) or keeps the target, its framebuffer and extent.
    pub(super) fn begin(&self, first: bool) -> (vk::RenderPass, vk::Framebuffer, vk::Extent2D) {
        let pass = match first {
            true => self.clear.raw(),
            false => self.keep.raw(),
        };
        (pass, self.framebuffer.raw(), self.extent)
    }

    /// What an overlay draws into after the frame.
    pub(super) fn kept(&self) -> KeptTarget {
        KeptTarget {
            render_pass: self.keep.raw(),
            framebuffer: self.framebuffer.raw(),
            extent: self.extent,
            depth: self.depth,
        }
    }
}
