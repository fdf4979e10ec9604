//! The window's swapchain: made for the window's size (and made again on resize or when the
//! driver says it is out of date), two slots in flight, and presentation by blitting the
//! renderer's target into the acquired image. Each slot's blit signals the timeline, and the
//! slot is reused once its last blit is complete.

use super::commands::Frame;
use super::conv::ImageUse;
use super::device::Gpu;
use super::error::GpuError;
use super::memory::GpuImage;
use super::owned::Owned;
use super::retire::Retired;
use ash::vk;
use std::sync::Arc;

/// What presenting a frame found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    Ok,
    /// The swapchain no longer matches the window: make it again before the next frame.
    OutOfDate,
}

/// One frame slot: its command buffers, its acquire semaphore, and the timeline value of its
/// last blit (0: none yet).
struct Slot {
    frame: Frame,
    acquired: Owned<vk::Semaphore>,
    last: u64,
}

pub struct Swapchain {
    gpu: Arc<Gpu>,
    loader: ash::khr::swapchain::Device,
    raw: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    format: vk::Format,
    /// One per swapchain image: signalled when its blit is done, waited by presentation.
    blitted: Vec<Owned<vk::Semaphore>>,
    slots: Vec<Slot>,
    current: usize,
    pub extent: vk::Extent2D,
}

const FRAMES_IN_FLIGHT: usize = 2;

/// What the surface allows a swapchain of the window's size to be.
struct SurfaceChoice {
    surface: vk::SurfaceKHR,
    caps: vk::SurfaceCapabilitiesKHR,
    extent: vk::Extent2D,
    format: vk::SurfaceFormatKHR,
}

impl SurfaceChoice {
    /// `None` while the window has no area.
    fn of(gpu: &Gpu, width: u32, height: u32) -> Result<Option<SurfaceChoice>, GpuError> {
        let Some((surface_loader, surface)) = gpu.surface.as_ref() else {
            return Err(GpuError::Unsupported(
                "the GPU was opened without a window".into(),
            ));
        };
        // SAFETY: the physical device and surface are alive.
        let caps = unsafe {
            surface_loader.get_physical_device_surface_capabilities(gpu.physical, *surface)
        }
        .map_err(GpuError::vk("vkGetPhysicalDeviceSurfaceCapabilitiesKHR"))?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: width.clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: height.clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            return Ok(None);
        }
        // SAFETY: as above.
        let formats =
            unsafe { surface_loader.get_physical_device_surface_formats(gpu.physical, *surface) }
                .map_err(GpuError::vk("vkGetPhysicalDeviceSurfaceFormatsKHR"))?;
        // UNORM: the window shows the same 8-bit values the headless PNG holds.
        let format = formats
            .iter()
            .find(|f| {
                f.format == vk::Format::B8G8R8A8_UNORM || f.format == vk::Format::R8G8B8A8_UNORM
            })
            .or(formats.first())
            .copied()
            .ok_or_else(|| GpuError::Unsupported("the surface offers no format".into()))?;
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(GpuError::Unsupported(
                "the surface's images cannot be blitted to".into(),
            ));
        }
        Ok(Some(SurfaceChoice {
            surface: *surface,
            caps,
            extent,
            format,
        }))
    }

    fn create_info(&self) -> vk::SwapchainCreateInfoKHR<'static> {
        let caps = &self.caps;
        let count = (caps.min_image_count + 1).min(if caps.max_image_count == 0 {
            u32::MAX
        } else {
            caps.max_image_count
        });
        vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(self.format.format)
            .image_color_space(self.format.color_space)
            .image_extent(self.extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true)
    }
}

fn semaphore(gpu: &Arc<Gpu>) -> Result<Owned<vk::Semaphore>, GpuError> {
    // SAFETY: the device is alive.
    let raw = unsafe {
        gpu.raw
            .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
    }
    .map_err(GpuError::vk("vkCreateSemaphore"))?;
    Ok(Owned::new(gpu, raw))
}

impl Swapchain {
    /// A swapchain of `width × height` (clamped to what the surface allows), or `None` while the
    /// window has no area (minimised).
    pub fn new(gpu: &Arc<Gpu>, width: u32, height: u32) -> Result<Option<Swapchain>, GpuError> {
        let Some(info) = SurfaceChoice::of(gpu, width, height)? else {
            return Ok(None);
        };
        let loader = ash::khr::swapchain::Device::new(&gpu.instance.raw, &gpu.raw);
        // SAFETY: the surface is alive and VK_KHR_swapchain is enabled (the Gpu has a window).
        let raw = unsafe { loader.create_swapchain(&info.create_info(), None) }
            .map_err(GpuError::vk("vkCreateSwapchainKHR"))?;
        // From here Drop retires whatever was made if a later step fails.
        let mut this = Swapchain {
            gpu: gpu.clone(),
            loader,
            raw,
            images: Vec::new(),
            format: info.format.format,
            blitted: Vec::new(),
            slots: Vec::new(),
            current: 0,
            extent: info.extent,
        };
        // SAFETY: the swapchain was just made.
        this.images = unsafe { this.loader.get_swapchain_images(raw) }
            .map_err(GpuError::vk("vkGetSwapchainImagesKHR"))?;
        for _ in 0..this.images.len() {
            this.blitted.push(semaphore(gpu)?);
        }
        for _ in 0..FRAMES_IN_FLIGHT {
            this.slots.push(Slot {
                frame: Frame::new(gpu)?,
                acquired: semaphore(gpu)?,
                last: 0,
            });
        }
        Ok(Some(this))
    }

    /// Shows `target` (in TRANSFER_SRC layout, its rendering submitted) in the window, scaled
    /// to the swapchain's extent. Waits only for this slot's blit of two frames ago.
    pub fn present(&mut self, target: &GpuImage) -> Result<Presented, GpuError> {
        let Some(index) = self.acquire()? else {
            return Ok(Presented::OutOfDate);
        };
        self.record_blit(self.images[index as usize], target)?;
        let presented = self.submit_and_present(index)?;
        self.current = (self.current + 1) % FRAMES_IN_FLIGHT;
        match presented {
            Ok(false) => Ok(Presented::Ok),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(Presented::OutOfDate),
            Err(result) => Err(GpuError::Vulkan {
                call: "vkQueuePresentKHR",
                result,
            }),
        }
    }

    /// Waits for this slot's last blit (its semaphore and buffers are then free) and acquires
    /// the next swapchain image; `None` when the swapchain is out of date.
    fn acquire(&mut self) -> Result<Option<u32>, GpuError> {
        let slot = &self.slots[self.current];
        if slot.last > 0 {
            self.gpu.wait_for(slot.last)?;
        }
        // SAFETY: the swapchain and semaphore are alive; the semaphore is unsignalled (its last
        // wait was the blit the timeline just saw complete).
        let acquired = unsafe {
            self.loader.acquire_next_image(
                self.raw,
                u64::MAX,
                slot.acquired.raw(),
                vk::Fence::null(),
            )
        };
        match acquired {
            Ok((index, _suboptimal)) => Ok(Some(index)),
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(None),
            Err(result) => Err(GpuError::Vulkan {
                call: "vkAcquireNextImageKHR",
                result,
            }),
        }
    }

    /// Records this slot's blit: `target` blitted (scaled) into swapchain `image`, with the
    /// layout transitions around it.
    fn record_blit(&mut self, image: vk::Image, target: &GpuImage) -> Result<(), GpuError> {
        let frame = &mut self.slots[self.current].frame;
        frame.begin()?;
        frame.transition_raw(
            image,
            self.format,
            1,
            (ImageUse::Acquired, ImageUse::CopyDst),
        );
        frame.transition(target, ImageUse::Drawn, ImageUse::CopySrc);
        let [tw, th, _] = target.desc().extent;
        let blit = vk::ImageBlit {
            src_subresource: COLOUR_LAYERS,
            src_offsets: corners(tw, th),
            dst_subresource: COLOUR_LAYERS,
            dst_offsets: corners(self.extent.width, self.extent.height),
        };
        // SAFETY: recording; the target is in TRANSFER_SRC, the swapchain image in TRANSFER_DST
        // layout, and both formats support blits (checked by the caller's format choice).
        unsafe {
            self.gpu.raw.cmd_blit_image(
                frame.cmd(),
                target.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[blit],
                vk::Filter::LINEAR,
            )
        };
        frame.transition_raw(
            image,
            self.format,
            1,
            (ImageUse::CopyDst, ImageUse::Present),
        );
        Ok(())
    }

    /// Submits this slot's blit (after the acquire, signalling the image's semaphore and the
    /// timeline) and presents the image; the present's own result is returned as it came.
    fn submit_and_present(&mut self, index: u32) -> Result<Result<bool, vk::Result>, GpuError> {
        let slot = &mut self.slots[self.current];
        let waits = [(slot.acquired.raw(), vk::PipelineStageFlags::TRANSFER)];
        let signals = [self.blitted[index as usize].raw()];
        let swapchains = [self.raw];
        let indices = [index];
        let loader = &self.loader;
        let (value, presented) = slot.frame.submit_with(&waits, &signals, |queue| {
            let present = vk::PresentInfoKHR::default()
                .wait_semaphores(&signals)
                .swapchains(&swapchains)
                .image_indices(&indices);
            // SAFETY: the queue lock is held; the image was acquired and its blit submitted.
            unsafe { loader.queue_present(queue, &present) }
        })?;
        slot.last = value;
        Ok(presented)
    }
}

/// The one colour mip and layer of a 2D image.
const COLOUR_LAYERS: vk::ImageSubresourceLayers = vk::ImageSubresourceLayers {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    mip_level: 0,
    base_array_layer: 0,
    layer_count: 1,
};

/// A blit region's corners: the origin and (w, h, 1).
fn corners(w: u32, h: u32) -> [vk::Offset3D; 2] {
    [
        vk::Offset3D { x: 0, y: 0, z: 0 },
        vk::Offset3D {
            x: w as i32,
            y: h as i32,
            z: 1,
        },
    ]
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        // A present is not on the timeline: let the device and the presentation engine finish
        // with the images before the swapchain goes (a resize, or the window closing).
        let _ = self.gpu.wait_idle();
        self.gpu.retire(Retired::Swapchain {
            loader: self.loader.clone(),
            raw: self.raw,
        });
    }
}
