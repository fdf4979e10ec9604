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
        // `as` saturates (and takes NaN to 0): a value is exact where it casts back to itself.
        let ranges = pack(&ranges, |v| (v as u8 as f32 == v).then_some(v as u8))
            .map(Packed::U8)
            .or_else(|| {
                pack(&ranges, |v| (v as u16 as f32 == v).then_some(v as u16)).map(Packed::U16)
            })
            .or_else(|| {
                pack(&ranges, |v| (v as i16 as f32 == v).then_some(v as i16)).map(Packed::I16)
            })
            .unwrap_or(Packed::F32(ranges));
        SubRanges { counts, ranges }
    }

    /// Ranges that are already u8 pairs (a u8 store's), packed as they are.
    pub fn from_u8(counts: [usize; 3], ranges: Vec<[u8; 2]>) -> SubRanges {
        SubRanges {
            counts,
            ranges: Packed::U8(ranges),
        }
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

    /// The bytes its ranges take on the heap.
    pub fn heap_bytes(&self) -> usize {
        match &self.ranges {
            Packed::U8(r) => std::mem::size_of_val(r.as_slice()),
            Packed::U16(r) => std::mem::size_of_val(r.as_slice()),
            Packed::I16(r) => std::mem::size_of_val(r.as_slice()),
            Packed::F32(r) => std::mem::size_of_val(r.as_slice()),
        }
    }

    /// Whether every bound is an integer (packed as u8, u16 or i16).
    pub fn integral(&self) -> bool {
        !matches!(self.ranges, Packed::F32(_))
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
    // The bounds of the visible sub-boxes, walked in order (no index divisions: at 2048³ this
    // runs over 134 M sub-boxes), then turned into cells once.
    let shown = sub_box_test(sub, tf, range);
    let [nx, ny, nz] = sub.counts;
    let (mut first, mut last) = ([usize::MAX; 3], [0; 3]);
    let mut i = 0;
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let (a, v) = sub.get(i);
                i += 1;
                if shown(a, v) {
                    let s = [x, y, z];
                    for axis in 0..3 {
                        first[axis] = first[axis].min(s[axis]);
                        last[axis] = last[axis].max(s[axis]);
                    }
                }
            }
        }
    }
    if first[0] == usize::MAX {
        return None;
    }
    let c = grid.cells(b);
    let from = first.map(|s| s * OCCUPANCY_CELLS);
    let to = std::array::from_fn(|a| ((last[a] + 1) * OCCUPANCY_CELLS).min(c[a]));
    Some((from, to))
}

/// Whether `tf` can show a sub-box's range (min, max) of `sub`: every one where it shows the
/// union; by table for integer ranges, where the table has fewer entries than the block has
/// sub-boxes (the same answers as `max_alpha`, in three lookups); else by `max_alpha`.
fn sub_box_test<'a>(
    sub: &SubRanges,
    tf: &'a TransferFunction,
    (lo, hi): (f64, f64),
) -> impl Fn(f32, f32) -> bool + 'a {
    let to_v = move |x: f32| ((x as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
    let union = union_of(sub);
    let all_shown = !sub.is_empty() && shows_whole_range(union, tf, (lo, hi));
    let table = match (all_shown, sub.integral()) {
        (false, true) => tf.shown_integers(union, to_v, sub.len()),
        _ => None,
    };
    move |a, z| {
        all_shown
            || match &table {
                Some(t) => t.shows(a, z),
                None => tf.max_alpha(to_v(a), to_v(z)) > 0.0,
            }
    }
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
    let c = grid.cells(b);
    let [nx, ny, _] = sub.counts;
    let shown = sub_box_test(sub, tf, (lo, hi));
    sub.iter()
        .enumerate()
        .filter(move |&(_, (a, z))| shown(a, z))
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
    !sub.is_empty() && shows_whole_range(union_of(sub), tf, range)
}

/// The union of a block's sub-box ranges.
fn union_of(sub: &SubRanges) -> (f32, f32) {
    sub.iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, m), (a, z)| {
            (l.min(a), m.max(z))
        })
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
    // Each part's first and last visible sub-box per axis, walked in order (no index divisions:
    // marched classification runs over every sub-box of the volume), turned into cells at the end.
    let shown = sub_box_test(sub, tf, range);
    let of_part = |n: usize| (0..n).map(|s| s / part).collect::<Vec<_>>();
    let [px, py, pz] = sub.counts.map(of_part);
    let mut bounds = vec![([usize::MAX; 3], [0usize; 3]); parts.iter().product()];
    let mut i = 0;
    for (z, &pz) in pz.iter().enumerate() {
        for (y, &py) in py.iter().enumerate() {
            for (x, &px) in px.iter().enumerate() {
                let (a, v) = sub.get(i);
                i += 1;
                if shown(a, v) {
                    let (first, last) = &mut bounds[(pz * parts[1] + py) * parts[0] + px];
                    let s = [x, y, z];
                    for axis in 0..3 {
                        first[axis] = first[axis].min(s[axis]);
                        last[axis] = last[axis].max(s[axis]);
                    }
                }
            }
        }
    }
    let c = grid.cells(b);
    bounds
        .into_iter()
        .enumerate()
        .filter(|(_, (first, _))| first[0] != usize::MAX)
        .map(|(i, (first, last))| {
            let p = [
                i % parts[0],
                i / parts[0] % parts[1],
                i / (parts[0] * parts[1]),
            ];
            let from = first.map(|s| s * OCCUPANCY_CELLS);
            let to = std::array::from_fn(|a| ((last[a] + 1) * OCCUPANCY_CELLS).min(c[a]));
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
