//! Per-frame proxy geometry of resident blocks: the object-aligned quads and image-aligned
//! slices cut against each block's visible part, and the marched blocks' instance records,
//! appended to one draw list with the depth slab of each draw. Knows block ids and levels, not
//! images.

use super::setup::{MarchPlanes, SliceSetup};
use super::vertices::{MarchRecord, SliceVertex, Slot, MARCH_RECORD_SLOTS};
use super::DrawLayout;
use crate::blocking::{self, BlockGrid, BlockIndex};
use crate::classify::{Classification, MARCH_PART};
use crate::config::{Order, Sampling};
use crate::slicing::{self, Slice};
use crate::voxel_frame::{TexelFrame, VoxelFrame};
use glam::DVec3;

/// Vertices per image-aligned slice piece at most: a hexagon is four triangles.
pub const VERTICES_PER_SLICE: u64 = 12;
/// An object-aligned slice is a quad: two triangles.
pub const VERTICES_PER_QUAD: u64 = 6;

/// The renderer's draw list: slots of slice or tile vertices, or marched records of
/// `MARCH_RECORD_SLOTS` slots each.
pub type DrawList = crate::schedule::DrawList<Slot>;

/// A resident block as the cutter sees it: which block, and at which level its texels are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockRef {
    pub id: usize,
    pub level: u32,
}

/// Cuts the geometry of resident blocks for one frame.
pub struct Cutter<'a> {
    pub grid: &'a BlockGrid,
    /// The resident blocks; a draw's set is its index here times `axes` plus the stack.
    pub blocks: &'a [BlockRef],
    pub classes: &'a Classification,
    pub layout: &'a DrawLayout,
    pub setup: &'a SliceSetup,
}

/// Storage the cutter reuses from block to block.
#[derive(Default)]
pub struct CutScratch {
    pub slices: Vec<Slice>,
    /// The drawing order of one block's parts.
    pub part_order: Vec<(i64, usize)>,
}

impl Cutter<'_> {
    /// Appends to `list` the geometry of the blocks `indices` (into `blocks`, in drawing
    /// order): one draw per block and slab that has any. Returns the slice pieces (or marched
    /// planes) and the blocks that had any.
    pub fn cut(
        &self,
        indices: &[usize],
        scratch: &mut CutScratch,
        list: &mut DrawList,
    ) -> (usize, usize) {
        let (mut pieces, mut with_slices) = (0, 0);
        for &index in indices {
            let block = &self.blocks[index];
            // Only the part of the block that can be visible is sliced.
            let Some(occupied) = self.classes.occupied.get(block.id).copied().flatten() else {
                continue;
            };
            let cut = match self.layout.march_stop {
                Some(stop) => self.march_block(index, stop, scratch, list),
                None => self.slice_block(index, occupied, scratch, list),
            };
            pieces += cut;
            with_slices += usize::from(cut > 0);
        }
        (pieces, with_slices)
    }

    fn set(&self, index: usize) -> usize {
        index * self.layout.axes() + self.setup.axis.unwrap_or(0)
    }

    fn texels(&self, block: &BlockRef) -> TexelFrame {
        TexelFrame::of_block(self.grid, self.grid.index(block.id), block.level)
    }

    /// Marched: one instance per visible part and slab, parts in visibility order (a
    /// rectilinear grid, so by Manhattan distance from the eye's part, as
    /// `blocking::back_to_front`). Returns the planes the parts hold.
    fn march_block(
        &self,
        index: usize,
        stop: f32,
        scratch: &mut CutScratch,
        list: &mut DrawList,
    ) -> usize {
        let block = &self.blocks[index];
        let b = self.grid.index(block.id);
        let voxels = &self.layout.voxels;
        let side = (blocking::OCCUPANCY_CELLS * MARCH_PART) as f64;
        let eye = self.setup.eye;
        let eye_part: [i64; 3] = std::array::from_fn(|a| {
            let origin = voxels.world(a, self.grid.origin(b)[a] as f64);
            ((eye[a] - origin) / (side * voxels.spacing[a]))
                .floor()
                .clamp(-1.0, 1e6) as i64
        });
        let distance = |p: &[i64; 3]| -> i64 { (0..3).map(|a| (p[a] - eye_part[a]).abs()).sum() };
        let parts = &self.classes.parts[block.id];
        let order = &mut scratch.part_order;
        order.clear();
        order.extend(
            parts
                .iter()
                .enumerate()
                .map(|(i, (p, _, _))| (distance(p), i)),
        );
        order.sort_unstable();
        if self.layout.order == Order::BackToFront {
            order.reverse();
        }
        let texels = self.texels(block);
        let stride = match self.layout.config.sampling {
            Sampling::Uniform => 1.0,
            Sampling::PerBlock => texels.step,
        };
        let records = MarchRecords {
            texels: &texels,
            voxels,
            setup: self.setup,
            stop,
            stride: stride as u32,
            set: self.set(index),
        };
        order
            .iter()
            .map(|&(_, i)| {
                // Without leaping every cell counts as visible.
                let leap = match self.layout.config.leaping {
                    true => self.classes.leaps[block.id][i],
                    false => u64::MAX,
                };
                records.append((parts[i].1, parts[i].2), leap, list)
            })
            .sum()
    }

    /// Slices: the block's slices (image-aligned planes, or object-aligned quads) cut against
    /// its visible part, one draw per run of slices in the same slab. Returns the pieces.
    fn slice_block(
        &self,
        index: usize,
        occupied: (DVec3, DVec3),
        scratch: &mut CutScratch,
        list: &mut DrawList,
    ) -> usize {
        let setup = self.setup;
        let block = &self.blocks[index];
        let slices = &mut scratch.slices;
        slices.clear();
        match setup.axis {
            None => slicing::image_aligned_in(
                occupied.0,
                occupied.1,
                setup.forward,
                (setup.step, setup.planes.origin),
                setup.near_limit,
                slices,
            ),
            Some(axis) => self.object_slices(self.grid.index(block.id), occupied, axis, slices),
        }
        if self.layout.order == Order::FrontToBack {
            slices.reverse();
        }
        let texels = self.texels(block);
        let eye_depth = setup.forward.dot(setup.eye);
        let slab_of = |s: &Slice| match setup.slab {
            None => 0,
            Some(thickness) => {
                let depth = match setup.axis {
                    None => s.offset - eye_depth,
                    Some(_) => s.offset,
                };
                (depth / thickness).floor() as i64
            }
        };
        let preintegrated = self.layout.preintegrated();
        let mut start = 0;
        while start < slices.len() {
            let slab = slab_of(&slices[start]);
            let mut end = start + 1;
            while end < slices.len() && slab_of(&slices[end]) == slab {
                end += 1;
            }
            let first = list.vertices.len() as u32;
            slicing::triangulate(&slices[start..end], &mut list.vertices, |p, _| {
                let back = preintegrated.then(|| setup.back_point(p));
                block_vertex(p, back, &texels, &self.layout.voxels, setup.axis)
            });
            let count = list.vertices.len() as u32 - first;
            list.push((self.set(index), first, count), slab);
            start = end;
        }
        if self.layout.config.blend.projects() {
            self.box_faces(occupied, &texels, index, list);
        }
        slices.len()
    }

    /// Max and min, sliced: the visible box's six faces as fragments that sample the volume
    /// where a ray enters and leaves it. A ray that grazes the box between two planes meets no
    /// slice, but it meets a face; and a point sampled twice does not change a maximum.
    fn box_faces(
        &self,
        (lo, hi): (DVec3, DVec3),
        texels: &TexelFrame,
        index: usize,
        list: &mut DrawList,
    ) {
        let first = list.vertices.len() as u32;
        let corner = |bits: usize| {
            DVec3::new(
                if bits & 1 == 0 { lo.x } else { hi.x },
                if bits & 2 == 0 { lo.y } else { hi.y },
                if bits & 4 == 0 { lo.z } else { hi.z },
            )
        };
        for axis in 0..3 {
            let (u, v) = (1 << ((axis + 1) % 3), 1 << ((axis + 2) % 3));
            for side in [0, 1 << axis] {
                for bits in [side, side | u, side | u | v, side, side | u | v, side | v] {
                    let p = corner(bits);
                    list.vertices.push(block_vertex(
                        p,
                        None,
                        texels,
                        &self.layout.voxels,
                        self.setup.axis,
                    ));
                }
            }
        }
        let count = list.vertices.len() as u32 - first;
        list.push((self.set(index), first, count), 0);
    }

    /// Object-aligned quads of block `b` perpendicular to `axis`: every global slice position
    /// x = i + j/k (in voxel indices, from the first to the last voxel centre) that the block
    /// owns (half-open, the last block closed) and its visible part (lo, hi) holds, far to
    /// near, each spanning that part.
    fn object_slices(
        &self,
        b: BlockIndex,
        (lo, hi): (DVec3, DVec3),
        axis: usize,
        out: &mut Vec<Slice>,
    ) {
        let (grid, voxels) = (self.grid, &self.layout.voxels);
        let k = self.setup.subdivision;
        let o = grid.origin(b)[axis];
        let c = grid.cells(b)[axis];
        let last = b[axis] + 1 == grid.counts()[axis] || voxels.dims[axis] == 1;
        let (first, end) = (o * k as usize, (o + c) * k as usize + usize::from(last));
        let direction = if self.setup.forward[axis] >= 0.0 {
            1.0
        } else {
            -1.0
        };
        // Positions the block owns outside its visible part would draw nothing.
        let slack = 1e-9 * voxels.spacing[axis];
        for n in first..end {
            let coordinate = voxels.world(axis, n as f64 / k as f64);
            if coordinate < lo[axis] - slack || coordinate > hi[axis] + slack {
                continue;
            }
            let mut quad = slicing::axis_quad(lo, hi, axis, coordinate, 0.0);
            quad.offset = (coordinate - self.setup.eye[axis]) * direction;
            out.push(quad);
        }
        out.sort_by(|a, b| b.offset.total_cmp(&a.offset));
    }
}

/// Writes marched blocks' instance records (`MARCH_RECORD_SLOTS` vertex slots each).
struct MarchRecords<'a> {
    texels: &'a TexelFrame,
    voxels: &'a VoxelFrame,
    setup: &'a SliceSetup,
    stop: f32,
    stride: u32,
    set: usize,
}

impl MarchRecords<'_> {
    /// Appends one record per depth slab that the planes through the visible box `(lo, hi)`
    /// fall in (one without slabs), front to back, each with its draw and slab, and returns how
    /// many planes the box holds.
    fn append(&self, (lo, hi): (DVec3, DVec3), leap: u64, list: &mut DrawList) -> usize {
        // The planes whose offsets lie in [min, max) over the box's corners (what slicing cuts),
        // and one more each way: which box a plane sample belongs to is decided per pixel, where
        // neighbours agree to the bit; this range only has to hold it.
        let MarchPlanes {
            normal: n,
            spacing: step,
            origin,
            range: (lowest, highest),
        } = self.setup.planes;
        let depths = (0..8).map(|i| n.dot(slicing::box_corner(lo, hi, i)) - origin);
        let (t_min, t_max) = depths.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
        let exact = ((t_min / step).ceil() as i64).max(lowest)
            ..=((t_max / step).ceil() as i64 - 1).min(highest);
        if exact.is_empty() {
            return 0;
        }
        let (first, last) = (
            (exact.start() - 1).max(lowest),
            (exact.end() + 1).min(highest),
        );
        let mut from = first;
        while from <= last {
            let slab = self.slab_of(from);
            let mut to = from;
            while to < last && self.slab_of(to + 1) == slab {
                to += 1;
            }
            self.record((lo, hi), leap, (from, to), list);
            from = to + 1;
        }
        (exact.end() - exact.start() + 1) as usize
    }

    fn slab_of(&self, k: i64) -> i64 {
        let p = &self.setup.planes;
        let eye_depth = p.normal.dot(self.setup.eye) - p.origin;
        match self.setup.slab {
            None => 0,
            Some(thickness) => ((k as f64 * p.spacing - eye_depth) / thickness).floor() as i64,
        }
    }

    /// One record: the box and its plane range, the world-to-texture map and stop opacity, the
    /// pixel-ray basis, and the slicing direction with (stacks) the block's layer count.
    fn record(
        &self,
        (lo, hi): (DVec3, DVec3),
        leap: u64,
        (from, to): (i64, i64),
        list: &mut DrawList,
    ) {
        let setup = self.setup;
        let (scale, offset) = self.texels.world_to_texture(self.voxels);
        // Stacks: the block's layers along the axis (stack_coordinate in march_body.glsl).
        let layers = setup.axis.map_or(0, |a| self.texels.extent[a] as u32);
        let at = list.vertices.len() as u32;
        let f = setup.ray_centre;
        let record = MarchRecord {
            box_lo: lo.as_vec3().to_array(),
            first_plane: from as f32,
            box_hi: hi.as_vec3().to_array(),
            last_plane: to as f32,
            tex_scale: scale.map(|s| s as f32),
            stop: self.stop,
            tex_offset: offset.map(|o| o as f32),
            plane_spacing: setup.planes.spacing as f32,
            ray_right: setup.ray_right,
            ray_down: setup.ray_down,
            forward: [f.x as f32, f.y as f32, f.z as f32],
            plane_origin: setup.planes.origin as f32,
            layers,
            stride: self.stride,
            leap: [leap as u32, (leap >> 32) as u32],
            ..MarchRecord::default()
        };
        list.vertices.extend(record.slots());
        list.push(
            (self.set, at, MARCH_RECORD_SLOTS as u32),
            self.slab_of(from),
        );
    }
}

/// A slice vertex at world point `p` of a block: its texture coordinate in the block's image
/// and, for stacks, its fractional layer; pre-integrated, the same for the `back` point (which
/// may lie outside the block: the sampler clamps it to the block's faces).
fn block_vertex(
    p: DVec3,
    back: Option<DVec3>,
    texels: &TexelFrame,
    voxels: &VoxelFrame,
    axis: Option<usize>,
) -> Slot {
    let place = |p: DVec3| {
        let local: [f64; 3] = std::array::from_fn(|a| texels.texel(a, voxels.index(a, p[a])));
        let tex: [f64; 3] = std::array::from_fn(|a| texels.coordinate(a, local[a]));
        (tex.map(|t| t as f32), axis.map_or(0.0, |a| local[a]) as f32)
    };
    let (texture, layer) = place(p);
    let (back_texture, back_layer) = back.map_or(([0.0; 3], 0.0), place);
    SliceVertex {
        position: p.as_vec3().to_array(),
        texture,
        layer,
        back_texture,
        back_layer,
        ..SliceVertex::default()
    }
    .slot()
}
