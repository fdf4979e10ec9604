//! `volslice convert`'s writer: any `PlaneSource` as an OME-Zarr multiscale (NGFF 0.5 on Zarr
//! v3) through `zarrs`, in chunks of the block size, compressed with zstd, blosc (zstd inside,
//! byte shuffle) or not at all, with the planner's statistics beside the voxels (`stats`). Level
//! k keeps every 2^k-th voxel of level 0 on each axis and the last one (`voxels::level_dims`):
//! the lattice the planner's levels sample, so a block read from level k holds exactly the texels
//! the planner gave it (a mean would shift them by half a coarse voxel). The input is read a slab
//! of planes at a time, so peak memory is one slab of S + 1 full planes whatever the volume's
//! size, and the layout on disk is the same whatever the thread count. A series (`Series`: T
//! time points of C channels) is written as NGFF's axes t, c, z, y, x, in chunks one image deep,
//! with each image's statistics of its own (`stats::prefix`), so that any time point and channel
//! streams and plans as a 3D store does. Pure CPU.

use super::staging::Staged;
use super::stats::{self, StatsWriter};
use super::{Kind, PlaneSource};
use crate::blocking::{BlockGrid, BlockIndex, ERROR_SUM_LOG2};
use crate::volume::voxels::level_dims;
use crate::volume::{Brick, VolumeError, VoxelData};
use serde_json::json;
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use zarrs::array::codec::ShardingCodecBuilder;
use zarrs::array::codec::{BloscCodec, BloscCompressionLevel, BloscCompressor, BloscShuffleMode};
use zarrs::array::codec::{BytesToBytesCodecTraits, ZstdCodec};
use zarrs::array::{Array, ArrayBuilder, DataType};
use zarrs::array_subset::ArraySubset;
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

/// How chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Compression {
    #[default]
    Zstd,
    Blosc,
    None,
}

/// What `write_series` reads: T time points of C channels of one lattice, each image a
/// `PlaneSource` opened when its turn comes (so only one is held at a time).
pub trait Series {
    /// (time points, channels), each at least 1.
    fn counts(&self) -> (usize, usize);
    /// The image of time point `t` and channel `c`.
    fn image(&self, t: usize, c: usize) -> Result<Box<dyn PlaneSource + '_>, VolumeError>;
}

/// One image as a series of one.
struct Single<'a>(&'a dyn PlaneSource);

impl Series for Single<'_> {
    fn counts(&self) -> (usize, usize) {
        (1, 1)
    }
    fn image(&self, _: usize, _: usize) -> Result<Box<dyn PlaneSource + '_>, VolumeError> {
        Ok(Box::new(Borrowed(self.0)))
    }
}

/// A borrowed source, to be boxed where `Series::image` returns one.
pub struct Borrowed<'a>(pub &'a dyn PlaneSource);

impl super::Shape for Borrowed<'_> {
    fn label(&self) -> &str {
        self.0.label()
    }
    fn dims(&self) -> [usize; 3] {
        self.0.dims()
    }
    fn spacing(&self) -> [f64; 3] {
        self.0.spacing()
    }
    fn kind(&self) -> Kind {
        self.0.kind()
    }
}

impl PlaneSource for Borrowed<'_> {
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError> {
        self.0.plane(z, shift)
    }
}

/// What `write` makes.
#[derive(Clone, Debug)]
pub struct Written {
    /// Each level's dims (x, y, z), finest first.
    pub levels: Vec<[usize; 3]>,
    pub chunks: usize,
    pub value_range: (f64, f64),
}

/// Where `write_with_sizes` puts the store, and what may stop it.
#[derive(Clone, Copy, Debug)]
pub struct Output<'a> {
    pub path: &'a Path,
    /// Replace a Zarr store already at `path` (`convert --force`); otherwise one is refused.
    pub replace: bool,
    /// Set (by a Ctrl-C handler) to stop after the slab being written: the store written so far
    /// is removed and the error says it was interrupted.
    pub cancel: Option<&'a AtomicBool>,
    /// Shards of this side (`convert --shard`): each shard one object holding its chunks and
    /// an index of where each is, so that a large store is a few files and a reader takes one
    /// chunk by a byte range. `None`: one object a chunk.
    pub shard: Option<usize>,
}

impl<'a> Output<'a> {
    /// A new store at `path`, which must not exist.
    pub fn new(path: &'a Path) -> Output<'a> {
        Output {
            path,
            replace: false,
            cancel: None,
            shard: None,
        }
    }
}

/// What the error of a write stopped through `Output::cancel` says.
pub const INTERRUPTED: &str = "interrupted: nothing was written";

/// Writes `source` into a new store at `path` (which must not exist) with chunks of side
/// `chunk` (a power of two, 8..=256); `progress(done, total)` after each slab of chunks.
pub fn write(
    source: &dyn PlaneSource,
    path: &Path,
    chunk: usize,
    compression: Compression,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Written, VolumeError> {
    let sizes = stats_sizes(source.dims(), chunk);
    let output = Output::new(path);
    write_with_sizes(source, output, (chunk, &sizes), compression, progress)
}

/// `write` to `output`, with statistics for the block sizes `sizes` (ascending powers of two
/// from the chunk up to 128) rather than `stats_sizes`'s. The store is written beside the target
/// (`staging`) and renamed onto it only when whole: an error, an interruption or a kill leaves
/// nothing at the target.
pub fn write_with_sizes(
    source: &dyn PlaneSource,
    output: Output,
    (chunk, sizes): (usize, &[usize]),
    compression: Compression,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Written, VolumeError> {
    let series = Single(source);
    write_series(&series, output, (chunk, sizes), compression, progress)
}

/// `write_with_sizes` for every image of `series`: axes t and c where it has more than one time
/// point or channel (a series of one image is the 3D store `write_with_sizes` makes).
pub fn write_series(
    series: &dyn Series,
    output: Output,
    (chunk, sizes): (usize, &[usize]),
    compression: Compression,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Written, VolumeError> {
    let name = output.path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    check_sizes(chunk, sizes).map_err(&fail)?;
    if let Some(shard) = output.shard {
        check_shard(chunk, shard).map_err(&fail)?;
    }
    let staged =
        Staged::begin(output.path, output.replace, &mut |w| log::warn!("{w}")).map_err(&fail)?;
    let written = write_staged(
        series,
        staged.dir(),
        (chunk, sizes, output.shard),
        compression,
        &mut |d, t| {
            progress(d, t);
            match output.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                true => Err(INTERRUPTED.to_string()),
                false => Ok(()),
            }
        },
    )
    .map_err(&fail)?;
    staged.commit().map_err(&fail)?;
    Ok(written)
}

/// One image of a series as written: its (time point, channel) and its index on the axes before
/// z, y, x.
type SeriesImage = ((usize, usize), Vec<u64>);

/// The axes before z, y, x a series is written with, and its images in the order written.
fn series_axes(times: usize, channels: usize) -> (Vec<&'static str>, Vec<SeriesImage>) {
    let mut kinds = Vec::new();
    if times > 1 {
        kinds.push("time");
    }
    if channels > 1 {
        kinds.push("channel");
    }
    let images = (0..times)
        .flat_map(|t| (0..channels).map(move |c| (t, c)))
        .map(|(t, c)| {
            let lead = kinds
                .iter()
                .map(|&k| if k == "time" { t as u64 } else { c as u64 })
                .collect();
            ((t, c), lead)
        })
        .collect();
    (kinds, images)
}

/// `write_series`'s work, into the folder `path`; `progress(done, total)` after each slab,
/// and its error stops the write.
fn write_staged(
    series: &dyn Series,
    path: &Path,
    (chunk, sizes, shard): (usize, &[usize], Option<usize>),
    compression: Compression,
    progress: &mut dyn FnMut(usize, usize) -> Result<(), String>,
) -> Result<Written, String> {
    let (times, channels) = series.counts();
    let first = series.image(0, 0).map_err(|e| e.to_string())?;
    let (dims, spacing, kind) = (first.dims(), first.spacing(), first.kind());
    let label = first.label().to_string();
    drop(first);
    let levels = level_shifts(dims, chunk);
    let store = Arc::new(FilesystemStore::new(path).map_err(|e| e.to_string())?);
    let mut group = GroupBuilder::new()
        .build(store.clone(), "/")
        .map_err(|e| e.to_string())?;
    group.store_metadata().map_err(|e| e.to_string())?;
    let (kinds, images) = series_axes(times, channels);
    let lead_shape: Vec<(&str, u64)> = kinds
        .iter()
        .map(|&k| (k, if k == "time" { times } else { channels } as u64))
        .collect();
    let arrays = levels
        .iter()
        .map(|&shift| {
            let layout = ArrayLayout {
                dims,
                kind,
                lead: &lead_shape,
            };
            level_array(&store, layout, shift, (chunk, shard), compression)
        })
        .collect::<Result<Vec<_>, String>>()?;
    let slab = *sizes.last().expect("the chunk's own size");
    // The coarser levels are written a shard deep, so that no shard is written twice.
    let level_slab = shard.unwrap_or(chunk);
    let slabs: usize = images.len()
        * (dims[2].div_ceil(slab)
            + levels
                .iter()
                .skip(1)
                .map(|&k| level_dims(dims, k)[2].div_ceil(level_slab))
                .sum::<usize>());
    let mut done = 0;
    let mut tick = || {
        done += 1;
        progress(done, slabs)
    };
    let mut value_range = (f64::INFINITY, f64::NEG_INFINITY);
    for ((t, c), lead) in &images {
        let source = series.image(*t, *c).map_err(|e| e.to_string())?;
        let at = |what: String| match images.len() {
            1 => what,
            _ => format!("time point {t}, channel {c}: {what}"),
        };
        if source.dims() != dims || source.spacing() != spacing || source.kind() != kind {
            return Err(at(format!(
                "{:?} of {:?} at {:?}, the first image {dims:?} of {kind:?} at {spacing:?}: a series shares one lattice and type",
                source.dims(),
                source.kind(),
                source.spacing()
            )));
        }
        let prefix = stats::prefix(
            &kinds
                .iter()
                .zip(lead)
                .map(|(&k, &i)| (k, i))
                .collect::<Vec<_>>(),
        );
        let place = Place {
            store: &store,
            array: &arrays[0],
            lead,
            prefix: &prefix,
        };
        let range = write_finest(&*source, place, sizes, &mut tick).map_err(&at)?;
        value_range = (value_range.0.min(range.0), value_range.1.max(range.1));
        for (array, &shift) in arrays.iter().zip(&levels).skip(1) {
            let place = Place { array, ..place };
            write_level(&*source, place, shift, level_slab, &mut tick).map_err(&at)?;
        }
    }
    let attributes = group.attributes_mut();
    attributes.insert("ome".into(), ome_attributes(spacing, &kinds, &levels));
    attributes.insert(
        "volslice".into(),
        json!({
            "version": 3,
            "pyramid": "lattice",
            "block_sizes": sizes,
            "value_range": [value_range.0, value_range.1],
            "source": label,
            "time_points": times,
            "channels": channels,
        }),
    );
    group.store_metadata().map_err(|e| e.to_string())?;
    let chunks = images.len()
        * levels
            .iter()
            .map(|&k| {
                level_dims(dims, k)
                    .iter()
                    .map(|n| n.div_ceil(chunk))
                    .product::<usize>()
            })
            .sum::<usize>();
    Ok(Written {
        levels: levels.iter().map(|&k| level_dims(dims, k)).collect(),
        chunks,
        value_range,
    })
}

/// A shard side: a power of two over the chunk side, up to 512 (a shard is encoded whole in
/// memory: 512 MiB of 32-bit voxels).
fn check_shard(chunk: usize, shard: usize) -> Result<(), String> {
    match shard.is_power_of_two() && shard > chunk && shard <= 512 {
        true => Ok(()),
        false => Err(format!(
            "shard {shard}: a power of two over the chunk side {chunk}, up to 512"
        )),
    }
}

/// A chunk side (a power of two, 8..=256) and the block sizes to store statistics for: the
/// chunk side first, then larger powers of two up to 128.
fn check_sizes(chunk: usize, sizes: &[usize]) -> Result<(), String> {
    if !(8..=256).contains(&chunk) || !chunk.is_power_of_two() {
        return Err(format!("chunk {chunk}: a power of two from 8 to 256"));
    }
    let ascending = sizes.windows(2).all(|w| w[0] < w[1]);
    if sizes.first() != Some(&chunk)
        || !ascending
        || sizes[1..].iter().any(|&s| !s.is_power_of_two() || s > 128)
    {
        return Err(format!(
            "statistics for blocks {sizes:?}: the chunk side {chunk} first, then larger powers of two up to 128"
        ));
    }
    Ok(())
}

/// The block sizes whose statistics a store of `dims` in chunks of `chunk` holds: the chunk's,
/// and each double of it while the grid still has over `FEW_BLOCKS` blocks (up to 128, the largest block the renderer draws), so that a
/// device that allows only a few thousand allocations finds a block size it can draw without
/// reading every voxel again.
pub fn stats_sizes(dims: [usize; 3], chunk: usize) -> Vec<usize> {
    let mut sizes = vec![chunk];
    let mut side = chunk;
    while BlockGrid::new(dims, side.trailing_zeros()).len() > FEW_BLOCKS && side < 128 {
        side *= 2;
        sizes.push(side);
    }
    sizes
}

/// Blocks few enough for one allocation each on every device (`maxMemoryAllocationCount` is
/// 4096 on many).
pub const FEW_BLOCKS: usize = 4096;

/// The levels' shifts: every step up to the chunk side (what a block's coarsest level samples),
/// and on until a level fits in one chunk a side.
pub fn level_shifts(dims: [usize; 3], chunk: usize) -> Vec<u32> {
    let mut shifts = vec![0];
    let mut k = 0u32;
    while (k < chunk.trailing_zeros() || level_dims(dims, k).iter().any(|&n| n > chunk))
        && level_dims(dims, k).iter().any(|&n| n > 1)
        && k < 15
    {
        k += 1;
        shifts.push(k);
    }
    shifts
}

/// What a level's array is made for: the images' dims and type, and the kind and length of each
/// axis before z (chunked one deep).
#[derive(Clone, Copy)]
struct ArrayLayout<'a> {
    dims: [usize; 3],
    kind: Kind,
    lead: &'a [(&'a str, u64)],
}

/// Where one image is written: the store, a level's array, the image's index on the axes before
/// z, and its statistics' prefix.
#[derive(Clone, Copy)]
struct Place<'a> {
    store: &'a Arc<FilesystemStore>,
    array: &'a Array<FilesystemStore>,
    lead: &'a [u64],
    prefix: &'a str,
}

fn level_array(
    store: &Arc<FilesystemStore>,
    layout: ArrayLayout,
    shift: u32,
    (chunk, shard): (usize, Option<usize>),
    compression: Compression,
) -> Result<Array<FilesystemStore>, String> {
    let [nx, ny, nz] = level_dims(layout.dims, shift);
    let mut shape: Vec<u64> = layout.lead.iter().map(|&(_, n)| n).collect();
    shape.extend([nz as u64, ny as u64, nx as u64]);
    let cube = |side: usize| {
        let mut chunks = vec![1u64; layout.lead.len()];
        chunks.extend([side as u64; 3]);
        chunks
    };
    let mut names: Vec<&str> = layout
        .lead
        .iter()
        .map(|&(kind, _)| axis_name(kind))
        .collect();
    names.extend(["z", "y", "x"]);
    let (data_type, fill): (DataType, zarrs::array::FillValue) = match layout.kind {
        Kind::U8 => (DataType::UInt8, 0u8.into()),
        Kind::U16 => (DataType::UInt16, 0u16.into()),
        Kind::I16 => (DataType::Int16, 0i16.into()),
        Kind::F32 => (DataType::Float32, 0f32.into()),
    };
    let compressed = codecs(compression, layout.kind.bytes());
    let mut builder = ArrayBuilder::new(shape, cube(shard.unwrap_or(chunk)), data_type, fill);
    builder.dimension_names(Some(names));
    match shard {
        Some(_) => {
            let inner = cube(chunk)
                .try_into()
                .map_err(|_| format!("chunk {chunk}: not a chunk shape"))?;
            let sharding = ShardingCodecBuilder::new(inner)
                .bytes_to_bytes_codecs(compressed)
                .build_arc();
            builder.array_to_bytes_codec(sharding);
        }
        None => {
            builder.bytes_to_bytes_codecs(compressed);
        }
    }
    let array = builder
        .build(store.clone(), &format!("/{shift}"))
        .map_err(|e| e.to_string())?;
    array.store_metadata().map_err(|e| e.to_string())?;
    Ok(array)
}

/// Level 0 and the statistics: per slab of `slab` planes (the largest block size, a multiple of
/// the chunk) and the one after it (a block's closed range reaches its neighbour's first plane),
/// as one brick, from which every block size's rows in the slab are computed. Returns the data's
/// value range.
fn write_finest(
    source: &dyn PlaneSource,
    place: Place,
    sizes: &[usize],
    tick: &mut dyn FnMut() -> Result<(), String>,
) -> Result<(f64, f64), String> {
    let dims = source.dims();
    let slab = *sizes.last().expect("the chunk's own size");
    let mut statistics = sizes
        .iter()
        .map(|&side| {
            let grid = BlockGrid::new(dims, side.trailing_zeros());
            Ok((
                StatsWriter::create(place.store.clone(), place.prefix, &grid, source.kind())?,
                grid,
            ))
        })
        .collect::<Result<Vec<_>, String>>()?;
    for z0 in (0..dims[2]).step_by(slab) {
        let last = (z0 + slab).min(dims[2] - 1);
        let planes: Vec<usize> = (z0..=last).collect();
        let data = read_planes(source, &planes, 0)?;
        let brick = Brick::new(dims, 0, [0, 0, z0], [dims[0], dims[1], planes.len()], data);
        // Sizes come smallest first: the rows of side 2^ERROR_SUM_LOG2 in this slab give the
        // larger blocks their finer levels' errors.
        let mut children: HashMap<usize, Vec<Vec<f64>>> = HashMap::new();
        for (writer, grid) in statistics.iter_mut() {
            let side = grid.side();
            let cx = dims[0]
                .saturating_sub(1)
                .div_ceil(1 << ERROR_SUM_LOG2)
                .max(1);
            let known = |c: BlockIndex| Some(children.get(&c[2])?[c[0] + cx * c[1]].clone());
            let mut rows = Vec::new();
            for bz in (z0 / side..(z0 + slab) / side).take_while(|&bz| bz < grid.counts()[2]) {
                let row = stats::row_stats_with(&brick, grid, bz, &known);
                writer.write_row(bz, &row)?;
                rows.push((bz, row.errors));
            }
            if grid.log2() == ERROR_SUM_LOG2 {
                children.extend(rows);
            }
        }
        let z1 = (z0 + slab).min(dims[2]);
        let count = dims[0] * dims[1] * (z1 - z0);
        store_slab(place, z0..z1, brick.data(), count)?;
        tick()?;
    }
    let mut value_range = (f64::INFINITY, f64::NEG_INFINITY);
    for (writer, _) in statistics {
        let (lo, hi) = writer.finish()?;
        value_range = (value_range.0.min(lo), value_range.1.max(hi));
    }
    Ok(value_range)
}

/// Level `shift`, a slab of chunks at a time.
fn write_level(
    source: &dyn PlaneSource,
    place: Place,
    shift: u32,
    chunk: usize,
    tick: &mut dyn FnMut() -> Result<(), String>,
) -> Result<(), String> {
    let dims = source.dims();
    let [nx, ny, nz] = level_dims(dims, shift);
    for z0 in (0..nz).step_by(chunk) {
        let z1 = (z0 + chunk).min(nz);
        let planes: Vec<usize> = (z0..z1).map(|i| (i << shift).min(dims[2] - 1)).collect();
        let data = read_planes(source, &planes, shift)?;
        store_slab(place, z0..z1, &data, nx * ny * (z1 - z0))
            .map_err(|e| format!("level {shift}: {e}"))?;
        tick()?;
    }
    Ok(())
}

/// Planes `planes` of level `shift`, one after another.
fn read_planes(
    source: &dyn PlaneSource,
    planes: &[usize],
    shift: u32,
) -> Result<VoxelData, String> {
    let mut out: Option<VoxelData> = None;
    for &z in planes {
        let plane = source.plane(z, shift).map_err(|e| e.to_string())?;
        match (&mut out, plane) {
            (None, p) => out = Some(p),
            (Some(VoxelData::U8(a)), VoxelData::U8(b)) => a.extend(b.iter().copied()),
            (Some(VoxelData::U16(a)), VoxelData::U16(b)) => a.extend(b.iter().copied()),
            (Some(VoxelData::I16(a)), VoxelData::I16(b)) => a.extend(b.iter().copied()),
            (Some(VoxelData::F32(a)), VoxelData::F32(b)) => a.extend(b.iter().copied()),
            _ => return Err(format!("plane {z} changed type")),
        }
    }
    out.ok_or_else(|| "no planes".into())
}

/// Stores the first `count` voxels of `data` as planes `zs` of `place`'s image in its array.
fn store_slab(
    place: Place,
    zs: std::ops::Range<usize>,
    data: &VoxelData,
    count: usize,
) -> Result<(), String> {
    let (array, (z0, z1)) = (place.array, (zs.start, zs.end));
    let shape = array.shape();
    let spatial = place.lead.len();
    let mut ranges: Vec<std::ops::Range<u64>> = place.lead.iter().map(|&i| i..i + 1).collect();
    ranges.extend([
        z0 as u64..z1 as u64,
        0..shape[spatial + 1],
        0..shape[spatial + 2],
    ]);
    let subset = ArraySubset::new_with_ranges(&ranges);
    let stored = match data {
        VoxelData::U8(v) => array.store_array_subset_elements(&subset, &v[..count]),
        VoxelData::U16(v) => array.store_array_subset_elements(&subset, &v[..count]),
        VoxelData::I16(v) => array.store_array_subset_elements(&subset, &v[..count]),
        VoxelData::F32(v) => array.store_array_subset_elements(&subset, &v[..count]),
    };
    stored.map_err(|e| format!("z {z0}..{z1}: {e}"))
}

fn codecs(
    compression: Compression,
    bytes_per_voxel: usize,
) -> Vec<Arc<dyn BytesToBytesCodecTraits>> {
    match compression {
        Compression::None => Vec::new(),
        Compression::Zstd => vec![Arc::new(ZstdCodec::new(5, false))],
        Compression::Blosc => {
            let level = BloscCompressionLevel::try_from(5u8).expect("5 is a blosc level");
            match BloscCodec::new(
                BloscCompressor::Zstd,
                level,
                None,
                BloscShuffleMode::Shuffle,
                Some(bytes_per_voxel),
            ) {
                Ok(codec) => vec![Arc::new(codec)],
                // Built with zstd inside (the crate's blosc feature); unreachable otherwise.
                Err(_) => vec![Arc::new(ZstdCodec::new(5, false))],
            }
        }
    }
}

/// The name NGFF gives an axis of `kind` ("time" or "channel").
fn axis_name(kind: &str) -> &'static str {
    match kind {
        "time" => "t",
        _ => "c",
    }
}

/// NGFF 0.5's `ome` attribute: the axes `lead` names ("time", "channel"), then z, y, x (space),
/// and each level's scale (1 on the axes before z, the spacing on the others).
fn ome_attributes(spacing: [f64; 3], lead: &[&str], levels: &[u32]) -> serde_json::Value {
    let datasets: Vec<_> = levels
        .iter()
        .map(|&k| {
            let [sx, sy, sz] = spacing.map(|s| s * (1u64 << k) as f64);
            let mut scale = vec![1.0; lead.len()];
            scale.extend([sz, sy, sx]);
            json!({"path": k.to_string(), "coordinateTransformations": [{"type": "scale", "scale": scale}]})
        })
        .collect();
    let mut axes: Vec<_> = lead
        .iter()
        .map(|&kind| json!({"name": axis_name(kind), "type": kind}))
        .collect();
    axes.extend(["z", "y", "x"].map(|a| json!({"name": a, "type": "space"})));
    json!({
        "version": "0.5",
        "multiscales": [{
            "name": "volslice",
            "axes": axes,
            "datasets": datasets
        }]
    })
}
