//! The Vulkan layer (ash + gpu-allocator): instance and validation, device and the budgeted
//! allocator, the timeline and the deletion queue, images and buffers, render passes and
//! pipelines from descriptions, command recording, and the passes that record themselves. The
//! only module with `unsafe`; each block makes one Vulkan call and says why it is sound.

mod allocators;
mod auto_budget;
pub mod bindings;
mod blend;
mod canary;
mod commands;
mod conv;
mod device;
mod error;
mod fullscreen;
mod graphics;
mod instance;
mod mark;
mod memory;
mod outline;
mod owned;
mod queue;
mod render_pass;
mod resolve;
mod retire;
mod ring;
mod sampled;
mod shader;
mod single_pass;
mod slice;
mod swapchain;
mod ui;
mod vertices;

pub use ash::vk::{BufferUsageFlags, Format, FormatFeatureFlags, ImageUsageFlags};
pub use auto_budget::HeapBudget;
pub use blend::SliceBlend;
pub use commands::{Frame, FrameTiming};
pub use device::{DeviceInfo, Faults, Gpu, GpuDesc, MemoryStats, WindowHandles};
pub use error::GpuError;
pub use instance::{validation_message_count, ValidationMessage, ValidationSink};
pub use mark::MarkPass;
pub use memory::{BufferDesc, BufferLocation, GpuBuffer, GpuImage, ImageDesc, ImageKind};
pub use outline::OutlinePipeline;
pub use render_pass::KeptTarget;
pub use resolve::{ResolvePass, ResolvePush};
pub use ring::Ring;
pub use single_pass::{SinglePassPipeline, SinglePassSet, SinglePassShader, SinglePassSources};
pub use slice::{
    Channels, SetSources, SlicePass, SlicePipeline, SliceShader, SourceSets, MARCH_BOX_VERTICES,
};
pub use swapchain::{Presented, Swapchain};
pub use ui::{UiMesh, UiPainter, UiVertex};
