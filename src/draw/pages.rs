//! The single pass's tables as plain data: the page table over the grid's cells (16³ voxels, a
//! marched part's size), the boxes a marched drawing would draw as records (a block's visible
//! parts, or its visible box whole), each resident block's slot in the atlas as a texture map,
//! and the frame's uniform. `render` writes them into buffers; single_body.glsl reads them.

use super::setup::SliceSetup;
use super::DrawLayout;
use crate::blocking::{BlockGrid, OCCUPANCY_CELLS};
use crate::classify::{Classification, MARCH_PART};
use crate::config::Sampling;
use crate::voxel_frame::{TexelFrame, VoxelFrame};
use bytemuck::{Pod, Zeroable};

/// Bytes of one page-table entry, one box and one block entry.
pub const PAGE_BYTES: u64 = 4;
pub const BOX_BYTES: u64 = 32;
pub const BLOCK_ENTRY_BYTES: u64 = 64;

/// The cells the page table covers: cubes of `side` voxel cells (a marched part, or a whole
/// block where blocks are smaller), from voxel centre 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PageCells {
    pub side: usize,
    pub counts: [usize; 3],
}

impl PageCells {
    pub fn new(grid: &BlockGrid) -> PageCells {
        let side = (OCCUPANCY_CELLS * MARCH_PART).min(grid.side());
        let counts = grid
            .dims()
            .map(|n| n.saturating_sub(1).div_ceil(side).max(1));
        PageCells { side, counts }
    }

    pub fn len(&self) -> usize {
        self.counts.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bytes of the three tables at their most: a box per cell, an entry per block. They
    /// are made that large once, so that no change of TF or plan changes what they cost.
    pub fn table_bytes(&self, blocks: usize) -> [u64; 3] {
        let cells = self.len() as u64;
        [
            cells * PAGE_BYTES,
            cells * BOX_BYTES,
            blocks.max(1) as u64 * BLOCK_ENTRY_BYTES,
        ]
    }
}

/// A resident block as the single pass sees it: its id, level and slot's first texel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SlotRef {
    pub id: usize,
    pub level: u32,
    pub origin: [usize; 3],
}

/// The three tables: one entry a cell (0: nothing visible, else 1 + its box), two vec4 a box,
/// four a block (`single_body.glsl`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PageTables {
    pub pages: Vec<u32>,
    pub boxes: Vec<[f32; 4]>,
    pub blocks: Vec<[f32; 4]>,
}

/// What the tables are made from.
pub struct PageSources<'a> {
    pub grid: &'a BlockGrid,
    pub classes: &'a Classification,
    pub voxels: &'a VoxelFrame,
    pub sampling: Sampling,
    /// The atlas's extent in texels.
    pub atlas: [usize; 3],
}

impl PageSources<'_> {
    /// The tables for the blocks `resident`: each block's parts (the boxes its marched records
    /// would have) entered in every cell of the block they reach.
    pub fn tables(&self, resident: &[SlotRef]) -> PageTables {
        let cells = PageCells::new(self.grid);
        let mut t = PageTables {
            pages: vec![0; cells.len()],
            boxes: Vec::new(),
            blocks: Vec::with_capacity(resident.len() * 4),
        };
        for (entry, slot) in resident.iter().enumerate() {
            t.blocks.extend(self.block_entry(slot));
            let b = self.grid.index(slot.id);
            for &(_, lo, hi) in &self.classes.parts[slot.id] {
                let number = t.boxes.len() as u32 / 2 + 1;
                t.boxes
                    .push([lo.x as f32, lo.y as f32, lo.z as f32, entry as f32]);
                t.boxes.push([hi.x as f32, hi.y as f32, hi.z as f32, 0.0]);
                let reach = self.cells_reached(&cells, b, (lo.to_array(), hi.to_array()));
                for z in reach[2].clone() {
                    for y in reach[1].clone() {
                        for x in reach[0].clone() {
                            let at = (z * cells.counts[1] + y) * cells.counts[0] + x;
                            debug_assert_eq!(t.pages[at], 0, "two boxes in cell {x}, {y}, {z}");
                            t.pages[at] = number;
                        }
                    }
                }
            }
        }
        t
    }

    /// The cells of block `b` that the box reaches (inside it, not only touching a face).
    fn cells_reached(
        &self,
        cells: &PageCells,
        b: [usize; 3],
        (lo, hi): ([f64; 3], [f64; 3]),
    ) -> [std::ops::Range<usize>; 3] {
        let o = self.grid.origin(b);
        let c = self.grid.cells(b);
        std::array::from_fn(|a| {
            let side = cells.side as f64;
            // A face on a cell boundary reaches neither cell beyond it; the margin (far below a
            // voxel) keeps rounding from making it reach one.
            let from = ((self.voxels.index(a, lo[a]) + 1e-6) / side)
                .floor()
                .max(0.0) as usize;
            let to = ((self.voxels.index(a, hi[a]) - 1e-6) / side)
                .ceil()
                .max(0.0) as usize;
            let start = o[a] / cells.side;
            let end = (o[a] + c[a].max(1))
                .div_ceil(cells.side)
                .min(cells.counts[a]);
            let from = from.clamp(start, end);
            from..to.clamp(from, end)
        })
    }

    /// Block `slot`'s entry: world to atlas coordinates (w: its plane stride), and its slot's
    /// first and last texel centres, all normalised over the atlas.
    fn block_entry(&self, slot: &SlotRef) -> [[f32; 4]; 4] {
        let b = self.grid.index(slot.id);
        let texels = TexelFrame::of_block(self.grid, b, slot.level);
        let (scale, offset) = texels.world_to_texture(self.voxels);
        let atlas = self.atlas.map(|n| n as f64);
        let e = texels.extent;
        let o = slot.origin.map(|n| n as f64);
        let stride = match self.sampling {
            Sampling::Uniform => 1.0,
            Sampling::PerBlock => texels.step,
        };
        let vec =
            |f: &dyn Fn(usize) -> f64, w: f64| [f(0) as f32, f(1) as f32, f(2) as f32, w as f32];
        [
            vec(&|a| scale[a] * e[a] / atlas[a], stride),
            vec(&|a| (offset[a] * e[a] + o[a]) / atlas[a], 0.0),
            vec(&|a| (o[a] + 0.5) / atlas[a], 0.0),
            vec(&|a| (o[a] + e[a] - 0.5) / atlas[a], 0.0),
        ]
    }
}

/// Mirrors `SinglePassFrame` in single_body.glsl: the frame's rays, planes and the page
/// table's grid.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SinglePassFrame {
    pub ray_right: [f32; 4],
    pub ray_down: [f32; 4],
    /// xyz: the ray at NDC (0, 0); w: the offset of plane 0.
    pub forward: [f32; 4],
    /// x: world distance between planes; y: the opacity a ray stops at (above 1: none); z, w:
    /// the first and last plane of the frame.
    pub march: [f32; 4],
    pub grid_lo: [f32; 4],
    pub cell_size: [f32; 4],
    pub cells: [u32; 4],
    pub volume_lo: [f32; 4],
    pub volume_hi: [f32; 4],
}

impl SinglePassFrame {
    pub fn new(layout: &DrawLayout, setup: &SliceSetup, cells: &PageCells) -> SinglePassFrame {
        let v = &layout.voxels;
        let f = setup.ray_centre;
        let planes = &setup.planes;
        let per_axis = |f: &dyn Fn(usize) -> f64| [f(0) as f32, f(1) as f32, f(2) as f32, 0.0];
        SinglePassFrame {
            ray_right: setup.ray_right,
            ray_down: setup.ray_down,
            forward: [f.x as f32, f.y as f32, f.z as f32, planes.origin as f32],
            march: [
                planes.spacing as f32,
                layout.march_stop.unwrap_or(2.0),
                planes.range.0 as f32,
                planes.range.1 as f32,
            ],
            grid_lo: per_axis(&|a| v.world(a, 0.0)),
            cell_size: per_axis(&|a| cells.side as f64 * v.spacing[a]),
            cells: [
                cells.counts[0] as u32,
                cells.counts[1] as u32,
                cells.counts[2] as u32,
                0,
            ],
            volume_lo: per_axis(&|a| -v.extent[a] / 2.0),
            volume_hi: per_axis(&|a| v.extent[a] / 2.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn each_cell_names_the_one_box_that_reaches_it_and_empty_cells_name_none() {
        // 65³ voxels in 32³ blocks: 2 blocks and 4 cells a side.
        let grid = BlockGrid::new([65; 3], 5);
        let voxels = VoxelFrame::new([65; 3], [1.0; 3]);
        let cells = voxels.cells_box(&grid, [0, 0, 0], [0; 3], [16; 3]);
        let far = voxels.cells_box(&grid, [0, 0, 0], [16; 3], [28, 32, 20]);
        // Block 1 (x = 1) marched whole: a box over its cells x 32..40, y 0..20, z 0..16.
        let whole = voxels.cells_box(&grid, [1, 0, 0], [0; 3], [8, 20, 16]);
        let mut classes = Classification {
            empty: vec![true; grid.len()],
            occupied: vec![None; grid.len()],
            parts: vec![Vec::new(); grid.len()],
            leaps: Vec::new(),
        };
        classes.parts[0] = vec![([0, 0, 0], cells.0, cells.1), ([1, 1, 1], far.0, far.1)];
        classes.parts[1] = vec![([0, 0, 0], whole.0, whole.1)];
        // Block 2 has parts but is not resident: it names no cell.
        classes.parts[2] = vec![([0, 0, 0], DVec3::ZERO, DVec3::ONE)];
        let resident = [
            SlotRef {
                id: 0,
                level: 5,
                origin: [0; 3],
            },
            SlotRef {
                id: 1,
                level: 4,
                origin: [33, 0, 0],
            },
        ];
        let t = PageSources {
            grid: &grid,
            classes: &classes,
            voxels: &voxels,
            sampling: Sampling::PerBlock,
            atlas: [66, 33, 33],
        }
        .tables(&resident);
        let at = |x: usize, y: usize, z: usize| t.pages[(z * 4 + y) * 4 + x];
        assert_eq!(t.pages.len(), 64);
        assert_eq!((at(0, 0, 0), at(1, 1, 1)), (1, 2));
        // The whole box reaches cells x 2, y 0 and 1 (20 voxels), z 0; not z 1.
        assert_eq!((at(2, 0, 0), at(2, 1, 0), at(2, 0, 1)), (3, 3, 0));
        assert_eq!(t.pages.iter().filter(|&&p| p != 0).count(), 4);
        assert_eq!(t.boxes.len(), 6);
        // Block entries: block 1 at level 4 samples every other plane (stride 2), and its
        // slot's texel centres run from texel 33.5 to 33 + 17 - 0.5 along x.
        assert_eq!(t.blocks.len(), 8);
        assert_eq!(t.blocks[4][3], 2.0);
        assert!((t.blocks[6][0] - 33.5 / 66.0).abs() < 1e-6);
        assert!((t.blocks[7][0] - 49.5 / 66.0).abs() < 1e-6);
        // A box's w names its block's entry.
        assert_eq!((t.boxes[0][3], t.boxes[4][3]), (0.0, 1.0));
    }
}
