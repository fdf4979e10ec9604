//! The residency report: the ledger's figures beside gpu-allocator's and the driver's, as JSON
//! (`--report FILE.json`) and as a table on stderr.

use super::BlockSummary;
use crate::units::format_bytes;
use crate::vk::{Gpu, HeapBudget};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

#[derive(Clone, Debug, Serialize)]
pub struct ResidencyReport {
    pub device: String,
    pub budget: u64,
    /// The ledger's highest total at any moment so far.
    pub peak: u64,
    /// What the ledger holds now.
    pub held: u64,
    pub categories: BTreeMap<String, u64>,
    pub allocations: u64,
    pub allocator_allocated: u64,
    pub allocator_reserved: u64,
    pub allocator_reserved_peak: u64,
    pub driver_heaps: Option<Vec<HeapBudget>>,
    pub driver_heaps_note: String,
    /// The renderer's block plan, when there is a renderer.
    pub blocks: Option<BlockSummary>,
    /// A streamed store's host cache and reads.
    pub host_cache: Option<crate::source::cache::CacheReport>,
    /// The process's peak resident set (VmHWM in /proc/self/status), where the OS says it.
    pub peak_rss: Option<u64>,
    /// A streamed store: seconds from opening to the first image and to the full plan.
    pub streamed: Option<StreamTimes>,
    /// What was drawn of the volume's non-spatial axes.
    pub volume: Option<VolumeAxes>,
}

/// The channels and the time point a report's image was drawn from.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct VolumeAxes {
    /// Channels drawn together (1 for a volume of one, or one channel chosen of several).
    pub channels: usize,
    /// Several channels: how the blocks hold them ("packed" or "separate").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channel_layout: Option<&'static str>,
    /// The time point drawn and how many the file holds, for a series.
    pub time_point: Option<usize>,
    pub time_points: Option<usize>,
    /// The values' unit, where the file states one (an RT Dose's Gy).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value_unit: Option<String>,
}

/// When a streamed store's images came, in seconds after it began to be opened.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StreamTimes {
    pub first_image_s: f64,
    pub refined_s: f64,
    pub steps: usize,
}

impl ResidencyReport {
    pub fn collect(gpu: &Gpu) -> ResidencyReport {
        let stats = gpu.memory_stats();
        let heaps = gpu.heap_budgets();
        let note = if heaps.is_some() {
            "VK_EXT_memory_budget: heap budget and usage as the driver reports them".to_string()
        } else {
            format!(
                "{} has no VK_EXT_memory_budget: no driver heap figures",
                gpu.info().name
            )
        };
        ResidencyReport {
            device: gpu.info().name.clone(),
            budget: stats.budget,
            peak: stats.peak,
            held: stats.held,
            categories: stats
                .by_category
                .iter()
                .map(|(c, b)| (c.name().to_string(), *b))
                .collect(),
            allocations: stats.allocations,
            allocator_allocated: stats.allocator_allocated,
            allocator_reserved: stats.allocator_reserved,
            allocator_reserved_peak: stats.allocator_reserved_peak,
            driver_heaps: heaps,
            driver_heaps_note: note,
            blocks: None,
            host_cache: None,
            peak_rss: peak_rss(),
            streamed: None,
            volume: None,
        }
    }

    /// The report of a render: the ledger's figures, and the renderer's plan and what was drawn
    /// of the source's channels and time points where there are a renderer and a source.
    pub fn of_render(
        gpu: &Gpu,
        renderer: Option<&super::SliceRenderer>,
        source: Option<&dyn crate::source::VolumeSource>,
        streamed: Option<StreamTimes>,
    ) -> ResidencyReport {
        let mut report = ResidencyReport::collect(gpu);
        report.streamed = streamed;
        report.blocks = renderer.map(super::SliceRenderer::block_summary);
        report.host_cache = source.and_then(|s| s.cache_report());
        report.volume = source.map(|s| VolumeAxes {
            channels: s.channel_count(),
            channel_layout: renderer
                .filter(|_| s.channel_count() > 1)
                .map(|r| r.config().channel_layout.label()),
            time_point: s.time_points().map(|(t, _)| t),
            time_points: s.time_points().map(|(_, n)| n),
            value_unit: s.source_provenance().and_then(|p| p.value_unit.clone()),
        });
        report
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the report serialises")
    }

    pub fn table(&self) -> String {
        let mut t = String::new();
        let row = |t: &mut String, name: &str, bytes: u64| {
            let _ = writeln!(t, "  {name:<26} {:>12}  {bytes:>12} B", format_bytes(bytes));
        };
        let _ = writeln!(t, "residency on {}", self.device);
        if let Some(v) = &self.volume {
            let time = match (v.time_point, v.time_points) {
                (Some(t), Some(n)) => format!(", time point {t} of {n}"),
                _ => String::new(),
            };
            let layout = match v.channel_layout {
                Some(l) => format!(" ({l})"),
                None => String::new(),
            };
            let unit = match &v.value_unit {
                Some(u) => format!(", values in {u}"),
                None => String::new(),
            };
            let _ = writeln!(
                t,
                "  volume: {} channel(s) drawn{layout}{time}{unit}",
                v.channels
            );
        }
        row(&mut t, "budget", self.budget);
        row(&mut t, "peak (ledger)", self.peak);
        row(&mut t, "held now", self.held);
        for (name, bytes) in &self.categories {
            row(&mut t, &format!("  {name}"), *bytes);
        }
        row(&mut t, "gpu-allocator allocated", self.allocator_allocated);
        row(&mut t, "gpu-allocator reserved", self.allocator_reserved);
        row(
            &mut t,
            "gpu-allocator reserved peak",
            self.allocator_reserved_peak,
        );
        if let Some(b) = &self.blocks {
            let size = b
                .block_size
                .map_or("none (one block)".to_string(), |s| format!("{s}³"));
            let _ = writeln!(
                t,
                "  blocks {size}: {} total, {} empty (not resident)",
                b.blocks, b.empty
            );
            let _ = writeln!(
                t,
                "  blocks per level (0 = coarsest … full): {:?}",
                b.per_level
            );
            row(&mut t, "block images resident", b.resident_bytes);
            let _ = writeln!(
                t,
                "  block images: {}, plan RMS error {:.4}, planned in {:.0} ms",
                b.resident_images, b.rms_error, b.planner_ms
            );
        }
        if let Some(c) = &self.host_cache {
            let _ = writeln!(t, "  {c}");
        }
        if let Some(s) = &self.streamed {
            let _ = writeln!(
                t,
                "  streamed: first image {:.2} s, full plan {:.2} s after opening ({} steps)",
                s.first_image_s, s.refined_s, s.steps
            );
        }
        if let Some(rss) = self.peak_rss {
            row(&mut t, "process peak RSS (VmHWM)", rss);
        }
        match &self.driver_heaps {
            Some(heaps) => {
                for h in heaps {
                    let _ = writeln!(
                        t,
                        "  heap {} ({}): size {}, budget {}, usage {}",
                        h.heap,
                        if h.device_local {
                            "device-local"
                        } else {
                            "host"
                        },
                        format_bytes(h.size),
                        format_bytes(h.budget),
                        format_bytes(h.usage)
                    );
                }
            }
            None => {
                let _ = writeln!(t, "  {}", self.driver_heaps_note);
            }
        }
        t
    }
}

/// VmHWM from /proc/self/status, in bytes.
pub fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
