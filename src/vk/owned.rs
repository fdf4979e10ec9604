//! `Owned<H>`: one owner of one device handle. It holds the device (which therefore outlives it)
//! and, when dropped, queues the handle on the deletion queue instead of destroying it, so no
//! submission still in flight can see it go. Made only from a handle that was created, so a
//! construction that fails half way retires exactly what it made.

use super::device::Gpu;
use super::retire::{Handle, Retired};
use ash::vk;
use std::sync::Arc;

/// A handle kind the deletion queue knows how to destroy.
pub(crate) trait Retire: Copy {
    fn retired(self) -> Handle;
}

macro_rules! retire_as {
    ($($kind:ident),* $(,)?) => {
        $(impl Retire for vk::$kind {
            fn retired(self) -> Handle {
                Handle::$kind(self)
            }
        })*
    };
}

retire_as!(
    Pipeline,
    PipelineLayout,
    RenderPass,
    Framebuffer,
    DescriptorPool,
    DescriptorSetLayout,
    Sampler,
    ShaderModule,
    CommandPool,
    QueryPool,
    Semaphore,
);

/// The one owner of `raw`.
pub(crate) struct Owned<H: Retire> {
    gpu: Arc<Gpu>,
    raw: H,
}

impl<H: Retire> Owned<H> {
    pub(crate) fn new(gpu: &Arc<Gpu>, raw: H) -> Owned<H> {
        Owned {
            gpu: gpu.clone(),
            raw,
        }
    }

    pub(crate) fn raw(&self) -> H {
        self.raw
    }
}

impl<H: Retire> Drop for Owned<H> {
    fn drop(&mut self) {
        self.gpu.retire(Retired::Handle(self.raw.retired()));
    }
}
