//! What `--budget auto` gives a device: a share of what VK_EXT_memory_budget leaves of its
//! largest device-local heap, else of the heap itself. Pure policy over the figures the device
//! reports (`Gpu::auto_budget` reads them).

use crate::units::format_bytes;
use serde::Serialize;

/// One heap as VK_EXT_memory_budget reports it.
#[derive(Clone, Debug, Serialize)]
pub struct HeapBudget {
    pub heap: u32,
    pub device_local: bool,
    pub size: u64,
    pub budget: u64,
    pub usage: u64,
}

/// The share of what VK_EXT_memory_budget leaves that `--budget auto` takes (the rest for the
/// driver's own objects, the swapchain's images among them), and of the largest device-local
/// heap without the extension (on an integrated device or a CPU, memory shared with everything
/// else).
const AUTO_OF_DRIVER_BUDGET: f64 = 0.9;
const AUTO_OF_HEAP: f64 = 0.5;

/// What `--budget auto` chooses from the device-local heaps (index, size) and, where the driver
/// reports them, its budget figures; and a line saying why.
pub fn choose(heaps: &[(u32, u64)], driver: Option<&[HeapBudget]>) -> (u64, String) {
    let reported = driver
        .into_iter()
        .flatten()
        .filter(|h| h.device_local)
        .max_by_key(|h| h.budget);
    if let Some(h) = reported {
        let left = h.budget.saturating_sub(h.usage);
        return (
            (left as f64 * AUTO_OF_DRIVER_BUDGET) as u64,
            format!(
                "90 % of the {} VK_EXT_memory_budget leaves of heap {} ({})",
                format_bytes(left),
                h.heap,
                format_bytes(h.size)
            ),
        );
    }
    let (heap, size) = heaps.iter().copied().max_by_key(|h| h.1).unwrap_or((0, 0));
    (
        (size as f64 * AUTO_OF_HEAP) as u64,
        format!(
            "half of device-local heap {heap} ({}): the device has no VK_EXT_memory_budget",
            format_bytes(size)
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_most_of_what_the_driver_leaves_else_half_the_heap() {
        let heap = |heap, device_local, size, budget, usage| HeapBudget {
            heap,
            device_local,
            size,
            budget,
            usage,
        };
        let gib = 1u64 << 30;
        // A discrete card: 8 GiB of VRAM, the driver allows 7, 1 of it used by others.
        let driver = [
            heap(0, true, 8 * gib, 7 * gib, gib),
            heap(1, false, 32 * gib, 16 * gib, 0),
        ];
        let (bytes, why) = choose(&[(0, 8 * gib)], Some(&driver));
        assert_eq!(bytes, (6.0 * gib as f64 * 0.9) as u64);
        assert!(
            why.contains("heap 0") && why.contains("VK_EXT_memory_budget"),
            "{why}"
        );
        // No extension: half the largest device-local heap.
        let (bytes, why) = choose(&[(0, 2 * gib), (2, 256 << 20)], None);
        assert_eq!(bytes, gib);
        assert!(why.contains("no VK_EXT_memory_budget"), "{why}");
    }
}
