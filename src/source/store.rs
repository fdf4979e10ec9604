//! `StoreVolume`: an OME-Zarr multiscale (a folder, or an `http://` URL) read a block at a time
//! through the host cache, planned from the statistics stored beside its voxels. A store
//! `volslice convert` wrote (`"pyramid": "lattice"`) gives each block its planned level's voxels
//! from that level's array; any other is read from level 0. A store without statistics for the
//! block size gets them computed once, a row of blocks at a time, and written beside it
//! (`NAME.ome.zarr.volslice`; remote stores compute them on each open). Pure CPU.

use super::cache::{CacheReport, ChunkCache, ChunkKey};
use super::stats::{self, StatsWriter};
use super::{block_region, BlockVoxels, Kind, PlaneSource, Shape, VolumeSource};
use crate::blocking::{BlockGrid, BlockIndex};
use crate::classify::Analysis;
use crate::volume::ome_zarr::{multiscale, scalar_type};
use crate::volume::voxels::level_index;
use crate::volume::{Brick, Progress, ScalarType, Volume, VolumeError, VoxelData};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use zarrs::array::Array;
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;
use zarrs::storage::storage_adapter::performance_metrics::PerformanceMetricsStorageAdapter;
use zarrs::storage::ReadableStorageTraits;

type Storage = PerformanceMetricsStorageAdapter<dyn ReadableStorageTraits>;

/// One level's array, its dims (x, y, z) and chunk shape (x, y, z).
struct LevelArray {
    array: Array<Storage>,
    dims: [usize; 3],
    chunk: [usize; 3],
}

/// How a store is opened.
#[derive(Clone, Debug)]
pub struct StoreOptions {
    /// The host cache's budget for decoded chunks.
    pub host_budget: u64,
    pub progress: Progress,
}

impl Default for StoreOptions {
    fn default() -> Self {
        StoreOptions {
            host_budget: 1 << 30,
            progress: Progress::default(),
        }
    }
}

/// A multiscale store, streamed.
pub struct StoreVolume {
    name: String,
    storage: Arc<Storage>,
    levels: Vec<LevelArray>,
    /// Whether level k is the lattice of step 2^k (written by `volslice convert`).
    lattice: bool,
    spacing: [f64; 3],
    kind: Kind,
    source_type: ScalarType,
    value_range: (f64, f64),
    cache: ChunkCache,
    /// Where computed statistics are kept (beside a local store).
    sidecar: Option<PathBuf>,
    progress: Progress,
    /// The block ranges of the store's own chunk side, when stored: they tell an absent chunk
    /// that should hold data from one that holds only the fill value.
    native_ranges: Option<(usize, Vec<(f32, f32)>)>,
    fill: f32,
    version: String,
    computed: Mutex<HashMap<usize, (f64, f64)>>,
}

/// Whether `spec` names a store to stream: an `http://` URL, or a local Zarr store.
pub fn is_store(spec: &str) -> bool {
    spec.starts_with("http://") || crate::volume::ome_zarr::is_store(Path::new(spec))
}

impl StoreVolume {
    /// Opens the store at `spec`. `Ok(None)` where its multiscale is not 3D (z, y, x) and must
    /// be read whole by `volume::load`.
    pub fn open(spec: &str, options: &StoreOptions) -> Result<Option<StoreVolume>, VolumeError> {
        let fail = |reason: String| VolumeError::new(spec, reason);
        let (raw, sidecar) = storage_of(spec).map_err(&fail)?;
        let storage = Arc::new(PerformanceMetricsStorageAdapter::new(raw));
        let group = Group::open(storage.clone(), "/")
            .map_err(|e| fail(format!("not a Zarr group: {e}")))?;
        let ms = multiscale(group.attributes()).map_err(&fail)?;
        let names: Vec<&str> = ms.axes.iter().map(|a| a.0.as_str()).collect();
        if names != ["z", "y", "x"] {
            return Ok(None);
        }
        let own = group.attributes().get("volslice");
        let lattice =
            own.and_then(|v| v.get("pyramid")).and_then(|v| v.as_str()) == Some("lattice");
        let count = if lattice { ms.levels.len() } else { 1 };
        let levels = open_levels(&storage, &ms.levels[..count]).map_err(&fail)?;
        let dims = levels[0].dims;
        crate::volume::voxel_count(spec, dims)?;
        let source_type = scalar_type(levels[0].array.data_type()).map_err(&fail)?;
        let kind = match source_type {
            ScalarType::U8 => Kind::U8,
            ScalarType::U16 => Kind::U16,
            ScalarType::I8 | ScalarType::I16 => Kind::I16,
            _ => Kind::F32,
        };
        let fill = fill_value(&levels[0].array);
        let spacing = [2, 1, 0].map(|a| ms.levels[0].scale[a]);
        crate::volume::check_spacing(spacing).map_err(&fail)?;
        let stated_range = own
            .and_then(|v| v.get("value_range"))
            .and_then(|v| serde_json::from_value::<[f64; 2]>(v.clone()).ok());
        let mut volume = StoreVolume {
            name: spec.to_string(),
            storage,
            levels,
            lattice,
            spacing,
            kind,
            source_type,
            value_range: stated_range.map_or((0.0, 0.0), |[a, b]| (a, b)),
            cache: ChunkCache::new(options.host_budget),
            sidecar,
            progress: options.progress.clone(),
            native_ranges: None,
            fill,
            version: ms.version.clone(),
            computed: Mutex::new(HashMap::new()),
        };
        let native = volume.levels[0].chunk[0];
        if native.is_power_of_two() && volume.levels[0].chunk.iter().all(|&c| c == native) {
            let grid = BlockGrid::new(dims, native.trailing_zeros());
            if let Some((analysis, range)) = volume.stored_analysis(&grid)? {
                volume.native_ranges = Some((native, analysis.ranges));
                volume.value_range = range;
            }
        }
        if stated_range.is_none() && volume.native_ranges.is_none() {
            // The value range sets the scene's default TF range: compute the statistics now.
            let grid = BlockGrid::new(dims, 5);
            volume.analysis(&grid, true)?;
        }
        Ok(Some(volume))
    }

    /// Its dims (x, y, z) at level 0.
    pub fn dims(&self) -> [usize; 3] {
        self.levels[0].dims
    }

    /// What `info` says of it, read from metadata and statistics alone.
    pub fn describe(&self) -> Vec<(&'static str, String)> {
        let dims: Vec<String> = self
            .levels
            .iter()
            .map(|l| format!("{}×{}×{}", l.dims[0], l.dims[1], l.dims[2]))
            .collect();
        let stats = match &self.native_ranges {
            Some((side, _)) => {
                format!("stored for {side}³ blocks (planned without reading voxels)")
            }
            None => "none for its chunk side: computed on first use and kept beside it".into(),
        };
        vec![
            (
                "format",
                format!(
                    "OME-Zarr {} multiscale, streamed a block at a time",
                    self.version
                ),
            ),
            (
                "levels",
                match self.lattice {
                    true => format!(
                        "{} on the planner's lattice: {}",
                        dims.len(),
                        dims.join(", ")
                    ),
                    false => format!(
                        "{} (not written by volslice: blocks read from level 0)",
                        dims.join(", ")
                    ),
                },
            ),
            ("chunks", format!("{:?} (x, y, z)", self.levels[0].chunk)),
            ("statistics", stats),
            ("type", self.source_type.to_string()),
        ]
    }

    /// Whether it was written by `volslice convert` (levels on the planner's lattice).
    pub fn is_lattice(&self) -> bool {
        self.lattice
    }

    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Statistics for `grid` from the store, or beside it.
    fn stored_analysis(&self, grid: &BlockGrid) -> Result<Option<stats::Stored>, VolumeError> {
        let fail = |reason: String| VolumeError::new(&self.name, reason);
        if let Some(found) = stats::read(self.storage.clone(), grid).map_err(&fail)? {
            return Ok(Some(found));
        }
        let Some(sidecar) = self.sidecar.as_ref().filter(|p| p.is_dir()) else {
            return Ok(None);
        };
        let store = Arc::new(FilesystemStore::new(sidecar).map_err(|e| fail(e.to_string()))?);
        stats::read(store, grid).map_err(|e| fail(format!("{}: {e}", sidecar.display())))
    }

    /// Computes the statistics for `grid` a row of blocks at a time and keeps them beside the
    /// store (in memory too, for a remote one).
    fn compute_analysis(&self, grid: &BlockGrid) -> Result<(Analysis, (f64, f64)), VolumeError> {
        let fail = |reason: String| VolumeError::new(&self.name, reason);
        log::warn!(
            "{}: no statistics for {}³ blocks; computing them once",
            self.name,
            grid.side()
        );
        let dims = self.dims();
        let mut writer = match &self.sidecar {
            Some(path) => {
                let store = Arc::new(FilesystemStore::new(path).map_err(|e| fail(e.to_string()))?);
                Some(StatsWriter::create(store, grid).map_err(&fail)?)
            }
            None => None,
        };
        let rows = grid.counts()[2];
        let mut analysis = Analysis::none();
        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
        for bz in 0..rows {
            let z0 = bz * grid.side();
            let z1 = (z0 + grid.side()).min(dims[2] - 1);
            let brick = self.read_brick(0, [0, 0, z0], [dims[0] - 1, dims[1] - 1, z1])?;
            let row = stats::row_stats(&brick, grid, bz);
            if let Some(w) = writer.as_mut() {
                w.write_row(bz, &row).map_err(&fail)?;
            }
            for &(lo, hi) in &row.ranges {
                range = (range.0.min(lo as f64), range.1.max(hi as f64));
            }
            analysis.ranges.extend(row.ranges);
            analysis.errors.extend(row.errors);
            analysis.sub_ranges.extend(row.sub_ranges);
            self.progress.report(bz as u64 + 1, rows as u64);
        }
        if let Some(w) = writer {
            w.finish().map_err(&fail)?;
        }
        Ok((analysis, range))
    }

    /// The voxels of level `shift` from `lo` to `hi` (inclusive, the level's indices).
    fn read_brick(&self, shift: u32, lo: [usize; 3], hi: [usize; 3]) -> Result<Brick, VolumeError> {
        let level = &self.levels[shift as usize];
        let size: [usize; 3] = std::array::from_fn(|a| hi[a] + 1 - lo[a]);
        let mut out = empty(self.kind, size.iter().product());
        let c = level.chunk;
        for cz in lo[2] / c[2]..=hi[2] / c[2] {
            for cy in lo[1] / c[1]..=hi[1] / c[1] {
                for cx in lo[0] / c[0]..=hi[0] / c[0] {
                    let chunk = self.chunk(shift, [cz as u64, cy as u64, cx as u64])?;
                    let origin = [cx * c[0], cy * c[1], cz * c[2]];
                    copy_overlap(&chunk, origin, c, &mut out, lo, hi);
                }
            }
        }
        Ok(Brick::new(self.dims(), shift, lo, size, out))
    }

    /// One decoded chunk, through the cache.
    fn chunk(&self, shift: u32, index: [u64; 3]) -> Result<Arc<VoxelData>, VolumeError> {
        let key: ChunkKey = (shift, index);
        self.cache.get_or_load(key, || {
            let name = format!("level {shift} chunk {}/{}/{}", index[0], index[1], index[2]);
            let fail = |reason: String| VolumeError::new(&self.name, format!("{name}: {reason}"));
            let array = &self.levels[shift as usize].array;
            let data = decode_chunk(array, &index).map_err(&fail)?;
            match data {
                Some(d) => Ok(d),
                None if self.absent_chunk_is_lost(shift, index) => Err(fail(
                    "absent, and the statistics say it holds values other than the fill value (a lost chunk)".into(),
                )),
                None => Ok(filled(self.kind, self.fill, self.levels[shift as usize].chunk.iter().product())),
            }
        })
    }

    /// Whether the statistics prove that an absent chunk cannot be all fill value: some block
    /// under it has a range without the fill value.
    fn absent_chunk_is_lost(&self, shift: u32, index: [u64; 3]) -> bool {
        let Some((side, ranges)) = &self.native_ranges else {
            return false;
        };
        let grid = BlockGrid::new(self.dims(), side.trailing_zeros());
        let c = self.levels[shift as usize].chunk;
        let counts = grid.counts();
        let step = 1usize << shift;
        let span = |a: usize, i: u64| {
            let from = i as usize * c[a] * step / side;
            let to = ((i as usize + 1) * c[a] * step)
                .div_ceil(*side)
                .min(counts[a]);
            from..to
        };
        let (xs, ys, zs) = (span(0, index[2]), span(1, index[1]), span(2, index[0]));
        let lost = |b: [usize; 3]| {
            let (lo, hi) = ranges[grid.id(b)];
            self.fill < lo || self.fill > hi
        };
        zs.into_iter()
            .any(|z| ys.clone().any(|y| xs.clone().any(|x| lost([x, y, z]))))
    }
}

/// Each level's array, checked to be 3D.
fn open_levels(
    storage: &Arc<Storage>,
    listed: &[crate::volume::ome_zarr::Level],
) -> Result<Vec<LevelArray>, String> {
    let mut levels = Vec::new();
    for (i, level) in listed.iter().enumerate() {
        let path = format!("/{}", level.path.trim_start_matches('/'));
        let array = Array::open(storage.clone(), &path)
            .map_err(|e| format!("level {i} ({}): {e}", level.path))?;
        let shape = array.shape().to_vec();
        if shape.len() != 3 {
            return Err(format!(
                "level {i} has {} dimensions, the axes name 3",
                shape.len()
            ));
        }
        let chunk = array
            .chunk_shape(&[0, 0, 0])
            .map_err(|e| format!("level {i}: {e}"))?;
        levels.push(LevelArray {
            dims: [2, 1, 0].map(|a| shape[a] as usize),
            chunk: [2, 1, 0].map(|a| chunk[a].get() as usize),
            array,
        });
    }
    Ok(levels)
}

/// The store behind `spec` (a URL or a folder), and where computed statistics are kept.
fn storage_of(spec: &str) -> Result<(Arc<dyn ReadableStorageTraits>, Option<PathBuf>), String> {
    if spec.starts_with("http://") {
        return Ok((Arc::new(super::http::HttpStore::new(spec)?), None));
    }
    let path = Path::new(spec);
    if !path.is_dir() {
        return Err("no such store (a folder)".into());
    }
    let store = FilesystemStore::new(path).map_err(|e| format!("not a Zarr store: {e}"))?;
    Ok((
        Arc::new(store),
        Some(PathBuf::from(format!("{spec}.volslice"))),
    ))
}

fn fill_value(array: &Array<Storage>) -> f32 {
    let bytes = array.fill_value().as_ne_bytes();
    match (array.data_type().fixed_size(), bytes.len()) {
        (_, 1) => match array.data_type() {
            zarrs::array::DataType::Int8 => bytes[0] as i8 as f32,
            _ => bytes[0] as f32,
        },
        (_, 2) => match array.data_type() {
            zarrs::array::DataType::Int16 => i16::from_ne_bytes([bytes[0], bytes[1]]) as f32,
            _ => u16::from_ne_bytes([bytes[0], bytes[1]]) as f32,
        },
        (_, 4) if matches!(array.data_type(), zarrs::array::DataType::Float32) => {
            f32::from_ne_bytes(bytes.try_into().unwrap_or([0; 4]))
        }
        _ => 0.0,
    }
}

fn empty(kind: Kind, count: usize) -> VoxelData {
    filled(kind, 0.0, count)
}

fn filled(kind: Kind, value: f32, count: usize) -> VoxelData {
    match kind {
        Kind::U8 => VoxelData::U8(vec![value as u8; count]),
        Kind::U16 => VoxelData::U16(vec![value as u16; count]),
        Kind::I16 => VoxelData::I16(vec![value as i16; count]),
        Kind::F32 => VoxelData::F32(vec![value; count]),
    }
}

/// A chunk's voxels in their in-memory form, or `None` where it is absent.
fn decode_chunk(array: &Array<Storage>, index: &[u64; 3]) -> Result<Option<VoxelData>, String> {
    use zarrs::array::DataType as T;
    macro_rules! take {
        ($t:ty, $variant:ident, $into:expr) => {
            array
                .retrieve_chunk_elements_if_exists::<$t>(index)
                .map_err(|e| e.to_string())?
                .map(|v| VoxelData::$variant(v.into_iter().map($into).collect()))
        };
    }
    Ok(match array.data_type() {
        T::UInt8 => take!(u8, U8, |v| v),
        T::UInt16 => take!(u16, U16, |v| v),
        T::Int16 => take!(i16, I16, |v| v),
        T::Int8 => take!(i8, I16, i16::from),
        T::Float32 => take!(f32, F32, |v| v),
        T::UInt32 => take!(u32, F32, |v| v as f32),
        T::Int32 => take!(i32, F32, |v| v as f32),
        T::Float64 => take!(f64, F32, |v| v as f32),
        other => return Err(format!("data type {other:?} is not read")),
    })
}

/// Copies the part of `chunk` (at `origin`, `shape` a side) inside [lo, hi] into `out`.
fn copy_overlap(
    chunk: &VoxelData,
    origin: [usize; 3],
    shape: [usize; 3],
    out: &mut VoxelData,
    lo: [usize; 3],
    hi: [usize; 3],
) {
    let size: [usize; 3] = std::array::from_fn(|a| hi[a] + 1 - lo[a]);
    let from: [usize; 3] = std::array::from_fn(|a| origin[a].max(lo[a]));
    let to: [usize; 3] = std::array::from_fn(|a| (origin[a] + shape[a] - 1).min(hi[a]));
    let row = to[0] + 1 - from[0];
    for z in from[2]..=to[2] {
        for y in from[1]..=to[1] {
            let src =
                (from[0] - origin[0]) + shape[0] * ((y - origin[1]) + shape[1] * (z - origin[2]));
            let dst = (from[0] - lo[0]) + size[0] * ((y - lo[1]) + size[1] * (z - lo[2]));
            match (chunk, &mut *out) {
                (VoxelData::U8(s), VoxelData::U8(d)) => {
                    d[dst..dst + row].copy_from_slice(&s[src..src + row])
                }
                (VoxelData::U16(s), VoxelData::U16(d)) => {
                    d[dst..dst + row].copy_from_slice(&s[src..src + row])
                }
                (VoxelData::I16(s), VoxelData::I16(d)) => {
                    d[dst..dst + row].copy_from_slice(&s[src..src + row])
                }
                (VoxelData::F32(s), VoxelData::F32(d)) => {
                    d[dst..dst + row].copy_from_slice(&s[src..src + row])
                }
                _ => unreachable!("a chunk is decoded into the store's kind"),
            }
        }
    }
}

impl Shape for StoreVolume {
    fn label(&self) -> &str {
        &self.name
    }
    fn dims(&self) -> [usize; 3] {
        self.levels[0].dims
    }
    fn spacing(&self) -> [f64; 3] {
        self.spacing
    }
    fn kind(&self) -> Kind {
        self.kind
    }
}

impl VolumeSource for StoreVolume {
    fn value_range(&self) -> (f64, f64) {
        let computed = self.computed.lock().unwrap_or_else(|p| p.into_inner());
        computed
            .values()
            .next()
            .copied()
            .unwrap_or(self.value_range)
    }
    fn in_memory(&self) -> Option<&Volume> {
        None
    }
    fn analysis(&self, grid: &BlockGrid, decimate: bool) -> Result<Analysis, VolumeError> {
        let (mut analysis, range) = match self.stored_analysis(grid)? {
            Some(found) => found,
            None => self.compute_analysis(grid)?,
        };
        self.computed
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(grid.side(), range);
        if !decimate {
            let n = grid.log2() as usize;
            for e in &mut analysis.errors {
                e.iter_mut().take(n).for_each(|x| *x = f64::INFINITY);
            }
        }
        Ok(analysis)
    }
    fn block_voxels(
        &self,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> Result<BlockVoxels<'_>, VolumeError> {
        let shift = if gradients || !self.lattice {
            0
        } else {
            shift.min(self.levels.len() as u32 - 1)
        };
        let (lo, hi) = block_region(grid, b, usize::from(gradients));
        let d = self.dims();
        let lo_k = std::array::from_fn(|a| level_index(lo[a], d[a], shift));
        let hi_k = std::array::from_fn(|a| level_index(hi[a], d[a], shift));
        Ok(BlockVoxels::Brick(self.read_brick(shift, lo_k, hi_k)?))
    }
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError> {
        let shift = self.levels.len() as u32 - 1;
        let d = self.levels[shift as usize].dims;
        let brick = self.read_brick(shift, [0; 3], d.map(|n| n - 1))?;
        let (lo, hi) = VolumeSource::value_range(self);
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        let data = brick.data();
        let mut counts = vec![0usize; bins.max(1)];
        for i in 0..data.len() {
            let t = (data.get(i) as f64 - lo) / width;
            counts[((t * bins as f64).max(0.0) as usize).min(bins - 1)] += 1;
        }
        Ok(counts
            .into_iter()
            .map(|c| c as f64 / data.len() as f64)
            .collect())
    }
    fn cache_report(&self) -> Option<CacheReport> {
        let mut report = self.cache.report();
        report.chunks_read = self.storage.reads() as u64;
        report.bytes_read = self.storage.bytes_read() as u64;
        Some(report)
    }
}

impl PlaneSource for StoreVolume {
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError> {
        let d = self.dims();
        let brick = self.read_brick(0, [0, 0, z], [d[0] - 1, d[1] - 1, z])?;
        let volume = Volume::new(
            &self.name,
            [d[0], d[1], 1],
            self.spacing,
            brick.data().clone(),
            self.source_type,
        )?;
        PlaneSource::plane(&volume, 0, shift)
    }
}
