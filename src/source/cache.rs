//! The host cache of decoded chunks between a store and the device: least recently used chunks
//! are evicted to keep the bytes it holds under `--host-budget`, and it counts what it did (hits,
//! misses, evictions, its peak) for the residency report. Pure CPU.

use crate::units::format_bytes;
use crate::volume::VoxelData;
use lru::LruCache;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A chunk: its level and its indices (z, y, x).
pub type ChunkKey = (u32, [u64; 3]);

/// What the cache holds and has done.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CacheReport {
    pub budget: u64,
    pub bytes: u64,
    pub peak: u64,
    pub hits: u64,
    pub misses: u64,
    pub evictions: u64,
    /// Chunks the prefetcher read ahead of the renderer (not counted as misses).
    pub prefetched: u64,
    /// Chunks the store was asked for, and the bytes it returned (encoded, as on disk).
    pub chunks_read: u64,
    pub bytes_read: u64,
}

impl CacheReport {
    /// Two caches' figures as one (channels streamed side by side, each through its own): the
    /// peak is the sum of peaks, an upper bound on what they held at once.
    pub fn sum(self, other: CacheReport) -> CacheReport {
        CacheReport {
            budget: self.budget + other.budget,
            bytes: self.bytes + other.bytes,
            peak: self.peak + other.peak,
            hits: self.hits + other.hits,
            misses: self.misses + other.misses,
            evictions: self.evictions + other.evictions,
            prefetched: self.prefetched + other.prefetched,
            chunks_read: self.chunks_read + other.chunks_read,
            bytes_read: self.bytes_read + other.bytes_read,
        }
    }
}

impl std::fmt::Display for CacheReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "host cache {} of {} (peak {}), {} hits, {} misses, {} prefetched, {} evicted; {} chunks read, {} from the store",
            format_bytes(self.bytes),
            format_bytes(self.budget),
            format_bytes(self.peak),
            self.hits,
            self.misses,
            self.prefetched,
            self.evictions,
            self.chunks_read,
            format_bytes(self.bytes_read)
        )
    }
}

struct Held {
    chunks: LruCache<ChunkKey, Arc<VoxelData>>,
    bytes: u64,
    peak: u64,
}

/// Decoded chunks under a byte budget.
pub struct ChunkCache {
    budget: u64,
    held: Mutex<Held>,
    hits: AtomicU64,
    misses: AtomicU64,
    prefetched: AtomicU64,
    evictions: AtomicU64,
}

fn bytes_of(data: &VoxelData) -> u64 {
    (data.len() * data.bytes_per_voxel()) as u64
}

impl ChunkCache {
    pub fn new(budget: u64) -> ChunkCache {
        ChunkCache {
            budget,
            held: Mutex::new(Held {
                chunks: LruCache::unbounded(),
                bytes: 0,
                peak: 0,
            }),
            hits: AtomicU64::new(0),
            misses: AtomicU64::new(0),
            prefetched: AtomicU64::new(0),
            evictions: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Held> {
        // A panic while holding the lock leaves only counts behind; the chunks stay valid.
        self.held.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The chunk at `key`, from the cache or else from `load` (outside the lock, so that workers
    /// decode side by side). A chunk larger than the whole budget is returned but not kept.
    pub fn get_or_load<E>(
        &self,
        key: ChunkKey,
        load: impl FnOnce() -> Result<VoxelData, E>,
    ) -> Result<Arc<VoxelData>, E> {
        if let Some(chunk) = self.lock().chunks.get(&key) {
            self.hits.fetch_add(1, Ordering::Relaxed);
            return Ok(chunk.clone());
        }
        self.misses.fetch_add(1, Ordering::Relaxed);
        let chunk = Arc::new(load()?);
        Ok(self.keep(key, chunk))
    }

    /// Loads the chunk at `key` into the cache unless it is there, ahead of a `get_or_load`
    /// (which then counts a hit).
    pub fn prefetch<E>(
        &self,
        key: ChunkKey,
        load: impl FnOnce() -> Result<VoxelData, E>,
    ) -> Result<(), E> {
        if self.lock().chunks.contains(&key) {
            return Ok(());
        }
        let chunk = Arc::new(load()?);
        self.prefetched.fetch_add(1, Ordering::Relaxed);
        self.keep(key, chunk);
        Ok(())
    }

    /// Keeps `chunk` at `key` (evicting the least recently used chunks for room) unless it is
    /// larger than the budget or already there; returns it.
    fn keep(&self, key: ChunkKey, chunk: Arc<VoxelData>) -> Arc<VoxelData> {
        let size = bytes_of(&chunk);
        let mut held = self.lock();
        if size > self.budget || held.chunks.contains(&key) {
            return chunk;
        }
        while held.bytes + size > self.budget {
            let Some((_, old)) = held.chunks.pop_lru() else {
                break;
            };
            held.bytes -= bytes_of(&old);
            self.evictions.fetch_add(1, Ordering::Relaxed);
        }
        held.bytes += size;
        held.peak = held.peak.max(held.bytes);
        held.chunks.put(key, chunk.clone());
        chunk
    }

    /// Whether it holds the chunk at `key` (without making it recently used).
    pub fn contains(&self, key: &ChunkKey) -> bool {
        self.lock().chunks.contains(key)
    }

    /// The bytes it may hold.
    pub fn budget(&self) -> u64 {
        self.budget
    }

    /// Its figures (the store's read counts are the caller's).
    pub fn report(&self) -> CacheReport {
        let held = self.lock();
        CacheReport {
            budget: self.budget,
            bytes: held.bytes,
            peak: held.peak,
            hits: self.hits.load(Ordering::Relaxed),
            misses: self.misses.load(Ordering::Relaxed),
            prefetched: self.prefetched.load(Ordering::Relaxed),
            evictions: self.evictions.load(Ordering::Relaxed),
            chunks_read: 0,
            bytes_read: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_recently_used_chunks_go_first_and_the_budget_holds() {
        let cache = ChunkCache::new(300);
        let chunk = |v: u8| Ok::<_, ()>(VoxelData::U8(vec![v; 100].into()));
        for i in 0..3 {
            cache
                .get_or_load((0, [i, 0, 0]), || chunk(i as u8))
                .unwrap();
        }
        // Touch chunk 0, so that chunk 1 is the least recently used.
        cache.get_or_load((0, [0, 0, 0]), || chunk(99)).unwrap();
        cache.get_or_load((0, [3, 0, 0]), || chunk(3)).unwrap();
        let reloaded = cache.get_or_load((0, [1, 0, 0]), || chunk(11)).unwrap();
        assert_eq!(reloaded.get(0), 11.0, "chunk 1 was evicted and read again");
        let kept = cache.get_or_load((0, [3, 0, 0]), || chunk(33)).unwrap();
        assert_eq!(kept.get(0), 3.0);
        let r = cache.report();
        assert_eq!((r.hits, r.misses, r.evictions), (2, 5, 2));
        assert!(r.bytes <= 300 && r.peak <= 300, "{r:?}");
    }

    #[test]
    fn a_chunk_over_the_budget_is_returned_and_not_kept() {
        let cache = ChunkCache::new(10);
        let big = cache
            .get_or_load((0, [0; 3]), || {
                Ok::<_, ()>(VoxelData::U8(vec![1; 64].into()))
            })
            .unwrap();
        assert_eq!(big.len(), 64);
        assert_eq!(cache.report().bytes, 0);
    }
}
