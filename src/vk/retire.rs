//! The deletion queue: what the program has let go of but the device may still be using.
//!
//! Every owned wrapper (`Owned`, `GpuImage`, `GpuBuffer`) queues its handles here when dropped,
//! with its allocation and its ledger reservation, tagged with the timeline value of the last
//! submission made before it was dropped. While a command buffer is being recorded, what is
//! dropped is held untagged until the last open recording is submitted (or abandoned), and then
//! takes that submission's value: a recording may already name it. Either way the tag is never
//! earlier than the last submission that used the object. `Gpu::collect` destroys every entry
//! whose tag the device has reached; until then its bytes stay in the ledger, so the budget
//! counts what the device still holds.

use gpu_allocator::vulkan::Allocation;

use crate::residency::Reservation;
use ash::vk;
use std::collections::VecDeque;

/// One handle of a kind the device destroys with its own call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Handle {
    Pipeline(vk::Pipeline),
    PipelineLayout(vk::PipelineLayout),
    RenderPass(vk::RenderPass),
    Framebuffer(vk::Framebuffer),
    DescriptorPool(vk::DescriptorPool),
    DescriptorSetLayout(vk::DescriptorSetLayout),
    Sampler(vk::Sampler),
    ShaderModule(vk::ShaderModule),
    CommandPool(vk::CommandPool),
    QueryPool(vk::QueryPool),
    Semaphore(vk::Semaphore),
}

/// What one dropped wrapper leaves behind.
pub(crate) enum Retired {
    Handle(Handle),
    /// An image, its view, and its memory with the bytes the ledger charged for it.
    Image {
        raw: vk::Image,
        view: vk::ImageView,
        memory: Option<(Allocation, Reservation)>,
    },
    Buffer {
        raw: vk::Buffer,
        memory: Option<(Allocation, Reservation)>,
    },
    /// A swapchain, destroyed through its extension's loader.
    Swapchain {
        loader: ash::khr::swapchain::Device,
        raw: vk::SwapchainKHR,
    },
}

impl Retired {
    /// The ledger bytes it still holds.
    fn bytes(&self) -> u64 {
        match self {
            Retired::Image { memory, .. } | Retired::Buffer { memory, .. } => {
                memory.as_ref().map_or(0, |(_, r)| r.bytes())
            }
            _ => 0,
        }
    }
}

/// The queue itself: pure bookkeeping of tags; `Gpu` does the destroying.
#[derive(Default)]
pub(crate) struct DeletionQueue {
    /// Tagged entries, tags non-decreasing from front to back.
    tagged: VecDeque<(u64, Retired)>,
    /// Dropped while a recording was open: tagged when the last open recording is submitted.
    untagged: Vec<Retired>,
    /// Command buffers begun and not yet submitted or abandoned.
    open_recordings: usize,
    /// Ledger bytes held by every entry, tagged or not.
    bytes: u64,
}

impl DeletionQueue {
    /// Queues `retired`, dropped after the submission of value `last_submitted`.
    pub(crate) fn push(&mut self, retired: Retired, last_submitted: u64) {
        self.bytes += retired.bytes();
        if self.open_recordings > 0 {
            self.untagged.push(retired);
        } else {
            self.tagged.push_back((last_submitted, retired));
        }
    }

    pub(crate) fn recording_opened(&mut self) {
        self.open_recordings += 1;
    }

    /// A recording was submitted as `value`, or abandoned (`value` is then the last submitted):
    /// once none is open, what was dropped meanwhile takes `value`.
    pub(crate) fn recording_closed(&mut self, value: u64) {
        self.open_recordings = self.open_recordings.saturating_sub(1);
        if self.open_recordings == 0 {
            for retired in self.untagged.drain(..) {
                self.tagged.push_back((value, retired));
            }
        }
    }

    /// Removes every entry whose tag is at most `completed` (all of them, untagged included,
    /// for `u64::MAX`: the device is idle).
    pub(crate) fn take_completed(&mut self, completed: u64) -> Vec<Retired> {
        let mut out = Vec::new();
        while self
            .tagged
            .front()
            .is_some_and(|(tag, _)| *tag <= completed)
        {
            out.push(self.tagged.pop_front().expect("checked").1);
        }
        if completed == u64::MAX {
            out.append(&mut self.untagged);
        }
        self.bytes -= out.iter().map(Retired::bytes).sum::<u64>();
        out
    }

    /// The tag to wait for so that at least `bytes` of ledger charge come back, if the tagged
    /// entries hold that much (the last tag otherwise, or `None` when nothing tagged holds any).
    pub(crate) fn tag_freeing(&self, bytes: u64) -> Option<u64> {
        let mut freed = 0;
        let mut last = None;
        for (tag, retired) in &self.tagged {
            let held = retired.bytes();
            if held == 0 {
                continue;
            }
            freed += held;
            last = Some(*tag);
            if freed >= bytes {
                break;
            }
        }
        last
    }

    /// Ledger bytes the queue holds.
    pub(crate) fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Entries waiting to be destroyed.
    pub(crate) fn len(&self) -> usize {
        self.tagged.len() + self.untagged.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ash::vk::Handle as _;

    fn sampler(n: u64) -> Retired {
        Retired::Handle(Handle::Sampler(vk::Sampler::from_raw(n)))
    }

    fn tags(queue: &mut DeletionQueue, completed: u64) -> Vec<u64> {
        queue
            .take_completed(completed)
            .into_iter()
            .map(|r| match r {
                Retired::Handle(Handle::Sampler(s)) => s.as_raw(),
                _ => unreachable!(),
            })
            .collect()
    }

    #[test]
    fn entries_wait_for_the_submission_they_were_dropped_after() {
        let mut q = DeletionQueue::default();
        q.push(sampler(1), 3);
        q.push(sampler(2), 5);
        assert_eq!(tags(&mut q, 2), Vec::<u64>::new());
        assert_eq!(tags(&mut q, 4), vec![1]);
        assert_eq!(tags(&mut q, 5), vec![2]);
        assert_eq!(q.len(), 0);
    }

    #[test]
    fn what_a_recording_may_name_waits_for_its_submission() {
        let mut q = DeletionQueue::default();
        q.recording_opened();
        // Dropped while a command buffer that may name it is being recorded.
        q.push(sampler(7), 10);
        q.recording_opened();
        q.recording_closed(11);
        // Another recording is still open: not yet tagged, not yet freed.
        assert_eq!(tags(&mut q, 11), Vec::<u64>::new());
        q.recording_closed(12);
        assert_eq!(tags(&mut q, 11), Vec::<u64>::new());
        assert_eq!(tags(&mut q, 12), vec![7]);
    }

    #[test]
    fn an_idle_device_takes_everything() {
        let mut q = DeletionQueue::default();
        q.recording_opened();
        q.push(sampler(1), 0);
        q.push(sampler(2), 0);
        assert_eq!(tags(&mut q, u64::MAX).len(), 2);
        assert_eq!(q.open_recordings, 1);
    }
}
