//! The window's swapchain: made for the window's size (and made again on resize or when the
//! driver says it is out of date), two frames in flight with their fences and semaphores, and
//! presentation by blitting the renderer's target into the acquired image.

use super::device::Gpu;
use super::memory::GpuImage;
use super::GpuError;
use ash::vk;
use std::sync::Arc;

/// What presenting a frame found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    Ok,
    /// The swapchain no longer matches the window: make it again before the next frame.
    OutOfDate,
}

struct InFlight {
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    acquired: vk::Semaphore,
    /// The target this frame's blit reads: kept alive until the fence says the blit is done,
    /// so a renderer may be dropped or rebuilt while its last frame is still presenting.
    holds: Option<Arc<GpuImage>>,
}

pub struct Swapchain {
    gpu: Arc<Gpu>,
    loader: ash::khr::swapchain::Device,
    raw: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    /// One per swapchain image: signalled when its blit is done, waited by presentation.
    blitted: Vec<vk::Semaphore>,
    frames: Vec<InFlight>,
    current: usize,
    pub extent: vk::Extent2D,
}

const FRAMES_IN_FLIGHT: usize = 2;

impl Swapchain {
    /// A swapchain of `width × height` (clamped to what the surface allows), or `None` while the
    /// window has no area (minimised).
    pub fn new(gpu: &Arc<Gpu>, width: u32, height: u32) -> Result<Option<Swapchain>, GpuError> {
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
        let count = (caps.min_image_count + 1).min(if caps.max_image_count == 0 {
            u32::MAX
        } else {
            caps.max_image_count
        });
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(*surface)
            .min_image_count(count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true);
        let loader = ash::khr::swapchain::Device::new(&gpu.instance.raw, &gpu.raw);
        // SAFETY: the surface is alive and VK_KHR_swapchain is enabled (the Gpu has a window).
        let raw = unsafe { loader.create_swapchain(&info, None) }
            .map_err(GpuError::vk("vkCreateSwapchainKHR"))?;
        let mut this = Swapchain {
            gpu: gpu.clone(),
            loader,
            raw,
            images: Vec::new(),
            blitted: Vec::new(),
            frames: Vec::new(),
            current: 0,
            extent,
        };
        // SAFETY: the swapchain was just made.
        this.images = unsafe { this.loader.get_swapchain_images(raw) }
            .map_err(GpuError::vk("vkGetSwapchainImagesKHR"))?;
        let device = &gpu.raw;
        for _ in 0..this.images.len() {
            // SAFETY: the device is alive; Drop destroys what was made if a later step fails.
            let s = unsafe { device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                .map_err(GpuError::vk("vkCreateSemaphore"))?;
            this.blitted.push(s);
        }
        for _ in 0..FRAMES_IN_FLIGHT {
            let pool_info = vk::CommandPoolCreateInfo::default()
                .queue_family_index(gpu.queue_family)
                .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
            // SAFETY: the device is alive.
            let pool = unsafe { device.create_command_pool(&pool_info, None) }
                .map_err(GpuError::vk("vkCreateCommandPool"))?;
            let alloc = vk::CommandBufferAllocateInfo::default()
                .command_pool(pool)
                .level(vk::CommandBufferLevel::PRIMARY)
                .command_buffer_count(1);
            // SAFETY: the pool is alive.
            let cmd = match unsafe { device.allocate_command_buffers(&alloc) } {
                Ok(c) => c[0],
                Err(result) => {
                    // SAFETY: the pool is unused.
                    unsafe { device.destroy_command_pool(pool, None) };
                    return Err(GpuError::Vulkan {
                        call: "vkAllocateCommandBuffers",
                        result,
                    });
                }
            };
            // Signalled, so that the first wait on each frame returns at once.
            let fence_info = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
            // SAFETY: the device is alive.
            let fence = unsafe { device.create_fence(&fence_info, None) }
                .map_err(GpuError::vk("vkCreateFence"))?;
            // SAFETY: the device is alive.
            let acquired =
                unsafe { device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                    .map_err(GpuError::vk("vkCreateSemaphore"))?;
            this.frames.push(InFlight {
                pool,
                cmd,
                fence,
                acquired,
                holds: None,
            });
        }
        Ok(Some(this))
    }

    /// Shows `target` (in TRANSFER_SRC layout, its rendering finished) in the window, scaled to
    /// the swapchain's extent.
    pub fn present(&mut self, target: &Arc<GpuImage>) -> Result<Presented, GpuError> {
        let device = &self.gpu.raw;
        let frame = &mut self.frames[self.current];
        // SAFETY: the fence belongs to this device.
        unsafe { device.wait_for_fences(&[frame.fence], true, u64::MAX) }
            .map_err(GpuError::vk("vkWaitForFences"))?;
        // The slot's last blit is done: what it read may go, and this blit's target stays.
        frame.holds = Some(target.clone());
        let frame = &self.frames[self.current];
        // SAFETY: the swapchain and semaphore are alive; the semaphore is unsignalled (its last
        // wait was the submission this frame's fence just saw complete).
        let acquired = unsafe {
            self.loader
                .acquire_next_image(self.raw, u64::MAX, frame.acquired, vk::Fence::null())
        };
        let index = match acquired {
            Ok((index, _suboptimal)) => index,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => return Ok(Presented::OutOfDate),
            Err(result) => {
                return Err(GpuError::Vulkan {
                    call: "vkAcquireNextImageKHR",
                    result,
                })
            }
        };
        // SAFETY: the fence is signalled and no longer in use.
        unsafe { device.reset_fences(&[frame.fence]) }.map_err(GpuError::vk("vkResetFences"))?;
        let image = self.images[index as usize];
        // SAFETY: the buffer's last submission has completed (its fence was waited).
        unsafe { device.reset_command_buffer(frame.cmd, vk::CommandBufferResetFlags::empty()) }
            .map_err(GpuError::vk("vkResetCommandBuffer"))?;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is in the initial state.
        unsafe { device.begin_command_buffer(frame.cmd, &begin) }
            .map_err(GpuError::vk("vkBeginCommandBuffer"))?;
        let range = vk::ImageSubresourceRange {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: 1,
        };
        let to_dst = vk::ImageMemoryBarrier::default()
            .old_layout(vk::ImageLayout::UNDEFINED)
            .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .src_access_mask(vk::AccessFlags::empty())
            .dst_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(range);
        // The target's rendering finished on this queue before (its frame was waited for); the
        // barrier orders the blit's read after its writes and after the acquire.
        let target_ready = vk::ImageMemoryBarrier::default()
            .old_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
            .new_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
            .src_access_mask(vk::AccessFlags::COLOR_ATTACHMENT_WRITE)
            .dst_access_mask(vk::AccessFlags::TRANSFER_READ)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(target.raw)
            .subresource_range(range);
        // SAFETY: recording; both images are alive.
        unsafe {
            device.cmd_pipeline_barrier(
                frame.cmd,
                vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_dst, target_ready],
            )
        };
        let [tw, th, _] = target.desc().extent;
        let corner = |w: u32, h: u32| {
            [
                vk::Offset3D { x: 0, y: 0, z: 0 },
                vk::Offset3D {
                    x: w as i32,
                    y: h as i32,
                    z: 1,
                },
            ]
        };
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
        let blit = vk::ImageBlit {
            src_subresource: layers,
            src_offsets: corner(tw, th),
            dst_subresource: layers,
            dst_offsets: corner(self.extent.width, self.extent.height),
        };
        // SAFETY: recording; the target is in TRANSFER_SRC, the swapchain image in TRANSFER_DST
        // layout, and both formats support blits (checked by the caller's format choice).
        unsafe {
            device.cmd_blit_image(
                frame.cmd,
                target.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[blit],
                vk::Filter::LINEAR,
            )
        };
        let to_present = vk::ImageMemoryBarrier::default()
            .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .new_layout(vk::ImageLayout::PRESENT_SRC_KHR)
            .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::empty())
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(range);
        // SAFETY: recording; the image is alive.
        unsafe {
            device.cmd_pipeline_barrier(
                frame.cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_present],
            )
        };
        // SAFETY: the buffer is recording.
        unsafe { device.end_command_buffer(frame.cmd) }
            .map_err(GpuError::vk("vkEndCommandBuffer"))?;
        let waits = [frame.acquired];
        let stages = [vk::PipelineStageFlags::TRANSFER];
        let signals = [self.blitted[index as usize]];
        let cmds = [frame.cmd];
        let submit = vk::SubmitInfo::default()
            .wait_semaphores(&waits)
            .wait_dst_stage_mask(&stages)
            .command_buffers(&cmds)
            .signal_semaphores(&signals);
        let swapchains = [self.raw];
        let indices = [index];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&signals)
            .swapchains(&swapchains)
            .image_indices(&indices);
        let presented = {
            let queue = self.gpu.queue();
            // SAFETY: the queue lock is held; the buffer is executable; the fence is unsignalled.
            unsafe { device.queue_submit(*queue, &[submit], frame.fence) }
                .map_err(GpuError::vk("vkQueueSubmit"))?;
            // SAFETY: the queue lock is held; the image was acquired and its blit submitted.
            unsafe { self.loader.queue_present(*queue, &present) }
        };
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
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        // Frames may still be in flight: let the device finish them before anything goes.
        let _ = self.gpu.wait_idle();
        let device = &self.gpu.raw;
        for frame in &self.frames {
            // SAFETY: the device is idle; each object is destroyed once.
            unsafe { device.destroy_semaphore(frame.acquired, None) };
            // SAFETY: as above.
            unsafe { device.destroy_fence(frame.fence, None) };
            // SAFETY: as above; the pool frees its command buffer.
            unsafe { device.destroy_command_pool(frame.pool, None) };
        }
        for &s in &self.blitted {
            // SAFETY: as above.
            unsafe { device.destroy_semaphore(s, None) };
        }
        // SAFETY: the device is idle and no image of the swapchain is in use.
        unsafe { self.loader.destroy_swapchain(self.raw, None) };
    }
}
