//! Deliberate validation messages, for the test that proves the layer and the messenger are
//! live: an invalid call (an error), a warning through the messenger, and a synchronization
//! hazard. Nothing in the product calls them.

use super::commands::Frame;
use super::device::Gpu;
use super::memory::GpuBuffer;
use ash::vk;

impl Gpu {
    /// Deliberately makes one invalid call that the validation layer reports and that is
    /// harmless either way: a sampler with anisotropy while the samplerAnisotropy feature is off
    /// (VUID-VkSamplerCreateInfo-anisotropyEnable-01070). A test uses it to prove that the layer
    /// and the messenger are live.
    pub fn provoke_validation_canary(&self) {
        let info = vk::SamplerCreateInfo::default()
            .anisotropy_enable(true)
            .max_anisotropy(1.0);
        // SAFETY: the device is alive and `info` is complete; only the feature is missing.
        if let Ok(sampler) = unsafe { self.raw.create_sampler(&info, None) } {
            // SAFETY: the sampler was just made and is unused.
            unsafe { self.raw.destroy_sampler(sampler, None) };
        }
    }

    /// Sends one WARNING through the messenger (vkSubmitDebugUtilsMessageEXT), the way the
    /// layer's own warnings travel: a test uses it to prove that warnings, not only errors,
    /// reach the sink and the process-wide count.
    pub fn provoke_validation_warning(&self) {
        let Some(du) = &self.instance.debug_utils else {
            return;
        };
        let data = vk::DebugUtilsMessengerCallbackDataEXT::default()
            .message_id_name(c"volslice-canary-warning")
            .message(c"a deliberate warning from the validation canary");
        // SAFETY: the instance is alive with VK_EXT_debug_utils; `data` outlives the call.
        unsafe {
            du.submit_debug_utils_message(
                vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
                vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
                &data,
            )
        };
    }
}

impl Frame {
    /// Records two fills of `buffer` (made with TRANSFER_DST) with no barrier between them: a
    /// write-after-write hazard that synchronization validation reports. A test uses it to
    /// prove that synchronization validation is live; nothing else calls it.
    pub fn provoke_sync_hazard(&mut self, buffer: &GpuBuffer) {
        for value in [0, 1] {
            // SAFETY: recording; the buffer is alive and allows transfer writes. The missing
            // barrier is the point: the two writes race only in the validator's model.
            unsafe {
                self.gpu
                    .raw
                    .cmd_fill_buffer(self.cmd(), buffer.raw, 0, vk::WHOLE_SIZE, value)
            };
        }
    }
}
