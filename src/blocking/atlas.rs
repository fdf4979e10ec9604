//! Where the single pass keeps the resident blocks: one 3D atlas image cut into slots, one slot
//! size per level (an inner block's extent at that level; a block on the volume's far faces is
//! smaller and takes a whole slot), each level's slots in a run of layers of their own. What a
//! packing holds beyond its blocks' slots is its slack, which the plan counts. Pure CPU.

/// One level's slots: the slot's extent, how many there are across x and y, where its layers
/// begin along z, and how many it holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LevelSlots {
    pub slot: [usize; 3],
    pub across: [usize; 2],
    pub z0: usize,
    pub capacity: usize,
}

/// The atlas's extent and every level's slots.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AtlasPacking {
    pub extent: [usize; 3],
    pub levels: Vec<LevelSlots>,
}

/// Every level's slot extent: block 0's extent at that level, the largest of any block on each
/// axis (it is whole wherever the grid has a second block along the axis, and the only one
/// where it has not).
pub fn slot_extents(grid: &super::BlockGrid) -> Vec<[usize; 3]> {
    (0..=grid.log2())
        .map(|level| grid.extent(grid.index(0), level))
        .collect()
}

impl AtlasPacking {
    /// The packing of `counts[level]` slots of extent `slots[level]` that `bytes` (what the
    /// device charges for an image of an extent) charges least, every side at most `max_side`:
    /// a cross-section W × W, then narrowed in y where that saves bytes; `None` where no atlas
    /// within `max_side` holds them. Only widths that are whole multiples of a slot side are
    /// tried: between two of them no level gains a slot across.
    pub fn new(
        slots: &[[usize; 3]],
        counts: &[usize],
        max_side: usize,
        bytes: &mut dyn FnMut([usize; 3]) -> u64,
    ) -> Option<AtlasPacking> {
        let used: Vec<usize> = (0..slots.len()).filter(|&l| counts[l] > 0).collect();
        let widest = used
            .iter()
            .map(|&l| slots[l][0].max(slots[l][1]))
            .max()
            .unwrap_or(1);
        let sides = |axis: usize, upto: usize| {
            let mut all: Vec<usize> = used
                .iter()
                .flat_map(|&l| (1..=upto / slots[l][axis]).map(move |k| k * slots[l][axis]))
                .filter(|&w| w >= widest)
                .collect();
            all.sort_unstable();
            all.dedup();
            if all.is_empty() {
                all.push(widest.min(upto));
            }
            all
        };
        let mut best: Option<(u64, AtlasPacking)> = None;
        let mut consider = |c: Option<AtlasPacking>, best: &mut Option<(u64, AtlasPacking)>| {
            if let Some(c) = c {
                let charge = bytes(c.extent);
                if best.as_ref().is_none_or(|(b, _)| charge < *b) {
                    *best = Some((charge, c));
                }
            }
        };
        for w in sides(0, max_side) {
            consider(
                Self::with_cross_section([w, w], slots, counts, max_side),
                &mut best,
            );
        }
        let w = best.as_ref()?.1.extent[0];
        for h in sides(1, w) {
            consider(
                Self::with_cross_section([w, h], slots, counts, max_side),
                &mut best,
            );
        }
        best.map(|(_, p)| p)
    }

    /// The packing over a cross-section of `[w, h]`, levels' layers one after another along z.
    fn with_cross_section(
        [w, h]: [usize; 2],
        slots: &[[usize; 3]],
        counts: &[usize],
        max_side: usize,
    ) -> Option<AtlasPacking> {
        let mut z = 0;
        let mut levels = Vec::with_capacity(slots.len());
        for (&slot, &count) in slots.iter().zip(counts) {
            let across = [w / slot[0], h / slot[1]];
            let per_layer = across[0] * across[1];
            let layers = match count {
                0 => 0,
                _ if per_layer == 0 => return None,
                n => n.div_ceil(per_layer),
            };
            levels.push(LevelSlots {
                slot,
                across,
                z0: z,
                capacity: layers * per_layer,
            });
            z += layers * slot[2];
        }
        (z <= max_side).then(|| AtlasPacking {
            extent: [w, h, z.max(1)],
            levels,
        })
    }

    /// The first texel of slot `index` of `level`.
    pub fn origin(&self, level: u32, index: usize) -> [usize; 3] {
        let l = &self.levels[level as usize];
        let per_layer = l.across[0] * l.across[1];
        [
            index % l.across[0] * l.slot[0],
            index / l.across[0] % l.across[1] * l.slot[1],
            l.z0 + index / per_layer * l.slot[2],
        ]
    }

    /// Whether it has a slot for each of `counts[level]` blocks.
    pub fn holds(&self, counts: &[usize]) -> bool {
        counts.len() == self.levels.len()
            && (self.levels.iter().zip(counts)).all(|(l, &n)| n <= l.capacity)
    }

    /// Texels of the slots `counts` fill: what the blocks themselves take.
    pub fn slot_texels(slots: &[[usize; 3]], counts: &[usize]) -> u64 {
        (slots.iter().zip(counts))
            .map(|(s, &n)| n as u64 * s.iter().map(|&e| e as u64).product::<u64>())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texels(e: [usize; 3]) -> u64 {
        e.iter().map(|&n| n as u64).product()
    }

    #[test]
    fn the_packing_is_the_cheapest_the_device_charges() {
        // A device that pads rows to 64 texels (as lavapipe pads R8 rows to 64 bytes) makes a
        // 64-texel-wide atlas of 32-texel slots cheaper than a 33-wide one of 33-texel slots.
        let mut padded = |e: [usize; 3]| (e[0].next_multiple_of(64) * e[1] * e[2]) as u64;
        let p = AtlasPacking::new(&[[32; 3]], &[4], 2048, &mut padded).unwrap();
        assert_eq!(p.extent[0], 64, "{p:?}");
        assert_eq!(padded(p.extent), 64 * 64 * 32);
    }

    #[test]
    fn slots_do_not_overlap_and_stay_inside_the_atlas() {
        let slots = vec![[2; 3], [3; 3], [5; 3], [9; 3], [17; 3], [33; 3]];
        let counts = [3, 0, 40, 7, 100, 61];
        let p = AtlasPacking::new(&slots, &counts, 2048, &mut texels).expect("fits");
        assert!(p.holds(&counts));
        let mut seen = std::collections::HashSet::new();
        for (level, &n) in counts.iter().enumerate() {
            for i in 0..n {
                let o = p.origin(level as u32, i);
                let s = slots[level];
                for a in 0..3 {
                    assert!(
                        o[a] + s[a] <= p.extent[a],
                        "level {level} slot {i} at {o:?}"
                    );
                }
                // Every texel of the slot belongs to it alone.
                for z in 0..s[2] {
                    for y in 0..s[1] {
                        for x in 0..s[0] {
                            assert!(seen.insert([o[0] + x, o[1] + y, o[2] + z]));
                        }
                    }
                }
            }
        }
        // The slack is bounded: at most a few layers of slots more than the blocks.
        let used = AtlasPacking::slot_texels(&slots, &counts);
        let held: u64 = p.extent.iter().map(|&e| e as u64).product();
        assert!(held >= used);
        assert!(held < 2 * used, "{held} texels for {used}");
    }

    #[test]
    fn one_slot_is_the_slot_itself_and_too_many_is_none() {
        let slots = vec![[2; 3], [33; 3]];
        let p = AtlasPacking::new(&slots, &[0, 1], 2048, &mut texels).unwrap();
        assert_eq!(p.extent, [33, 33, 33]);
        assert_eq!(p.origin(1, 0), [0, 0, 0]);
        // 4 slots of 33 fit in 66 × 66 × 33.
        let p = AtlasPacking::new(&slots, &[0, 4], 2048, &mut texels).unwrap();
        assert_eq!(p.extent.iter().product::<usize>(), 66 * 66 * 33);
        // An atlas of at most 64 texels a side holds no slot of 65.
        assert_eq!(AtlasPacking::new(&[[65; 3]], &[1], 64, &mut texels), None);
        assert_eq!(AtlasPacking::new(&[[33; 3]], &[9], 64, &mut texels), None);
        // Nothing to hold: one texel.
        assert_eq!(
            AtlasPacking::new(&slots, &[0, 0], 2048, &mut texels)
                .unwrap()
                .extent,
            [1, 1, 1]
        );
    }
}
