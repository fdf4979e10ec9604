//! Physical-device choice, the logical device and its queue, and the allocator + ledger pair
//! through which every device allocation passes.

use super::allocators::{Allocators, ShardSource};
use super::auto_budget::HeapBudget;
use super::error::GpuError;
use super::instance::{Instance, ValidationSink};
use super::retire::DeletionQueue;
use crate::residency::{Category, Ledger};
use ash::vk;
use serde::Serialize;
use std::mem::ManuallyDrop;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex, MutexGuard};

/// How to open the GPU.
#[derive(Clone, Debug)]
pub struct GpuDesc {
    /// Enable VK_LAYER_KHRONOS_validation and collect its messages.
    pub validation: bool,
    /// `--device INDEX|NAME`: an index into the enumeration or a case-insensitive substring of
    /// the device name. `None` picks discrete > integrated > virtual > CPU.
    pub device: Option<String>,
    /// The device-memory budget in bytes that every allocation is held to.
    pub budget: u64,
    /// Treat the device as allowing at most this many memory allocations (lower than its own
    /// `maxMemoryAllocationCount`): to share a GPU, or to test a driver's limit on lavapipe.
    pub allocation_limit: Option<u32>,
    /// A window to present to: its surface is made with the instance, and the queue must be
    /// able to present to it.
    pub window: Option<WindowHandles>,
    /// Driver faults to simulate (tests only; none by default).
    pub faults: Faults,
}

/// Faults the vk layer simulates where a driver would report them, so that tests can prove
/// what a user sees and that nothing leaks: the driver refusing memory the ledger allowed, and
/// the device lost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Faults {
    /// Every allocation after this many fails as VK_ERROR_OUT_OF_DEVICE_MEMORY would.
    pub out_of_memory_after: Option<u64>,
    /// Every submission after this many fails as VK_ERROR_DEVICE_LOST would.
    pub device_lost_after: Option<u64>,
}

/// The raw handles of a window (from raw-window-handle), for its Vulkan surface, and the
/// window itself: the `Gpu` keeps it until the surface is destroyed, so no owner has to drop
/// the two in the right order.
#[derive(Clone)]
pub struct WindowHandles {
    pub display: raw_window_handle::RawDisplayHandle,
    pub window: raw_window_handle::RawWindowHandle,
    pub owner: Arc<dyn std::any::Any + Send + Sync>,
}

impl std::fmt::Debug for WindowHandles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WindowHandles")
            .field("display", &self.display)
            .field("window", &self.window)
            .finish_non_exhaustive()
    }
}

impl GpuDesc {
    /// Validation on when `VOLSLICE_VALIDATION=1`.
    pub fn new(budget: u64, device: Option<String>) -> Self {
        GpuDesc {
            validation: std::env::var("VOLSLICE_VALIDATION").is_ok_and(|v| v == "1"),
            device,
            budget,
            allocation_limit: None,
            window: None,
            faults: Faults::default(),
        }
    }
}

/// What the chosen device is and can do.
#[derive(Clone, Debug, Serialize)]
pub struct DeviceInfo {
    pub index: usize,
    pub name: String,
    pub device_type: String,
    pub api_version: String,
    pub max_image_dimension_3d: u32,
    pub max_image_dimension_2d: u32,
    pub max_image_dimension_1d: u32,
    pub max_image_array_layers: u32,
    pub max_memory_allocation_count: u32,
    /// Rasterisation snaps vertex positions to 1 / 2^this of a pixel: which side of a polygon
    /// edge a pixel centre closer than that falls on is the device's call.
    pub sub_pixel_precision_bits: u32,
    /// Nanoseconds per timestamp tick; timestamps are used only when `timestamps` is true.
    pub timestamp_period: f32,
    pub timestamps: bool,
    /// Pipeline-statistics queries (fragment-shader invocations) are enabled.
    pub pipeline_statistics: bool,
    pub memory_budget_extension: bool,
    /// Offsets into a uniform buffer bound with a dynamic offset are multiples of this.
    pub min_uniform_buffer_offset_alignment: u64,
}

/// The ledger's totals beside what gpu-allocator holds from the driver.
#[derive(Clone, Debug, Serialize)]
pub struct MemoryStats {
    pub budget: u64,
    pub held: u64,
    pub peak: u64,
    pub by_category: Vec<(Category, u64)>,
    pub allocations: u64,
    /// Allocations ever made (staging for uploads included), freed or not.
    pub allocations_made: u64,
    /// Bytes gpu-allocator has handed out.
    pub allocator_allocated: u64,
    /// Bytes gpu-allocator holds from the driver (its memory blocks).
    pub allocator_reserved: u64,
    /// The largest `allocator_reserved` seen right after any allocation.
    pub allocator_reserved_peak: u64,
    /// Of `held`, the bytes of objects the program has let go of that the device may still be
    /// using: freed once the submissions they wait for complete.
    pub queued_bytes: u64,
    /// Objects on the deletion queue.
    pub queued_objects: usize,
}

pub(crate) struct Memory {
    pub allocator: Allocators,
    pub ledger: Ledger,
    pub reserved_peak: u64,
    /// What gpu-allocator reserves from the driver, kept as it changes: every allocation is
    /// dedicated, so its memory block is the allocation. `Allocator::capacity` walks every block,
    /// which made each allocation O(allocations) at hundreds of thousands of blocks; the
    /// residency report still reads `capacity` itself, and tests compare the two.
    pub reserved: u64,
}

impl Memory {
    pub fn note_allocated(&mut self, bytes: u64) {
        self.reserved += bytes;
        self.reserved_peak = self.reserved_peak.max(self.reserved);
    }

    pub fn note_freed(&mut self, bytes: u64) {
        self.reserved -= bytes;
    }
}

/// The logical device, its queue, its timeline and its memory. Shared as `Arc<Gpu>`; every
/// resource holds a clone, so the device outlives everything made from it.
///
/// Every submission signals the timeline semaphore with the next value, so one number says how
/// far the device has got; what is dropped waits on the deletion queue for the value of the
/// last submission that may use it (`retire`), and `collect` frees what the device is done with.
pub struct Gpu {
    memory: ManuallyDrop<Mutex<Memory>>,
    pub(super) retired: Mutex<DeletionQueue>,
    /// The timeline semaphore every submission signals, and the last value submitted.
    pub(super) timeline: vk::Semaphore,
    pub(super) submitted: AtomicU64,
    pub(crate) raw: ash::Device,
    pub(crate) physical: vk::PhysicalDevice,
    queue: Mutex<vk::Queue>,
    pub(crate) queue_family: u32,
    debug_utils: Option<ash::ext::debug_utils::Device>,
    info: DeviceInfo,
    /// The window surface, when presenting; destroyed after the device, before the instance.
    pub(crate) surface: Option<(ash::khr::surface::Instance, vk::SurfaceKHR)>,
    /// The window the surface is made for, kept until the surface is destroyed (a field drops
    /// after `drop` has run).
    _window: Option<Arc<dyn std::any::Any + Send + Sync>>,
    pub(crate) instance: Instance,
    pub(crate) faults: Faults,
}

/// The window's surface, if there is a window.
fn create_surface(
    instance: &Instance,
    window: Option<&WindowHandles>,
) -> Result<SurfaceGuard, GpuError> {
    let Some(w) = window else {
        return Ok(SurfaceGuard(None));
    };
    // SAFETY: the window outlives the Gpu (the viewer drops the Gpu first) and the instance
    // has the extensions ash-window asked for.
    let raw = unsafe {
        ash_window::create_surface(&instance.entry, &instance.raw, w.display, w.window, None)
    }
    .map_err(GpuError::vk("vkCreate*SurfaceKHR"))?;
    let loader = ash::khr::surface::Instance::new(&instance.entry, &instance.raw);
    Ok(SurfaceGuard(Some((loader, raw))))
}

/// Every physical device, with a queue family that draws (and presents to `surface`).
fn candidates(
    instance: &Instance,
    surface: Option<&(ash::khr::surface::Instance, vk::SurfaceKHR)>,
) -> Result<Vec<Candidate>, GpuError> {
    // SAFETY: the instance is alive.
    let physicals = unsafe { instance.raw.enumerate_physical_devices() }
        .map_err(GpuError::vk("vkEnumeratePhysicalDevices"))?;
    let family_of = |raw: vk::PhysicalDevice| {
        // SAFETY: `raw` was enumerated from this live instance.
        let families = unsafe {
            instance
                .raw
                .get_physical_device_queue_family_properties(raw)
        };
        families
            .iter()
            .enumerate()
            .position(|(index, f)| {
                let presents = surface.is_none_or(|(loader, s)| {
                    // SAFETY: the physical device, family index and surface are alive and valid.
                    unsafe { loader.get_physical_device_surface_support(raw, index as u32, *s) }
                        .unwrap_or(false)
                });
                f.queue_flags.contains(vk::QueueFlags::GRAPHICS) && presents
            })
            .map(|f| f as u32)
    };
    Ok(physicals
        .iter()
        .enumerate()
        .map(|(index, &raw)| Candidate {
            index,
            raw,
            // SAFETY: `raw` was enumerated from this live instance.
            props: unsafe { instance.raw.get_physical_device_properties(raw) },
            family: family_of(raw),
        })
        .collect())
}

/// The device `wanted` names (an index or a name substring), or the best kind there is.
fn choose<'a>(
    candidates: &'a [Candidate],
    wanted: Option<&str>,
) -> Result<&'a Candidate, GpuError> {
    let usable: Vec<&Candidate> = candidates.iter().filter(|c| c.family.is_some()).collect();
    let Some(wanted) = wanted else {
        return usable
            .into_iter()
            .min_by_key(|c| (type_rank(c.props.device_type), c.index))
            .ok_or(GpuError::NoDevice);
    };
    let found = match wanted.parse::<usize>() {
        Ok(index) => usable.iter().find(|c| c.index == index),
        Err(_) => usable
            .iter()
            .find(|c| c.name().to_lowercase().contains(&wanted.to_lowercase())),
    };
    found.copied().ok_or_else(|| GpuError::DeviceNotFound {
        wanted: wanted.to_string(),
        present: candidates
            .iter()
            .map(|c| format!("{}: {}", c.index, c.name()))
            .collect::<Vec<_>>()
            .join(", "),
    })
}

fn capabilities(
    instance: &Instance,
    chosen: &Candidate,
    family: u32,
) -> Result<Capabilities, GpuError> {
    // SAFETY: the physical device is alive.
    let extensions = unsafe {
        instance
            .raw
            .enumerate_device_extension_properties(chosen.raw)
    }
    .map_err(GpuError::vk("vkEnumerateDeviceExtensionProperties"))?;
    // SAFETY: as above.
    let families = unsafe {
        instance
            .raw
            .get_physical_device_queue_family_properties(chosen.raw)
    };
    // SAFETY: as above.
    let supported = unsafe { instance.raw.get_physical_device_features(chosen.raw) };
    Ok(Capabilities {
        memory_budget_extension: extensions
            .iter()
            .any(|e| e.extension_name_as_c_str().ok() == Some(ash::ext::memory_budget::NAME)),
        timestamps: families[family as usize].timestamp_valid_bits > 0
            && chosen.props.limits.timestamp_period > 0.0,
        pipeline_statistics: supported.pipeline_statistics_query == vk::TRUE,
        timeline_semaphore: timeline_supported(instance, chosen.raw),
    })
}

/// Whether the device has timeline semaphores (core in Vulkan 1.2, a feature to enable).
fn timeline_supported(instance: &Instance, physical: vk::PhysicalDevice) -> bool {
    let mut v12 = vk::PhysicalDeviceVulkan12Features::default();
    let mut features = vk::PhysicalDeviceFeatures2::default().push_next(&mut v12);
    // SAFETY: the physical device is alive and the instance is Vulkan 1.2, whose core provides
    // vkGetPhysicalDeviceFeatures2.
    unsafe {
        instance
            .raw
            .get_physical_device_features2(physical, &mut features)
    };
    v12.timeline_semaphore == vk::TRUE
}

/// The logical device with one queue of `family`, the memory-budget extension where it exists
/// and the swapchain extension when presenting.
fn create_device(
    instance: &Instance,
    chosen: &Candidate,
    family: u32,
    capabilities: Capabilities,
    presents: bool,
) -> Result<ash::Device, GpuError> {
    let priorities = [1.0f32];
    let queue_info = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(family)
        .queue_priorities(&priorities)];
    let mut extensions = Vec::new();
    if capabilities.memory_budget_extension {
        extensions.push(ash::ext::memory_budget::NAME.as_ptr());
    }
    if presents {
        extensions.push(ash::khr::swapchain::NAME.as_ptr());
    }
    let features = vk::PhysicalDeviceFeatures::default()
        .pipeline_statistics_query(capabilities.pipeline_statistics);
    let mut v12 = vk::PhysicalDeviceVulkan12Features::default().timeline_semaphore(true);
    let info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queue_info)
        .enabled_extension_names(&extensions)
        .enabled_features(&features)
        .push_next(&mut v12);
    // SAFETY: `info` borrows locals only; the physical device belongs to this instance.
    unsafe { instance.raw.create_device(chosen.raw, &info, None) }
        .map_err(GpuError::vk("vkCreateDevice"))
}

fn device_info(chosen: &Candidate, desc: &GpuDesc, capabilities: Capabilities) -> DeviceInfo {
    let v = chosen.props.api_version;
    let limits = chosen.props.limits;
    DeviceInfo {
        index: chosen.index,
        name: chosen.name(),
        device_type: type_name(chosen.props.device_type).to_string(),
        api_version: format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        ),
        max_image_dimension_3d: limits.max_image_dimension3_d,
        max_image_dimension_2d: limits.max_image_dimension2_d,
        max_image_dimension_1d: limits.max_image_dimension1_d,
        max_image_array_layers: limits.max_image_array_layers,
        max_memory_allocation_count: desc
            .allocation_limit
            .map_or(limits.max_memory_allocation_count, |l| {
                l.min(limits.max_memory_allocation_count)
            }),
        sub_pixel_precision_bits: limits.sub_pixel_precision_bits,
        timestamp_period: limits.timestamp_period,
        timestamps: capabilities.timestamps,
        pipeline_statistics: capabilities.pipeline_statistics,
        memory_budget_extension: capabilities.memory_budget_extension,
        min_uniform_buffer_offset_alignment: limits.min_uniform_buffer_offset_alignment.max(1),
    }
}

fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

fn type_name(t: vk::PhysicalDeviceType) -> &'static str {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual",
        vk::PhysicalDeviceType::CPU => "cpu",
        _ => "other",
    }
}

/// A physical device and what the choice needs to know of it.
struct Candidate {
    index: usize,
    raw: vk::PhysicalDevice,
    props: vk::PhysicalDeviceProperties,
    /// A queue family with graphics (and, with a window, presentation).
    family: Option<u32>,
}

impl Candidate {
    fn name(&self) -> String {
        self.props
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}

/// The window surface until the `Gpu` owns it: destroyed if opening the device fails.
struct SurfaceGuard(Option<(ash::khr::surface::Instance, vk::SurfaceKHR)>);

impl SurfaceGuard {
    fn get(&self) -> Option<&(ash::khr::surface::Instance, vk::SurfaceKHR)> {
        self.0.as_ref()
    }

    fn keep(mut self) -> Option<(ash::khr::surface::Instance, vk::SurfaceKHR)> {
        self.0.take()
    }
}

impl Drop for SurfaceGuard {
    fn drop(&mut self) {
        if let Some((loader, raw)) = self.0.take() {
            // SAFETY: nothing made from the surface exists: the device was never opened.
            unsafe { loader.destroy_surface(raw, None) };
        }
    }
}

/// The device's features and extensions the renderer uses where they exist.
#[derive(Clone, Copy)]
struct Capabilities {
    memory_budget_extension: bool,
    timestamps: bool,
    pipeline_statistics: bool,
    timeline_semaphore: bool,
}

impl Gpu {
    pub fn new(desc: &GpuDesc) -> Result<Arc<Gpu>, GpuError> {
        let extensions = match &desc.window {
            Some(w) => ash_window::enumerate_required_extensions(w.display)
                .map_err(GpuError::vk(
                    "vkEnumerateInstanceExtensionProperties (surface)",
                ))?
                .to_vec(),
            None => Vec::new(),
        };
        let instance = Instance::new(desc.validation, &extensions)?;
        let surface = create_surface(&instance, desc.window.as_ref())?;
        let candidates = candidates(&instance, surface.get())?;
        let chosen = choose(&candidates, desc.device.as_deref())?;
        let family = chosen
            .family
            .expect("usable devices have a graphics family");
        let capabilities = capabilities(&instance, chosen, family)?;
        if !capabilities.timeline_semaphore {
            return Err(GpuError::Unsupported(format!(
                "{} has no timeline semaphores (Vulkan 1.2), which frames in flight are ordered by",
                chosen.name()
            )));
        }
        let raw = create_device(
            &instance,
            chosen,
            family,
            capabilities,
            surface.get().is_some(),
        )?;
        // SAFETY: the device was created with one queue in `family`.
        let queue = unsafe { raw.get_device_queue(family, 0) };
        let allocator = Allocators::new(ShardSource {
            instance: instance.raw.clone(),
            device: raw.clone(),
            physical: chosen.raw,
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: nothing was created from the device yet.
                unsafe { raw.destroy_device(None) };
                return Err(GpuError::Allocator(e.to_string()));
            }
        };
        let mut timeline_type = vk::SemaphoreTypeCreateInfo::default()
            .semaphore_type(vk::SemaphoreType::TIMELINE)
            .initial_value(0);
        let timeline_info = vk::SemaphoreCreateInfo::default().push_next(&mut timeline_type);
        // SAFETY: the device is alive with the timelineSemaphore feature enabled.
        let timeline = match unsafe { raw.create_semaphore(&timeline_info, None) } {
            Ok(t) => t,
            Err(result) => {
                drop(allocator);
                // SAFETY: nothing else was created from the device.
                unsafe { raw.destroy_device(None) };
                return Err(GpuError::vk("vkCreateSemaphore (timeline)")(result));
            }
        };
        let debug_utils = instance
            .debug_utils
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&instance.raw, &raw));
        Ok(Arc::new(Gpu {
            memory: ManuallyDrop::new(Mutex::new(Memory {
                allocator,
                ledger: Ledger::new(desc.budget),
                reserved_peak: 0,
                reserved: 0,
            })),
            retired: Mutex::new(DeletionQueue::default()),
            timeline,
            submitted: AtomicU64::new(0),
            raw,
            physical: chosen.raw,
            queue: Mutex::new(queue),
            queue_family: family,
            debug_utils,
            info: device_info(chosen, desc, capabilities),
            surface: surface.keep(),
            _window: desc.window.as_ref().map(|w| w.owner.clone()),
            instance,
            faults: desc.faults,
        }))
    }

    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// The sink of validation messages (empty when validation is off).
    pub fn validation_sink(&self) -> Arc<ValidationSink> {
        self.instance.sink()
    }

    pub fn validation_enabled(&self) -> bool {
        self.instance.validation
    }

    /// Changes the budget; refused (false) if more than `budget` is held even once the
    /// deletion queue has given back what the device is done with (waited for).
    pub fn set_budget(&self, budget: u64) -> bool {
        loop {
            if self.memory().ledger.set_budget(budget) {
                return true;
            }
            let over = self.memory().ledger.held().saturating_sub(budget);
            if !matches!(self.make_room(over), Ok(true)) {
                return false;
            }
        }
    }

    pub(crate) fn memory(&self) -> MutexGuard<'_, Memory> {
        // A panic while the lock was held leaves the ledger consistent (each update is one
        // statement), so a poisoned lock is still usable.
        self.memory.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(crate) fn queue(&self) -> MutexGuard<'_, vk::Queue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The ledger's figures, after freeing what the device is done with.
    pub fn memory_stats(&self) -> MemoryStats {
        self.collect();
        let (queued_bytes, queued_objects) = {
            let queue = self.deletion_queue();
            (queue.bytes(), queue.len())
        };
        let memory = self.memory();
        let (allocated, reserved) = memory.allocator.totals();
        MemoryStats {
            budget: memory.ledger.budget(),
            held: memory.ledger.held(),
            peak: memory.ledger.peak(),
            by_category: Category::ALL
                .iter()
                .map(|&c| (c, memory.ledger.held_by(c)))
                .collect(),
            allocations: memory.ledger.allocations(),
            allocations_made: memory.ledger.reservations_made(),
            allocator_allocated: allocated,
            allocator_reserved: reserved,
            allocator_reserved_peak: memory.reserved_peak,
            queued_bytes,
            queued_objects,
        }
    }

    /// The device-local heaps: their index and size, as the device reports them (no extension
    /// needed).
    pub fn device_local_heaps(&self) -> Vec<(u32, u64)> {
        // SAFETY: the physical device is alive for as long as the instance is.
        let props = unsafe {
            self.instance
                .raw
                .get_physical_device_memory_properties(self.physical)
        };
        let count = props.memory_heap_count as usize;
        props.memory_heaps[..count]
            .iter()
            .enumerate()
            .filter(|(_, h)| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|(i, h)| (i as u32, h.size))
            .collect()
    }

    /// What `--budget auto` gives this device, and a line saying why (`choose_auto_budget`).
    pub fn auto_budget(&self) -> (u64, String) {
        super::auto_budget::choose(&self.device_local_heaps(), self.heap_budgets().as_deref())
    }

    /// The driver's own heap figures, where VK_EXT_memory_budget is present.
    pub fn heap_budgets(&self) -> Option<Vec<HeapBudget>> {
        if !self.info.memory_budget_extension {
            return None;
        }
        let mut budget = vk::PhysicalDeviceMemoryBudgetPropertiesEXT::default();
        let mut props = vk::PhysicalDeviceMemoryProperties2::default().push_next(&mut budget);
        // SAFETY: VK_EXT_memory_budget is enabled on this device (checked above) and the
        // physical device is alive; Vulkan 1.1 core provides the entry point.
        unsafe {
            self.instance
                .raw
                .get_physical_device_memory_properties2(self.physical, &mut props)
        };
        let heaps = props.memory_properties.memory_heaps;
        let count = props.memory_properties.memory_heap_count as usize;
        Some(
            (0..count)
                .map(|i| HeapBudget {
                    heap: i as u32,
                    device_local: heaps[i].flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL),
                    size: heaps[i].size,
                    budget: budget.heap_budget[i],
                    usage: budget.heap_usage[i],
                })
                .collect(),
        )
    }

    /// Whether `format` supports `features` with optimal tiling.
    pub fn format_supports(&self, format: vk::Format, features: vk::FormatFeatureFlags) -> bool {
        // SAFETY: the physical device is alive.
        let props = unsafe {
            self.instance
                .raw
                .get_physical_device_format_properties(self.physical, format)
        };
        props.optimal_tiling_features.contains(features)
    }

    /// Names an object for validation messages and debuggers; a no-op without debug utils.
    pub(crate) fn name_object<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(du) = &self.debug_utils else { return };
        let Ok(name) = std::ffi::CString::new(name) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&name);
        // SAFETY: `handle` is a live object of this device; VK_EXT_debug_utils is enabled.
        let _ = unsafe { du.set_debug_utils_object_name(&info) };
    }
}

impl Drop for Gpu {
    fn drop(&mut self) {
        // SAFETY: the device is alive; every resource holds an `Arc<Gpu>`, so none is left.
        let _ = unsafe { self.raw.device_wait_idle() };
        // Idle: everything queued goes, untagged entries of an abandoned recording included.
        let all = self.deletion_queue().take_completed(u64::MAX);
        for retired in all {
            self.destroy(retired);
        }
        // SAFETY: no submission is pending, so nothing waits on or signals the timeline.
        unsafe { self.raw.destroy_semaphore(self.timeline, None) };
        // SAFETY: taken once, here; gpu-allocator frees its blocks on drop, before the device goes.
        unsafe { ManuallyDrop::drop(&mut self.memory) };
        // SAFETY: every child object was destroyed (each resource's Drop ran before this).
        unsafe { self.raw.destroy_device(None) };
        if let Some((loader, raw)) = self.surface.take() {
            // SAFETY: the swapchain made from it died with the device's children; the instance is alive.
            unsafe { loader.destroy_surface(raw, None) };
        }
    }
}
