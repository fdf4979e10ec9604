//! What the on-screen controls show, borrowed from the viewer for one frame: the view, the
//! settings, the ledger, the plan's figures and the recent frame times.

use crate::config::RenderConfig;
use crate::scene::View;
use crate::vk::MemoryStats;

/// What the panel shows, borrowed from the viewer for one frame.
pub(super) struct Shown<'a> {
    pub view: &'a View,
    pub options: &'a RenderConfig,
    pub memory: &'a MemoryStats,
    pub per_level: &'a [usize],
    pub resident_images: usize,
    pub frame_ms: &'a [f64],
    pub notice: Option<&'a str>,
    /// The volume's box (world units, centred on the origin).
    pub extent: [f64; 3],
    /// What the plan counts besides the blocks, by name (the largest transient among them).
    pub fixed: &'a [(String, u64)],
    /// What lies under the cursor: voxel, RAS millimetres, value.
    pub status: Option<&'a str>,
    /// A time series: the time point shown, how many, whether it plays, and at what rate.
    pub time: Option<TimeState>,
}

/// A time series as the panel shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TimeState {
    pub shown: usize,
    pub count: usize,
    pub playing: bool,
    pub fps: f64,
}
