//! gpu-allocator in shards of at most `SHARD_ALLOCATIONS` live allocations each. Every
//! allocation here is dedicated, and gpu-allocator finds the slot for a dedicated allocation by
//! walking its list of memory blocks, so one allocator makes N allocations in O(N²): at 257 285
//! block images that walk took half the time to the first image. Shards bound each walk; the
//! allocations, and what they reserve, are the same.

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, Allocator, AllocatorCreateDesc};
use gpu_allocator::AllocatorDebugSettings;
use std::collections::HashMap;

/// Live allocations one shard holds before another is made.
const SHARD_ALLOCATIONS: usize = 4096;

/// What every shard is made from.
pub(crate) struct ShardSource {
    pub instance: ash::Instance,
    pub device: ash::Device,
    pub physical: vk::PhysicalDevice,
}

pub(crate) struct Allocators {
    source: ShardSource,
    /// Each shard and its live allocations.
    shards: Vec<(Allocator, usize)>,
    /// Which shard made each live allocation, by its (dedicated, so unique) memory object.
    owner: HashMap<vk::DeviceMemory, usize>,
}

impl Allocators {
    /// The first shard is made at once, so that a device gpu-allocator refuses fails here.
    pub fn new(source: ShardSource) -> Result<Allocators, gpu_allocator::AllocationError> {
        let first = make_shard(&source)?;
        Ok(Allocators {
            source,
            shards: vec![(first, 0)],
            owner: HashMap::new(),
        })
    }

    pub fn allocate(
        &mut self,
        desc: &AllocationCreateDesc<'_>,
    ) -> Result<Allocation, gpu_allocator::AllocationError> {
        let shard = match self.shards.iter().position(|s| s.1 < SHARD_ALLOCATIONS) {
            Some(i) => i,
            None => {
                self.shards.push((make_shard(&self.source)?, 0));
                self.shards.len() - 1
            }
        };
        let allocation = self.shards[shard].0.allocate(desc)?;
        self.shards[shard].1 += 1;
        // SAFETY: only the handle is read, as a key; the memory is neither bound nor freed here.
        self.owner.insert(unsafe { allocation.memory() }, shard);
        Ok(allocation)
    }

    pub fn free(&mut self, allocation: Allocation) -> Result<(), gpu_allocator::AllocationError> {
        // SAFETY: only the handle is read, as a key.
        let memory = unsafe { allocation.memory() };
        let shard = self.owner.remove(&memory).ok_or_else(|| {
            gpu_allocator::AllocationError::Internal("an allocation no shard made".into())
        })?;
        self.shards[shard].1 -= 1;
        self.shards[shard].0.free(allocation)
    }

    /// (bytes handed out, bytes held from the driver) over every shard, as gpu-allocator's
    /// reports say.
    pub fn totals(&self) -> (u64, u64) {
        self.shards.iter().fold((0, 0), |(a, r), (shard, _)| {
            let report = shard.generate_report();
            (
                a + report.total_allocated_bytes,
                r + report.total_capacity_bytes,
            )
        })
    }
}

fn make_shard(source: &ShardSource) -> Result<Allocator, gpu_allocator::AllocationError> {
    let mut debug_settings = AllocatorDebugSettings::default();
    debug_settings.log_leaks_on_shutdown = true;
    Allocator::new(&AllocatorCreateDesc {
        instance: source.instance.clone(),
        device: source.device.clone(),
        physical_device: source.physical,
        debug_settings,
        buffer_device_address: false,
        allocation_sizes: Default::default(),
    })
}
