//! Where a run of draws can reach on screen (the scissor its mark is cut to), from the
//! renderer's own vertex layouts; the bookkeeping itself lives in `schedule`.

use super::passes::PassTotals;
use crate::schedule::scissor_around;
use crate::slicing;
use crate::vk::{SliceVertex, MARCH_RECORD_SLOTS};
use glam::DVec3;

/// Where the triangles `vertices` can draw: a mark after them need look nowhere else.
pub(super) fn footprint(vertices: &[SliceVertex], totals: &PassTotals) -> [u32; 4] {
    if totals.marched {
        // Records: the corners of each visible box.
        let points = vertices.chunks_exact(MARCH_RECORD_SLOTS).flat_map(|r| {
            let lo = DVec3::new(r[0][0] as f64, r[0][1] as f64, r[0][2] as f64);
            let hi = DVec3::new(r[0][4] as f64, r[0][5] as f64, r[0][6] as f64);
            (0..8).map(move |i| slicing::box_corner(lo, hi, i))
        });
        return scissor_around(&totals.view_proj, points, totals.size);
    }
    let points = vertices
        .iter()
        .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64));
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
