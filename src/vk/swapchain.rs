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

fn semaphore(gpu: &Gpu) -> Result<vk::Semaphore, GpuError> {
    // SAFETY: the device is alive.
    unsafe {
        gpu.raw
            .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
    }
    .map_err(GpuError::vk("vkCreateSemaphore"))
}

impl InFlight {
    /// A frame slot: its command pool and buffer, a signalled fence (the first wait returns at
    /// once) and its acquire semaphore; on a failure what was made is destroyed.
    fn new(gpu: &Gpu) -> Result<InFlight, GpuError> {
        let device = &gpu.raw;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(gpu.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is alive.
        let pool = unsafe { device.create_command_pool(&pool_info, None) }
            .map_err(GpuError::vk("vkCreateCommandPool"))?;
        let mut frame = InFlight {
            pool,
            cmd: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            acquired: vk::Semaphore::null(),
            holds: None,
        };
        let made = frame.fill(gpu);
        if made.is_err() {
            frame.destroy(device);
        }
        made.map(|()| frame)
    }

    fn fill(&mut self, gpu: &Gpu) -> Result<(), GpuError> {
        let device = &gpu.raw;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is alive.
        self.cmd = unsafe { device.allocate_command_buffers(&alloc) }
            .map_err(GpuError::vk("vkAllocateCommandBuffers"))?[0];
        let fence_info = vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED);
        // SAFETY: the device is alive.
        self.fence = unsafe { device.create_fence(&fence_info, None) }
            .map_err(GpuError::vk("vkCreateFence"))?;
        self.acquired = semaphore(gpu)?;
        Ok(())
    }

    /// Destroys the slot's objects (null handles are ignored); the device must be done with
    /// them.
    fn destroy(&self, device: &ash::Device) {
        // SAFETY: the caller guarantees the device no longer uses them; destroying a null
        // handle is a no-op.
        unsafe { device.destroy_semaphore(self.acquired, None) };
        // SAFETY: as above.
        unsafe { device.destroy_fence(self.fence, None) };
        // SAFETY: as above; the pool frees its command buffer.
        unsafe { device.destroy_command_pool(self.pool, None) };
    }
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
        // From here Drop destroys whatever was made if a later step fails.
        let mut this = Swapchain {
            gpu: gpu.clone(),
            loader,
            raw,
            images: Vec::new(),
            blitted: Vec::new(),
            frames: Vec::new(),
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
            this.frames.push(InFlight::new(gpu)?);
        }
        Ok(Some(this))
    }

    /// Shows `target` (in TRANSFER_SRC layout, its rendering finished) in the window, scaled to
    /// the swapchain's extent.
    pub fn present(&mut self, target: &Arc<GpuImage>) -> Result<Presented, GpuError> {
        let Some(index) = self.acquire(target)? else {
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

    /// Waits for this slot's last frame (freeing what it held, holding `target` instead) and
    /// acquires the next swapchain image; `None` when the swapchain is out of date.
    fn acquire(&mut self, target: &Arc<GpuImage>) -> Result<Option<u32>, GpuError> {
        let device = &self.gpu.raw;
        let frame = &mut self.frames[self.current];
        // SAFETY: the fence belongs to this device.
        unsafe { device.wait_for_fences(&[frame.fence], true, u64::MAX) }
            .map_err(GpuError::vk("vkWaitForFences"))?;
        // The slot's last blit is done: what it read may go, and this blit's target stays.
        frame.holds = Some(target.clone());
        // SAFETY: the swapchain and semaphore are alive; the semaphore is unsignalled (its last
        // wait was the submission this frame's fence just saw complete).
        let acquired = unsafe {
            self.loader
                .acquire_next_image(self.raw, u64::MAX, frame.acquired, vk::Fence::null())
        };
        let index = match acquired {
            Ok((index, _suboptimal)) => index,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => return Ok(None),
            Err(result) => {
                return Err(GpuError::Vulkan {
                    call: "vkAcquireNextImageKHR",
                    result,
                })
            }
        };
        // SAFETY: the fence is signalled and no longer in use.
        unsafe { device.reset_fences(&[frame.fence]) }.map_err(GpuError::vk("vkResetFences"))?;
        // SAFETY: the buffer's last submission has completed (its fence was waited).
        unsafe { device.reset_command_buffer(frame.cmd, vk::CommandBufferResetFlags::empty()) }
            .map_err(GpuError::vk("vkResetCommandBuffer"))?;
        Ok(Some(index))
    }

    /// Records this slot's command buffer: `target` blitted (scaled) into swapchain `image`,
    /// with the layout transitions around it.
    fn record_blit(&self, image: vk::Image, target: &GpuImage) -> Result<(), GpuError> {
        let device = &self.gpu.raw;
        let cmd = self.frames[self.current].cmd;
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is in the initial state.
        unsafe { device.begin_command_buffer(cmd, &begin) }
            .map_err(GpuError::vk("vkBeginCommandBuffer"))?;
        use vk::ImageLayout as L;
        let to_dst = barrier(
            image,
            [L::UNDEFINED, L::TRANSFER_DST_OPTIMAL],
            [vk::AccessFlags::empty(), vk::AccessFlags::TRANSFER_WRITE],
        );
        // The target's rendering finished on this queue before (its frame was waited for); the
        // barrier orders the blit's read after its writes and after the acquire.
        let target_ready = barrier(
            target.raw,
            [L::TRANSFER_SRC_OPTIMAL, L::TRANSFER_SRC_OPTIMAL],
            [
                vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
                vk::AccessFlags::TRANSFER_READ,
            ],
        );
        // SAFETY: recording; both images are alive.
        unsafe {
            device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_dst, target_ready],
            )
        };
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
            device.cmd_blit_image(
                cmd,
                target.raw,
                L::TRANSFER_SRC_OPTIMAL,
                image,
                L::TRANSFER_DST_OPTIMAL,
                &[blit],
                vk::Filter::LINEAR,
            )
        };
        let to_present = barrier(
            image,
            [L::TRANSFER_DST_OPTIMAL, L::PRESENT_SRC_KHR],
            [vk::AccessFlags::TRANSFER_WRITE, vk::AccessFlags::empty()],
        );
        // SAFETY: recording; the image is alive.
        unsafe {
            device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_present],
            )
        };
        // SAFETY: the buffer is recording.
        unsafe { device.end_command_buffer(cmd) }.map_err(GpuError::vk("vkEndCommandBuffer"))
    }

    /// Submits this slot's blit (after the acquire, signalling the image's semaphore) and
    /// presents the image; the present's own result is returned as it came.
    fn submit_and_present(&self, index: u32) -> Result<Result<bool, vk::Result>, GpuError> {
        let frame = &self.frames[self.current];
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
        let queue = self.gpu.queue();
        // SAFETY: the queue lock is held; the buffer is executable; the fence is unsignalled.
        unsafe { self.gpu.raw.queue_submit(*queue, &[submit], frame.fence) }
            .map_err(GpuError::vk("vkQueueSubmit"))?;
        // SAFETY: the queue lock is held; the image was acquired and its blit submitted.
        Ok(unsafe { self.loader.queue_present(*queue, &present) })
    }
}

/// A layout transition of a whole colour image, queue families unchanged.
fn barrier(
    image: vk::Image,
    layouts: [vk::ImageLayout; 2],
    access: [vk::AccessFlags; 2],
) -> vk::ImageMemoryBarrier<'static> {
    vk::ImageMemoryBarrier::default()
        .old_layout(layouts[0])
        .new_layout(layouts[1])
        .src_access_mask(access[0])
        .dst_access_mask(access[1])
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(COLOUR_RANGE)
}

/// The one colour mip and layer of a 2D image.
const COLOUR_RANGE: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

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
        // Frames may still be in flight: let the device finish them before anything goes.
        let _ = self.gpu.wait_idle();
        let device = &self.gpu.raw;
        for frame in &self.frames {
            // The device is idle; each slot is destroyed once.
            frame.destroy(device);
        }
        for &s in &self.blitted {
            // SAFETY: as above.
            unsafe { device.destroy_semaphore(s, None) };
        }
        // SAFETY: the device is idle and no image of the swapchain is in use.
        unsafe { self.loader.destroy_swapchain(self.raw, None) };
    }
}
