//! The paper's 2^{2N} option: tiles of 2D slices, their lossless size, errors, ranges, per-slice
//! plans and texels.

use super::plan::original;
use super::*;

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
