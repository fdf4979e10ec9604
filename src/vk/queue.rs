//! The queue's side of the device: every submission and the timeline value it signals, waits
//! for a value, and the deletion queue (what dropped objects leave behind, destroyed once the
//! device has completed the last submission that may use them) with the ledger room it gives
//! back.

use super::device::Gpu;
use super::error::GpuError;
use super::retire::{DeletionQueue, Handle, Retired};
use crate::residency::{Category, Reservation};
use ash::vk;
use std::sync::atomic::Ordering;
use std::sync::MutexGuard;

impl Gpu {
    /// Waits until the device has finished everything submitted, then frees all that was
    /// queued for deletion before the call.
    pub fn wait_idle(&self) -> Result<(), GpuError> {
        {
            let _queue = self.queue();
            // SAFETY: the device is alive; holding the queue lock keeps other submissions out.
            unsafe { self.raw.device_wait_idle() }.map_err(GpuError::vk("vkDeviceWaitIdle"))?;
        }
        self.collect();
        Ok(())
    }

    pub(super) fn deletion_queue(&self) -> MutexGuard<'_, DeletionQueue> {
        self.retired.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Submits `cmd` (ended), waiting on `waits` and signalling the binary `signals` and the
    /// timeline; returns the submission's timeline value. `then` runs under the queue lock
    /// right after (a present, which must follow its blit's submission). With
    /// `Faults::device_lost_after` passed, fails as a lost device would.
    pub(crate) fn submit<R>(
        &self,
        cmd: vk::CommandBuffer,
        waits: &[(vk::Semaphore, vk::PipelineStageFlags)],
        signals: &[vk::Semaphore],
        then: impl FnOnce(vk::Queue) -> R,
    ) -> Result<(u64, R), GpuError> {
        let queue = self.queue();
        let value = self.submitted.load(Ordering::Acquire) + 1;
        if self.faults.device_lost_after.is_some_and(|n| value > n) {
            return Err(GpuError::DeviceLost {
                call: "vkQueueSubmit",
            });
        }
        let wait_semaphores: Vec<vk::Semaphore> = waits.iter().map(|w| w.0).collect();
        let wait_stages: Vec<vk::PipelineStageFlags> = waits.iter().map(|w| w.1).collect();
        let wait_values = vec![0; waits.len()];
        let mut signal_semaphores = signals.to_vec();
        signal_semaphores.push(self.timeline);
        let mut signal_values = vec![0; signals.len()];
        signal_values.push(value);
        let mut values = vk::TimelineSemaphoreSubmitInfo::default()
            .wait_semaphore_values(&wait_values)
            .signal_semaphore_values(&signal_values);
        let cmds = [cmd];
        let submit = vk::SubmitInfo::default()
            .wait_semaphores(&wait_semaphores)
            .wait_dst_stage_mask(&wait_stages)
            .command_buffers(&cmds)
            .signal_semaphores(&signal_semaphores)
            .push_next(&mut values);
        // SAFETY: the queue lock is held; the buffer is executable; the timeline's new value is
        // above every value signalled before (each submission takes the next under this lock).
        unsafe { self.raw.queue_submit(*queue, &[submit], vk::Fence::null()) }
            .map_err(GpuError::vk("vkQueueSubmit"))?;
        self.submitted.store(value, Ordering::Release);
        let after = then(*queue);
        Ok((value, after))
    }

    /// The timeline value of the last submission.
    pub(crate) fn last_submitted(&self) -> u64 {
        self.submitted.load(Ordering::Acquire)
    }

    /// The timeline value the device has reached: every submission up to it is complete.
    pub(crate) fn completed(&self) -> Result<u64, GpuError> {
        // SAFETY: the timeline semaphore belongs to this device.
        unsafe { self.raw.get_semaphore_counter_value(self.timeline) }
            .map_err(GpuError::vk("vkGetSemaphoreCounterValue"))
    }

    /// Waits until the submission of timeline value `value` (and every one before it) is
    /// complete, then frees what the deletion queue held for them.
    pub(crate) fn wait_for(&self, value: u64) -> Result<(), GpuError> {
        if value > self.last_submitted() {
            return Err(GpuError::Unsupported(format!(
                "waited for submission {value}, but only {} were made",
                self.last_submitted()
            )));
        }
        let semaphores = [self.timeline];
        let values = [value];
        let info = vk::SemaphoreWaitInfo::default()
            .semaphores(&semaphores)
            .values(&values);
        // SAFETY: the timeline belongs to this device and `value` was submitted, so the wait
        // ends (or the device is lost, which it reports).
        unsafe { self.raw.wait_semaphores(&info, u64::MAX) }
            .map_err(GpuError::vk("vkWaitSemaphores"))?;
        self.collect();
        Ok(())
    }

    /// A command buffer began recording: what is dropped until it is submitted waits for it.
    pub(crate) fn recording_opened(&self) {
        self.deletion_queue().recording_opened();
    }

    /// A recording was submitted as `value`, or abandoned (`None`).
    pub(crate) fn recording_closed(&self, value: Option<u64>) {
        let value = value.unwrap_or_else(|| self.last_submitted());
        self.deletion_queue().recording_closed(value);
    }

    /// Queues what a dropped wrapper leaves behind, to be destroyed once the device is done
    /// with the last submission that may use it.
    pub(crate) fn retire(&self, retired: Retired) {
        let last = self.last_submitted();
        self.deletion_queue().push(retired, last);
    }

    /// Destroys what the deletion queue holds for submissions the device has completed, and
    /// gives its bytes back to the ledger. Called as a frame begins and before the ledger is
    /// reported.
    pub(crate) fn collect(&self) {
        let Ok(completed) = self.completed() else {
            return;
        };
        let done = self.deletion_queue().take_completed(completed);
        for retired in done {
            self.destroy(retired);
        }
    }

    /// Waits for the device to give back at least `bytes` of what the deletion queue holds
    /// (or all it can); false when nothing queued holds any bytes.
    pub(crate) fn make_room(&self, bytes: u64) -> Result<bool, GpuError> {
        let tag = self.deletion_queue().tag_freeing(bytes);
        match tag {
            Some(tag) => self.wait_for(tag).map(|()| true),
            None => Ok(false),
        }
    }

    /// Destroys one entry of the deletion queue: views before images, handles before memory,
    /// memory before its reservation.
    pub(super) fn destroy(&self, retired: Retired) {
        let raw = &self.raw;
        match retired {
            Retired::Handle(handle) => destroy_handle(raw, handle),
            Retired::Image {
                raw: image,
                view,
                memory,
            } => {
                // SAFETY: the deletion queue held it until the device completed every
                // submission that may use it; it is destroyed once.
                unsafe { raw.destroy_image_view(view, None) };
                // SAFETY: as above; its view is gone.
                unsafe { raw.destroy_image(image, None) };
                if let Some((allocation, reservation)) = memory {
                    self.free_memory(allocation, reservation);
                }
            }
            Retired::Buffer {
                raw: buffer,
                memory,
            } => {
                // SAFETY: as for images.
                unsafe { raw.destroy_buffer(buffer, None) };
                if let Some((allocation, reservation)) = memory {
                    self.free_memory(allocation, reservation);
                }
            }
            Retired::Swapchain {
                loader,
                raw: swapchain,
            } => {
                // SAFETY: every submission that presented its images is complete.
                unsafe { loader.destroy_swapchain(swapchain, None) };
            }
        }
    }

    /// Reserves `bytes` of `category` in the ledger, first waiting for the deletion queue to
    /// give back what it holds when the budget has no room: a re-plan waits for the frame in
    /// flight to let go of the blocks it drops rather than pass the budget.
    pub(crate) fn reserve(
        &self,
        bytes: u64,
        category: Category,
        name: &str,
    ) -> Result<Reservation, GpuError> {
        loop {
            let refused = match self.memory().ledger.try_reserve(bytes, category, name) {
                Ok(reservation) => return Ok(reservation),
                Err(e) => e,
            };
            let over = {
                let memory = self.memory();
                (memory.ledger.held() + bytes).saturating_sub(memory.ledger.budget())
            };
            let waited = std::time::Instant::now();
            if !self.make_room(over)? {
                return Err(GpuError::OverBudget(refused));
            }
            log::debug!(
                "{name}: waited {:.1} ms for the device to give back {over} queued bytes",
                waited.elapsed().as_secs_f64() * 1e3
            );
        }
    }
}

/// Destroys a handle the deletion queue held until the device was done with it.
fn destroy_handle(raw: &ash::Device, handle: Handle) {
    // SAFETY: the handle was made from this device, the deletion queue held it until every
    // submission that may use it completed, and it is destroyed once (each arm is one call).
    unsafe {
        match handle {
            Handle::Pipeline(h) => raw.destroy_pipeline(h, None),
            Handle::PipelineLayout(h) => raw.destroy_pipeline_layout(h, None),
            Handle::RenderPass(h) => raw.destroy_render_pass(h, None),
            Handle::Framebuffer(h) => raw.destroy_framebuffer(h, None),
            Handle::DescriptorPool(h) => raw.destroy_descriptor_pool(h, None),
            Handle::DescriptorSetLayout(h) => raw.destroy_descriptor_set_layout(h, None),
            Handle::Sampler(h) => raw.destroy_sampler(h, None),
            Handle::ShaderModule(h) => raw.destroy_shader_module(h, None),
            Handle::CommandPool(h) => raw.destroy_command_pool(h, None),
            Handle::QueryPool(h) => raw.destroy_query_pool(h, None),
            Handle::Semaphore(h) => raw.destroy_semaphore(h, None),
        }
    }
}
