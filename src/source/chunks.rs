//! The chunks of a store's levels, decoded through the host cache, and the prefetcher: a
//! thread of its own that reads the chunks the renderer will ask for next while it uploads and
//! draws what it has, so that a streaming step finds them decoded. Pure CPU.

use super::cache::{ChunkCache, ChunkKey};
use super::Kind;
use crate::blocking::BlockGrid;
use crate::volume::input::try_vec_with_capacity;
use crate::volume::{Brick, VolumeError, VoxelData};
use std::collections::HashSet;
use std::sync::{Arc, Condvar, Mutex};
use zarrs::array::codec::CodecOptions;
use zarrs::array::{Array, ArrayShardedReadableExt, ArrayShardedReadableExtCache};
use zarrs::storage::storage_adapter::performance_metrics::PerformanceMetricsStorageAdapter;
use zarrs::storage::ReadableStorageTraits;

pub(super) type Storage = PerformanceMetricsStorageAdapter<dyn ReadableStorageTraits>;

/// One level's array, its dims (x, y, z) and chunk shape (x, y, z), and the index read on each
/// axis before z (a store's time point and channel, whose chunks are 1 deep along them). In a
/// sharded array the chunk is the inner chunk, read by its byte range in the shard through the
/// shard's index (`shards` keeps the indexes read).
pub(super) struct LevelArray {
    pub(super) array: Array<Storage>,
    pub(super) dims: [usize; 3],
    pub(super) chunk: [usize; 3],
    pub(super) lead: Vec<u64>,
    pub(super) shards: Option<ArrayShardedReadableExtCache>,
}

/// A store's levels as chunks through the cache: what the foreground and the prefetcher share.
pub(super) struct Chunks {
    pub(super) name: String,
    pub(super) levels: Vec<LevelArray>,
    pub(super) kind: Kind,
    pub(super) fill: f32,
    pub(super) cache: ChunkCache,
    /// The block ranges of the store's own chunk side, when stored: they tell an absent chunk
    /// that should hold data from one that holds only the fill value.
    pub(super) native_ranges: Option<(usize, Vec<(f32, f32)>)>,
    /// Chunks the prefetcher failed to read: ready for the foreground, which reads them again
    /// and reports the error.
    pub(super) failed: Mutex<HashSet<ChunkKey>>,
}

impl Chunks {
    /// The voxels of level `shift` from `lo` to `hi` (inclusive, the level's indices).
    pub(super) fn read_brick(
        &self,
        shift: u32,
        lo: [usize; 3],
        hi: [usize; 3],
    ) -> Result<Brick, VolumeError> {
        let level = &self.levels[shift as usize];
        let size: [usize; 3] = std::array::from_fn(|a| hi[a] + 1 - lo[a]);
        let mut out = empty(self.kind, size.iter().product())
            .map_err(|e| VolumeError::new(&self.name, format!("a brick of {size:?}: {e}")))?;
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
        Ok(Brick::new(self.levels[0].dims, shift, lo, size, out))
    }

    /// One decoded chunk, through the cache.
    fn chunk(&self, shift: u32, index: [u64; 3]) -> Result<Arc<VoxelData>, VolumeError> {
        self.cache
            .get_or_load((shift, index), || self.decode(shift, index))
    }

    /// Reads `key` into the cache unless it is there (the prefetcher's read). Its errors are
    /// the foreground's to report, when it asks for the chunk itself.
    pub(super) fn prefetch(&self, key: ChunkKey) {
        match self.cache.prefetch(key, || self.decode(key.0, key.1)) {
            Ok(()) => {
                lock(&self.failed).remove(&key);
            }
            Err(e) => {
                log::debug!("prefetch: {e}");
                lock(&self.failed).insert(key);
            }
        }
    }

    /// One chunk read from the store and decoded.
    fn decode(&self, shift: u32, index: [u64; 3]) -> Result<VoxelData, VolumeError> {
        let name = format!("level {shift} chunk {}/{}/{}", index[0], index[1], index[2]);
        let fail = |reason: String| VolumeError::new(&self.name, format!("{name}: {reason}"));
        let level = &self.levels[shift as usize];
        let mut full = level.lead.clone();
        full.extend(index);
        match decode_chunk(level, &full).map_err(&fail)? {
            Some(d) => Ok(d),
            None if self.absent_chunk_is_lost(shift, index) => Err(fail(
                "absent, and the statistics say it holds values other than the fill value (a lost chunk)".into(),
            )),
            None => filled(self.kind, self.fill, level.chunk.iter().product()).map_err(fail),
        }
    }

    /// Whether the statistics prove that an absent chunk cannot be all fill value: some block
    /// under it has a range without the fill value.
    fn absent_chunk_is_lost(&self, shift: u32, index: [u64; 3]) -> bool {
        let Some((side, ranges)) = &self.native_ranges else {
            return false;
        };
        let grid = BlockGrid::new(self.levels[0].dims, side.trailing_zeros());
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

    /// Whether reading [lo, hi] of level `shift` would wait on the store: false once every chunk
    /// under it is in the cache, or failed to prefetch (the read then says why).
    pub(super) fn ready(&self, shift: u32, lo: [usize; 3], hi: [usize; 3]) -> bool {
        let failed = lock(&self.failed);
        self.keys(shift, lo, hi)
            .iter()
            .all(|k| self.cache.contains(k) || failed.contains(k))
    }

    /// The chunks of level `shift` that cover [lo, hi] (the level's indices).
    pub(super) fn keys(&self, shift: u32, lo: [usize; 3], hi: [usize; 3]) -> Vec<ChunkKey> {
        let c = self.levels[shift as usize].chunk;
        let mut keys = Vec::new();
        for cz in lo[2] / c[2]..=hi[2] / c[2] {
            for cy in lo[1] / c[1]..=hi[1] / c[1] {
                for cx in lo[0] / c[0]..=hi[0] / c[0] {
                    keys.push((shift, [cz as u64, cy as u64, cx as u64]));
                }
            }
        }
        keys
    }

    /// The decoded bytes of one chunk of level `shift`.
    pub(super) fn chunk_bytes(&self, shift: u32) -> u64 {
        let c = self.levels[shift as usize].chunk;
        (c.iter().product::<usize>() * self.kind.bytes()) as u64
    }
}

pub(super) fn empty(kind: Kind, count: usize) -> Result<VoxelData, String> {
    filled(kind, 0.0, count)
}

/// `count` voxels of `value`; an allocation the host refuses is an error, never an abort.
pub(super) fn filled(kind: Kind, value: f32, count: usize) -> Result<VoxelData, String> {
    fn fill<T: Copy>(value: T, count: usize) -> Result<Vec<T>, String> {
        let mut voxels = try_vec_with_capacity(count)?;
        voxels.resize(count, value);
        Ok(voxels)
    }
    Ok(match kind {
        Kind::U8 => VoxelData::U8(fill(value as u8, count)?.into()),
        Kind::U16 => VoxelData::U16(fill(value as u16, count)?.into()),
        Kind::I16 => VoxelData::I16(fill(value as i16, count)?.into()),
        Kind::F32 => VoxelData::F32(fill(value, count)?.into()),
    })
}

/// A chunk's voxels in their in-memory form, or `None` where it is absent. A sharded level's
/// chunk is an inner chunk: its shard's index (read once, by a range request where the store
/// has them) says whether it is there and where.
fn decode_chunk(level: &LevelArray, index: &[u64]) -> Result<Option<VoxelData>, String> {
    use zarrs::array::DataType as T;
    let array = &level.array;
    if let Some(shards) = &level.shards {
        let at = array
            .inner_chunk_byte_range(shards, index)
            .map_err(|e| e.to_string())?;
        if at.is_none() {
            return Ok(None);
        }
    }
    macro_rules! take {
        ($t:ty, $variant:ident, $into:expr) => {{
            let voxels = match &level.shards {
                Some(shards) => array
                    .retrieve_inner_chunk_elements_opt::<$t>(
                        shards,
                        index,
                        &CodecOptions::default(),
                    )
                    .map(Some),
                None => array.retrieve_chunk_elements_if_exists::<$t>(index),
            };
            voxels
                .map_err(|e| e.to_string())?
                .map(|v| VoxelData::$variant(v.into_iter().map($into).collect()))
        }};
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

/// What the prefetcher is asked to do, and whether it is at it.
#[derive(Default)]
struct Queue {
    /// The newest request, not yet taken (a newer one replaces it).
    request: Option<Vec<ChunkKey>>,
    busy: bool,
    closed: bool,
}

/// The prefetch thread: it reads the chunks of the newest request into the cache, `parallel` at
/// a time (a remote store's GETs wait mostly on the network), and drops the rest of a request
/// once a newer one arrives.
pub(super) struct Prefetcher {
    queue: Arc<(Mutex<Queue>, Condvar)>,
    worker: Option<std::thread::JoinHandle<()>>,
}

fn lock<T>(keys: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The queue and the failed set hold only keys: one left by a panicking thread is valid.
    keys.lock().unwrap_or_else(|p| p.into_inner())
}

impl Prefetcher {
    pub(super) fn start(chunks: Arc<Chunks>, parallel: usize) -> Prefetcher {
        let queue: Arc<(Mutex<Queue>, Condvar)> = Arc::default();
        let shared = queue.clone();
        // A pool of its own: a GET that stalls must never hold a thread of the global pool,
        // which the foreground's block reads use.
        let pool = (parallel > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(parallel)
                    .thread_name(|i| format!("volslice prefetch {i}"))
                    .build()
                    .ok()
            })
            .flatten();
        let worker = std::thread::Builder::new()
            .name("volslice prefetch".into())
            .spawn(move || prefetch_loop(&chunks, &shared, pool.as_ref()))
            .ok();
        Prefetcher { queue, worker }
    }

    /// Replaces what is left to prefetch with `keys` (in the order given).
    pub(super) fn request(&self, keys: Vec<ChunkKey>) {
        let (queue, wake) = &*self.queue;
        lock(queue).request = Some(keys);
        wake.notify_all();
    }

    /// Waits until the prefetcher has read everything it was asked for.
    pub(super) fn settle(&self) {
        let (queue, wake) = &*self.queue;
        let mut q = lock(queue);
        while self.worker.is_some() && (q.request.is_some() || q.busy) {
            q = wake.wait(q).unwrap_or_else(|p| p.into_inner());
        }
    }
}

fn prefetch_loop(
    chunks: &Chunks,
    queue: &(Mutex<Queue>, Condvar),
    pool: Option<&rayon::ThreadPool>,
) {
    let batch = pool.map_or(1, |p| p.current_num_threads());
    let (queue, wake) = queue;
    loop {
        let keys = {
            let mut q = lock(queue);
            q.busy = false;
            wake.notify_all();
            while q.request.is_none() && !q.closed {
                q = wake.wait(q).unwrap_or_else(|p| p.into_inner());
            }
            if q.closed {
                return;
            }
            q.busy = true;
            q.request.take().expect("a request")
        };
        // Batches of keys not yet held: a request repeats what an earlier one brought, and a
        // held key would take a GET's place in its batch.
        let mut left = keys.into_iter().filter(|k| !chunks.cache.contains(k));
        loop {
            let keys: Vec<ChunkKey> = left.by_ref().take(batch).collect();
            let q = lock(queue);
            if keys.is_empty() || q.request.is_some() || q.closed {
                break;
            }
            drop(q);
            match pool {
                Some(pool) => pool.install(|| {
                    use rayon::prelude::*;
                    keys.par_iter().for_each(|&key| chunks.prefetch(key))
                }),
                None => chunks.prefetch(keys[0]),
            }
        }
    }
}

impl Drop for Prefetcher {
    fn drop(&mut self) {
        let (queue, wake) = &*self.queue;
        lock(queue).closed = true;
        wake.notify_all();
        if let Some(worker) = self.worker.take() {
            // A prefetcher that panicked has nothing left to clean up.
            let _ = worker.join();
        }
    }
}
