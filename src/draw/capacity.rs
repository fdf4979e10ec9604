//! How many vertex slots a frame can need at most, for every view: what the plan charges the
//! vertex buffer for, before anything is drawn.

use super::cutter::{VERTICES_PER_QUAD, VERTICES_PER_SLICE};
use super::setup::SLABS_PER_FRAME;
use super::vertices::{MARCH_RECORD_SLOTS, SLOT_BYTES};
use super::DrawLayout;
use crate::blocking::{self, BlockGrid};
use crate::classify::MARCH_PART;
use crate::scene::Mode;
use crate::slicing;

/// The most vertices any view can need for the non-`empty` blocks of `grid`, slices `step`
/// apart.
/// The triangles of a box's six faces, as slice vertices.
pub const BOX_FACE_VERTICES: u64 = 36;

pub fn vertex_capacity(grid: &BlockGrid, empty: &[bool], layout: &DrawLayout, step: f64) -> u64 {
    // The single pass draws one triangle of no vertex data: the ring keeps one record's room.
    if layout.single_pass() {
        return MARCH_RECORD_SLOTS as u64;
    }
    let (mode, marched) = (layout.mode(), layout.marched());
    let per_piece = match mode {
        _ if marched => MARCH_RECORD_SLOTS as u64,
        Mode::ImageAligned => VERTICES_PER_SLICE,
        Mode::ObjectAligned => VERTICES_PER_QUAD,
    };
    // A marched block: a record per visible part and depth slab (a part spans at most two more
    // slab planes than its share).
    let part_side = blocking::OCCUPANCY_CELLS * MARCH_PART;
    let per_block: Vec<u64> = (0..grid.len())
        .filter(|&id| !empty[id])
        .map(|id| {
            let b = grid.index(id);
            let pieces = match mode {
                _ if marched => {
                    let parts: u64 = grid
                        .cells(b)
                        .iter()
                        .map(|&c| c.div_ceil(part_side).max(1) as u64)
                        .product();
                    parts * (SLABS_PER_FRAME as u64 + 2)
                }
                Mode::ImageAligned => {
                    let (lo, hi) = layout.voxels.block_box(grid, b);
                    ((hi - lo).length() / step).floor() as u64 + 2
                }
                Mode::ObjectAligned => {
                    let c = grid.cells(b);
                    (0..3)
                        .map(|a| c[a] as u64 * slicing::MAX_SUBDIVISION as u64 + 2)
                        .max()
                        .unwrap_or(2)
                }
            };
            // Sliced max and min also draw the visible box's faces.
            let faces = match layout.config.blend.projects() && !marched {
                true => BOX_FACE_VERTICES,
                false => 0,
            };
            pieces * per_piece + faces
        })
        .collect();
    // Enough for every block at once, but no more than the cap (frames that need more are
    // drawn in several passes), and never less than the largest single block.
    let total: u64 = per_block.iter().sum();
    let largest = per_block.iter().copied().max().unwrap_or(per_piece);
    let cap = layout.config.max_geometry_bytes / SLOT_BYTES as u64;
    total.min(cap).max(largest).max(1)
}
