//! Scheduling a frame's draws, on the CPU and unit-tested without a device: one draw type
//! over one vertex list (whatever a proxy's vertex is), slab order, where early-termination
//! marks go, merged draws, reversal for front-to-back compositing, the culling waves and the
//! opaque mask's bookkeeping (a summed-area table of what the mask read back left unmarked).

use crate::slicing;
use glam::DVec3;

/// Mark passes per frame with early termination over 2^{2N} tiles: each costs about one slice
/// over the footprint of what was drawn since the last.
pub const MARKS_PER_FRAME: u64 = 16;

/// One draw: (descriptor set, first vertex, vertex count).
pub type Draw = (usize, u32, u32);

/// A frame's geometry: the vertices (or marched records), the draws over them, and each
/// draw's depth slab (0 without slabs).
#[derive(Clone, Debug)]
pub struct DrawList<V> {
    pub vertices: Vec<V>,
    pub draws: Vec<Draw>,
    pub slabs: Vec<i64>,
}

impl<V> Default for DrawList<V> {
    fn default() -> Self {
        DrawList {
            vertices: Vec::new(),
            draws: Vec::new(),
            slabs: Vec::new(),
        }
    }
}

impl<V> DrawList<V> {
    pub fn clear(&mut self) {
        self.vertices.clear();
        self.draws.clear();
        self.slabs.clear();
    }

    pub fn push(&mut self, draw: Draw, slab: i64) {
        self.draws.push(draw);
        self.slabs.push(slab);
    }
}

/// The sizes of the waves a front-to-back block order is drawn in: `CULL_WAVES` waves to begin
/// with, each twice as large as the last while the mask is nearly clear (a test can hide
/// almost nothing then, and every wave costs a submission).
pub struct Waves {
    len: usize,
    next: usize,
    total: usize,
}

impl Waves {
    /// Waves over `total` blocks; one wave of everything without culling.
    pub fn new(total: usize, culling: bool) -> Waves {
        let len = match culling {
            true => total.div_ceil(CULL_WAVES).max(1),
            false => total,
        };
        Waves {
            len,
            next: 0,
            total,
        }
    }

    /// Whether every block has been handed out.
    pub fn done(&self) -> bool {
        self.next >= self.total
    }

    /// The next wave's range, given the share of the footprint the mask has marked so far
    /// (`None` before the first wave); `None` once every block is drawn (after at least one
    /// wave, which may be empty).
    pub fn next(&mut self, marked_share: Option<f64>) -> Option<std::ops::Range<usize>> {
        if self.next > 0 && self.next >= self.total || self.next > self.total {
            return None;
        }
        if marked_share.is_some_and(|m| m < CULL_MIN_MARKED) {
            self.len *= 2;
        }
        let wave = self.next..(self.next + self.len).min(self.total);
        self.next = wave.end.max(self.next + 1);
        Some(wave)
    }
}

/// Occlusion culling draws the blocks in this many waves (one submission each): more waves cull
/// more finely and wait on the device more often.
pub const CULL_WAVES: usize = 8;

/// Below this share of the volume's footprint marked opaque, the next wave is twice as large.
pub const CULL_MIN_MARKED: f64 = 0.02;

/// The early-termination mask as the host read it back, held as a summed-area table of the
/// pixels not (yet) marked opaque within the volume's footprint, so that a box's footprint is
/// tested in constant time.
pub struct OpaqueMask<'a> {
    pub unmarked: &'a [u32],
    pub size: [u32; 2],
    /// The footprint rectangle (x, y, width, height) the table covers.
    pub area: [usize; 4],
}

impl<'a> OpaqueMask<'a> {
    /// From `mask` (D16 texels of a `size` target, rows packed: 0 where marked), over `area`
    /// (nothing is drawn outside it); `table` is reused storage.
    pub fn new(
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
    pub fn marked_share(&self) -> f64 {
        let [_, _, aw, ah] = self.area;
        let unmarked = self.unmarked[ah * (aw + 1) + aw] as f64;
        1.0 - unmarked / (aw * ah).max(1) as f64
    }

    /// Whether nothing drawn inside the world box [lo, hi] could show: every pixel of its
    /// footprint's bounding rectangle (a pixel wider each way) is opaque, or it is off the
    /// image. A box reaching behind the eye is never hidden.
    pub fn hides(&self, lo: DVec3, hi: DVec3, view_proj: &glam::Mat4) -> bool {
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
pub fn pixel_bounds(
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
pub fn pixel_span(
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
pub fn scissor_around(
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

/// Puts the draws of `list` (one per block and slab, blocks in visibility order) in slab
/// order, blocks still in order within a slab, with their vertices moved to match (through
/// `reordered`), and returns after which draws a slab ends. Slabs are depth ranges: drawing
/// every block's part of one slab before the next is a valid front-to-back order (the cells
/// slab ∩ block, by slab then by block, are in visibility order), and lets a mark between
/// slabs stop rays inside blocks.
pub fn order_by_slab<V: Copy>(list: &mut DrawList<V>, reordered: &mut Vec<V>) -> Vec<bool> {
    let (draws, slabs) = (&list.draws, &list.slabs);
    let mut by_slab: Vec<usize> = (0..draws.len()).collect();
    by_slab.sort_by_key(|&i| slabs[i]);
    reordered.clear();
    let mut sorted = Vec::with_capacity(draws.len());
    let mut ends = vec![false; draws.len()];
    for (n, &i) in by_slab.iter().enumerate() {
        let (set, first, count) = draws[i];
        let at = reordered.len() as u32;
        reordered.extend_from_slice(&list.vertices[first as usize..(first + count) as usize]);
        sorted.push((set, at, count));
        ends[n] = by_slab.get(n + 1).is_none_or(|&j| slabs[j] != slabs[i]);
    }
    std::mem::swap(&mut list.vertices, reordered);
    list.draws = sorted;
    ends
}

/// Marks every 1/`MARKS_PER_FRAME` of the vertices (2^{2N} tiles, which have no slabs), and
/// no more often than every 192 vertices.
pub fn marks_by_share<V>(list: &DrawList<V>) -> Vec<bool> {
    let chunk = (list.vertices.len() as u64 / MARKS_PER_FRAME).max(3 * 64) as u32;
    let mut since = 0;
    list.draws
        .iter()
        .map(|d| {
            since += d.2;
            let end = since >= chunk;
            if end {
                since = 0;
            }
            end
        })
        .collect()
}

/// Merges each run of draws of the same descriptor set over adjacent vertices (no mark between
/// them) into one draw: lavapipe charges tens of microseconds a draw, whatever its size.
/// Returns `mark_after` for the merged draws.
pub fn coalesce_draws(draws: &mut Vec<Draw>, mark_after: Vec<bool>) -> Vec<bool> {
    let mut merged: Vec<Draw> = Vec::with_capacity(draws.len());
    let mut marks: Vec<bool> = Vec::with_capacity(draws.len());
    for (&(set, first, count), &mark) in draws.iter().zip(&mark_after) {
        match (merged.last_mut(), marks.last_mut()) {
            (Some(last), Some(last_mark))
                if last.0 == set && last.1 + last.2 == first && !*last_mark =>
            {
                last.2 += count;
                *last_mark = mark;
            }
            _ => {
                merged.push((set, first, count));
                marks.push(mark);
            }
        }
    }
    *draws = merged;
    marks
}

/// Reverses the drawing order of the draws (and the quads of `quad` vertices within each) in
/// place, for front-to-back compositing of geometry that was built back to front.
pub fn reverse_draws<V: Copy>(list: &mut DrawList<V>, quad: usize) {
    let mut reordered = Vec::with_capacity(list.vertices.len());
    let mut new_draws = Vec::with_capacity(list.draws.len());
    for &(set, first, count) in list.draws.iter().rev() {
        let start = reordered.len() as u32;
        let quads = &list.vertices[first as usize..(first + count) as usize];
        for quad in quads.chunks_exact(quad).rev() {
            reordered.extend_from_slice(quad);
        }
        new_draws.push((set, start, count));
    }
    list.vertices = reordered;
    list.draws = new_draws;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list(draws: &[Draw], slabs: &[i64]) -> DrawList<u32> {
        let total = draws.iter().map(|d| d.1 + d.2).max().unwrap_or(0);
        DrawList {
            vertices: (0..total).collect(),
            draws: draws.to_vec(),
            slabs: slabs.to_vec(),
        }
    }

    #[test]
    fn slab_order_keeps_block_order_within_a_slab_and_moves_vertices() {
        // Two blocks, each cut into slabs 0 and 1: block order within a slab must survive.
        let mut l = list(&[(0, 0, 2), (0, 2, 3), (1, 5, 1), (1, 6, 2)], &[0, 1, 0, 1]);
        let ends = order_by_slab(&mut l, &mut Vec::new());
        assert_eq!(l.draws, vec![(0, 0, 2), (1, 2, 1), (0, 3, 3), (1, 6, 2)]);
        assert_eq!(l.vertices, vec![0, 1, 5, 2, 3, 4, 6, 7]);
        assert_eq!(ends, vec![false, true, false, true]);
    }

    #[test]
    fn draws_merge_only_when_adjacent_in_one_set_without_a_mark() {
        let mut draws = vec![
            (0, 0, 3),
            (0, 3, 3),
            (1, 6, 3),
            (1, 9, 3),
            (1, 12, 3),
            (1, 20, 1),
        ];
        let marks = coalesce_draws(&mut draws, vec![false, true, false, true, false, false]);
        assert_eq!(draws, vec![(0, 0, 6), (1, 6, 6), (1, 12, 3), (1, 20, 1)]);
        assert_eq!(marks, vec![true, true, false, false]);
    }

    #[test]
    fn marks_fall_every_share_of_the_vertices() {
        let draws: Vec<Draw> = (0..64).map(|i| (0, i * 100, 100)).collect();
        let l = list(&draws, &[0; 64]);
        let marks = marks_by_share(&l);
        // 6400 vertices / 16 = 400 a chunk: a mark after every fourth draw.
        assert_eq!(marks.iter().filter(|&&m| m).count(), 16);
        assert!(marks[3] && !marks[2] && marks[7]);
    }

    #[test]
    fn reversal_reverses_draws_and_quads_but_not_vertices_within_a_quad() {
        let mut l = list(&[(0, 0, 4), (1, 4, 2)], &[0, 0]);
        reverse_draws(&mut l, 2);
        assert_eq!(l.draws, vec![(1, 0, 2), (0, 2, 4)]);
        assert_eq!(l.vertices, vec![4, 5, 2, 3, 0, 1]);
    }

    #[test]
    fn waves_grow_while_the_mask_is_clear_and_cover_every_block_once() {
        let mut w = Waves::new(80, true);
        assert_eq!(w.next(None), Some(0..10));
        assert_eq!(w.next(Some(0.5)), Some(10..20));
        assert_eq!(w.next(Some(0.0)), Some(20..40));
        assert_eq!(w.next(Some(0.0)), Some(40..80));
        assert_eq!(w.next(Some(0.0)), None);
        let mut one = Waves::new(5, false);
        assert_eq!((one.next(None), one.next(None)), (Some(0..5), None));
        let mut empty = Waves::new(0, true);
        assert_eq!((empty.next(None), empty.next(None)), (Some(0..0), None));
    }

    #[test]
    fn the_mask_hides_only_boxes_behind_marked_pixels() {
        // A 4×4 target looking down -z; the left half marked opaque (depth 0), the right not.
        let size = [4, 4];
        let mut mask = vec![0u8; 4 * 4 * 2];
        for y in 0..4 {
            for x in 2..4 {
                mask[2 * (y * 4 + x)] = 0xff;
                mask[2 * (y * 4 + x) + 1] = 0xff;
            }
        }
        let view_proj = glam::Mat4::orthographic_rh(-2.0, 2.0, -2.0, 2.0, 0.1, 10.0)
            * glam::Mat4::from_translation(glam::Vec3::new(0.0, 0.0, -5.0));
        let mut table = Vec::new();
        let opaque = OpaqueMask::new(&mask, size, [0, 0, 4, 4], &mut table);
        assert!((opaque.marked_share() - 0.5).abs() < 1e-12);
        // Off the image: hidden. Over unmarked pixels: not hidden.
        let off = opaque.hides(
            DVec3::new(10.0, 10.0, 0.0),
            DVec3::new(11.0, 11.0, 1.0),
            &view_proj,
        );
        assert!(off);
        let right = opaque.hides(
            DVec3::new(0.5, -1.0, 0.0),
            DVec3::new(1.5, 1.0, 1.0),
            &view_proj,
        );
        assert!(!right);
        // A box whose footprint (widened a pixel) stays inside the marked half is hidden.
        let fully_marked = OpaqueMask::new(&[0u8; 32], size, [0, 0, 4, 4], &mut Vec::new()).hides(
            DVec3::new(-0.5, -0.5, 0.0),
            DVec3::new(0.5, 0.5, 1.0),
            &view_proj,
        );
        assert!(fully_marked);
    }

    #[test]
    fn scissors_hold_what_points_cover_and_the_whole_image_behind_the_eye() {
        let view_proj = glam::Mat4::orthographic_rh(-2.0, 2.0, -2.0, 2.0, 0.1, 10.0);
        let s = scissor_around(
            &view_proj,
            [DVec3::new(-1.0, -1.0, -1.0), DVec3::new(1.0, 1.0, -1.0)],
            [8, 8],
        );
        assert_eq!(s, [1, 1, 6, 6]);
        let persp = glam::Mat4::perspective_rh(1.0, 1.0, 0.1, 10.0);
        let behind = scissor_around(&persp, [DVec3::new(0.0, 0.0, 1.0)], [8, 8]);
        assert_eq!(behind, [0, 0, 8, 8]);
    }
}
