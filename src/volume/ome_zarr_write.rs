//! Writing a volume as an OME-Zarr multiscale (NGFF 0.5 on Zarr v3) through `zarrs`: level 0
//! as given and each further level the 2× mean of the one before, in chunks of the block size,
//! compressed with zstd, blosc (zstd inside, byte shuffle) or not at all; and beside them, in
//! the group's `volslice` attribute, what the planner needs per block (its value range and
//! eq. 10's error at each coarser level). Each level is written a slab of chunks at a time, so
//! the layout on disk is the same whatever the thread count. Pure CPU.

use super::{ScalarType, Volume, VolumeError, VoxelData};
use crate::blocking::BlockGrid;
use crate::classify::Analysis;
use serde_json::json;
use std::path::Path;
use std::sync::Arc;
use zarrs::array::codec::{BloscCodec, BloscCompressionLevel, BloscCompressor, BloscShuffleMode};
use zarrs::array::codec::{BytesToBytesCodecTraits, ZstdCodec};
use zarrs::array::{ArrayBuilder, DataType};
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

/// What `write` makes.
#[derive(Clone, Debug)]
pub struct Written {
    /// Each level's dims (x, y, z), finest first.
    pub levels: Vec<[usize; 3]>,
    pub chunks: usize,
}

/// Writes `volume` into a new store at `path` (which must not exist) with chunks of side
/// `chunk` (a power of two, 8..=256); `progress(done, total)` after each slab of chunks.
pub fn write(
    volume: &Volume,
    path: &Path,
    chunk: usize,
    compression: Compression,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Written, VolumeError> {
    let name = path.display().to_string();
    let fail = |reason: String| VolumeError::new(&name, reason);
    if !(8..=256).contains(&chunk) || !chunk.is_power_of_two() {
        return Err(fail(format!("chunk {chunk}: a power of two from 8 to 256")));
    }
    if path.exists() {
        return Err(fail(
            "exists: give a new path (nothing is overwritten)".into(),
        ));
    }
    let coarser = pyramid(volume, chunk);
    let levels: Vec<&Volume> = std::iter::once(volume).chain(&coarser).collect();
    let store = Arc::new(FilesystemStore::new(path).map_err(|e| fail(e.to_string()))?);
    let mut group = GroupBuilder::new()
        .build(store.clone(), "/")
        .map_err(|e| fail(e.to_string()))?;
    let attributes = group.attributes_mut();
    attributes.insert("ome".into(), ome_attributes(&levels));
    attributes.insert("volslice".into(), block_statistics(volume, chunk));
    group.store_metadata().map_err(|e| fail(e.to_string()))?;
    let slabs: usize = levels.iter().map(|l| l.dims()[2].div_ceil(chunk)).sum();
    let (mut done, mut chunks) = (0, 0);
    for (index, level) in levels.iter().enumerate() {
        let [nx, ny, nz] = level.dims();
        let shape = vec![nz as u64, ny as u64, nx as u64];
        let c = chunk as u64;
        let (data_type, fill): (DataType, zarrs::array::FillValue) = match level.data() {
            VoxelData::U8(_) => (DataType::UInt8, 0u8.into()),
            VoxelData::U16(_) => (DataType::UInt16, 0u16.into()),
            VoxelData::I16(_) => (DataType::Int16, 0i16.into()),
            VoxelData::F32(_) => (DataType::Float32, 0f32.into()),
        };
        let mut builder = ArrayBuilder::new(shape, vec![c, c, c], data_type, fill);
        builder.dimension_names(Some(["z", "y", "x"]));
        builder.bytes_to_bytes_codecs(codecs(compression, level.data().bytes_per_voxel()));
        let array = builder
            .build(store.clone(), &format!("/{index}"))
            .map_err(|e| fail(e.to_string()))?;
        array.store_metadata().map_err(|e| fail(e.to_string()))?;
        for z0 in (0..nz).step_by(chunk) {
            let z1 = (z0 + chunk).min(nz);
            let subset =
                ArraySubset::new_with_ranges(&[z0 as u64..z1 as u64, 0..ny as u64, 0..nx as u64]);
            let (a, b) = (z0 * nx * ny, z1 * nx * ny);
            let stored = match level.data() {
                VoxelData::U8(v) => array.store_array_subset_elements(&subset, &v[a..b]),
                VoxelData::U16(v) => array.store_array_subset_elements(&subset, &v[a..b]),
                VoxelData::I16(v) => array.store_array_subset_elements(&subset, &v[a..b]),
                VoxelData::F32(v) => array.store_array_subset_elements(&subset, &v[a..b]),
            };
            stored.map_err(|e| fail(format!("level {index}, z {z0}..{z1}: {e}")))?;
            chunks += nx.div_ceil(chunk) * ny.div_ceil(chunk);
            done += 1;
            progress(done, slabs);
        }
    }
    Ok(Written {
        levels: levels.iter().map(|l| l.dims()).collect(),
        chunks,
    })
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

/// The 2× means of `volume`, of each other, until a level fits in one chunk a side (or is one
/// voxel thick).
fn pyramid(volume: &Volume, chunk: usize) -> Vec<Volume> {
    let mut levels: Vec<Volume> = Vec::new();
    loop {
        let last = levels.last().unwrap_or(volume);
        let dims = last.dims();
        if dims.iter().all(|&d| d <= chunk) || dims.iter().any(|&d| d == 1) || levels.len() >= 15 {
            return levels;
        }
        let next = halve(last);
        levels.push(next);
    }
}

/// The mean of each 2×2×2 group of voxels (the last one of an odd side counted alone), in the
/// volume's own type (integers rounded), at twice the spacing.
fn halve(volume: &Volume) -> Volume {
    let [nx, ny, nz] = volume.dims();
    let dims = [nx.div_ceil(2), ny.div_ceil(2), nz.div_ceil(2)];
    let data = volume.data();
    let mut means = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let (mut sum, mut n) = (0.0f64, 0.0f64);
                for (dk, dj, di) in (0..8).map(|c| (c >> 2 & 1, c >> 1 & 1, c & 1)) {
                    let (x, y, z) = (2 * i + di, 2 * j + dj, 2 * k + dk);
                    if x < nx && y < ny && z < nz {
                        sum += data.get(x + nx * (y + ny * z)) as f64;
                        n += 1.0;
                    }
                }
                means.push(sum / n);
            }
        }
    }
    let halved = match data {
        VoxelData::U8(_) => VoxelData::U8(means.iter().map(|&m| m.round() as u8).collect()),
        VoxelData::U16(_) => VoxelData::U16(means.iter().map(|&m| m.round() as u16).collect()),
        VoxelData::I16(_) => VoxelData::I16(means.iter().map(|&m| m.round() as i16).collect()),
        VoxelData::F32(_) => VoxelData::F32(means.iter().map(|&m| m as f32).collect()),
    };
    let spacing = volume.spacing().map(|s| s * 2.0);
    let source: ScalarType = volume.source_type();
    Volume::new(volume.label(), dims, spacing, halved, source).expect("dims match the means")
}

/// NGFF 0.5's `ome` attribute: axes z, y, x (space) and each level's scale (its spacing).
fn ome_attributes(levels: &[&Volume]) -> serde_json::Value {
    let datasets: Vec<_> = levels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let [sx, sy, sz] = l.spacing();
            json!({"path": i.to_string(), "coordinateTransformations": [{"type": "scale", "scale": [sz, sy, sx]}]})
        })
        .collect();
    json!({
        "version": "0.5",
        "multiscales": [{
            "name": "volslice",
            "axes": [
                {"name": "z", "type": "space"},
                {"name": "y", "type": "space"},
                {"name": "x", "type": "space"}
            ],
            "datasets": datasets
        }]
    })
}

/// Per block of side `chunk` (x fastest): its value range and eq. 10's RMS error at each
/// coarser level, as the planner computes them (`classify::Analysis`).
fn block_statistics(volume: &Volume, chunk: usize) -> serde_json::Value {
    let grid = BlockGrid::new(volume.dims(), chunk.trailing_zeros());
    let analysis = Analysis::new(volume, &grid, true);
    json!({
        "version": 1,
        "block_size": chunk,
        "blocks": grid.counts(),
        "ranges": analysis.ranges,
        "errors": analysis.errors,
    })
}
