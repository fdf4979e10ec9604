//! The planner's per-block statistics as Zarr arrays beside a store's voxels, so that a plan
//! needs no voxel read: for blocks of side S, the group `volslice/bS` holds `ranges` (f32,
//! [bz, by, bx, 2]: each block's closed value range), `errors` (f64, [bz, by, bx, N + 1]: eq.
//! 10's R_m per level m, R_N = 0) and `sub_ranges` ([bz, by, bx, (S/4)³, 2] in the voxels' own
//! type, f32 before version 3: the ranges of its 4³-cell sub-boxes, x fastest, padded past a
//! partial block's own), one chunk per z row of blocks; its attributes say the block size, the
//! block counts and the data's value range. Computed a row of blocks at a time from a `Brick` of
//! S + 1 planes. A store with time or channel axes holds them per image, under
//! `volslice/t{T}/c{C}/bS` (`prefix`). Pure CPU.

use super::Kind;
use crate::blocking::Analysis;
use crate::blocking::{self, BlockGrid, SubRanges, OCCUPANCY_CELLS};
use crate::volume::Brick;
use rayon::prelude::*;
use serde_json::json;
use std::sync::Arc;
use zarrs::array::{Array, ArrayBuilder, DataType};
use zarrs::array_subset::ArraySubset;
use zarrs::group::{Group, GroupBuilder};
use zarrs::storage::{ReadableStorageTraits, ReadableWritableStorageTraits};

/// Where one image's statistics live: `/volslice` for a 3D store, and below it `t{T}` and or
/// `c{C}` for the time point and channel of a store with those axes (`lead`: each non-spatial
/// axis's kind and index, in the store's order).
pub fn prefix(lead: &[(&str, u64)]) -> String {
    let mut path = String::from("/volslice");
    for (kind, index) in lead {
        let letter = if *kind == "time" { 't' } else { 'c' };
        path.push_str(&format!("/{letter}{index}"));
    }
    path
}

/// The group of the statistics for blocks of side `side` under `prefix`.
pub fn group_path(prefix: &str, side: usize) -> String {
    format!("{prefix}/b{side}")
}

/// One z row of blocks' statistics, x fastest.
pub struct RowStats {
    pub ranges: Vec<(f32, f32)>,
    pub errors: Vec<Vec<f64>>,
    pub sub_ranges: Vec<SubRanges>,
}

/// The statistics of row `bz` of `grid`, from a brick holding planes bz·S ..= bz·S + S (clamped).
pub fn row_stats(brick: &Brick, grid: &BlockGrid, bz: usize) -> RowStats {
    row_stats_with(brick, grid, bz, &|_| None)
}

/// Errors of blocks of the grid of side 2^`blocking::ERROR_SUM_LOG2`, where they are known.
pub type KnownErrors<'a> = dyn Fn(blocking::BlockIndex) -> Option<Vec<f64>> + Sync + 'a;

/// `row_stats`, with the errors of children already computed taken from `known` (see
/// `blocking::block_level_errors_with`).
pub fn row_stats_with(brick: &Brick, grid: &BlockGrid, bz: usize, known: &KnownErrors) -> RowStats {
    let [cx, cy, _] = grid.counts();
    let per_block: Vec<_> = (0..cx * cy)
        .into_par_iter()
        .map(|i| {
            let b = [i % cx, i / cx, bz];
            (
                blocking::block_range(brick, grid, b),
                blocking::block_level_errors_with(brick, grid, b, known),
                blocking::block_sub_ranges(brick, grid, b),
            )
        })
        .collect();
    let mut row = RowStats {
        ranges: Vec::with_capacity(per_block.len()),
        errors: Vec::with_capacity(per_block.len()),
        sub_ranges: Vec::with_capacity(per_block.len()),
    };
    for (r, e, s) in per_block {
        row.ranges.push(r);
        row.errors.push(e);
        row.sub_ranges.push(s);
    }
    row
}

/// Sub-boxes a side of a full block.
fn sub_side(side: usize) -> usize {
    side.div_ceil(OCCUPANCY_CELLS).max(1)
}

/// Writes the statistics arrays a row at a time.
pub struct StatsWriter<S: ?Sized> {
    group: Group<S>,
    ranges: Array<S>,
    errors: Array<S>,
    sub_ranges: Array<S>,
    /// The voxels' type, which `sub_ranges` is stored in (exact, and a quarter of f32 for u8).
    kind: Kind,
    grid: BlockGrid,
    value_range: (f64, f64),
}

impl<S: ?Sized + ReadableWritableStorageTraits + 'static> StatsWriter<S> {
    /// Creates the group and its arrays for `grid` under `prefix` in `store`, for voxels of
    /// `kind`.
    pub fn create(
        store: Arc<S>,
        prefix: &str,
        grid: &BlockGrid,
        kind: Kind,
    ) -> Result<StatsWriter<S>, String> {
        let side = grid.side();
        let path = group_path(prefix, side);
        let e = |e: &dyn std::fmt::Display| e.to_string();
        // Every group on the way down, so that a Zarr reader can walk to the arrays.
        let mut parent = String::new();
        for part in prefix.split('/').filter(|p| !p.is_empty()) {
            parent.push('/');
            parent.push_str(part);
            GroupBuilder::new()
                .build(store.clone(), &parent)
                .map_err(|x| e(&x))?
                .store_metadata()
                .map_err(|x| e(&x))?;
        }
        let group = GroupBuilder::new()
            .build(store.clone(), &path)
            .map_err(|x| e(&x))?;
        let [cx, cy, cz] = grid.counts().map(|c| c as u64);
        let levels = grid.log2() as u64 + 1;
        let sub = (sub_side(side) as u64).pow(3);
        let array = |name: &str, inner: &[u64], ty: DataType, fill: zarrs::array::FillValue| {
            let mut shape = vec![cz, cy, cx];
            shape.extend(inner);
            let mut chunk = vec![1, cy, cx];
            chunk.extend(inner);
            let mut builder = ArrayBuilder::new(shape, chunk, ty, fill);
            builder.bytes_to_bytes_codecs(vec![Arc::new(zarrs::array::codec::ZstdCodec::new(
                3, false,
            ))]);
            let array = builder
                .build(store.clone(), &format!("{path}/{name}"))
                .map_err(|x| e(&x))?;
            array.store_metadata().map_err(|x| e(&x))?;
            Ok::<_, String>(array)
        };
        // Padding past a partial block's own sub-boxes is never read back.
        let (sub_type, sub_fill): (DataType, zarrs::array::FillValue) = match kind {
            Kind::U8 => (DataType::UInt8, 0u8.into()),
            Kind::U16 => (DataType::UInt16, 0u16.into()),
            Kind::I16 => (DataType::Int16, 0i16.into()),
            Kind::F32 => (DataType::Float32, f32::NAN.into()),
        };
        Ok(StatsWriter {
            ranges: array("ranges", &[2], DataType::Float32, f32::NAN.into())?,
            errors: array("errors", &[levels], DataType::Float64, f64::NAN.into())?,
            sub_ranges: array("sub_ranges", &[sub, 2], sub_type, sub_fill)?,
            kind,
            group,
            grid: grid.clone(),
            value_range: (f64::INFINITY, f64::NEG_INFINITY),
        })
    }

    /// Stores row `bz`.
    pub fn write_row(&mut self, bz: usize, row: &RowStats) -> Result<(), String> {
        let [cx, cy, _] = self.grid.counts().map(|c| c as u64);
        let z = bz as u64..bz as u64 + 1;
        let levels = self.grid.log2() as u64 + 1;
        let sub = sub_side(self.grid.side());
        let ranges: Vec<f32> = row.ranges.iter().flat_map(|&(a, b)| [a, b]).collect();
        let errors: Vec<f64> = row.errors.iter().flatten().copied().collect();
        let mut subs = vec![0.0f32; row.sub_ranges.len() * sub.pow(3) * 2];
        for (i, s) in row.sub_ranges.iter().enumerate() {
            let [nx, ny, nz] = s.counts;
            for (k, (lo, hi)) in s.iter().enumerate() {
                let (x, y, z) = (k % nx, k / nx % ny, k / (nx * ny));
                debug_assert!(z < nz);
                let at = (i * sub.pow(3) + (z * sub + y) * sub + x) * 2;
                subs[at] = lo;
                subs[at + 1] = hi;
            }
        }
        for &(lo, hi) in &row.ranges {
            self.value_range.0 = self.value_range.0.min(lo as f64);
            self.value_range.1 = self.value_range.1.max(hi as f64);
        }
        let subset = |inner: &[u64]| {
            let mut r = vec![z.clone(), 0..cy, 0..cx];
            r.extend(inner.iter().map(|&n| 0..n));
            ArraySubset::new_with_ranges(&r)
        };
        let e = |x: zarrs::array::ArrayError| x.to_string();
        self.ranges
            .store_array_subset_elements(&subset(&[2]), &ranges)
            .map_err(e)?;
        self.errors
            .store_array_subset_elements(&subset(&[levels]), &errors)
            .map_err(e)?;
        let at = subset(&[sub.pow(3) as u64, 2]);
        // The values came from voxels of `kind`: the casts are exact.
        let stored = match self.kind {
            Kind::U8 => self
                .sub_ranges
                .store_array_subset_elements(&at, &cast(&subs, |v| v as u8)),
            Kind::U16 => self
                .sub_ranges
                .store_array_subset_elements(&at, &cast(&subs, |v| v as u16)),
            Kind::I16 => self
                .sub_ranges
                .store_array_subset_elements(&at, &cast(&subs, |v| v as i16)),
            Kind::F32 => self.sub_ranges.store_array_subset_elements(&at, &subs),
        };
        stored.map_err(e)
    }

    /// Writes the group's attributes; returns the data's value range over every row written.
    pub fn finish(mut self) -> Result<(f64, f64), String> {
        let attributes = self.group.attributes_mut();
        attributes.insert("block_size".into(), json!(self.grid.side()));
        attributes.insert("blocks".into(), json!(self.grid.counts()));
        attributes.insert(
            "value_range".into(),
            json!([self.value_range.0, self.value_range.1]),
        );
        self.group.store_metadata().map_err(|e| e.to_string())?;
        Ok(self.value_range)
    }
}

/// Stored statistics and the data's value range.
pub type Stored = (Analysis, (f64, f64));

/// The stored block ranges and the data's value range.
pub type StoredRanges = (Vec<(f32, f32)>, (f64, f64));

/// A block size's statistics group, its block counts and value range checked.
struct StatsGroup<S: ?Sized> {
    store: Arc<S>,
    path: String,
    counts: [usize; 3],
    value_range: (f64, f64),
}

impl<S: ?Sized + ReadableStorageTraits + 'static> StatsGroup<S> {
    /// `None` where the store holds no statistics for `grid`'s block size under `prefix`.
    fn open(
        store: Arc<S>,
        prefix: &str,
        grid: &BlockGrid,
    ) -> Result<Option<StatsGroup<S>>, String> {
        let path = group_path(prefix, grid.side());
        let Ok(group) = Group::open(store.clone(), &path) else {
            return Ok(None);
        };
        let counts = grid.counts();
        let stated: Option<[usize; 3]> = group
            .attributes()
            .get("blocks")
            .and_then(|v| serde_json::from_value(v.clone()).ok());
        if stated != Some(counts) {
            return Err(format!(
                "{path}: statistics for blocks {stated:?}, the volume has {counts:?}"
            ));
        }
        let value_range: (f64, f64) = group
            .attributes()
            .get("value_range")
            .and_then(|v| serde_json::from_value::<[f64; 2]>(v.clone()).ok())
            .map(|[a, b]| (a, b))
            .ok_or_else(|| format!("{path}: no value_range attribute"))?;
        Ok(Some(StatsGroup {
            store,
            path,
            counts,
            value_range,
        }))
    }

    /// Array `name`, checked to hold one `inner`-shaped element per block.
    fn array(&self, name: &str, inner: &[usize]) -> Result<(Array<S>, ArraySubset), String> {
        let path = &self.path;
        let array = Array::open(self.store.clone(), &format!("{path}/{name}"))
            .map_err(|e| format!("{path}/{name}: {e}"))?;
        let mut expected: Vec<u64> = self.counts.iter().rev().map(|&c| c as u64).collect();
        expected.extend(inner.iter().map(|&n| n as u64));
        if array.shape() != expected.as_slice() {
            return Err(format!(
                "{path}: an array of shape {:?}, {expected:?} expected",
                array.shape()
            ));
        }
        Ok((array, ArraySubset::new_with_shape(expected)))
    }

    fn ranges(&self) -> Result<Vec<(f32, f32)>, String> {
        let (array, all) = self.array("ranges", &[2])?;
        let ranges: Vec<f32> = array
            .retrieve_array_subset_elements(&all)
            .map_err(|x| format!("{}: {x}", self.path))?;
        let ranges: Vec<(f32, f32)> = ranges.chunks_exact(2).map(|p| (p[0], p[1])).collect();
        if ranges.iter().any(|r| r.0.is_nan() || r.1.is_nan()) {
            return Err(format!(
                "{}: a block without a stored range (a row never written)",
                self.path
            ));
        }
        Ok(ranges)
    }
}

/// The statistics stored under `prefix` for `grid`'s block size, with the data's value range;
/// `None` where the store holds none for it. Wrong shapes are errors.
pub fn read<S: ?Sized + ReadableStorageTraits + 'static>(
    store: Arc<S>,
    prefix: &str,
    grid: &BlockGrid,
) -> Result<Option<Stored>, String> {
    let Some(group) = StatsGroup::open(store, prefix, grid)? else {
        return Ok(None);
    };
    let levels = grid.log2() as usize + 1;
    let (errors_array, all) = group.array("errors", &[levels])?;
    let (subs_array, _) = group.array("sub_ranges", &[sub_side(grid.side()).pow(3), 2])?;
    let errors: Vec<f64> = errors_array
        .retrieve_array_subset_elements(&all)
        .map_err(|x| format!("{}: {x}", group.path))?;
    let analysis = Analysis {
        ranges: group.ranges()?,
        errors: errors.chunks_exact(levels).map(<[f64]>::to_vec).collect(),
        sub_ranges: read_sub_ranges(&subs_array, grid, &group.path)?,
        channels: Vec::new(),
    };
    Ok(Some((analysis, group.value_range)))
}

/// Only the blocks' value ranges stored for `grid`'s block size, and the data's value range
/// (what opening a store needs: at 2048³ the sub-box ranges alone take seconds to read).
pub fn read_ranges<S: ?Sized + ReadableStorageTraits + 'static>(
    store: Arc<S>,
    prefix: &str,
    grid: &BlockGrid,
) -> Result<Option<StoredRanges>, String> {
    match StatsGroup::open(store, prefix, grid)? {
        Some(group) => Ok(Some((group.ranges()?, group.value_range))),
        None => Ok(None),
    }
}

/// Every block's sub-ranges from `array` (at `path`, its shape checked), a row of blocks at a
/// time: at 2048³ the padded array alone is 1 GiB, and reading it whole held it twice over
/// beside the unpadded copy.
fn read_sub_ranges<S: ?Sized + ReadableStorageTraits + 'static>(
    array: &Array<S>,
    grid: &BlockGrid,
    path: &str,
) -> Result<Vec<SubRanges>, String> {
    let (counts, sub) = (grid.counts(), sub_side(grid.side()));
    let row_blocks = counts[0] * counts[1];
    // A row is one chunk, decoded on one thread: rows in parallel use every core.
    let rows: Vec<Vec<SubRanges>> = (0..counts[2])
        .into_par_iter()
        .map(|z| {
            let row = ArraySubset::new_with_start_shape(
                vec![z as u64, 0, 0, 0, 0],
                vec![1, counts[1] as u64, counts[0] as u64, sub.pow(3) as u64, 2],
            )
            .map_err(|x| format!("{path}: {x}"))?;
            let ids = z * row_blocks..(z + 1) * row_blocks;
            let e = |x: zarrs::array::ArrayError| format!("{path}: {x}");
            // u8 (most scans) goes straight into the packing it ends in.
            if *array.data_type() == DataType::UInt8 {
                let subs: Vec<u8> = array.retrieve_array_subset_elements(&row).map_err(e)?;
                return Ok(unpad_sub_ranges(grid, ids, &subs, SubRanges::from_u8));
            }
            let subs = retrieve_as_f32(array, &row).map_err(e)?;
            Ok(unpad_sub_ranges(grid, ids, &subs, |n, pairs| {
                SubRanges::new(n, pairs.into_iter().map(|[a, b]| (a, b)).collect())
            }))
        })
        .collect::<Result<_, String>>()?;
    Ok(rows.into_iter().flatten().collect())
}

/// `values` (each one a value of type `T`) as `T`s.
fn cast<T>(values: &[f32], to: impl Fn(f32) -> T) -> Vec<T> {
    values.iter().map(|&v| to(v)).collect()
}

/// The elements of `subset` as f32, whatever integer or float type they are stored as (stores
/// written before version 3 hold f32 sub-ranges; later ones the voxels' own type).
fn retrieve_as_f32<S: ?Sized + ReadableStorageTraits + 'static>(
    array: &Array<S>,
    subset: &ArraySubset,
) -> Result<Vec<f32>, zarrs::array::ArrayError> {
    fn widen<T: Into<f32>>(v: Vec<T>) -> Vec<f32> {
        v.into_iter().map(Into::into).collect()
    }
    Ok(match array.data_type() {
        DataType::UInt8 => widen(array.retrieve_array_subset_elements::<u8>(subset)?),
        DataType::UInt16 => widen(array.retrieve_array_subset_elements::<u16>(subset)?),
        DataType::Int16 => widen(array.retrieve_array_subset_elements::<i16>(subset)?),
        _ => array.retrieve_array_subset_elements::<f32>(subset)?,
    })
}

/// Each of blocks `ids`' own sub-box ranges from the padded (S/4)³ per block in `subs` (whose
/// rows start at the first of them).
fn unpad_sub_ranges<T: Copy>(
    grid: &BlockGrid,
    ids: std::ops::Range<usize>,
    subs: &[T],
    pack: impl Fn([usize; 3], Vec<[T; 2]>) -> SubRanges,
) -> Vec<SubRanges> {
    let sub = sub_side(grid.side());
    let first = ids.start;
    ids.map(|id| {
        let c = grid.cells(grid.index(id));
        let n: [usize; 3] = std::array::from_fn(|a| c[a].div_ceil(OCCUPANCY_CELLS).max(1));
        let mut out = Vec::with_capacity(n.iter().product());
        for z in 0..n[2] {
            for y in 0..n[1] {
                for x in 0..n[0] {
                    let at = ((id - first) * sub.pow(3) + (z * sub + y) * sub + x) * 2;
                    out.push([subs[at], subs[at + 1]]);
                }
            }
        }
        pack(n, out)
    })
    .collect()
}
