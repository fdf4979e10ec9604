//! Occlusion culling on the CPU: the early-termination mask read back as a summed-area table,
//! box footprints on screen, and the scissors marks are cut to.

use super::passes::PassTotals;
use crate::slicing;
use crate::vk::{SliceVertex, MARCH_RECORD_SLOTS};
use glam::DVec3;

/// Occlusion culling draws the blocks in this many waves (one submission each): more waves cull
/// more finely and wait on the device more often.
pub(super) const CULL_WAVES: usize = 8;

/// Below this share of the volume's footprint marked opaque, the next wave is twice as large.
pub(super) const CULL_MIN_MARKED: f64 = 0.02;

/// The early-termination mask as the host read it back, held as a summed-area table of the
/// pixels not (yet) marked opaque within the volume's footprint, so that a box's footprint is
/// tested in constant time.
pub(super) struct OpaqueMask<'a> {
    pub(super) unmarked: &'a [u32],
    pub(super) size: [u32; 2],
    /// The footprint rectangle (x, y, width, height) the table covers.
    pub(super) area: [usize; 4],
}

impl<'a> OpaqueMask<'a> {
    /// From `mask` (D16 texels of a `size` target, rows packed: 0 where marked), over `area`
    /// (nothing is drawn outside it); `table` is reused storage.
    pub(super) fn new(
        mask: &[u8],
        size: [u32; 2],
        area: [u32; 4],
        table: &'a mut Vec<u32>,
    ) -> OpaqueMask<'a> {
        let width = size[0] as usize;
        let [ax, ay, aw, ah] = area.map(|a| a as usize);
        table.clear();
        table.resize((aw + 1) * (ah + 1), 0);
        for y in 0..ah {
            let mut row = 0;
            for x in 0..aw {
                let at = 2 * ((ay + y) * width + ax + x);
                row += u32::from(mask[at] != 0 || mask[at + 1] != 0);
                table[(y + 1) * (aw + 1) + x + 1] = table[y * (aw + 1) + x + 1] + row;
            }
        }
        OpaqueMask {
            unmarked: table,
            size,
            area: [ax, ay, aw, ah],
        }
    }

    /// The share of the area's pixels marked opaque.
    pub(super) fn marked_share(&self) -> f64 {
        let [_, _, aw, ah] = self.area;
        let unmarked = self.unmarked[ah * (aw + 1) + aw] as f64;
        1.0 - unmarked / (aw * ah).max(1) as f64
    }

    /// Whether nothing drawn inside the world box [lo, hi] could show: every pixel of its
    /// footprint's bounding rectangle (a pixel wider each way) is opaque, or it is off the
    /// image. A box reaching behind the eye is never hidden.
    pub(super) fn hides(&self, lo: DVec3, hi: DVec3, view_proj: &glam::Mat4) -> bool {
        let corners = (0..8).map(|i| slicing::box_corner(lo, hi, i));
        let Some((from, to)) = pixel_bounds(&view_proj.as_dmat4(), corners, self.size) else {
            return false;
        };
        // In table coordinates: the footprint rectangle's pixels, clipped to the area.
        let [ax, ay, aw, ah] = self.area;
        let ([x0, y0], [x1, y1]) =
            pixel_span(from, to, [ax as f64, ay as f64], [aw as f64, ah as f64]);
        if x0 >= x1 || y0 >= y1 {
            return true;
        }
        let t = |x: usize, y: usize| self.unmarked[y * (aw + 1) + x];
        t(x1, y1) + t(x0, y0) - t(x1, y0) - t(x0, y1) == 0
    }
}

/// Where `points` fall in a `size` image under `view_proj`, in pixels: the least and greatest
/// x and y, or `None` if a point is at or behind the eye.
pub(super) fn pixel_bounds(
    view_proj: &glam::DMat4,
    points: impl IntoIterator<Item = DVec3>,
    size: [u32; 2],
) -> Option<([f64; 2], [f64; 2])> {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in points {
        let clip = *view_proj * p.extend(1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        for a in 0..2 {
            let pixel = (clip[a] / clip.w * 0.5 + 0.5) * size[a] as f64;
            lo[a] = lo[a].min(pixel);
            hi[a] = hi[a].max(pixel);
        }
    }
    Some((lo, hi))
}

/// The pixels [from, to) of bounds (lo, hi), a pixel wider each way (rasterisation covers pixel
/// centres inside), relative to `origin` and clipped to `limit`.
pub(super) fn pixel_span(
    lo: [f64; 2],
    hi: [f64; 2],
    origin: [f64; 2],
    limit: [f64; 2],
) -> ([usize; 2], [usize; 2]) {
    let from =
        std::array::from_fn(|a| (lo[a].floor() - 1.0 - origin[a]).clamp(0.0, limit[a]) as usize);
    let to =
        std::array::from_fn(|a| (hi[a].ceil() + 1.0 - origin[a]).clamp(0.0, limit[a]) as usize);
    (from, to)
}

/// The scissor (x, y, width, height) that holds every pixel `points` can cover; the whole image
/// if one is behind the eye.
pub(super) fn scissor_around(
    view_proj: &glam::Mat4,
    points: impl IntoIterator<Item = DVec3>,
    size: [u32; 2],
) -> [u32; 4] {
    let Some((lo, hi)) = pixel_bounds(&view_proj.as_dmat4(), points, size) else {
        return [0, 0, size[0], size[1]];
    };
    let (from, to) = pixel_span(lo, hi, [0.0; 2], size.map(f64::from));
    if to[0] <= from[0] || to[1] <= from[1] {
        return [0, 0, 1, 1];
    }
    [from[0], from[1], to[0] - from[0], to[1] - from[1]].map(|v| v as u32)
}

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
