//! Eq. 9–10's level errors and the greedy plan under a byte budget (block levels, fixed costs, the
//! minimum when nothing fits).

use super::*;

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
pub fn level_errors<V: Voxels + ?Sized>(volume: &V, grid: &BlockGrid) -> Vec<Vec<f64>> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| block_level_errors(volume, grid, grid.index(id)))
        .collect()
}

/// The original value at `p`, clamped into the volume.
#[inline]
pub(super) fn original<V: Voxels + ?Sized>(volume: &V, p: [usize; 3]) -> f32 {
    let d = volume.dims();
    volume.at([p[0].min(d[0] - 1), p[1].min(d[1] - 1), p[2].min(d[2] - 1)])
}

/// R_m for one block, reconstructing its owned voxels separably (z, then y, then x) from the
/// level-m lattice: the same trilinear interpolation as eq. 9, in O(voxels) per level.
pub fn block_level_errors<V: Voxels + ?Sized>(
    volume: &V,
    grid: &BlockGrid,
    b: BlockIndex,
) -> Vec<f64> {
    block_level_errors_with(volume, grid, b, &|_| None)
}

/// Blocks larger than 2^`ERROR_SUM_LOG2` sum the errors of their levels of step 2^`ERROR_SUM_LOG2`
/// or less over their children of that side (in z, y, x order), whose lattices are theirs: the
/// same squared differences, grouped so that `convert` computes a large block's finer levels
/// from the children it has already computed, to the bit.
pub const ERROR_SUM_LOG2: u32 = 5;

/// `block_level_errors`, taking a child's errors (of the grid of side 2^`ERROR_SUM_LOG2`) from
/// `known` where it has them.
pub fn block_level_errors_with<V: Voxels + ?Sized>(
    volume: &V,
    grid: &BlockGrid,
    b: BlockIndex,
    known: &dyn Fn(BlockIndex) -> Option<Vec<f64>>,
) -> Vec<f64> {
    let n = grid.log2();
    if n <= ERROR_SUM_LOG2 {
        return direct_level_errors(volume, grid, b, 0..n);
    }
    let shift = n - ERROR_SUM_LOG2;
    let mut errors = direct_level_errors(volume, grid, b, 0..shift);
    let children = BlockGrid::new(grid.dims(), ERROR_SUM_LOG2);
    let [cx, cy, cz] = children.counts();
    let first = b.map(|i| i << shift);
    let per = 1usize << shift;
    for z in (first[2]..first[2] + per).filter(|&z| z < cz) {
        for y in (first[1]..first[1] + per).filter(|&y| y < cy) {
            for x in (first[0]..first[0] + per).filter(|&x| x < cx) {
                let c = [x, y, z];
                let child = known(c).unwrap_or_else(|| {
                    direct_level_errors(volume, &children, c, 0..ERROR_SUM_LOG2)
                });
                for (m, e) in child.iter().take(ERROR_SUM_LOG2 as usize).enumerate() {
                    errors[shift as usize + m] += e;
                }
            }
        }
    }
    errors
}

/// R_m of block `b` for the levels in `levels` (0 elsewhere).
fn direct_level_errors<V: Voxels + ?Sized>(
    volume: &V,
    grid: &BlockGrid,
    b: BlockIndex,
    levels: std::ops::Range<u32>,
) -> Vec<f64> {
    let o = grid.origin(b);
    let owned = grid.owned(b);
    let n = [0, 1, 2].map(|a| owned[a].len());
    let mut errors = vec![0.0; grid.log2() as usize + 1];
    if n.contains(&0) {
        return errors;
    }
    let local = |i: usize, j: usize, k: usize| original(volume, [o[0] + i, o[1] + j, o[2] + k]);
    for level in levels {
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
