//! Pure maps from what the renderer means to what Vulkan calls it: an image's use to the
//! (stage, access, layout) a barrier names (after wgpu-hal's `conv.rs`), and a format's aspect.

use ash::vk;

/// What an image is being used for, on one side of a barrier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageUse {
    /// Its contents do not matter (about to be written whole); any earlier sampling is done.
    Discarded,
    /// Written by a copy from a buffer.
    CopyDst,
    /// Read by a copy, or blitted, to a buffer or another image.
    CopySrc,
    /// Sampled by fragment shaders.
    Sampled,
    /// A colour target a render pass left in SHADER_READ_ONLY layout for a later pass to
    /// sample (max/min's projection), its writes made and then sampled.
    Projected,
    /// A colour target a render pass left in TRANSFER_SRC layout, its writes just made.
    Drawn,
    /// The same, about to be blended over (read and written as a colour attachment).
    DrawnAgain,
    /// The early-termination mask, tested and written as a depth attachment.
    DepthMask,
    /// A swapchain image just acquired (its semaphore is waited for at the transfer stage).
    Acquired,
    /// A swapchain image handed to presentation.
    Present,
}

impl ImageUse {
    /// The layout, pipeline stages and access of this use.
    pub fn state(self) -> (vk::ImageLayout, vk::PipelineStageFlags, vk::AccessFlags) {
        use vk::{AccessFlags as A, ImageLayout as L, PipelineStageFlags as S};
        let fragment_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
        match self {
            ImageUse::Discarded => (L::UNDEFINED, S::FRAGMENT_SHADER, A::empty()),
            ImageUse::CopyDst => (L::TRANSFER_DST_OPTIMAL, S::TRANSFER, A::TRANSFER_WRITE),
            ImageUse::CopySrc => (L::TRANSFER_SRC_OPTIMAL, S::TRANSFER, A::TRANSFER_READ),
            ImageUse::Sampled => (
                L::SHADER_READ_ONLY_OPTIMAL,
                S::FRAGMENT_SHADER,
                A::SHADER_READ,
            ),
            ImageUse::Projected => (
                L::SHADER_READ_ONLY_OPTIMAL,
                S::COLOR_ATTACHMENT_OUTPUT | S::FRAGMENT_SHADER,
                A::COLOR_ATTACHMENT_WRITE,
            ),
            ImageUse::Drawn => (
                L::TRANSFER_SRC_OPTIMAL,
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE,
            ),
            ImageUse::DrawnAgain => (
                L::TRANSFER_SRC_OPTIMAL,
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE,
            ),
            ImageUse::DepthMask => (
                L::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
                fragment_tests,
                A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            ),
            ImageUse::Acquired => (L::UNDEFINED, S::TRANSFER, A::empty()),
            ImageUse::Present => (L::PRESENT_SRC_KHR, S::BOTTOM_OF_PIPE, A::empty()),
        }
    }
}

/// The aspect of the whole of an image of `format`.
pub fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        _ => vk::ImageAspectFlags::COLOR,
    }
}

/// The barrier that takes `layers` layers of `image` (of `format`) from one use to another.
pub fn image_barrier(
    image: vk::Image,
    format: vk::Format,
    layers: u32,
    (from, to): (ImageUse, ImageUse),
) -> (
    vk::PipelineStageFlags,
    vk::PipelineStageFlags,
    vk::ImageMemoryBarrier<'static>,
) {
    let (old_layout, src_stage, src_access) = from.state();
    let (new_layout, dst_stage, dst_access) = to.state();
    let barrier = vk::ImageMemoryBarrier::default()
        .old_layout(old_layout)
        .new_layout(new_layout)
        .src_access_mask(src_access)
        .dst_access_mask(dst_access)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(vk::ImageSubresourceRange {
            aspect_mask: aspect_of(format),
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: layers,
        });
    (src_stage, dst_stage, barrier)
}
