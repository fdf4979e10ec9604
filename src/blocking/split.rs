//! The kd-split of a block grid into N convex regions of whole blocks, balanced by a per-block
//! cost, and the regions' visibility order from an eye: what sort-last rendering over several
//! processes divides the volume by (issue 38). Pure CPU.
//!
//! Regions are boxes of whole blocks, so every sample keeps the one block, and so the one region,
//! that owns it today: no sample is drawn twice or dropped at a region's face. A kd-tree's
//! regions always have a visibility order: at each split the side holding the eye is in front.

use super::{BlockGrid, BlockIndex};

/// A box of whole blocks: block indices `lo` (inclusive) to `hi` (exclusive) on each axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockRegion {
    pub lo: [usize; 3],
    pub hi: [usize; 3],
}

impl BlockRegion {
    /// Every block of `grid`.
    pub fn whole(grid: &BlockGrid) -> BlockRegion {
        BlockRegion {
            lo: [0; 3],
            hi: grid.counts(),
        }
    }

    pub fn contains(&self, b: BlockIndex) -> bool {
        (0..3).all(|a| self.lo[a] <= b[a] && b[a] < self.hi[a])
    }

    pub fn blocks(&self) -> usize {
        (0..3).map(|a| self.hi[a] - self.lo[a]).product()
    }

    /// The blocks inside, x fastest.
    pub fn indices(&self) -> impl Iterator<Item = BlockIndex> + '_ {
        (self.lo[2]..self.hi[2]).flat_map(move |k| {
            (self.lo[1]..self.hi[1])
                .flat_map(move |j| (self.lo[0]..self.hi[0]).map(move |i| [i, j, k]))
        })
    }
}

/// A node of the split: a region, or a plane between two subtrees.
#[derive(Clone, Debug, PartialEq)]
enum Node {
    Region(usize),
    /// Blocks with index `< at` on `axis` are in `below`, the others in `above`.
    Split {
        axis: usize,
        at: usize,
        below: Box<Node>,
        above: Box<Node>,
    },
}

/// N regions of a grid's blocks and the tree that orders them.
#[derive(Clone, Debug, PartialEq)]
pub struct KdSplit {
    regions: Vec<BlockRegion>,
    root: Node,
    side: usize,
}

impl KdSplit {
    /// `parts` regions of `grid`, each of whole blocks, their summed `cost` as even as planes
    /// between blocks allow: each split cuts the region's longest axis (in blocks) where the two
    /// sides' costs come closest to the share of regions each gets (⌊n/2⌋ and ⌈n/2⌉, so any n
    /// works, not only powers of two).
    pub fn new(
        grid: &BlockGrid,
        parts: usize,
        cost: impl Fn(BlockIndex) -> f64,
    ) -> Result<KdSplit, String> {
        let blocks = grid.len();
        if parts == 0 || parts > blocks {
            return Err(format!(
                "{parts} regions of {blocks} blocks: 1 to {blocks} (a region holds one block at least; a smaller --block-size makes more)"
            ));
        }
        let mut regions = Vec::with_capacity(parts);
        let root = split(BlockRegion::whole(grid), parts, &cost, &mut regions)?;
        Ok(KdSplit {
            regions,
            root,
            side: grid.side(),
        })
    }

    pub fn regions(&self) -> &[BlockRegion] {
        &self.regions
    }

    /// The regions front to back from an eye at voxel-index position `eye` (the lattice's
    /// coordinates, in which block b spans b·side to (b+1)·side): at each split plane the side
    /// holding the eye comes first. An eye on the plane puts either first; both orders are right
    /// there, since neither side can then hide the other.
    pub fn front_to_back(&self, eye: [f64; 3]) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.regions.len());
        visit(&self.root, eye, self.side as f64, &mut order);
        order
    }
}

fn visit(node: &Node, eye: [f64; 3], side: f64, order: &mut Vec<usize>) {
    match node {
        Node::Region(r) => order.push(*r),
        Node::Split {
            axis,
            at,
            below,
            above,
        } => {
            let (near, far) = match eye[*axis] < *at as f64 * side {
                true => (below, above),
                false => (above, below),
            };
            visit(near, eye, side, order);
            visit(far, eye, side, order);
        }
    }
}

fn region_cost(region: &BlockRegion, cost: &impl Fn(BlockIndex) -> f64) -> f64 {
    region.indices().map(cost).sum()
}

/// The plane across `axis` of `region` whose sides' costs come closest to `below_parts` and the
/// rest of `parts` regions' shares, among those leaving each side a block per region.
fn best_plane(
    region: &BlockRegion,
    axis: usize,
    parts: usize,
    below_parts: usize,
    cost: &impl Fn(BlockIndex) -> f64,
) -> Option<usize> {
    let length = region.hi[axis] - region.lo[axis];
    let across = region.blocks() / length;
    let want = region_cost(region, cost) * below_parts as f64 / parts as f64;
    let slab = |i: usize| {
        let mut s = *region;
        (s.lo[axis], s.hi[axis]) = (i, i + 1);
        region_cost(&s, cost)
    };
    let mut best: Option<(f64, usize)> = None;
    let mut below_cost = 0.0;
    for at in region.lo[axis] + 1..region.hi[axis] {
        below_cost += slab(at - 1);
        let below_blocks = (at - region.lo[axis]) * across;
        if below_blocks < below_parts || region.blocks() - below_blocks < parts - below_parts {
            continue;
        }
        let miss = (below_cost - want).abs();
        if best.is_none_or(|(m, _)| miss < m) {
            best = Some((miss, at));
        }
    }
    best.map(|(_, at)| at)
}

fn split(
    region: BlockRegion,
    parts: usize,
    cost: &impl Fn(BlockIndex) -> f64,
    regions: &mut Vec<BlockRegion>,
) -> Result<Node, String> {
    if parts == 1 {
        regions.push(region);
        return Ok(Node::Region(regions.len() - 1));
    }
    // The longest axis (in blocks) with a plane that leaves each side at least a block per
    // region it gets; on it, the plane whose two sides' costs come closest to their shares.
    let below_parts = parts / 2;
    let mut axes = [0, 1, 2];
    axes.sort_by_key(|&a| std::cmp::Reverse(region.hi[a] - region.lo[a]));
    let (axis, at) = axes
        .into_iter()
        .find_map(|axis| best_plane(&region, axis, parts, below_parts, cost).map(|at| (axis, at)))
        .ok_or_else(|| {
            format!(
                "{} blocks cannot be cut into {parts} regions",
                region.blocks()
            )
        })?;
    let (mut below, mut above) = (region, region);
    below.hi[axis] = at;
    above.lo[axis] = at;
    Ok(Node::Split {
        axis,
        at,
        below: Box::new(split(below, below_parts, cost, regions)?),
        above: Box::new(split(above, parts - below_parts, cost, regions)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> BlockGrid {
        // 4 × 3 × 2 blocks of 8 voxels.
        BlockGrid::new([32, 24, 16], 3)
    }

    #[test]
    fn every_block_is_in_exactly_one_region_for_any_count() {
        let g = grid();
        for n in 1..=g.len() {
            let split = KdSplit::new(&g, n, |_| 1.0).unwrap();
            assert_eq!(split.regions().len(), n);
            for id in 0..g.len() {
                let b = g.index(id);
                let holders = split.regions().iter().filter(|r| r.contains(b)).count();
                assert_eq!(holders, 1, "block {b:?} of {n} regions");
            }
            let mut order = split.front_to_back([-5.0, 3.0, 40.0]);
            order.sort();
            assert_eq!(order, (0..n).collect::<Vec<_>>());
        }
        assert!(KdSplit::new(&g, g.len() + 1, |_| 1.0).is_err());
        assert!(KdSplit::new(&g, 0, |_| 1.0).is_err());
    }

    #[test]
    fn the_split_balances_cost_not_block_counts() {
        let g = grid();
        // Counted by blocks, the cut on x falls at block 2 (12 blocks a side).
        let even = KdSplit::new(&g, 2, |_| 1.0).unwrap();
        assert_eq!(even.regions()[0].hi[0], 2);
        // With the first column of blocks ten times as dear (60 of 78), the cut comes closest
        // to half the cost at block 1: 60 against 18, where block 2 gives 66 against 12.
        let dear = |b: BlockIndex| if b[0] == 0 { 10.0 } else { 1.0 };
        let split = KdSplit::new(&g, 2, dear).unwrap();
        assert_eq!(split.regions()[0].hi[0], 1, "{:?}", split.regions());
    }

    #[test]
    fn the_region_holding_the_eye_side_comes_first() {
        let g = grid();
        let split = KdSplit::new(&g, 2, |_| 1.0).unwrap();
        // Cut on x (the longest axis) at block 2, voxel-index 16.
        assert_eq!(split.regions()[0].hi[0], 2);
        assert_eq!(split.front_to_back([-10.0, 12.0, 8.0]), vec![0, 1]);
        assert_eq!(split.front_to_back([50.0, 12.0, 8.0]), vec![1, 0]);
        // Four regions seen from beyond the far corner: the region of the corner first, the
        // one of the opposite corner last.
        let four = KdSplit::new(&g, 4, |_| 1.0).unwrap();
        let order = four.front_to_back([100.0, 100.0, 100.0]);
        let far_corner = four
            .regions()
            .iter()
            .position(|r| r.contains([3, 2, 1]))
            .unwrap();
        let near_origin = four
            .regions()
            .iter()
            .position(|r| r.contains([0, 0, 0]))
            .unwrap();
        assert_eq!(order[0], far_corner);
        assert_eq!(*order.last().unwrap(), near_origin);
    }
}
