//! Images and buffers whose memory comes through the ledger: create → requirements → reserve →
//! allocate → bind → view, with every earlier step undone when a later one fails.
//!
//! Every allocation is dedicated (one `VkDeviceMemory` per resource), so what gpu-allocator
//! reserves from the driver is exactly what the ledger has charged, alignment included.
//! Dropping a resource queues it on the deletion queue with its memory and reservation: its
//! bytes stay charged until the device has finished the last submission that may use it.

use super::device::Gpu;
use super::error::GpuError;
use super::retire::Retired;
use crate::residency::{Category, Reservation};
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageKind {
    D1,
    D2,
    D2Array,
    D3,
}

/// How to make an image.
#[derive(Clone, Debug)]
pub struct ImageDesc {
    pub kind: ImageKind,
    pub format: vk::Format,
    pub extent: [u32; 3],
    pub layers: u32,
    pub usage: vk::ImageUsageFlags,
    pub category: Category,
    pub name: String,
}

impl ImageDesc {
    fn new(
        kind: ImageKind,
        format: vk::Format,
        extent: [u32; 3],
        category: Category,
        name: &str,
    ) -> Self {
        ImageDesc {
            kind,
            format,
            extent,
            layers: 1,
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            category,
            name: name.to_string(),
        }
    }
    /// The view of the whole image `raw` made from this description (depth or colour aspect).
    fn view_info(&self, raw: vk::Image) -> vk::ImageViewCreateInfo<'static> {
        let aspect = match self.format {
            vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
                vk::ImageAspectFlags::DEPTH
            }
            _ => vk::ImageAspectFlags::COLOR,
        };
        vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(self.view_type())
            .format(self.format)
            .subresource_range(vk::ImageSubresourceRange {
                aspect_mask: aspect,
                base_mip_level: 0,
                level_count: 1,
                base_array_layer: 0,
                layer_count: self.layers,
            })
    }

    pub fn new_1d(format: vk::Format, width: u32, category: Category, name: &str) -> Self {
        Self::new(ImageKind::D1, format, [width, 1, 1], category, name)
    }
    pub fn new_2d(format: vk::Format, [w, h]: [u32; 2], category: Category, name: &str) -> Self {
        Self::new(ImageKind::D2, format, [w, h, 1], category, name)
    }
    pub fn new_2d_array(
        format: vk::Format,
        [w, h]: [u32; 2],
        layers: u32,
        category: Category,
        name: &str,
    ) -> Self {
        ImageDesc {
            layers,
            ..Self::new(ImageKind::D2Array, format, [w, h, 1], category, name)
        }
    }
    pub fn new_3d(format: vk::Format, extent: [u32; 3], category: Category, name: &str) -> Self {
        Self::new(ImageKind::D3, format, extent, category, name)
    }
    pub fn usage(mut self, usage: vk::ImageUsageFlags) -> Self {
        self.usage = usage;
        self
    }

    fn create_info(&self) -> vk::ImageCreateInfo<'static> {
        let image_type = match self.kind {
            ImageKind::D1 => vk::ImageType::TYPE_1D,
            ImageKind::D2 | ImageKind::D2Array => vk::ImageType::TYPE_2D,
            ImageKind::D3 => vk::ImageType::TYPE_3D,
        };
        let [width, height, depth] = self.extent;
        vk::ImageCreateInfo::default()
            .image_type(image_type)
            .format(self.format)
            .extent(vk::Extent3D {
                width,
                height,
                depth,
            })
            .mip_levels(1)
            .array_layers(self.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(self.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED)
    }

    fn view_type(&self) -> vk::ImageViewType {
        match self.kind {
            ImageKind::D1 => vk::ImageViewType::TYPE_1D,
            ImageKind::D2 => vk::ImageViewType::TYPE_2D,
            ImageKind::D2Array => vk::ImageViewType::TYPE_2D_ARRAY,
            ImageKind::D3 => vk::ImageViewType::TYPE_3D,
        }
    }
}

/// An image, its view, its memory and the bytes it holds in the ledger.
pub struct GpuImage {
    gpu: Arc<Gpu>,
    pub(crate) raw: vk::Image,
    pub(crate) view: vk::ImageView,
    memory: Option<(Allocation, Reservation)>,
    desc: ImageDesc,
}

impl GpuImage {
    pub fn desc(&self) -> &ImageDesc {
        &self.desc
    }
    /// The bytes the device charged for it.
    pub fn bytes(&self) -> u64 {
        self.memory.as_ref().map_or(0, |(_, r)| r.bytes())
    }
}

impl Drop for GpuImage {
    fn drop(&mut self) {
        self.gpu.retire(Retired::Image {
            raw: self.raw,
            view: self.view,
            memory: self.memory.take(),
        });
    }
}

/// Where a buffer lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BufferLocation {
    /// Written by the CPU, read by the device (staging, vertex data).
    Upload,
    /// Written by the device, read by the CPU (readback).
    Readback,
}

#[derive(Clone, Debug)]
pub struct BufferDesc {
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: BufferLocation,
    pub category: Category,
    pub name: String,
}

/// A host-visible buffer, its memory and the bytes it holds in the ledger.
pub struct GpuBuffer {
    gpu: Arc<Gpu>,
    pub(crate) raw: vk::Buffer,
    memory: Option<(Allocation, Reservation)>,
    size: u64,
}

impl GpuBuffer {
    /// The size asked for (the device may have charged more).
    pub fn size(&self) -> u64 {
        self.size
    }
    pub fn bytes(&self) -> u64 {
        self.memory.as_ref().map_or(0, |(_, r)| r.bytes())
    }
    /// The buffer's bytes, for the CPU to write.
    pub fn mapped_mut(&mut self) -> &mut [u8] {
        let size = self.size as usize;
        let (allocation, _) = self.memory.as_mut().expect("a live buffer has memory");
        &mut allocation
            .mapped_slice_mut()
            .expect("host-visible allocations are mapped")[..size]
    }
    pub fn mapped(&self) -> &[u8] {
        let (allocation, _) = self.memory.as_ref().expect("a live buffer has memory");
        &allocation
            .mapped_slice()
            .expect("host-visible allocations are mapped")[..self.size as usize]
    }
}

impl Drop for GpuBuffer {
    fn drop(&mut self) {
        self.gpu.retire(Retired::Buffer {
            raw: self.raw,
            memory: self.memory.take(),
        });
    }
}

impl Gpu {
    /// Reserves `requirements.size` in the ledger and allocates it, or neither.
    fn reserve_and_allocate(
        &self,
        requirements: vk::MemoryRequirements,
        location: MemoryLocation,
        scheme: AllocationScheme,
        category: Category,
        name: &str,
    ) -> Result<(Allocation, Reservation), GpuError> {
        let reservation = self.reserve(requirements.size, category, name)?;
        let mut memory = self.memory();
        let injected = self
            .faults
            .out_of_memory_after
            .is_some_and(|n| memory.ledger.reservations_made() > n);
        if injected {
            memory.ledger.release(reservation);
            return Err(GpuError::DeviceOutOfMemory {
                what: name.to_string(),
                bytes: requirements.size,
                budget: memory.ledger.budget(),
                call: "vkAllocateMemory",
            });
        }
        let desc = AllocationCreateDesc {
            name,
            requirements,
            location,
            linear: !matches!(scheme, AllocationScheme::DedicatedImage(_)),
            allocation_scheme: scheme,
        };
        match memory.allocator.allocate(&desc) {
            Ok(allocation) => {
                memory.note_allocated(allocation.size());
                let reserved = memory.reserved;
                if reserved > memory.ledger.budget() {
                    // Cannot happen with dedicated allocations; refuse rather than pass the budget.
                    memory.note_freed(allocation.size());
                    let _ = memory.allocator.free(allocation);
                    memory.ledger.release(reservation);
                    return Err(GpuError::Allocator(format!(
                        "gpu-allocator would reserve {reserved} bytes, over the budget"
                    )));
                }
                Ok((allocation, reservation))
            }
            Err(gpu_allocator::AllocationError::OutOfMemory) => {
                memory.ledger.release(reservation);
                Err(GpuError::DeviceOutOfMemory {
                    what: name.to_string(),
                    bytes: requirements.size,
                    budget: memory.ledger.budget(),
                    call: "vkAllocateMemory",
                })
            }
            Err(e) => {
                memory.ledger.release(reservation);
                Err(GpuError::Allocator(format!("{name}: {e}")))
            }
        }
    }

    pub(super) fn free_memory(&self, allocation: Allocation, reservation: Reservation) {
        let mut memory = self.memory();
        memory.note_freed(allocation.size());
        if let Err(e) = memory.allocator.free(allocation) {
            log::error!("gpu-allocator free failed: {e}");
        }
        memory.ledger.release(reservation);
    }

    /// The bytes an image of `desc` would be charged, without allocating it.
    pub fn image_bytes(&self, desc: &ImageDesc) -> Result<u64, GpuError> {
        let info = desc.create_info();
        // SAFETY: `info` is a complete create-info; the image is destroyed below.
        let raw =
            unsafe { self.raw.create_image(&info, None) }.map_err(GpuError::vk("vkCreateImage"))?;
        // SAFETY: `raw` is alive.
        let requirements = unsafe { self.raw.get_image_memory_requirements(raw) };
        // SAFETY: `raw` is unused and unbound.
        unsafe { self.raw.destroy_image(raw, None) };
        Ok(requirements.size)
    }

    /// The bytes a buffer of `desc` would be charged, without allocating it.
    pub fn buffer_bytes(&self, desc: &BufferDesc) -> Result<u64, GpuError> {
        let info = vk::BufferCreateInfo::default()
            .size(desc.size.max(4))
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: `info` is complete; the buffer is destroyed below.
        let raw = match unsafe { self.raw.create_buffer(&info, None) } {
            Ok(raw) => raw,
            // A buffer the driver will not even describe costs at least its size: the budget
            // check, which comes next, judges that with the message a user can act on.
            Err(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | vk::Result::ERROR_OUT_OF_HOST_MEMORY) => {
                return Ok(desc.size)
            }
            Err(result) => return Err(GpuError::vk("vkCreateBuffer")(result)),
        };
        // SAFETY: `raw` is alive.
        let requirements = unsafe { self.raw.get_buffer_memory_requirements(raw) };
        // SAFETY: `raw` is unused and unbound.
        unsafe { self.raw.destroy_buffer(raw, None) };
        Ok(requirements.size)
    }

    /// A failed call's error; running out of device memory names what was being made and the
    /// budget that allowed it.
    fn device_error(
        &self,
        result: vk::Result,
        call: &'static str,
        what: &str,
        bytes: u64,
    ) -> GpuError {
        match result {
            vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | vk::Result::ERROR_OUT_OF_HOST_MEMORY => {
                GpuError::DeviceOutOfMemory {
                    what: what.to_string(),
                    bytes,
                    budget: self.memory().ledger.budget(),
                    call,
                }
            }
            other => GpuError::vk(call)(other),
        }
    }

    /// Bytes the ledger can still grant, once what the device is done with is freed.
    pub fn available_bytes(&self) -> u64 {
        self.collect();
        self.memory().ledger.available()
    }

    /// Makes an image in device-local memory, charged to the ledger.
    pub fn create_image(self: &Arc<Self>, desc: ImageDesc) -> Result<GpuImage, GpuError> {
        self.check_image_limits(&desc)?;
        let info = desc.create_info();
        // SAFETY: `info` borrows nothing; the device is alive.
        let raw =
            unsafe { self.raw.create_image(&info, None) }.map_err(GpuError::vk("vkCreateImage"))?;
        let destroy_image = |gpu: &Gpu| {
            // SAFETY: `raw` is unbound or its memory is freed after; no submission uses it.
            unsafe { gpu.raw.destroy_image(raw, None) }
        };
        // SAFETY: `raw` is alive.
        let requirements = unsafe { self.raw.get_image_memory_requirements(raw) };
        let (allocation, reservation) = match self.reserve_and_allocate(
            requirements,
            MemoryLocation::GpuOnly,
            AllocationScheme::DedicatedImage(raw),
            desc.category,
            &desc.name,
        ) {
            Ok(pair) => pair,
            Err(e) => {
                destroy_image(self);
                return Err(e);
            }
        };
        // SAFETY: the allocation is alive until `free_memory`, which runs after the image is destroyed.
        let device_memory = unsafe { allocation.memory() };
        // SAFETY: the allocation was made for `raw`'s requirements and is unbound.
        let bound = unsafe {
            self.raw
                .bind_image_memory(raw, device_memory, allocation.offset())
        };
        if let Err(result) = bound {
            destroy_image(self);
            self.free_memory(allocation, reservation);
            return Err(GpuError::Vulkan {
                call: "vkBindImageMemory",
                result,
            });
        }
        let view_info = desc.view_info(raw);
        // SAFETY: `raw` is alive and bound; `view_info` borrows nothing else.
        let view = match unsafe { self.raw.create_image_view(&view_info, None) } {
            Ok(view) => view,
            Err(result) => {
                destroy_image(self);
                self.free_memory(allocation, reservation);
                return Err(GpuError::Vulkan {
                    call: "vkCreateImageView",
                    result,
                });
            }
        };
        self.name_object(raw, &desc.name);
        self.name_object(view, &format!("{} view", desc.name));
        Ok(GpuImage {
            gpu: self.clone(),
            raw,
            view,
            memory: Some((allocation, reservation)),
            desc,
        })
    }

    /// An image past the device's size limit for its kind is refused by name, before anything
    /// is made.
    fn check_image_limits(&self, desc: &ImageDesc) -> Result<(), GpuError> {
        for (axis, &side) in desc.extent.iter().enumerate() {
            let limit = match desc.kind {
                ImageKind::D3 => self.info().max_image_dimension_3d,
                ImageKind::D1 if axis == 0 => self.info().max_image_dimension_1d,
                ImageKind::D2 | ImageKind::D2Array if axis < 2 => {
                    self.info().max_image_dimension_2d
                }
                _ => u32::MAX,
            };
            if side > limit {
                return Err(GpuError::Unsupported(format!(
                    "{}: side {side} exceeds the device's limit of {limit} for this image type",
                    desc.name
                )));
            }
        }
        Ok(())
    }

    /// Makes a host-visible buffer, charged to the ledger.
    pub fn create_buffer(self: &Arc<Self>, desc: BufferDesc) -> Result<GpuBuffer, GpuError> {
        let info = vk::BufferCreateInfo::default()
            .size(desc.size.max(4))
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: `info` borrows nothing; the device is alive.
        let raw = unsafe { self.raw.create_buffer(&info, None) }
            .map_err(|result| self.device_error(result, "vkCreateBuffer", &desc.name, desc.size))?;
        // SAFETY: `raw` is alive.
        let requirements = unsafe { self.raw.get_buffer_memory_requirements(raw) };
        let location = match desc.location {
            BufferLocation::Upload => MemoryLocation::CpuToGpu,
            BufferLocation::Readback => MemoryLocation::GpuToCpu,
        };
        let (allocation, reservation) = match self.reserve_and_allocate(
            requirements,
            location,
            AllocationScheme::DedicatedBuffer(raw),
            desc.category,
            &desc.name,
        ) {
            Ok(pair) => pair,
            Err(e) => {
                // SAFETY: `raw` is unbound and unused.
                unsafe { self.raw.destroy_buffer(raw, None) };
                return Err(e);
            }
        };
        // SAFETY: the allocation is alive until `free_memory`, which runs after the buffer is destroyed.
        let device_memory = unsafe { allocation.memory() };
        // SAFETY: the allocation was made for `raw`'s requirements and is unbound.
        let bound = unsafe {
            self.raw
                .bind_buffer_memory(raw, device_memory, allocation.offset())
        };
        if let Err(result) = bound {
            // SAFETY: `raw` is unused; its memory is freed next.
            unsafe { self.raw.destroy_buffer(raw, None) };
            self.free_memory(allocation, reservation);
            return Err(GpuError::Vulkan {
                call: "vkBindBufferMemory",
                result,
            });
        }
        self.name_object(raw, &desc.name);
        Ok(GpuBuffer {
            gpu: self.clone(),
            raw,
            memory: Some((allocation, reservation)),
            size: desc.size,
        })
    }
}
