//! Value ranges: per block and per occupancy sub-box, what a TF can show of them (empty blocks, the
//! visible cells, the visible parts).

use super::*;

/// Per-block min and max of the data over the block's closed sample range: every value its
/// images can hold, at any level, lies in this interval.
pub fn block_ranges<V: Voxels + ?Sized>(volume: &V, grid: &BlockGrid) -> Vec<(f32, f32)> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| block_range(volume, grid, grid.index(id)))
        .collect()
}

/// One block's `block_ranges` entry.
pub fn block_range<V: Voxels + ?Sized>(volume: &V, grid: &BlockGrid, b: BlockIndex) -> (f32, f32) {
    let (o, c) = (grid.origin(b), grid.cells(b));
    value_range(volume, o, std::array::from_fn(|a| o[a] + c[a]))
}

/// Min and max of the voxels from `from` to `to`, both inclusive.
fn value_range<V: Voxels + ?Sized>(volume: &V, from: [usize; 3], to: [usize; 3]) -> (f32, f32) {
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for k in from[2]..=to[2] {
        for j in from[1]..=to[1] {
            for i in from[0]..=to[0] {
                let v = volume.at([i, j, k]);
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
#[derive(Clone, Debug, PartialEq)]
pub struct SubRanges {
    pub counts: [usize; 3],
    ranges: Packed,
}

/// Sub-box ranges in the narrowest form that holds them exactly: a 2048³ volume has 134 M
/// sub-boxes, 1 GiB as f32 pairs and a quarter of that as the bytes of a u8 scan.
#[derive(Clone, Debug, PartialEq)]
enum Packed {
    U8(Vec<[u8; 2]>),
    U16(Vec<[u16; 2]>),
    I16(Vec<[i16; 2]>),
    F32(Vec<(f32, f32)>),
}

impl SubRanges {
    /// Packs `ranges` (one per sub-box, `counts` of them a side).
    pub fn new(counts: [usize; 3], ranges: Vec<(f32, f32)>) -> SubRanges {
        fn pack<T: Copy>(
            ranges: &[(f32, f32)],
            to: impl Fn(f32) -> Option<T>,
        ) -> Option<Vec<[T; 2]>> {
            ranges
                .iter()
                .map(|&(a, b)| Some([to(a)?, to(b)?]))
                .collect()
        }
        let exact = |v: f32, lo: f32, hi: f32| v.fract() == 0.0 && v >= lo && v <= hi;
        let ranges = pack(&ranges, |v| exact(v, 0.0, 255.0).then_some(v as u8))
            .map(Packed::U8)
            .or_else(|| {
                pack(&ranges, |v| exact(v, 0.0, 65535.0).then_some(v as u16)).map(Packed::U16)
            })
            .or_else(|| {
                pack(&ranges, |v| exact(v, -32768.0, 32767.0).then_some(v as i16)).map(Packed::I16)
            })
            .unwrap_or(Packed::F32(ranges));
        SubRanges { counts, ranges }
    }

    pub fn len(&self) -> usize {
        match &self.ranges {
            Packed::U8(r) => r.len(),
            Packed::U16(r) => r.len(),
            Packed::I16(r) => r.len(),
            Packed::F32(r) => r.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Sub-box `i`'s range.
    #[inline]
    pub fn get(&self, i: usize) -> (f32, f32) {
        match &self.ranges {
            Packed::U8(r) => (r[i][0] as f32, r[i][1] as f32),
            Packed::U16(r) => (r[i][0] as f32, r[i][1] as f32),
            Packed::I16(r) => (r[i][0] as f32, r[i][1] as f32),
            Packed::F32(r) => r[i],
        }
    }

    /// Every sub-box's range, x fastest.
    pub fn iter(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }
}

/// `SubRanges` of every block. A sample anywhere in a sub-box interpolates voxels of that
/// sub-box's closed range, so its value lies in the sub-box's interval.
pub fn sub_ranges<V: Voxels + ?Sized>(volume: &V, grid: &BlockGrid) -> Vec<SubRanges> {
    (0..grid.len())
        .into_par_iter()
        .map(|id| block_sub_ranges(volume, grid, grid.index(id)))
        .collect()
}

/// One block's `sub_ranges` entry.
pub fn block_sub_ranges<V: Voxels + ?Sized>(
    volume: &V,
    grid: &BlockGrid,
    b: BlockIndex,
) -> SubRanges {
    {
        {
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
            SubRanges::new(counts, ranges)
        }
    }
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
    if shows_every_sub_box(sub, tf, range) {
        return Some(([0; 3], grid.cells(b)));
    }
    // One part holding every sub-box: its bounds are the union.
    occupied_parts(grid, b, sub, tf, range, usize::MAX)
        .into_iter()
        .next()
        .map(|(_, from, to)| (from, to))
}

/// The sub-boxes of block `b` whose values `tf` can show: each one's index in the block's
/// sub-box grid and its cells [from, to) (block-relative, as `occupied_cells`). x fastest.
pub fn visible_sub_boxes<'a>(
    grid: &BlockGrid,
    b: BlockIndex,
    sub: &'a SubRanges,
    tf: &'a TransferFunction,
    (lo, hi): (f64, f64),
) -> impl Iterator<Item = ([usize; 3], [usize; 3], [usize; 3])> + 'a {
    let to_v = move |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    let c = grid.cells(b);
    let [nx, ny, _] = sub.counts;
    let all_shown = shows_every_sub_box(sub, tf, (lo, hi));
    sub.iter()
        .enumerate()
        .filter(move |&(_, (a, z))| all_shown || tf.max_alpha(to_v(a), to_v(z)) > 0.0)
        .map(move |(i, _)| {
            let s = [i % nx, i / nx % ny, i / (nx * ny)];
            let from = s.map(|v| v * OCCUPANCY_CELLS);
            let to = std::array::from_fn(|a| ((s[a] + 1) * OCCUPANCY_CELLS).min(c[a]));
            (s, from, to)
        })
}

/// Whether `tf` shows every value of the block's whole range, and so every sub-box: one test
/// instead of one per sub-box (most blocks of a smooth volume under a broad TF).
fn shows_every_sub_box(sub: &SubRanges, tf: &TransferFunction, range: (f64, f64)) -> bool {
    let union = sub
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, m), (a, z)| {
            (l.min(a), m.max(z))
        });
    !sub.is_empty() && shows_whole_range(union, tf, range)
}

/// Whether `tf` gives every value in `values` some opacity (`range` maps data values to
/// v ∈ [0, 1] as the scene does).
pub fn shows_whole_range(
    (least, most): (f32, f32),
    tf: &TransferFunction,
    (lo, hi): (f64, f64),
) -> bool {
    let to_v = |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    tf.min_alpha(to_v(least), to_v(most)) > 0.0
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
    let parts: [usize; 3] = std::array::from_fn(|a| sub.counts[a].div_ceil(part));
    let mut bounds = vec![([usize::MAX; 3], [0usize; 3]); parts.iter().product()];
    for (s, cells_from, cells_to) in visible_sub_boxes(grid, b, sub, tf, range) {
        let p = s.map(|v| v / part);
        let (from, to) = &mut bounds[(p[2] * parts[1] + p[1]) * parts[0] + p[0]];
        for axis in 0..3 {
            from[axis] = from[axis].min(cells_from[axis]);
            to[axis] = to[axis].max(cells_to[axis]);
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
