//! What a streamed store may take of host memory, decided from its metadata alone before
//! anything is read: the host cache, the statistics of a block grid with what planning keeps per
//! block, and, where the statistics must be computed, a slab of voxels to compute them from; all
//! checked against the host limit (`--max-host-memory`). Pure CPU.

use crate::blocking::{Analysis, BlockGrid};
use crate::units::format_bytes;

/// The host cache's default budget: 1 GiB, or a quarter of the host limit where that is less
/// (under `ulimit -v 1G` the statistics and the driver need the rest).
pub fn default_cache(limit: u64) -> u64 {
    (1u64 << 30).min(limit / 4)
}

/// A store's host memory: its limit and what the cache takes of it.
#[derive(Clone, Copy, Debug)]
pub struct HostBudget {
    /// `--max-host-memory`: the most the store's cache, statistics and planning take together.
    pub limit: u64,
    /// `--host-budget`: the cache of decoded chunks.
    pub cache: u64,
}

/// What the statistics of a grid need of host memory, by part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StatisticsCost {
    pub blocks: usize,
    pub side: usize,
    /// The statistics and what planning keeps per block (`Analysis::host_bytes`).
    pub statistics: u64,
    /// Computing them: one slab of full planes, a row of blocks and the plane after it.
    pub slab: u64,
}

impl StatisticsCost {
    /// For `grid` over a store of `dims` at `value_bytes` a voxel; `computing` where the store
    /// lacks them.
    pub fn new(grid: &BlockGrid, dims: [usize; 3], value_bytes: usize, computing: bool) -> Self {
        let slab = match computing {
            true => {
                let planes = (grid.side() + 1).min(dims[2]) as u64;
                dims[0] as u64 * dims[1] as u64 * planes * value_bytes as u64
            }
            false => 0,
        };
        StatisticsCost {
            blocks: grid.len(),
            side: grid.side(),
            statistics: Analysis::host_bytes(grid, value_bytes),
            slab,
        }
    }

    fn total(&self, cache: u64) -> u64 {
        self.statistics
            .saturating_add(self.slab)
            .saturating_add(cache)
    }
}

impl HostBudget {
    /// Refuses a cache larger than the limit, naming both flags.
    pub fn check_cache(&self) -> Result<(), String> {
        match self.cache > self.limit {
            true => Err(format!(
                "the host cache {} (--host-budget) is over the host-memory limit {} \
                 (--max-host-memory)",
                format_bytes(self.cache),
                format_bytes(self.limit)
            )),
            false => Ok(()),
        }
    }

    /// Whether `cost` fits beside the cache.
    pub fn fits(&self, cost: &StatisticsCost) -> bool {
        cost.total(self.cache) <= self.limit
    }

    /// Refuses `cost` where it does not fit, with each part's figure, the flags that move them,
    /// and `alternatives` (other block sides' costs) that would fit.
    pub fn check(
        &self,
        cost: &StatisticsCost,
        alternatives: &[StatisticsCost],
    ) -> Result<(), String> {
        if self.fits(cost) {
            return Ok(());
        }
        let computing = match cost.slab {
            0 => String::new(),
            slab => format!(
                ", a slab of {} to compute them from (the store has none for {}³ blocks)",
                format_bytes(slab),
                cost.side
            ),
        };
        let instead = match alternatives.iter().find(|c| self.fits(c)) {
            Some(c) => format!(
                "; --block-size {} needs {}",
                c.side,
                format_bytes(c.total(self.cache))
            ),
            None => String::new(),
        };
        Err(format!(
            "statistics for {} blocks of {}³ take {} of host memory with planning{computing}, \
             and the host cache {} (--host-budget): {} in all, over the host-memory limit {} \
             (--max-host-memory){instead}",
            cost.blocks,
            cost.side,
            format_bytes(cost.statistics),
            format_bytes(self.cache),
            format_bytes(cost.total(self.cache)),
            format_bytes(self.limit),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_huge_grid_is_refused_with_each_figure_and_a_side_that_fits_is_named() {
        let dims = [4097, 4097, 4097];
        let budget = HostBudget {
            limit: 6 << 30,
            cache: 1 << 30,
        };
        let cost = |log2| StatisticsCost::new(&BlockGrid::new(dims, log2), dims, 1, true);
        let e = budget.check(&cost(3), &[cost(5), cost(7)]).unwrap_err();
        assert!(e.contains("134217728 blocks of 8³"), "{e}");
        assert!(
            e.contains("--max-host-memory") && e.contains("--host-budget"),
            "{e}"
        );
        assert!(e.contains("a slab of"), "{e}");
        // 128³ blocks: 32 768 of them, their statistics 2 GiB (the sub-box ranges of a u8 scan
        // are 1/32 of its voxels at any block size) and a slab of 2 GiB.
        assert!(budget.fits(&cost(7)), "{:?}", cost(7));
        // The smallest side that fits is named: 32³ (4.78 GiB with its slab and the cache).
        assert!(e.contains("--block-size 32 needs 4.78 GiB"), "{e}");
        let stored = StatisticsCost::new(&BlockGrid::new(dims, 7), dims, 1, false);
        assert_eq!(stored.slab, 0);
        assert!(budget.check(&stored, &[]).is_ok());
        let over = HostBudget {
            limit: 1 << 20,
            cache: 1 << 30,
        };
        assert!(over.check_cache().unwrap_err().contains("--host-budget"));
        assert_eq!(default_cache(1 << 30), 256 << 20);
        assert_eq!(default_cache(64 << 30), 1 << 30);
    }
}
