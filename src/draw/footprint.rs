//! Where a run of draws can reach on screen: the scissor its early-termination mark is cut to,
//! from the draw list's own vertex layouts; the rectangle arithmetic lives in `schedule`.

use super::vertices::{slot_position, MarchRecord, Slot};
use crate::schedule::scissor_around;
use crate::slicing;
use glam::{DVec3, Mat4};

/// The screen a frame is drawn on, and what its draw list holds.
#[derive(Clone, Copy, Debug)]
pub struct Screen {
    pub view_proj: Mat4,
    /// Width and height in pixels.
    pub size: [u32; 2],
    /// The vertices are marched blocks' records, `MARCH_RECORD_SLOTS` slots each.
    pub marched: bool,
}

/// Where the triangles (or marched records) `vertices` can draw, as (x, y, width, height): a
/// mark after them need look nowhere else.
pub fn footprint(vertices: &[Slot], screen: &Screen) -> [u32; 4] {
    if screen.marched {
        // Records: the corners of each visible box.
        let records: &[MarchRecord] = bytemuck::cast_slice(vertices);
        let points = records.iter().flat_map(|r| {
            let lo = DVec3::from(r.box_lo.map(f64::from));
            let hi = DVec3::from(r.box_hi.map(f64::from));
            (0..8).map(move |i| slicing::box_corner(lo, hi, i))
        });
        return scissor_around(&screen.view_proj, points, screen.size);
    }
    let points = vertices
        .iter()
        .map(|v| DVec3::from(slot_position(v).map(f64::from)));
    scissor_around(&screen.view_proj, points, screen.size)
}

/// Where the volume box (`extent`, centred on the origin) can draw: slices lie inside it, so no
/// mark need look elsewhere.
pub fn volume_scissor(view_proj: &Mat4, extent: [f64; 3], size: [u32; 2]) -> [u32; 4] {
    let half = DVec3::from(extent) / 2.0;
    scissor_around(
        view_proj,
        (0..8).map(|i| slicing::box_corner(-half, half, i)),
        size,
    )
}
