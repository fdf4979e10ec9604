//! Adaptive 2^{3N} blocking (paper §4, eq. 9–10): the block grid, per-block levels and their
//! errors, empty space under a TF, the greedy plan under a byte budget, and the crack-free texels
//! each block uploads. Pure CPU (rayon for the per-block work); no Vulkan.
//!
//! **Layout.** Blocks tile the *cells* between voxel centres: block b along an axis covers voxel
//! indices [b·S, b·S + c] with c = min(S, n − 1 − b·S) cells (S = 2^N; the last block is partial).
//! Level m of a block keeps the samples at indices b·S + j·S/2^m, j = 0 ..= ⌈c·2^m/S⌉ (indices past
//! the volume read its last voxel, as clamp-to-edge does), so neighbours share their face samples
//! and all level-m samples lie on one lattice of spacing S/2^m across the volume. Level N is the
//! original. Every voxel is *owned* by exactly one block (the first c samples of each block, and
//! the last voxel by the last block); the shared face is the apron trilinear filtering needs.
//!
//! **No cracks.** A sample on a face, edge or corner shared by blocks at different levels takes
//! the value the coarsest of them gives it: the interpolation, on that block's lattice, of the
//! (recursively constrained) lattice values around it. Two blocks then agree on every point of
//! their shared face, so trilinear sampling is continuous across blocks at any mix of levels.
//!
//! **Errors.** R_m^B (eq. 10) is the sum over the voxels B owns of the squared difference between
//! the original and its trilinear reconstruction from level m (eq. 9), in the data's units.
//!
//! **Plan.** All non-empty blocks start at level N; while the bytes exceed the budget, the block
//! whose next level down adds the least error per byte saved is lowered (ties by block index, so
//! the plan is the same on every machine); blocks with ΔR = 0 go first, losslessly.

use crate::transfer::TransferFunction;
use crate::volume::Volume;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// The smallest and largest block side exponent N (blocks of 8 to 128 voxels).
pub const MIN_LOG2: u32 = 3;
pub const MAX_LOG2: u32 = 7;

/// The block grid over a volume.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockGrid {
    dims: [usize; 3],
    log2: u32,
    counts: [usize; 3],
}

/// One block's place: its index in each axis.
pub type BlockIndex = [usize; 3];

impl BlockGrid {
    /// Blocks of side 2^log2 over `dims`. A volume thinner than two voxels along an axis has one
    /// block of zero cells there.
    pub fn new(dims: [usize; 3], log2: u32) -> BlockGrid {
        let side = 1usize << log2;
        let counts = dims.map(|n| (n.saturating_sub(1)).div_ceil(side).max(1));
        BlockGrid { dims, log2, counts }
    }

    /// The grid of a single block holding the whole volume at full resolution (no blocking).
    pub fn single(dims: [usize; 3]) -> BlockGrid {
        let cells = dims
            .iter()
            .map(|n| n.saturating_sub(1))
            .max()
            .unwrap_or(1)
            .max(1);
        let log2 = usize::BITS - (cells - 1).leading_zeros();
        BlockGrid {
            dims,
            log2,
            counts: [1, 1, 1],
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn log2(&self) -> u32 {
        self.log2
    }
    pub fn side(&self) -> usize {
        1 << self.log2
    }
    pub fn counts(&self) -> [usize; 3] {
        self.counts
    }
    pub fn len(&self) -> usize {
        self.counts.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn index(&self, id: usize) -> BlockIndex {
        let [cx, cy, _] = self.counts;
        [id % cx, (id / cx) % cy, id / (cx * cy)]
    }
    pub fn id(&self, b: BlockIndex) -> usize {
        b[0] + self.counts[0] * (b[1] + self.counts[1] * b[2])
    }

    /// The first voxel index of block `b` on each axis.
    pub fn origin(&self, b: BlockIndex) -> [usize; 3] {
        b.map(|i| i << self.log2)
    }

    /// Cells of block `b` on each axis (S, or fewer for the last block).
    pub fn cells(&self, b: BlockIndex) -> [usize; 3] {
        std::array::from_fn(|a| {
            let o = b[a] << self.log2;
            (self.dims[a].saturating_sub(1) - o.min(self.dims[a].saturating_sub(1)))
                .min(self.side())
        })
    }

    /// The distance between level-`level` samples, in voxels.
    pub fn step(&self, level: u32) -> usize {
        1 << (self.log2 - level)
    }

    /// Samples of block `b` at `level` on each axis.
    pub fn extent(&self, b: BlockIndex, level: u32) -> [usize; 3] {
        let step = self.step(level);
        self.cells(b).map(|c| c.div_ceil(step) + 1)
    }

    /// The voxel range block `b` owns on each axis (half-open).
    pub fn owned(&self, b: BlockIndex) -> [std::ops::Range<usize>; 3] {
        std::array::from_fn(|a| {
            let o = b[a] << self.log2;
            let end = if b[a] + 1 == self.counts[a] {
                self.dims[a]
            } else {
                o + self.side()
            };
            o..end.min(self.dims[a])
        })
    }

    /// The block that owns voxel `v`.
    pub fn owner(&self, v: [usize; 3]) -> BlockIndex {
        std::array::from_fn(|a| (v[a] >> self.log2).min(self.counts[a] - 1))
    }

    /// Blocks whose closed sample range contains lattice point `p` on every axis: one to eight.
    fn containing(&self, p: [usize; 3], mut visit: impl FnMut(BlockIndex)) {
        let per_axis: [[Option<usize>; 2]; 3] = std::array::from_fn(|a| {
            let own = (p[a] >> self.log2).min(self.counts[a] - 1);
            let below =
                (p[a] % self.side() == 0 && p[a] > 0 && own == p[a] >> self.log2).then(|| own - 1);
            [Some(own), below]
        });
        for x in per_axis[0].iter().flatten() {
            for y in per_axis[1].iter().flatten() {
                for z in per_axis[2].iter().flatten() {
                    visit([*x, *y, *z]);
                }
            }
        }
    }
}

/// Per-block min and max of the data over the block's closed sample range: every value its
/// images can hold, at any level, lies in this interval.
pub fn block_ranges(volume: &Volume, grid: &BlockGrid) -> Vec<(f32, f32)> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| {
            let b = grid.index(id);
            let (o, c) = (grid.origin(b), grid.cells(b));
            value_range(volume, o, std::array::from_fn(|a| o[a] + c[a]))
        })
        .collect()
}

/// Min and max of the voxels from `from` to `to`, both inclusive.
fn value_range(volume: &Volume, from: [usize; 3], to: [usize; 3]) -> (f32, f32) {
    let data = volume.data();
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for k in from[2]..=to[2] {
        for j in from[1]..=to[1] {
            for i in from[0]..=to[0] {
                let v = data.get(volume.index(i, j, k));
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    (lo, hi)
}

/// Side, in cells, of the sub-boxes whose value ranges bound the part of a block that can be
/// visible: slices are cut against the box of the visible sub-boxes, not the whole block.
pub const OCCUPANCY_CELLS: usize = 4;

/// One block's value ranges per sub-box of `OCCUPANCY_CELLS`³ cells (the last ones smaller),
/// each over its closed sample range, x fastest.
#[derive(Clone, Debug)]
pub struct SubRanges {
    pub counts: [usize; 3],
    pub ranges: Vec<(f32, f32)>,
}

/// `SubRanges` of every block. A sample anywhere in a sub-box interpolates voxels of that
/// sub-box's closed range, so its value lies in the sub-box's interval.
pub fn sub_ranges(volume: &Volume, grid: &BlockGrid) -> Vec<SubRanges> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| {
            let b = grid.index(id);
            let o = grid.origin(b);
            let c = grid.cells(b);
            let counts: [usize; 3] = std::array::from_fn(|a| c[a].div_ceil(OCCUPANCY_CELLS).max(1));
            let span = |a: usize, s: usize| {
                let from = o[a] + s * OCCUPANCY_CELLS;
                (from, (from + OCCUPANCY_CELLS).min(o[a] + c[a]))
            };
            let mut ranges = Vec::with_capacity(counts.iter().product());
            for sz in 0..counts[2] {
                for sy in 0..counts[1] {
                    for sx in 0..counts[0] {
                        let ([x0, x1], [y0, y1], [z0, z1]) = (
                            <[usize; 2]>::from(span(0, sx)),
                            <[usize; 2]>::from(span(1, sy)),
                            <[usize; 2]>::from(span(2, sz)),
                        );
                        ranges.push(value_range(volume, [x0, y0, z0], [x1, y1, z1]));
                    }
                }
            }
            SubRanges { counts, ranges }
        })
        .collect()
}

/// The cells of block `b` (relative to its origin, half-open) of the smallest box holding every
/// sub-box whose values can be visible under `tf`, or `None` if no sample of the block can be.
pub fn occupied_cells(
    grid: &BlockGrid,
    b: BlockIndex,
    sub: &SubRanges,
    tf: &TransferFunction,
    range: (f64, f64),
) -> Option<([usize; 3], [usize; 3])> {
    // One part holding every sub-box: its bounds are the union.
    occupied_parts(grid, b, sub, tf, range, usize::MAX)
        .into_iter()
        .next()
        .map(|(_, from, to)| (from, to))
}

/// The visible parts of block `b` at a finer grain: the block's sub-boxes grouped into parts of
/// `part`³ sub-boxes (`part` ≥ 1), and for each part that the TF can show, its index in the
/// block's part grid and the cell range [from, to) of its visible sub-boxes (block-relative
/// voxel cells, as `occupied_cells`). x fastest.
pub fn occupied_parts(
    grid: &BlockGrid,
    b: BlockIndex,
    sub: &SubRanges,
    tf: &TransferFunction,
    range: (f64, f64),
    part: usize,
) -> Vec<([usize; 3], [usize; 3], [usize; 3])> {
    let part = part.max(1);
    let (lo, hi) = range;
    let to_v = |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    let c = grid.cells(b);
    let parts: [usize; 3] = std::array::from_fn(|a| sub.counts[a].div_ceil(part));
    let mut bounds = vec![([usize::MAX; 3], [0usize; 3]); parts.iter().product()];
    let [nx, ny, _] = sub.counts;
    for (i, &(a, z)) in sub.ranges.iter().enumerate() {
        if tf.max_alpha(to_v(a), to_v(z)) == 0.0 {
            continue;
        }
        let s = [i % nx, i / nx % ny, i / (nx * ny)];
        let p = s.map(|v| v / part);
        let (from, to) = &mut bounds[(p[2] * parts[1] + p[1]) * parts[0] + p[0]];
        for axis in 0..3 {
            from[axis] = from[axis].min(s[axis] * OCCUPANCY_CELLS);
            to[axis] = to[axis].max(((s[axis] + 1) * OCCUPANCY_CELLS).min(c[axis]));
        }
    }
    bounds
        .into_iter()
        .enumerate()
        .filter(|(_, (from, _))| from[0] != usize::MAX)
        .map(|(i, (from, to))| {
            let p = [
                i % parts[0],
                i / parts[0] % parts[1],
                i / (parts[0] * parts[1]),
            ];
            (p, from, to)
        })
        .collect()
}

/// Which blocks are empty under `tf`: every value in the block classifies to zero opacity.
/// `range` maps data values to v ∈ [0, 1] as the scene does.
pub fn empty_blocks(ranges: &[(f32, f32)], tf: &TransferFunction, range: (f64, f64)) -> Vec<bool> {
    let (lo, hi) = range;
    let to_v = |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    ranges
        .iter()
        .map(|&(a, b)| tf.max_alpha(to_v(a), to_v(b)) == 0.0)
        .collect()
}

/// Ordered by error per byte, then by block id, smallest first in a max-heap.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    cost: f64,
    id: usize,
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then(other.id.cmp(&self.id))
    }
}

/// Eq. 10 for every level of every block: `errors[id][m]` = R_m for m = 0 ..= N (R_N = 0).
pub fn level_errors(volume: &Volume, grid: &BlockGrid) -> Vec<Vec<f64>> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| block_level_errors(volume, grid, grid.index(id)))
        .collect()
}

/// The original value at `p`, clamped into the volume.
#[inline]
fn original(volume: &Volume, p: [usize; 3]) -> f32 {
    let d = volume.dims();
    volume
        .data()
        .get(volume.index(p[0].min(d[0] - 1), p[1].min(d[1] - 1), p[2].min(d[2] - 1)))
}

/// R_m for one block, reconstructing its owned voxels separably (z, then y, then x) from the
/// level-m lattice: the same trilinear interpolation as eq. 9, in O(voxels) per level.
fn block_level_errors(volume: &Volume, grid: &BlockGrid, b: BlockIndex) -> Vec<f64> {
    let o = grid.origin(b);
    let owned = grid.owned(b);
    let n = [0, 1, 2].map(|a| owned[a].len());
    let mut errors = vec![0.0; grid.log2() as usize + 1];
    if n.contains(&0) {
        return errors;
    }
    let local = |i: usize, j: usize, k: usize| original(volume, [o[0] + i, o[1] + j, o[2] + k]);
    for level in 0..grid.log2() {
        let step = grid.step(level);
        // Lattice coordinates covering the owned range on each axis.
        let lattice: [usize; 3] = n.map(|len| (len - 1) / step + 2);
        // Pass 1: interpolate along z at lattice (x, y).
        let mut t1 = vec![0.0f32; lattice[0] * lattice[1] * n[2]];
        for jy in 0..lattice[1] {
            for jx in 0..lattice[0] {
                for z in 0..n[2] {
                    let (z0, f) = (z / step, (z % step) as f32 / step as f32);
                    let a = local(jx * step, jy * step, z0 * step);
                    let v = if f > 0.0 {
                        a + (local(jx * step, jy * step, (z0 + 1) * step) - a) * f
                    } else {
                        a
                    };
                    t1[(z * lattice[1] + jy) * lattice[0] + jx] = v;
                }
            }
        }
        // Pass 2: along y at lattice x.
        let mut t2 = vec![0.0f32; lattice[0] * n[1] * n[2]];
        for z in 0..n[2] {
            for y in 0..n[1] {
                let (y0, f) = (y / step, (y % step) as f32 / step as f32);
                for jx in 0..lattice[0] {
                    let a = t1[(z * lattice[1] + y0) * lattice[0] + jx];
                    let v = if f > 0.0 {
                        a + (t1[(z * lattice[1] + y0 + 1) * lattice[0] + jx] - a) * f
                    } else {
                        a
                    };
                    t2[(z * n[1] + y) * lattice[0] + jx] = v;
                }
            }
        }
        // Pass 3: along x, and the squared error against the original.
        let mut sum = 0.0f64;
        for z in 0..n[2] {
            for y in 0..n[1] {
                let row = &t2[(z * n[1] + y) * lattice[0]..];
                for x in 0..n[0] {
                    let (x0, f) = (x / step, (x % step) as f32 / step as f32);
                    let a = row[x0];
                    let v = if f > 0.0 {
                        a + (row[x0 + 1] - a) * f
                    } else {
                        a
                    };
                    let d = (local(x, y, z) - v) as f64;
                    sum += d * d;
                }
            }
        }
        errors[level as usize] = sum;
    }
    errors
}

/// A block's level in a plan; `None` for a block that is empty under the TF (neither resident
/// nor drawn).
pub type Level = Option<u32>;

/// What the plan must leave room for besides the blocks (target, LUT, geometry, staging, …).
#[derive(Clone, Debug, Default)]
pub struct FixedCosts {
    pub items: Vec<(String, u64)>,
}

impl FixedCosts {
    pub fn total(&self) -> u64 {
        self.items.iter().map(|(_, b)| b).sum()
    }
}

/// A plan: each block's level and the bytes everything will hold.
#[derive(Clone, Debug)]
pub struct Plan {
    pub grid: BlockGrid,
    pub levels: Vec<Level>,
    /// Bytes of all block images (as `block_bytes` charges them).
    pub block_bytes: u64,
    pub fixed: FixedCosts,
    /// Σ R over all blocks at their levels (empty blocks count 0: they are transparent anyway).
    pub error: f64,
    /// Blocks per level, index = level; empty blocks are not counted.
    pub per_level: Vec<usize>,
    pub empty: usize,
}

impl Plan {
    /// A plan with no block resident (when 2^{2N} tiles hold the volume instead).
    pub fn nothing(grid: &BlockGrid) -> Plan {
        Plan {
            grid: grid.clone(),
            levels: vec![None; grid.len()],
            block_bytes: 0,
            fixed: FixedCosts::default(),
            error: 0.0,
            per_level: vec![0; grid.log2() as usize + 1],
            empty: grid.len(),
        }
    }

    pub fn total_bytes(&self) -> u64 {
        self.block_bytes + self.fixed.total()
    }
    /// RMS error per voxel over the whole volume, in the data's units.
    pub fn rms_error(&self) -> f64 {
        let voxels: usize = self.grid.dims().iter().product();
        (self.error / voxels as f64).sqrt()
    }
}

/// A budget smaller than the smallest plan; `minimum` is that plan's bytes.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a budget of {budget} bytes cannot hold the coarsest plan, which needs {minimum} bytes")]
pub struct PlanTooLarge {
    pub budget: u64,
    pub minimum: u64,
}

/// The greedy of the plan over any units (3D blocks, or the 2D tiles of 2^{2N} blocking): every
/// non-empty unit starts at level `top`; while the bytes plus `fixed` exceed `budget`, the unit
/// whose next level down adds the least error per byte saved is lowered (ties by id); ΔR = 0
/// reductions are always taken. Returns the levels and the units' bytes.
pub fn plan_units(
    count: usize,
    top: u32,
    errors: &[Vec<f64>],
    empty: &[bool],
    budget: u64,
    fixed: u64,
    unit_bytes: &(dyn Fn(usize, u32) -> u64 + Sync),
) -> Result<(Vec<Level>, u64), PlanTooLarge> {
    let mut levels: Vec<Level> = empty.iter().map(|&e| (!e).then_some(top)).collect();
    let mut bytes: u64 = (0..count)
        .into_par_iter()
        .filter(|&id| !empty[id])
        .map(|id| unit_bytes(id, top))
        .sum();
    let cost_of = |id: usize, level: u32| -> Option<Candidate> {
        if level == 0 {
            return None;
        }
        let saved = unit_bytes(id, level).saturating_sub(unit_bytes(id, level - 1));
        let added = (errors[id][level as usize - 1] - errors[id][level as usize]).max(0.0);
        if !added.is_finite() {
            // A level that must not be used (no blocking): never a candidate.
            return None;
        }
        let cost = if added == 0.0 {
            0.0
        } else if saved == 0 {
            f64::INFINITY
        } else {
            added / saved as f64
        };
        Some(Candidate { cost, id })
    };
    let mut heap: BinaryHeap<Candidate> = (0..count)
        .filter(|&id| !empty[id])
        .filter_map(|id| cost_of(id, top))
        .collect();
    // Lossless reductions are always taken: they cost nothing and free memory for later.
    while let Some(candidate) = heap.peek().copied() {
        if candidate.cost > 0.0 && bytes + fixed <= budget {
            break;
        }
        heap.pop();
        let level = levels[candidate.id].expect("only resident units are candidates");
        bytes = bytes - unit_bytes(candidate.id, level) + unit_bytes(candidate.id, level - 1);
        levels[candidate.id] = Some(level - 1);
        if let Some(next) = cost_of(candidate.id, level - 1) {
            heap.push(next);
        }
    }
    if bytes + fixed > budget {
        return Err(PlanTooLarge {
            budget,
            minimum: bytes + fixed,
        });
    }
    Ok((levels, bytes))
}

/// Plans levels for the non-empty blocks under `budget`. `block_bytes(b, level)` is what the
/// device charges for block `b` at `level` (all its images).
pub fn plan(
    grid: &BlockGrid,
    errors: &[Vec<f64>],
    empty: &[bool],
    budget: u64,
    fixed: FixedCosts,
    block_bytes: &(dyn Fn(BlockIndex, u32) -> u64 + Sync),
) -> Result<Plan, PlanTooLarge> {
    let top = grid.log2();
    let unit_bytes = |id: usize, level: u32| block_bytes(grid.index(id), level);
    let (levels, bytes) = plan_units(
        grid.len(),
        top,
        errors,
        empty,
        budget,
        fixed.total(),
        &unit_bytes,
    )?;
    let fixed_total = fixed.total();
    if bytes + fixed_total > budget {
        return Err(PlanTooLarge {
            budget,
            minimum: bytes + fixed_total,
        });
    }
    let mut per_level = vec![0usize; top as usize + 1];
    let mut error = 0.0;
    for (id, level) in levels.iter().enumerate() {
        if let Some(l) = level {
            per_level[*l as usize] += 1;
            error += errors[id][*l as usize];
        }
    }
    Ok(Plan {
        grid: grid.clone(),
        empty: empty.iter().filter(|&&e| e).count(),
        levels,
        block_bytes: bytes,
        fixed,
        error,
        per_level,
    })
}

/// Texel `j` of block `b` at its planned level, in the data's units: the original sample, or on
/// a shared face, edge or corner the value its coarsest resident neighbour gives it.
pub fn texel(volume: &Volume, plan: &Plan, b: BlockIndex, j: [usize; 3]) -> f32 {
    texel_of(plan, b, j, &|p| [original(volume, p) as f64, 0.0, 0.0, 0.0])[0] as f32
}

/// Gradient texel `j` of block `b` (see `gradient::encode`), made from the full-resolution
/// gradients at the block's lattice and constrained on shared faces like the scalar texels, so
/// that shading is continuous across blocks too.
pub fn gradient_texel(
    volume: &Volume,
    plan: &Plan,
    b: BlockIndex,
    j: [usize; 3],
    range: (f64, f64),
) -> [f64; 4] {
    texel_of(plan, b, j, &|p| crate::gradient::encode(volume, p, range))
}

/// Texel `j` of block `b` of the field `value` (given at lattice points, clamped into the volume).
fn texel_of(
    plan: &Plan,
    b: BlockIndex,
    j: [usize; 3],
    value: &dyn Fn([usize; 3]) -> [f64; 4],
) -> [f64; 4] {
    let grid = &plan.grid;
    let level = plan.levels[grid.id(b)].expect("resident block");
    let step = grid.step(level);
    let o = grid.origin(b);
    let p = [o[0] + j[0] * step, o[1] + j[1] * step, o[2] + j[2] * step];
    let cells = grid.cells(b);
    let on_boundary = (0..3).any(|a| p[a] == o[a] || p[a] >= o[a] + cells[a]);
    if on_boundary && grid.len() > 1 {
        constrained(plan, p, value)
    } else {
        value(p)
    }
}

/// All texels of block `b` at its planned level, x fastest.
pub fn block_texels(volume: &Volume, plan: &Plan, b: BlockIndex) -> Vec<f32> {
    let level = plan.levels[plan.grid.id(b)].expect("resident block");
    let e = plan.grid.extent(b, level);
    let mut out = Vec::with_capacity(e.iter().product());
    for z in 0..e[2] {
        for y in 0..e[1] {
            for x in 0..e[0] {
                out.push(texel(volume, plan, b, [x, y, z]));
            }
        }
    }
    out
}

/// What a block's texels depend on: its level and its 26 neighbours' levels. Two plans that give
/// a block the same signature give it the same texels, so it need not be uploaded again.
pub fn signature(plan: &Plan, b: BlockIndex) -> Vec<Level> {
    let counts = plan.grid.counts();
    let mut out = Vec::with_capacity(27);
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let n = [b[0] as i64 + dx, b[1] as i64 + dy, b[2] as i64 + dz];
                let inside = (0..3).all(|a| n[a] >= 0 && n[a] < counts[a] as i64);
                out.push(if inside {
                    plan.levels[plan.grid.id(n.map(|x| x as usize))]
                } else {
                    None
                });
            }
        }
    }
    out
}

/// V(p): the value every block containing lattice point `p` agrees on.
fn constrained(plan: &Plan, p: [usize; 3], value: &dyn Fn([usize; 3]) -> [f64; 4]) -> [f64; 4] {
    let grid = &plan.grid;
    let mut coarsest = u32::MAX;
    grid.containing(p, |b| {
        if let Some(level) = plan.levels[grid.id(b)] {
            coarsest = coarsest.min(level);
        }
    });
    if coarsest == u32::MAX {
        return value(p);
    }
    let step = grid.step(coarsest);
    if p.iter().all(|c| c % step == 0) {
        return value(p);
    }
    // Interpolate on the coarsest block's lattice from its (constrained) corner values.
    let base = p.map(|c| c / step * step);
    let frac = [0, 1, 2].map(|a| (p[a] - base[a]) as f64 / step as f64);
    let mut out = [0.0; 4];
    for corner in 0..8 {
        let mut q = base;
        let mut weight = 1.0;
        for a in 0..3 {
            let up = corner >> a & 1 == 1;
            if frac[a] == 0.0 {
                if up {
                    weight = 0.0;
                }
                continue;
            }
            if up {
                q[a] += step;
                weight *= frac[a];
            } else {
                weight *= 1.0 - frac[a];
            }
        }
        if weight > 0.0 {
            let v = constrained(plan, q, value);
            for c in 0..4 {
                out[c] += weight * v[c];
            }
        }
    }
    out
}

/// Bytes of one z-stack of 2D slices under lossless 2^{2N} blocking (the paper's option for
/// object-aligned mode): every block's every z-slice (a 2D tile of its closed range) is lowered
/// on its own to the coarsest 2D level whose bilinear reconstruction of the tile is exact.
pub fn lossless_2n_bytes(volume: &Volume, grid: &BlockGrid) -> u64 {
    let bpv = volume.data().bytes_per_voxel() as u64;
    (0..grid.len())
        .into_par_iter()
        .map(|id| {
            let b = grid.index(id);
            let o = grid.origin(b);
            let c = grid.cells(b);
            let mut bytes = 0u64;
            for k in o[2]..=o[2] + c[2] {
                let level = (0..=grid.log2())
                    .find(|&m| tile_exact(volume, grid, o, c, k, m))
                    .unwrap_or(grid.log2());
                let step = grid.step(level);
                bytes += ((c[0].div_ceil(step) + 1) * (c[1].div_ceil(step) + 1)) as u64 * bpv;
            }
            bytes
        })
        .sum()
}

/// Whether the bilinear reconstruction of the xy tile at z = `k` from its level-`m` lattice
/// reproduces every voxel of the tile.
fn tile_exact(
    volume: &Volume,
    grid: &BlockGrid,
    o: [usize; 3],
    c: [usize; 3],
    k: usize,
    m: u32,
) -> bool {
    let step = grid.step(m);
    let at = |i: usize, j: usize| original(volume, [i, j, k]);
    for j in o[1]..=o[1] + c[1] {
        for i in o[0]..=o[0] + c[0] {
            let (li, lj) = (i - o[0], j - o[1]);
            let (i0, j0) = (o[0] + li / step * step, o[1] + lj / step * step);
            let (ti, tj) = (
                (li % step) as f32 / step as f32,
                (lj % step) as f32 / step as f32,
            );
            let v = (1.0 - ti) * (1.0 - tj) * at(i0, j0)
                + ti * (1.0 - tj) * at(i0 + step, j0)
                + (1.0 - ti) * tj * at(i0, j0 + step)
                + ti * tj * at(i0 + step, j0 + step);
            if (v - at(i, j)).abs() > 1e-3 * (1.0 + v.abs()) {
                return false;
            }
        }
    }
    true
}

/// 2^{2N} blocking of one object-aligned stack (paper §4, the 2D option): the stack perpendicular
/// to `axis` is a set of 2D slices, one per voxel index along it; each slice is cut into tiles of
/// S cells by the in-plane grid `plane` (a 2D grid over the other two axes, in cyclic order, as
/// the stacks are laid out), and every tile — one (column, layer) — has a level of its own.
#[derive(Clone, Debug)]
pub struct TileSet {
    pub axis: usize,
    /// The in-plane grid: dims (n_u, n_v, 1) with u = axis + 1, v = axis + 2 (mod 3).
    pub plane: BlockGrid,
    pub layers: usize,
}

impl TileSet {
    pub fn new(dims: [usize; 3], log2: u32, axis: usize) -> TileSet {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        TileSet {
            axis,
            plane: BlockGrid::new([dims[u], dims[v], 1], log2),
            layers: dims[axis],
        }
    }
    pub fn len(&self) -> usize {
        self.plane.len() * self.layers
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Tile id of `column` (an id in `plane`) at `layer`.
    pub fn id(&self, column: usize, layer: usize) -> usize {
        layer * self.plane.len() + column
    }
    /// The volume index of in-plane point (pu, pv) at `layer`.
    fn voxel(&self, pu: usize, pv: usize, layer: usize) -> [usize; 3] {
        let mut p = [0usize; 3];
        p[self.axis] = layer;
        p[(self.axis + 1) % 3] = pu;
        p[(self.axis + 2) % 3] = pv;
        p
    }
    /// Texels of `column` at `level`: (width, height).
    pub fn extent(&self, column: usize, level: u32) -> [usize; 2] {
        let e = self.plane.extent(self.plane.index(column), level);
        [e[0], e[1]]
    }
}

/// R_m of every tile (the 2D analog of eq. 10: the squared error of the bilinear
/// reconstruction from level m over the tile's closed range in its slice), `[tile][level]`.
pub fn tile_errors(volume: &Volume, tiles: &TileSet) -> Vec<Vec<f64>> {
    let top = tiles.plane.log2();
    (0..tiles.len())
        .into_par_iter()
        .map(|id| {
            let (column, layer) = (id % tiles.plane.len(), id / tiles.plane.len());
            let b = tiles.plane.index(column);
            let o = tiles.plane.origin(b);
            let c = tiles.plane.cells(b);
            let at = |pu: usize, pv: usize| original(volume, tiles.voxel(pu, pv, layer)) as f64;
            (0..=top)
                .map(|m| {
                    let step = tiles.plane.step(m);
                    let mut sum = 0.0;
                    for pv in o[1]..=o[1] + c[1] {
                        for pu in o[0]..=o[0] + c[0] {
                            let (lu, lv) = (pu - o[0], pv - o[1]);
                            let (u0, v0) = (o[0] + lu / step * step, o[1] + lv / step * step);
                            let (tu, tv) = (
                                (lu % step) as f64 / step as f64,
                                (lv % step) as f64 / step as f64,
                            );
                            let r = (1.0 - tu) * (1.0 - tv) * at(u0, v0)
                                + tu * (1.0 - tv) * at(u0 + step, v0)
                                + (1.0 - tu) * tv * at(u0, v0 + step)
                                + tu * tv * at(u0 + step, v0 + step);
                            let d = at(pu, pv) - r;
                            sum += d * d;
                        }
                    }
                    sum
                })
                .collect()
        })
        .collect()
}

/// Per tile the min and max over its closed in-plane range on its own layer and both
/// neighbouring layers: a tile empty by this range makes both slabs it bounds transparent.
pub fn tile_ranges(volume: &Volume, tiles: &TileSet) -> Vec<(f32, f32)> {
    (0..tiles.len())
        .into_par_iter()
        .map(|id| {
            let (column, layer) = (id % tiles.plane.len(), id / tiles.plane.len());
            let b = tiles.plane.index(column);
            let o = tiles.plane.origin(b);
            let c = tiles.plane.cells(b);
            let mut lo = f32::INFINITY;
            let mut hi = f32::NEG_INFINITY;
            for x in layer.saturating_sub(1)..=(layer + 1).min(tiles.layers - 1) {
                for pv in o[1]..=o[1] + c[1] {
                    for pu in o[0]..=o[0] + c[0] {
                        let v = original(volume, tiles.voxel(pu, pv, x));
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
            }
            (lo, hi)
        })
        .collect()
}

/// The levels of one slice's tiles as a 2D plan, for the shared-edge constraints.
pub fn slice_plan(tiles: &TileSet, levels: &[Level], layer: usize) -> Plan {
    let columns = tiles.plane.len();
    Plan {
        grid: tiles.plane.clone(),
        levels: (0..columns).map(|c| levels[tiles.id(c, layer)]).collect(),
        block_bytes: 0,
        fixed: FixedCosts::default(),
        error: 0.0,
        per_level: Vec::new(),
        empty: 0,
    }
}

/// Texel (ju, jv) of tile (`column`, `layer`) at its level in `slice` (from `slice_plan`): the
/// original sample, or on an edge or corner shared with a coarser tile of the same slice, the
/// value the coarsest of them interpolates there.
pub fn tile_texel(
    volume: &Volume,
    tiles: &TileSet,
    slice: &Plan,
    column: usize,
    layer: usize,
    j: [usize; 2],
) -> f32 {
    let value = |p: [usize; 3]| {
        [
            original(volume, tiles.voxel(p[0], p[1], layer)) as f64,
            0.0,
            0.0,
            0.0,
        ]
    };
    texel_of(slice, tiles.plane.index(column), [j[0], j[1], 0], &value)[0] as f32
}

/// A visibility order of `ids` for an eye at voxel-index position `eye`: farthest first.
/// For a rectilinear grid, a block can only occlude blocks whose index is farther from the eye's
/// block on every axis, so decreasing Manhattan distance of block indices is back to front.
pub fn back_to_front(grid: &BlockGrid, ids: &mut [usize], eye: [f64; 3]) {
    let side = grid.side() as f64;
    let eye_block: [i64; 3] = std::array::from_fn(|a| {
        let cell = (eye[a] / side).floor();
        cell.clamp(-1.0, grid.counts()[a] as f64) as i64
    });
    let distance = |id: usize| -> i64 {
        let b = grid.index(id);
        (0..3).map(|a| (b[a] as i64 - eye_block[a]).abs()).sum()
    };
    ids.sort_by(|&x, &y| distance(y).cmp(&distance(x)).then(x.cmp(&y)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{ScalarType, VoxelData};
    use proptest::prelude::*;

    fn volume_from(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> f32) -> Volume {
        let mut data = Vec::with_capacity(dims.iter().product());
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    data.push(f(i, j, k));
                }
            }
        }
        Volume::new(
            "test",
            dims,
            [1.0; 3],
            VoxelData::F32(data),
            ScalarType::F32,
        )
        .unwrap()
    }

    #[test]
    fn occupied_cells_bound_the_visible_voxels_at_sub_box_granularity() {
        // One bright voxel at (13, 6, 20) in a 32³ block of zeros: only the sub-boxes whose closed
        // range holds it are visible.
        let volume = volume_from([33, 33, 33], |i, j, k| {
            if (i, j, k) == (13, 6, 20) {
                1.0
            } else {
                0.0
            }
        });
        let grid = BlockGrid::new(volume.dims(), 5);
        let sub = sub_ranges(&volume, &grid);
        assert_eq!(sub[0].counts, [8, 8, 8]);
        let tf = TransferFunction::preset("ramp").unwrap();
        let b = grid.index(0);
        let (from, to) = occupied_cells(&grid, b, &sub[0], &tf, (0.0, 1.0)).unwrap();
        // x = 13 lies inside sub-box 3 (cells 12..16); y = 6 in sub-box 1; z = 20 is on the
        // face between sub-boxes 4 and 5, which both hold it.
        assert_eq!((from, to), ([12, 4, 16], [16, 8, 24]));
        // A TF that hides the bright value leaves nothing visible.
        let dark =
            TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 1.0, 0.0]])
                .unwrap();
        assert_eq!(occupied_cells(&grid, b, &sub[0], &dark, (0.0, 1.0)), None);
    }

    /// Eq. 9–10 evaluated literally: every owned voxel reconstructed by the 8-corner formula.
    fn direct_error(volume: &Volume, grid: &BlockGrid, b: BlockIndex, level: u32) -> f64 {
        let step = grid.step(level) as f64;
        let o = grid.origin(b);
        let owned = grid.owned(b);
        let mut sum = 0.0;
        for k in owned[2].clone() {
            for j in owned[1].clone() {
                for i in owned[0].clone() {
                    let local = [i - o[0], j - o[1], k - o[2]].map(|x| x as f64 / step);
                    let base = local.map(f64::floor);
                    let t = [0, 1, 2].map(|a| local[a] - base[a]);
                    let mut v = 0.0;
                    for corner in 0..8 {
                        let mut w = 1.0;
                        let mut p = [0usize; 3];
                        for a in 0..3 {
                            let up = corner >> a & 1;
                            w *= if up == 1 { t[a] } else { 1.0 - t[a] };
                            p[a] = o[a] + ((base[a] as usize + up) as f64 * step) as usize;
                        }
                        v += w * original(volume, p) as f64;
                    }
                    let d = original(volume, [i, j, k]) as f64 - v;
                    sum += d * d;
                }
            }
        }
        sum
    }

    #[test]
    fn errors_match_a_direct_evaluation_of_eq_9_and_10() {
        let v = volume_from([21, 17, 13], |i, j, k| {
            ((i * 7 + j * 3) % 11) as f32 + (k as f32 * 0.3).sin() * 5.0
        });
        let grid = BlockGrid::new(v.dims(), 3);
        let errors = level_errors(&v, &grid);
        for id in 0..grid.len() {
            let b = grid.index(id);
            for level in 0..=3 {
                let direct = direct_error(&v, &grid, b, level);
                let fast = errors[id][level as usize];
                assert!(
                    (direct - fast).abs() <= 1e-3 * direct.max(1.0),
                    "block {b:?} level {level}: {fast} vs {direct}"
                );
            }
            assert_eq!(errors[id][3], 0.0);
        }
    }

    #[test]
    fn linear_fields_reduce_losslessly() {
        let v = volume_from([33, 33, 33], |i, j, k| {
            i as f32 * 2.0 + j as f32 - k as f32 * 0.5
        });
        let grid = BlockGrid::new(v.dims(), 4);
        for e in level_errors(&v, &grid) {
            assert!(e.iter().all(|&r| r < 1e-6), "{e:?}");
        }
    }

    #[test]
    fn plan_lowers_the_cheapest_blocks_and_reports_the_minimum() {
        let v = volume_from([33, 17, 17], |i, _, _| {
            if i <= 16 {
                3.0
            } else {
                ((i * 13) % 7) as f32
            }
        });
        let grid = BlockGrid::new(v.dims(), 4);
        let errors = level_errors(&v, &grid);
        let empty = vec![false; grid.len()];
        let bytes = |b: BlockIndex, l: u32| grid.extent(b, l).iter().product::<usize>() as u64;
        let full: u64 = (0..grid.len()).map(|id| bytes(grid.index(id), 4)).sum();
        let p = plan(&grid, &errors, &empty, full, FixedCosts::default(), &bytes).unwrap();
        // The constant half goes all the way down for free; the noisy half stays at full resolution.
        assert_eq!(p.levels[grid.id([0, 0, 0])], Some(0));
        assert_eq!(p.levels[grid.id([1, 0, 0])], Some(4));
        assert_eq!(p.error, 0.0);
        let err = plan(&grid, &errors, &empty, 10, FixedCosts::default(), &bytes).unwrap_err();
        assert_eq!(
            err.minimum,
            (0..grid.len())
                .map(|id| bytes(grid.index(id), 0))
                .sum::<u64>()
        );
        let squeezed = plan(
            &grid,
            &errors,
            &empty,
            full / 2,
            FixedCosts::default(),
            &bytes,
        )
        .unwrap();
        assert!(squeezed.total_bytes() <= full / 2);
        assert!(squeezed.error > 0.0);
    }

    #[test]
    fn shared_faces_agree_between_levels() {
        let v = volume_from([17, 9, 9], |i, j, k| {
            ((i * 31 + j * 17 + k * 7) % 23) as f32
        });
        let grid = BlockGrid::new(v.dims(), 3);
        let plan = Plan {
            grid: grid.clone(),
            levels: vec![Some(3), Some(1)],
            block_bytes: 0,
            fixed: FixedCosts::default(),
            error: 0.0,
            per_level: vec![],
            empty: 0,
        };
        let fine = block_texels(&v, &plan, [0, 0, 0]);
        let coarse = block_texels(&v, &plan, [1, 0, 0]);
        let fe = grid.extent([0, 0, 0], 3);
        let ce = grid.extent([1, 0, 0], 1);
        // The fine block's x = 8 face must be the bilinear interpolation of the coarse block's x = 0 face.
        for k in 0..9 {
            for j in 0..9 {
                let f = fine[(k * fe[1] + j) * fe[0] + 8];
                let (cj, ck) = (j as f32 / 4.0, k as f32 / 4.0);
                let (j0, k0) = (cj.floor() as usize, ck.floor() as usize);
                let (tj, tk) = (cj - j0 as f32, ck - k0 as f32);
                let at = |j: usize, k: usize| coarse[(k.min(2) * ce[1] + j.min(2)) * ce[0]];
                let c = (1.0 - tj) * (1.0 - tk) * at(j0, k0)
                    + tj * (1.0 - tk) * at(j0 + 1, k0)
                    + (1.0 - tj) * tk * at(j0, k0 + 1)
                    + tj * tk * at(j0 + 1, k0 + 1);
                assert!((f - c).abs() < 1e-4, "face sample ({j}, {k}): {f} vs {c}");
            }
        }
    }

    #[test]
    fn back_to_front_puts_the_eyes_block_last() {
        let grid = BlockGrid::new([65, 65, 65], 4);
        let mut ids: Vec<usize> = (0..grid.len()).collect();
        back_to_front(&grid, &mut ids, [-10.0, 40.0, 40.0]);
        let last = grid.index(*ids.last().unwrap());
        assert_eq!(last, [0, 2, 2]);
        assert_eq!(grid.index(ids[0])[0], 3);
    }

    proptest! {
        #[test]
        fn every_voxel_has_exactly_one_owner(nx in 1usize..70, ny in 1usize..40, nz in 1usize..40, log2 in 3u32..6) {
            let grid = BlockGrid::new([nx, ny, nz], log2);
            let mut owners = vec![0u8; nx * ny * nz];
            for id in 0..grid.len() {
                let r = grid.owned(grid.index(id));
                for k in r[2].clone() { for j in r[1].clone() { for i in r[0].clone() {
                    owners[i + nx * (j + ny * k)] += 1;
                    prop_assert_eq!(grid.owner([i, j, k]), grid.index(id));
                }}}
            }
            prop_assert!(owners.iter().all(|&c| c == 1));
            // Each block's samples at every level cover its owned range.
            for id in 0..grid.len() {
                let b = grid.index(id);
                for level in 0..=log2 {
                    let e = grid.extent(b, level);
                    for a in 0..3 {
                        prop_assert!((e[a] - 1) * grid.step(level) >= grid.cells(b)[a]);
                    }
                }
            }
        }
    }
}
