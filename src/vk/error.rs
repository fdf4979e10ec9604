//! What can go wrong below the renderer, each variant saying what to do about it; `crate::Error`
//! wraps it. The layer's own error: nothing above `vk` is needed to name a Vulkan failure.

use crate::residency::OverBudget;
use ash::vk;

/// What can go wrong below the renderer. Every variant says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("the Vulkan loader could not be loaded ({0}); install libvulkan1 and mesa-vulkan-drivers (Debian/Ubuntu: apt-get install libvulkan1 mesa-vulkan-drivers)")]
    NoLoader(String),
    #[error("no Vulkan device found; install a driver, e.g. lavapipe (Debian/Ubuntu: apt-get install mesa-vulkan-drivers)")]
    NoDevice,
    #[error("--device {wanted}: no such device; present: {present}")]
    DeviceNotFound { wanted: String, present: String },
    #[error("the validation layer VK_LAYER_KHRONOS_validation is not installed (Debian/Ubuntu: apt-get install vulkan-validationlayers)")]
    NoValidationLayer,
    #[error("{call} failed: {result}")]
    Vulkan {
        call: &'static str,
        result: vk::Result,
    },
    #[error(transparent)]
    OverBudget(#[from] OverBudget),
    #[error("gpu-allocator: {0}")]
    Allocator(String),
    #[error("the device cannot do this: {0}")]
    Unsupported(String),
    #[error("the driver ran out of device memory making {what} ({bytes} bytes) although the budget of {budget} bytes allowed it ({call}): the device holds less than the budget; lower --budget")]
    DeviceOutOfMemory {
        what: String,
        bytes: u64,
        budget: u64,
        call: &'static str,
    },
    #[error("the device was lost ({call}): the driver reset it or it failed; nothing more can be drawn in this run")]
    DeviceLost { call: &'static str },
}

impl GpuError {
    /// For `map_err`: names the Vulkan call that failed.
    pub(crate) fn vk(call: &'static str) -> impl Fn(vk::Result) -> GpuError {
        move |result| match result {
            vk::Result::ERROR_DEVICE_LOST => GpuError::DeviceLost { call },
            _ => GpuError::Vulkan { call, result },
        }
    }
}
