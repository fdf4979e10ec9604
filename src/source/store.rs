//! `StoreVolume`: an OME-Zarr multiscale (a folder, or an `http://` URL) read a block at a time
//! through the host cache, planned from the statistics stored beside its voxels. A store
//! `volslice convert` wrote (`"pyramid": "lattice"`) gives each block its planned level's voxels
//! from that level's array; any other is read from level 0. A store without statistics for the
//! block size gets them computed once, a row of blocks at a time, and written beside it
//! (`NAME.ome.zarr.volslice`; remote stores compute them on each open). Pure CPU.

use super::cache::{CacheReport, ChunkCache};
use super::chunks::{Chunks, LevelArray, Prefetcher, Storage};
use super::host::{self, HostBudget, StatisticsCost};
use super::http::{HttpActivity, HttpOptions, HttpStore};
use super::object::{is_object_url, ObjectStorage};
use super::stats::{self, StatsWriter};
use super::{block_region, BlockVoxels, Kind, PlaneSource, Shape, VolumeSource};
use crate::blocking::Analysis;
use crate::blocking::{BlockGrid, BlockIndex};
use crate::units::format_bytes;
use crate::volume::input::HostLimits;
use crate::volume::ome_zarr::{multiscale, other_axes, scalar_type, unless_partial, Multiscale};
use crate::volume::voxels::level_index;
use crate::volume::{Progress, Provenance, ScalarType, Selection, Volume, VolumeError, VoxelData};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zarrs::array::{Array, ArrayShardedExt, ArrayShardedReadableExtCache};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;
use zarrs::storage::storage_adapter::performance_metrics::PerformanceMetricsStorageAdapter;
use zarrs::storage::ReadableStorageTraits;

/// How a store is opened.
#[derive(Clone, Debug)]
pub struct StoreOptions {
    /// The host limit and the cache's share of it.
    pub host: HostBudget,
    pub progress: Progress,
    /// For `http://` stores: deadlines, retries and what is in flight.
    pub http: HttpOptions,
}

impl Default for StoreOptions {
    fn default() -> Self {
        let limit = HostLimits::default().max_bytes;
        StoreOptions {
            host: HostBudget {
                limit,
                cache: host::default_cache(limit),
            },
            progress: Progress::default(),
            http: HttpOptions::default(),
        }
    }
}

/// Which image of a store with time or channel axes is streamed: the time point and channel
/// (0 where not given; a channel not asked for among several is said, as `volume::load` says it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StoreAt {
    pub time: Option<usize>,
    pub channel: Option<usize>,
}

/// About how many voxels a store's histogram reads, at most: a sample of its coarsest level
/// where that is larger.
const HISTOGRAM_VOXELS: u64 = 1 << 24;

/// The block sides a store's statistics may be computed for, smallest first.
const COMPUTED_SIDES: [usize; 3] = [32, 64, 128];

/// A multiscale store, streamed.
pub struct StoreVolume {
    name: String,
    storage: Arc<Storage>,
    chunks: Arc<Chunks>,
    prefetcher: Prefetcher,
    /// Whether level k is the lattice of step 2^k (written by `volslice convert`).
    lattice: bool,
    spacing: [f64; 3],
    source_type: ScalarType,
    value_range: (f64, f64),
    /// Where computed statistics are kept (beside a local store).
    sidecar: Option<PathBuf>,
    progress: Progress,
    version: String,
    computed: Mutex<HashMap<usize, (f64, f64)>>,
    /// The block sides whose statistics the store holds, smallest first.
    stats_sides: Vec<usize>,
    host: HostBudget,
    /// A remote store's GETs: what is in flight (`None` for a local store).
    activity: Option<Arc<HttpActivity>>,
    /// Where this image's statistics live (`stats::prefix`).
    stats_prefix: String,
    /// (the time point streamed, how many the store holds), where it has a time axis; likewise
    /// the channel.
    time: Option<(usize, usize)>,
    channel: Option<(usize, usize)>,
    /// What was picked of the store (its time point and channel), as a file's provenance says
    /// it: what a saved scene names.
    provenance: Provenance,
}

/// The block sides the volslice attributes `own` say statistics are stored for, with `native`
/// (the chunk side, where its statistics were found), smallest first; sides the renderer does
/// not draw are left out.
fn stats_sides(own: Option<&serde_json::Value>, native: Option<usize>) -> Vec<usize> {
    let mut sides: Vec<usize> = own
        .and_then(|v| v.get("block_sizes"))
        .and_then(|v| serde_json::from_value(v.clone()).ok())
        .unwrap_or_default();
    sides.extend(native.filter(|n| !sides.contains(n)));
    sides.retain(|s| s.is_power_of_two() && (8..=128).contains(s));
    sides.sort_unstable();
    sides
}

/// Of the stored block sides `sides` (smallest first), the smallest that gives a volume of
/// `dims` at most `FEW_BLOCKS` blocks (what every device allows one allocation each, and what
/// `convert` stores statistics down to), or else the largest. Past it, each block image's own
/// cost outweighs what finer blocks save: on lavapipe 4.4 KB of host memory and 43 µs to make,
/// which at 2048³ in 32³ blocks came to 1.1 GiB and 11 s before the first image.
fn preferred_side(dims: [usize; 3], sides: &[usize]) -> Option<usize> {
    use super::write::FEW_BLOCKS;
    let few = |side: &&usize| BlockGrid::new(dims, side.trailing_zeros()).len() <= FEW_BLOCKS;
    sides.iter().find(few).or(sides.last()).copied()
}

/// How many chunks the prefetcher reads at once: a remote store's GETs side by side (their time
/// is the network's), a local store's one at a time.
fn prefetch_parallel(spec: &str) -> usize {
    match super::is_remote(spec) {
        true => 8,
        false => 1,
    }
}

/// Refuses chunks that one by one would not fit the host cache (a chunk is decoded whole).
fn check_chunks(levels: &[LevelArray], kind: Kind, host: HostBudget) -> Result<(), String> {
    for (i, level) in levels.iter().enumerate() {
        let voxels = level.chunk.iter().map(|&c| c as u64).product::<u64>();
        let bytes = voxels.saturating_mul(kind.bytes() as u64);
        if bytes > host.cache {
            let [x, y, z] = level.chunk;
            return Err(format!(
                "level {i}'s chunks of {x}×{y}×{z} voxels take {} each decoded, over the host \
                 cache {} (--host-budget; at most --max-host-memory {})",
                format_bytes(bytes),
                format_bytes(host.cache),
                format_bytes(host.limit)
            ));
        }
    }
    Ok(())
}

/// Refuses reading the value ranges of `grid`'s blocks (what opening a store reads of its
/// statistics) where they would not fit beside the cache.
/// The type a stored type is drawn in: the renderer's kinds hold every value of it.
fn drawn_kind(source_type: ScalarType) -> Kind {
    match source_type {
        ScalarType::U8 => Kind::U8,
        ScalarType::U16 => Kind::U16,
        ScalarType::I8 | ScalarType::I16 => Kind::I16,
        _ => Kind::F32,
    }
}

/// Where an image's stored block ranges are looked for: its statistics in the store, or else
/// in the sidecar beside it.
struct RangeSource<'a> {
    spec: &'a str,
    storage: &'a Arc<Storage>,
    sidecar: Option<&'a Path>,
    prefix: &'a str,
    host: HostBudget,
}

impl RangeSource<'_> {
    /// The ranges of the blocks of the chunks' side (and the image's value range), where the
    /// chunks are cubes of a power of two and statistics for that side are stored.
    fn read(
        &self,
        dims: [usize; 3],
        chunk: [usize; 3],
    ) -> Result<Option<stats::StoredRanges>, VolumeError> {
        let native = chunk[0];
        if !native.is_power_of_two() || chunk.iter().any(|&c| c != native) {
            return Ok(None);
        }
        let grid = BlockGrid::new(dims, native.trailing_zeros());
        check_ranges(&grid, self.host).map_err(|e| VolumeError::new(self.spec, e))?;
        let read = |s| stats::read_ranges(s, self.prefix, &grid);
        from_store_or_sidecar(self.spec, self.storage, self.sidecar, read)
    }
}

fn check_ranges(grid: &BlockGrid, host: HostBudget) -> Result<(), String> {
    let bytes = grid.len() as u64 * std::mem::size_of::<(f32, f32)>() as u64;
    match bytes.saturating_add(host.cache) > host.limit {
        true => Err(format!(
            "the value ranges of its {} blocks of {}³ take {}, and the host cache {} \
             (--host-budget), over the host-memory limit {} (--max-host-memory)",
            grid.len(),
            grid.side(),
            format_bytes(bytes),
            format_bytes(host.cache),
            format_bytes(host.limit)
        )),
        false => Ok(()),
    }
}

/// Whether `spec` names a store to stream: an `http://` URL, or a local Zarr store.
pub fn is_store(spec: &str) -> bool {
    super::is_remote(spec) || crate::volume::ome_zarr::is_store(Path::new(spec))
}

impl StoreVolume {
    /// Opens the store at `spec`: its image at time point 0, channel 0.
    pub fn open(spec: &str, options: &StoreOptions) -> Result<Option<StoreVolume>, VolumeError> {
        Self::open_at(spec, options, StoreAt::default())
    }

    /// Opens image `at` of the store at `spec`. `Ok(None)` where it cannot be streamed and must
    /// be read whole by `volume::load`: axes other than a time and a channel axis before z, y,
    /// x, or chunks deeper than 1 along those two.
    pub fn open_at(
        spec: &str,
        options: &StoreOptions,
        at: StoreAt,
    ) -> Result<Option<StoreVolume>, VolumeError> {
        let fail = |reason: String| VolumeError::new(spec, reason);
        let (raw, sidecar) = storage_of(spec, &options.http).map_err(&fail)?;
        let storage = Arc::new(PerformanceMetricsStorageAdapter::new(raw));
        let partial = |reason| match super::is_remote(spec) {
            true => reason,
            false => unless_partial(Path::new(spec), reason),
        };
        let group = Group::open(storage.clone(), "/").map_err(|e| match e {
            // A store that cannot be reached is not a store that is no Zarr group.
            zarrs::group::GroupCreateError::StorageError(e) => fail(e.to_string()),
            e => fail(partial(format!("not a Zarr group: {e}"))),
        })?;
        let ms = multiscale(group.attributes()).map_err(|e| fail(partial(e)))?;
        let Some(lead_kinds) = lead_axes(&ms) else {
            return Ok(None);
        };
        let own = group.attributes().get("volslice");
        let lattice =
            own.and_then(|v| v.get("pyramid")).and_then(|v| v.as_str()) == Some("lattice");
        let count = if lattice { ms.levels.len() } else { 1 };
        let Some(levels) = open_levels(&storage, &ms, count, at).map_err(&fail)? else {
            return Ok(None);
        };
        let lead = &levels[0].lead;
        let axis = |kind: &str| {
            let i = lead_kinds.iter().position(|k| k == kind)?;
            let n = levels[0].array.shape()[i] as usize;
            Some((lead[i] as usize, n))
        };
        let (time, channel) = (axis("time"), axis("channel"));
        let stats_prefix = stats::prefix(
            &lead_kinds
                .iter()
                .zip(lead)
                .map(|(k, &i)| (k.as_str(), i))
                .collect::<Vec<_>>(),
        );
        let dims = levels[0].dims;
        crate::volume::voxel_count(spec, dims)?;
        let source_type = scalar_type(levels[0].array.data_type()).map_err(&fail)?;
        let kind = drawn_kind(source_type);
        options.host.check_cache().map_err(&fail)?;
        check_chunks(&levels, kind, options.host).map_err(&fail)?;
        let fill = fill_value(&levels[0].array);
        let spatial = lead_kinds.len();
        let spacing = [2, 1, 0].map(|a| ms.levels[0].scale[spatial + a]);
        crate::volume::check_spacing(spacing).map_err(&fail)?;
        let stated_range = own
            .and_then(|v| v.get("value_range"))
            .and_then(|v| serde_json::from_value::<[f64; 2]>(v.clone()).ok());
        let native = levels[0].chunk[0];
        let stored = RangeSource {
            spec,
            storage: &storage,
            sidecar: sidecar.as_deref(),
            prefix: &stats_prefix,
            host: options.host,
        };
        let (native_ranges, value_range) = match stored.read(dims, levels[0].chunk)? {
            Some((ranges, range)) => (Some((native, ranges)), range),
            None => (None, stated_range.map_or((0.0, 0.0), |[a, b]| (a, b))),
        };
        let found_stats = native_ranges.is_some();
        let stats_sides = stats_sides(own, found_stats.then_some(native));
        let chunks = Arc::new(Chunks {
            name: spec.to_string(),
            levels,
            kind,
            fill,
            cache: ChunkCache::new(options.host.cache),
            native_ranges,
            failed: Default::default(),
        });
        let volume = StoreVolume {
            name: spec.to_string(),
            storage,
            prefetcher: Prefetcher::start(chunks.clone(), prefetch_parallel(spec)),
            chunks,
            lattice,
            spacing,
            source_type,
            value_range,
            sidecar,
            progress: options.progress.clone(),
            version: ms.version.clone(),
            computed: Mutex::new(HashMap::new()),
            stats_sides,
            host: options.host,
            activity: super::is_remote(spec).then(|| options.http.activity.clone()),
            stats_prefix,
            time,
            channel,
            provenance: Provenance {
                format: format!("OME-Zarr {} multiscale, streamed", ms.version),
                frames: time,
                channels: channel.filter(|&(_, n)| n > 1),
                selection: Selection {
                    frame: at.time,
                    channel: at.channel,
                    ..Selection::default()
                },
                ..Provenance::default()
            },
        };
        if stated_range.is_none() && !found_stats {
            // The value range sets the scene's default TF range: compute the statistics now, for
            // the block size they will be drawn in.
            let side = volume.computed_side().unwrap_or(COMPUTED_SIDES[0]);
            let grid = BlockGrid::new(dims, side.trailing_zeros());
            volume.check_statistics(&grid, true)?;
            volume.analysis(&grid, true)?;
        }
        Ok(Some(volume))
    }

    /// Its dims (x, y, z) at level 0.
    pub fn dims(&self) -> [usize; 3] {
        self.chunks.levels[0].dims
    }

    /// What `info` says of it, read from metadata and statistics alone.
    pub fn describe(&self) -> Vec<(&'static str, String)> {
        let dims: Vec<String> = self
            .chunks
            .levels
            .iter()
            .map(|l| format!("{}×{}×{}", l.dims[0], l.dims[1], l.dims[2]))
            .collect();
        let stats = match (&self.chunks.native_ranges, self.stats_sides.as_slice()) {
            (Some(_), sides) => format!(
                "stored for {} blocks (planned without reading voxels); drawn in {}³ blocks by default",
                sides.iter().map(|s| format!("{s}³")).collect::<Vec<_>>().join(", "),
                self.preferred_block_size().unwrap_or(sides[0])
            ),
            (None, _) => {
                "none for its chunk side: computed on first use and kept beside it".into()
            }
        };
        let mut lines = vec![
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
            (
                "chunks",
                format!("{:?} (x, y, z)", self.chunks.levels[0].chunk),
            ),
            ("statistics", stats),
            ("type", self.source_type.to_string()),
        ];
        if let Some((t, n)) = self.time {
            lines.push((
                "time",
                format!("{n} time points (t = {t} streamed; --time T picks another)"),
            ));
        }
        if let Some((c, n)) = self.channel {
            lines.push((
                "channels",
                format!("{n} (c = {c} streamed; --channel C picks another, --channel all draws them together)"),
            ));
        }
        lines
    }

    /// Waits until the prefetcher has read all it was asked for.
    pub fn settle(&self) {
        self.prefetcher.settle();
    }

    /// Which level `block_voxels` reads for block `b` at `shift`, and the region of it
    /// (inclusive, that level's indices).
    fn block_region(
        &self,
        grid: &BlockGrid,
        b: BlockIndex,
        shift: u32,
        gradients: bool,
    ) -> (u32, [usize; 3], [usize; 3]) {
        let shift = if gradients || !self.lattice {
            0
        } else {
            shift.min(self.chunks.levels.len() as u32 - 1)
        };
        let (lo, hi) = block_region(grid, b, usize::from(gradients));
        let d = self.dims();
        let lo_k = std::array::from_fn(|a| level_index(lo[a], d[a], shift));
        let hi_k = std::array::from_fn(|a| level_index(hi[a], d[a], shift));
        (shift, lo_k, hi_k)
    }

    /// Whether it was written by `volslice convert` (levels on the planner's lattice).
    pub fn is_lattice(&self) -> bool {
        self.lattice
    }

    pub fn levels(&self) -> usize {
        self.chunks.levels.len()
    }

    /// What `grid`'s statistics take of host memory; `computing` where the store lacks them.
    fn statistics_cost(&self, grid: &BlockGrid, computing: bool) -> StatisticsCost {
        StatisticsCost::new(grid, self.dims(), self.chunks.kind.bytes(), computing)
    }

    /// Refuses `grid`'s statistics where they would not fit the host limit, naming a block size
    /// whose would.
    fn check_statistics(&self, grid: &BlockGrid, computing: bool) -> Result<(), VolumeError> {
        let cost = self.statistics_cost(grid, computing);
        let alternatives: Vec<StatisticsCost> = COMPUTED_SIDES
            .iter()
            .chain(&self.stats_sides)
            .filter(|&&side| side > grid.side())
            .map(|&side| {
                let other = BlockGrid::new(self.dims(), side.trailing_zeros());
                self.statistics_cost(&other, !self.stats_sides.contains(&side))
            })
            .collect();
        self.host
            .check(&cost, &alternatives)
            .map_err(|e| VolumeError::new(&self.name, e))
    }

    /// For a store without statistics: the smallest block side whose statistics can be computed
    /// within the host limit, where one can.
    fn computed_side(&self) -> Option<usize> {
        COMPUTED_SIDES.into_iter().find(|&side| {
            let grid = BlockGrid::new(self.dims(), side.trailing_zeros());
            self.host.fits(&self.statistics_cost(&grid, true))
        })
    }

    /// Statistics for `grid` from the store, or beside it.
    fn stored_analysis(&self, grid: &BlockGrid) -> Result<Option<stats::Stored>, VolumeError> {
        let read = |s| stats::read(s, &self.stats_prefix, grid);
        from_store_or_sidecar(&self.name, &self.storage, self.sidecar.as_deref(), read)
    }

    /// (the channel streamed, how many the store holds), where it has a channel axis.
    pub fn channel(&self) -> Option<(usize, usize)> {
        self.channel
    }

    /// Computes the statistics for `grid` a row of blocks at a time and keeps them beside the
    /// store (in memory too, for a remote one).
    fn compute_analysis(&self, grid: &BlockGrid) -> Result<(Analysis, (f64, f64)), VolumeError> {
        let fail = |reason: String| VolumeError::new(&self.name, reason);
        self.check_statistics(grid, true)?;
        log::warn!(
            "{}: no statistics for {}³ blocks; computing them once, a row of blocks at a time",
            self.name,
            grid.side()
        );
        let dims = self.dims();
        let mut writer = match &self.sidecar {
            Some(path) => {
                let store = Arc::new(FilesystemStore::new(path).map_err(|e| fail(e.to_string()))?);
                let prefix = &self.stats_prefix;
                Some(StatsWriter::create(store, prefix, grid, self.chunks.kind).map_err(&fail)?)
            }
            None => None,
        };
        let rows = grid.counts()[2];
        let mut analysis = Analysis::none();
        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
        for bz in 0..rows {
            let z0 = bz * grid.side();
            let z1 = (z0 + grid.side()).min(dims[2] - 1);
            let brick = self
                .chunks
                .read_brick(0, [0, 0, z0], [dims[0] - 1, dims[1] - 1, z1])?;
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
}

/// What `read` finds in the store at `name`, or else in its sidecar.
fn from_store_or_sidecar<T>(
    name: &str,
    storage: &Arc<Storage>,
    sidecar: Option<&Path>,
    read: impl Fn(Arc<dyn ReadableStorageTraits>) -> Result<Option<T>, String>,
) -> Result<Option<T>, VolumeError> {
    let fail = |reason: String| VolumeError::new(name, reason);
    if let Some(found) = read(storage.clone()).map_err(&fail)? {
        return Ok(Some(found));
    }
    let Some(sidecar) = sidecar.filter(|p| p.is_dir()) else {
        return Ok(None);
    };
    let store = Arc::new(FilesystemStore::new(sidecar).map_err(|e| fail(e.to_string()))?);
    read(store).map_err(|e| fail(format!("{}: {e}", sidecar.display())))
}

/// The kinds of the axes before z, y, x ("time", "channel"), where a store can be streamed: the
/// last three axes z, y, x, and before them at most one time and one channel axis.
fn lead_axes(ms: &Multiscale) -> Option<Vec<String>> {
    let names: Vec<&str> = ms.axes.iter().map(|a| a.0.as_str()).collect();
    let spatial = names.len().checked_sub(3)?;
    let kinds: Vec<String> = ms.axes[..spatial].iter().map(|a| a.1.clone()).collect();
    let one_each = ["time", "channel"]
        .iter()
        .all(|k| kinds.iter().filter(|x| x == k).count() <= 1);
    let known = kinds.iter().all(|k| k == "time" || k == "channel");
    (names[spatial..] == ["z", "y", "x"] && one_each && known).then_some(kinds)
}

/// The first `count` levels' arrays, each with the indices `at` reads on the axes before z
/// (checked against the axes' lengths); `None` where a chunk is deeper than 1 along one of them
/// (such a store is read whole).
fn open_levels(
    storage: &Arc<Storage>,
    ms: &Multiscale,
    count: usize,
    at: StoreAt,
) -> Result<Option<Vec<LevelArray>>, String> {
    let mut levels: Vec<LevelArray> = Vec::new();
    for (i, level) in ms.levels[..count].iter().enumerate() {
        let path = format!("/{}", level.path.trim_start_matches('/'));
        let array = Array::open(storage.clone(), &path)
            .map_err(|e| format!("level {i} ({}): {e}", level.path))?;
        let shape = array.shape().to_vec();
        if shape.len() != ms.axes.len() {
            return Err(format!(
                "level {i} has {} dimensions, the axes name {}",
                shape.len(),
                ms.axes.len()
            ));
        }
        let spatial = shape.len() - 3;
        // Level 0 checks (and says) what `at` picks; every other level must agree with it.
        let lead = match levels.first() {
            None => {
                let picks = (at.time, at.channel);
                other_axes(ms, &shape, [spatial + 2, spatial + 1, spatial], picks)?[..spatial]
                    .to_vec()
            }
            Some(first) if shape[..spatial] == first.array.shape()[..spatial] => first.lead.clone(),
            Some(first) => {
                return Err(format!(
                    "level {i}'s shape {shape:?} disagrees with level 0's {:?} before z",
                    first.array.shape()
                ))
            }
        };
        // A shard whose only codec is the sharding is read an inner chunk at a time; one with
        // codecs outside the sharding (a transpose, a compression of the whole shard) whole.
        let inner = match array.is_exclusively_sharded() {
            true => array.effective_inner_chunk_shape(),
            false => None,
        };
        let chunk = match &inner {
            Some(inner) => inner.to_vec(),
            None => array
                .chunk_shape(&vec![0; shape.len()])
                .map_err(|e| format!("level {i}: {e}"))?
                .to_vec(),
        };
        if chunk[..spatial].iter().any(|c| c.get() != 1) {
            return Ok(None);
        }
        levels.push(LevelArray {
            dims: [2, 1, 0].map(|a| shape[spatial + a] as usize),
            chunk: [2, 1, 0].map(|a| chunk[spatial + a].get() as usize),
            shards: inner.map(|_| ArrayShardedReadableExtCache::new(&array)),
            array,
            lead,
        });
    }
    Ok(Some(levels))
}

/// The store behind `spec` (a URL or a folder), and where computed statistics are kept.
fn storage_of(
    spec: &str,
    http: &HttpOptions,
) -> Result<(Arc<dyn ReadableStorageTraits>, Option<PathBuf>), String> {
    if is_object_url(spec) {
        return Ok((Arc::new(ObjectStorage::new(spec, http)?), None));
    }
    if super::is_remote(spec) {
        return Ok((Arc::new(HttpStore::new(spec, http)?), None));
    }
    let path = Path::new(spec);
    if !path.is_dir() {
        return Err(match super::staging::interrupted_hint(path) {
            Some(hint) => format!("no such store: {hint}"),
            None => "no such store (a folder)".into(),
        });
    }
    let store = FilesystemStore::new(path).map_err(|e| format!("not a Zarr store: {e}"))?;
    Ok((Arc::new(store), Some(super::staging::sidecar_path(path))))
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

impl Shape for StoreVolume {
    fn label(&self) -> &str {
        &self.name
    }
    fn dims(&self) -> [usize; 3] {
        self.chunks.levels[0].dims
    }
    fn spacing(&self) -> [f64; 3] {
        self.spacing
    }
    fn kind(&self) -> Kind {
        self.chunks.kind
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
        self.check_statistics(grid, false)?;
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
        let (shift, lo, hi) = self.block_region(grid, b, shift, gradients);
        Ok(BlockVoxels::Brick(self.chunks.read_brick(shift, lo, hi)?))
    }
    fn preferred_block_size(&self) -> Option<usize> {
        match self.stats_sides.is_empty() {
            true => self.computed_side(),
            false => preferred_side(self.dims(), &self.stats_sides),
        }
    }
    fn block_ready(&self, grid: &BlockGrid, b: BlockIndex, shift: u32, gradients: bool) -> bool {
        // A local store's reads are the disk's and are read in parallel by the foreground
        // faster than ahead: only a remote store's may stall.
        if self.activity.is_none() {
            return true;
        }
        let (shift, lo, hi) = self.block_region(grid, b, shift, gradients);
        self.chunks.ready(shift, lo, hi)
    }
    fn waiting_for(&self) -> Option<String> {
        let snapshot = self.activity.as_ref()?.snapshot();
        let (_, waited) = snapshot.stalled.as_ref()?;
        (*waited >= Duration::from_millis(500)).then(|| format!("{}: {snapshot}", self.name))
    }
    fn prefetch(&self, grid: &BlockGrid, blocks: &[(BlockIndex, u32)], gradients: bool) {
        // At most half the cache ahead, so that prefetching never evicts what a step in
        // progress reads.
        let room = self.chunks.cache.budget() / 2;
        let (mut keys, mut seen, mut bytes) = (Vec::new(), HashSet::new(), 0);
        'blocks: for &(b, shift) in blocks {
            let (shift, lo, hi) = self.block_region(grid, b, shift, gradients);
            for key in self.chunks.keys(shift, lo, hi) {
                if seen.insert(key) {
                    bytes += self.chunks.chunk_bytes(shift);
                    if bytes > room {
                        break 'blocks;
                    }
                    keys.push(key);
                }
            }
        }
        self.prefetcher.request(keys);
    }
    fn histogram(&self, bins: usize) -> Result<Vec<f64>, VolumeError> {
        // From the coarsest level, a slab of chunks at a time; where that level is large (a
        // store with one level), from evenly spaced slabs of about HISTOGRAM_VOXELS in all.
        let shift = self.chunks.levels.len() as u32 - 1;
        let level = &self.chunks.levels[shift as usize];
        let [nx, ny, nz] = level.dims;
        let depth = level.chunk[2].min(16).min(nz);
        let slabs = nz.div_ceil(depth);
        let per_slab = (nx * ny * depth) as u64;
        let wanted = HISTOGRAM_VOXELS.div_ceil(per_slab).clamp(1, slabs as u64) as usize;
        let (lo, hi) = VolumeSource::value_range(self);
        let width = (hi - lo).max(f64::MIN_POSITIVE);
        let bins = bins.max(1);
        let mut counts = vec![0usize; bins];
        let mut total = 0;
        for slab in (0..wanted).map(|i| i * slabs / wanted) {
            let z0 = slab * depth;
            let z1 = (z0 + depth).min(nz) - 1;
            let brick = self
                .chunks
                .read_brick(shift, [0, 0, z0], [nx - 1, ny - 1, z1])?;
            let data = brick.data();
            for i in 0..data.len() {
                let t = (data.get(i) as f64 - lo) / width;
                counts[((t * bins as f64).max(0.0) as usize).min(bins - 1)] += 1;
            }
            total += data.len();
        }
        Ok(counts
            .into_iter()
            .map(|c| c as f64 / total as f64)
            .collect())
    }
    fn time_points(&self) -> Option<(usize, usize)> {
        self.time
    }
    fn source_provenance(&self) -> Option<&Provenance> {
        Some(&self.provenance)
    }
    fn cache_report(&self) -> Option<CacheReport> {
        let mut report = self.chunks.cache.report();
        report.chunks_read = self.storage.reads() as u64;
        report.bytes_read = self.storage.bytes_read() as u64;
        Some(report)
    }
}

impl PlaneSource for StoreVolume {
    fn plane(&self, z: usize, shift: u32) -> Result<VoxelData, VolumeError> {
        let d = self.dims();
        let brick = self
            .chunks
            .read_brick(0, [0, 0, z], [d[0] - 1, d[1] - 1, z])?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_store_is_drawn_in_the_smallest_stored_blocks_that_are_not_too_many() {
        // 2048³: 262 144 blocks of 32³, 32 768 of 64³, 4096 of 128³.
        assert_eq!(preferred_side([2048; 3], &[32, 64, 128]), Some(128));
        assert_eq!(preferred_side([1024; 3], &[32, 64]), Some(64));
        assert_eq!(preferred_side([512; 3], &[32]), Some(32));
        // None few enough: the largest there is.
        assert_eq!(preferred_side([4096; 3], &[32, 64]), Some(64));
        assert_eq!(preferred_side([512; 3], &[]), None);
    }
}
