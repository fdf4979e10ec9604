//! Where a run of draws can reach on screen (the scissor its mark is cut to), from the
//! renderer's own vertex layouts; the bookkeeping itself lives in `schedule`.

use super::passes::PassTotals;
use crate::schedule::scissor_around;
use crate::slicing;
use crate::vk::{slot_position, MarchRecord, Slot};
use glam::DVec3;

/// Where the triangles `vertices` can draw: a mark after them need look nowhere else.
pub(super) fn footprint(vertices: &[Slot], totals: &PassTotals) -> [u32; 4] {
    if totals.marched {
        // Records: the corners of each visible box.
        let records: &[MarchRecord] = bytemuck::cast_slice(vertices);
        let points = records.iter().flat_map(|r| {
            let lo = DVec3::from(r.box_lo.map(f64::from));
            let hi = DVec3::from(r.box_hi.map(f64::from));
            (0..8).map(move |i| slicing::box_corner(lo, hi, i))
        });
        return scissor_around(&totals.view_proj, points, totals.size);
    }
    let points = vertices
        .iter()
        .map(|v| DVec3::from(slot_position(v).map(f64::from)));
    scissor_around(&totals.view_proj, points, totals.size)
}

/// Where the volume box can draw: slices lie inside it, so no mark need look elsewhere.
pub(super) fn volume_scissor(view_proj: &glam::Mat4, extent: [f64; 3], size: [u32; 2]) -> [u32; 4] {
    let half = DVec3::from(extent) / 2.0;
    scissor_around(
        view_proj,
        (0..8).map(|i| slicing::box_corner(-half, half, i)),
        size,
    )
}
