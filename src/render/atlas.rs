//! The single pass's resources and what the plan counts for them: the atlas images (the scalar
//! texels and, shaded, the gradients, in slots packed by level), which slot each resident block
//! holds, the page tables and the frame's uniform; whole slots, the packing's slack and the
//! tables at their largest in the plan. `single_pass` makes them resident and draws with them.

use super::images::{image_desc, texel_bytes, Role, FRAMES_IN_FLIGHT};
use super::layout::Layout;
use crate::blocking::{slot_extents, AtlasPacking, BlockGrid, Plan};
use crate::draw::{PageCells, SinglePassFrame, SlotRef};
use crate::error::Error;
use crate::residency::Category;
use crate::scene::Mode;
use crate::units::format_bytes;
use crate::vk::{
    BufferDesc, BufferLocation, BufferUsageFlags, Gpu, GpuBuffer, GpuError, GpuImage, ImageDesc,
    SinglePassPipeline, SinglePassSet,
};
use std::collections::HashMap;
use std::sync::Arc;

/// The name of the plan's fixed item for what the atlas holds beyond its blocks' slots.
pub(super) const ATLAS_SLACK: &str = "atlas packing";
/// The name of the plan's fixed item for the page tables and the frame's uniform.
pub(super) const PAGE_TABLES: &str = "page tables";

/// The atlas: its packing, images and which block holds which slot.
pub(super) struct Atlas {
    pub(super) packing: AtlasPacking,
    pub(super) scalar: GpuImage,
    pub(super) gradient: Option<GpuImage>,
    /// Block id → (level, slot).
    slots: HashMap<usize, (u32, usize)>,
    /// Each level's free slots, the highest first (so the lowest is taken first).
    pub(super) free: Vec<Vec<usize>>,
}

/// The single pass's state beside the renderer's.
pub(super) struct SinglePass {
    pub(super) pipeline: SinglePassPipeline,
    pub(super) cells: PageCells,
    pub(super) atlas: Option<Atlas>,
    /// Pages, boxes, blocks: made anew whenever the blocks or their classification change
    /// (the old ones wait on the deletion queue for the frames that read them).
    pub(super) tables: Option<[GpuBuffer; 3]>,
    pub(super) set: Option<SinglePassSet>,
    /// The frame's uniform, one slot a frame in flight.
    pub(super) uniform: GpuBuffer,
    pub(super) slot: u64,
}

/// The atlas images' descriptions for `packing`: the scalar texels, and shaded the gradients.
fn atlas_descs(layout: &Layout, packing: &AtlasPacking) -> (ImageDesc, Option<ImageDesc>) {
    let format = layout.encoding.format;
    let extent = packing.extent;
    (
        image_desc(
            Role::Scalar,
            extent,
            Mode::ImageAligned,
            format,
            "block atlas",
        ),
        (layout.draw.shaded).then(|| {
            image_desc(
                Role::Gradient,
                extent,
                Mode::ImageAligned,
                format,
                "gradient atlas",
            )
        }),
    )
}

/// What the device charges for the atlas images of `packing`.
pub(super) fn atlas_bytes(
    gpu: &Gpu,
    layout: &Layout,
    packing: &AtlasPacking,
) -> Result<u64, Error> {
    let (scalar, gradient) = atlas_descs(layout, packing);
    let gradient = match gradient {
        Some(g) => gpu.image_bytes(&g)?,
        None => 0,
    };
    Ok(gpu.image_bytes(&scalar)? + gradient)
}

/// A slot's bytes at each level: every texel of it, scalar and (shaded) gradient.
pub(super) fn slot_bytes(grid: &BlockGrid, layout: &Layout) -> Vec<u64> {
    let per_texel = texel_bytes(Role::Scalar, &layout.encoding)
        + usize::from(layout.draw.shaded) * texel_bytes(Role::Gradient, &layout.encoding);
    slot_extents(grid)
        .iter()
        .map(|e| e.iter().map(|&n| n as u64).product::<u64>() * per_texel as u64)
        .collect()
}

pub(super) fn table_desc(bytes: u64, name: &str) -> BufferDesc {
    BufferDesc {
        size: bytes,
        usage: BufferUsageFlags::STORAGE_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: name.into(),
    }
}

pub(super) const TABLE_NAMES: [&str; 3] = ["page table", "page table boxes", "page table blocks"];

fn uniform_slot(gpu: &Gpu) -> u64 {
    (std::mem::size_of::<SinglePassFrame>() as u64)
        .next_multiple_of(gpu.info().min_uniform_buffer_offset_alignment.max(1))
}

fn uniform_desc(gpu: &Gpu) -> BufferDesc {
    BufferDesc {
        size: uniform_slot(gpu) * FRAMES_IN_FLIGHT as u64,
        usage: BufferUsageFlags::UNIFORM_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: "single pass frame".into(),
    }
}

/// The three tables at their largest and the frame's uniform, as the device charges them:
/// fixed for the grid, whatever the plan or the TF.
pub(super) fn table_bytes(gpu: &Gpu, grid: &BlockGrid) -> Result<u64, Error> {
    let sizes = PageCells::new(grid).table_bytes(grid.len());
    let mut total = gpu.buffer_bytes(&uniform_desc(gpu))?;
    for (bytes, name) in sizes.into_iter().zip(TABLE_NAMES) {
        total += gpu.buffer_bytes(&table_desc(bytes, name))?;
    }
    Ok(total)
}

/// The packing `counts` blocks a level take that the device charges least, or an error naming
/// the atlas's limit.
pub(super) fn packing_for(
    gpu: &Gpu,
    layout: &Layout,
    grid: &BlockGrid,
    counts: &[usize],
) -> Result<AtlasPacking, Error> {
    let largest = gpu.info().max_image_dimension_3d as usize;
    let mut failed = None;
    let mut charged = HashMap::new();
    let mut bytes = |extent: [usize; 3]| -> u64 {
        *charged.entry(extent).or_insert_with(|| {
            let packing = AtlasPacking {
                extent,
                levels: Vec::new(),
            };
            atlas_bytes(gpu, layout, &packing).unwrap_or_else(|e| {
                failed = Some(e);
                u64::MAX
            })
        })
    };
    let packing = AtlasPacking::new(&slot_extents(grid), counts, largest, &mut bytes);
    if let Some(e) = failed {
        return Err(e);
    }
    packing.ok_or_else(|| {
        Error::Gpu(GpuError::Unsupported(format!(
            "the single pass's atlas cannot hold {} blocks in 3D images of at most {largest} texels a side on {}: use a larger --block-size or --drawing marched",
            counts.iter().sum::<usize>(),
            gpu.info().name
        )))
    })
}

/// Sets the plan's `ATLAS_SLACK` item to `slack`.
pub(super) fn set_slack(plan: &mut Plan, slack: u64) {
    match plan.fixed.items.iter_mut().find(|(n, _)| n == ATLAS_SLACK) {
        Some(item) => item.1 = slack,
        None => plan.fixed.items.push((ATLAS_SLACK.into(), slack)),
    }
}

pub(super) fn slack_of(plan: &Plan) -> u64 {
    (plan.fixed.items.iter())
        .find(|(n, _)| n == ATLAS_SLACK)
        .map_or(0, |(_, b)| *b)
}

impl Atlas {
    /// The atlas images for `packing`, made ready to sample (their slots filled later).
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        frame: &mut crate::vk::Frame,
        layout: &Layout,
        packing: AtlasPacking,
    ) -> Result<Atlas, Error> {
        let (scalar, gradient) = atlas_descs(layout, &packing);
        let scalar = gpu.create_image(scalar)?;
        let gradient = gradient.map(|g| gpu.create_image(g)).transpose()?;
        frame.begin()?;
        frame.make_sampled(&scalar);
        if let Some(g) = &gradient {
            frame.make_sampled(g);
        }
        frame.submit()?;
        let free = (packing.levels.iter())
            .map(|l| (0..l.capacity).rev().collect())
            .collect();
        Ok(Atlas {
            packing,
            scalar,
            gradient,
            slots: HashMap::new(),
            free,
        })
    }

    pub(super) fn bytes(&self) -> u64 {
        self.scalar.bytes() + self.gradient.as_ref().map_or(0, |g| g.bytes())
    }

    /// Frees the slot of every block not in `kept`.
    pub(super) fn release_except(&mut self, kept: &[usize]) {
        let kept: std::collections::HashSet<usize> = kept.iter().copied().collect();
        let mut gone: Vec<usize> = (self.slots.keys())
            .filter(|id| !kept.contains(id))
            .copied()
            .collect();
        // In id order, so that the same re-plan frees the same slots on every run.
        gone.sort_unstable();
        for id in gone {
            let (level, slot) = self.slots.remove(&id).expect("held");
            self.free[level as usize].push(slot);
        }
    }

    /// A free slot of `level` for block `id`: its first texel.
    pub(super) fn take(&mut self, id: usize, level: u32) -> [usize; 3] {
        let slot = self.free[level as usize]
            .pop()
            .expect("the packing holds the plan");
        self.slots.insert(id, (level, slot));
        self.packing.origin(level, slot)
    }

    pub(super) fn origin(&self, id: usize) -> Option<SlotRef> {
        let &(level, slot) = self.slots.get(&id)?;
        Some(SlotRef {
            id,
            level,
            origin: self.packing.origin(level, slot),
        })
    }

    /// Block `id`'s slot (for tests and the report): level and first texel.
    pub(super) fn slot_of(&self, id: usize) -> Option<(u32, [usize; 3])> {
        self.origin(id).map(|s| (s.level, s.origin))
    }
}

impl SinglePass {
    pub(super) fn new(
        gpu: &Arc<Gpu>,
        pipeline: SinglePassPipeline,
        grid: &BlockGrid,
    ) -> Result<SinglePass, Error> {
        Ok(SinglePass {
            pipeline,
            cells: PageCells::new(grid),
            atlas: None,
            tables: None,
            set: None,
            uniform: gpu.create_buffer(uniform_desc(gpu))?,
            slot: uniform_slot(gpu),
        })
    }
}

/// What a plan for the single pass is made from: the grid, which blocks are empty, and the
/// room the plan has (the budget less the controls) with what it counts besides the blocks.
pub(super) struct SinglePassPlanning<'a> {
    pub(super) grid: &'a BlockGrid,
    pub(super) empty: &'a [bool],
    pub(super) room: u64,
    pub(super) fixed: u64,
}

/// A plan for the single pass: blocks cost whole slots, and the fixed costs carry the tables
/// and the packing's slack (what the atlas holds beyond the slots, which depends on the plan).
/// `plan_with(extra items)` makes a plan with those items beside the fixed costs. The slack
/// starts at the coarsest plan's (so an error names the true minimum) and follows what each
/// plan's packing leaves, halving back where a guess leaves no room, until a plan's packing
/// fits the slack it was made with (then what it left over is offered back to the blocks);
/// failing that, the coarsest plan.
pub(super) fn plan_single_pass(
    gpu: &Gpu,
    layout: &Layout,
    planning: &SinglePassPlanning,
    plan_with: &dyn Fn(Vec<(String, u64)>) -> Result<Plan, Error>,
) -> Result<Plan, Error> {
    let grid = planning.grid;
    let tables = table_bytes(gpu, grid)?;
    let slots = slot_bytes(grid, layout);
    let mut coarsest = vec![0; slots.len()];
    coarsest[0] = planning.empty.iter().filter(|e| !**e).count();
    let coarsest_bytes = coarsest[0] as u64 * slots[0];
    let floor = atlas_bytes(gpu, layout, &packing_for(gpu, layout, grid, &coarsest)?)?
        .saturating_sub(coarsest_bytes);
    let with_slack = |slack: u64| -> Result<(Plan, u64), Error> {
        let plan = plan_with(vec![
            (PAGE_TABLES.into(), tables),
            (ATLAS_SLACK.into(), slack),
        ])?;
        let packing = packing_for(gpu, layout, grid, &plan.per_level)?;
        let needed = atlas_bytes(gpu, layout, &packing)?.saturating_sub(plan.block_bytes);
        Ok((plan, needed))
    };
    let (mut slack, mut planned_at, mut failed_at) = (floor, floor, None::<u64>);
    // A plan whose packing fits its slack; then, twice at most, the slack it left is offered
    // to the blocks, and the plan kept if it still fits (fewer bytes lost to a guess).
    let mut settled: Option<Plan> = None;
    let mut offers = 2;
    for _ in 0..12 {
        match with_slack(slack) {
            Ok((mut plan, needed)) if needed <= slack => {
                set_slack(&mut plan, needed);
                let lower = settled.as_ref().is_none_or(|s| plan.error <= s.error);
                if lower {
                    settled = Some(plan);
                }
                if needed == slack || offers == 0 || !lower {
                    break;
                }
                offers -= 1;
                slack = needed;
                continue;
            }
            Ok(_) | Err(Error::BudgetTooSmall { .. }) if settled.is_some() => break,
            Ok((_, needed)) => {
                planned_at = slack;
                slack = match failed_at {
                    Some(failed) => needed.min((slack + failed) / 2),
                    None => needed,
                };
            }
            // At the floor, the coarsest plan does not fit: the error names its minimum.
            Err(e @ Error::BudgetTooSmall { .. }) if slack <= floor => return Err(e),
            Err(Error::BudgetTooSmall { .. }) => {
                failed_at = Some(slack);
                slack = (planned_at + slack) / 2;
            }
            Err(e) => return Err(e),
        }
        log::debug!(
            "single pass: re-planning with {} of atlas slack",
            format_bytes(slack)
        );
    }
    if let Some(plan) = settled {
        return Ok(plan);
    }
    // The coarsest plan: a slack that leaves the blocks no more room than their coarsest.
    let forced = (planning.room)
        .saturating_sub(planning.fixed + tables + coarsest_bytes)
        .max(floor);
    let (mut plan, needed) = with_slack(forced)?;
    set_slack(&mut plan, needed);
    Ok(plan)
}
