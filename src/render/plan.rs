//! The plan against the device: every image's real charge, the fixed costs beside the blocks,
//! the vertex buffer's capacity, and the greedy plan under the budget (eq. 9–10).

use super::encoding::target_bytes_per_pixel;
use super::images::{
    block_images, image_desc, lighting_desc, mask_readback_desc, readback_desc, staging_desc,
    texel_bytes, vertex_buffer_desc, FixedImages, Role,
};
use super::layout::Layout;
use crate::blocking::Analysis;
use crate::blocking::{self, BlockGrid, BlockIndex, FixedCosts, Plan};
use crate::error::Error;
use crate::residency::Category;
use crate::scene::View;
use crate::units::format_bytes;
use crate::vk::{Gpu, ImageDesc};
use std::collections::HashMap;
use std::sync::Arc;

/// Allocations kept free for everything that is not a block image.
const ALLOCATION_RESERVE: u32 = 64;

/// How many block (or tile) images the device's allocation count leaves room for: every image
/// is a dedicated allocation, capped by `maxMemoryAllocationCount`.
pub(super) fn image_allocations_allowed(gpu: &Gpu) -> usize {
    gpu.info()
        .max_memory_allocation_count
        .saturating_sub(ALLOCATION_RESERVE) as usize
}

/// The LUT's (or pre-integration table's) upload staging: 8 bytes (RGBA16F) per entry.
pub(super) fn lut_staging_bytes(lut: &ImageDesc) -> u64 {
    let [width, height, depth] = lut.extent;
    width as u64 * height as u64 * depth as u64 * 8
}

/// Everything the renderer holds besides the block (or tile) images, as the device charges it:
/// target, depth mask, LUT, geometry, lighting, and the largest transient buffer (one layer of
/// upload staging, the LUT staging or the readback).
pub(super) fn fixed_costs(
    gpu: &Gpu,
    images: &FixedImages,
    vertices: u64,
    largest_layer: u64,
    shaded: bool,
) -> Result<FixedCosts, Error> {
    let [width, height, _] = images.target.extent;
    let transient = [
        gpu.buffer_bytes(&staging_desc(largest_layer.max(1)))?,
        gpu.buffer_bytes(&staging_desc(lut_staging_bytes(&images.lut)))?,
        gpu.buffer_bytes(&readback_desc(
            width,
            height,
            target_bytes_per_pixel(images.target.format),
        ))?,
    ];
    let when = |yes: bool, bytes: Result<u64, crate::vk::GpuError>| match yes {
        true => bytes,
        false => Ok(0),
    };
    let depth = match &images.depth {
        Some(d) => gpu.image_bytes(d)?,
        None => 0,
    };
    let projection = match &images.projection {
        Some(p) => gpu.image_bytes(p)?,
        None => 0,
    };
    Ok(FixedCosts {
        items: vec![
            ("target".into(), gpu.image_bytes(&images.target)?),
            ("depth mask".into(), depth),
            ("max/min projection".into(), projection),
            ("lut".into(), gpu.image_bytes(&images.lut)?),
            (
                "geometry".into(),
                gpu.buffer_bytes(&vertex_buffer_desc(vertices))?,
            ),
            (
                "opacity mask readback".into(),
                when(
                    images.mask_readback,
                    gpu.buffer_bytes(&mask_readback_desc(width, height)),
                )?,
            ),
            (
                "lighting".into(),
                when(
                    shaded,
                    gpu.buffer_bytes(&lighting_desc(
                        gpu.info().min_uniform_buffer_offset_alignment,
                    )),
                )?,
            ),
            (
                "staging (largest transient)".into(),
                transient.into_iter().max().unwrap_or(0),
            ),
        ],
    })
}

/// What a plan of 3D blocks is made from.
pub(super) struct PlanRequest<'a> {
    pub(super) gpu: &'a Arc<Gpu>,
    pub(super) layout: &'a Layout,
    pub(super) analysis: &'a Analysis,
    /// Blocks empty under the TF.
    pub(super) empty: &'a [bool],
    pub(super) view: &'a View,
    pub(super) images: &'a FixedImages,
}

/// What the viewer's controls hold (category `ui`): theirs, not the renderer's to plan.
pub(super) fn held_by_controls(gpu: &Gpu) -> u64 {
    gpu.memory_stats()
        .by_category
        .iter()
        .find(|(c, _)| *c == Category::Ui)
        .map_or(0, |&(_, bytes)| bytes)
}

impl PlanRequest<'_> {
    /// Plans the blocks of `grid` under `budget` less what the controls hold, counting
    /// everything that will be resident. `costs` caches the device's charge per image extent.
    pub(super) fn plan(
        &self,
        grid: BlockGrid,
        costs: &mut HashMap<(Role, [usize; 3]), u64>,
        budget: u64,
    ) -> Result<Plan, Error> {
        let largest_layer = self.probe_costs(&grid, costs)?;
        let layout = self.layout;
        let step = self.view.step_voxels * layout.draw.voxels.min_spacing();
        let capacity = crate::draw::vertex_capacity(&grid, self.empty, &layout.draw, step);
        let fixed = fixed_costs(
            self.gpu,
            self.images,
            capacity,
            largest_layer,
            layout.draw.shaded,
        )?;
        let costs = &*costs;
        let scalars = layout.scalar_roles(self.view);
        // The single pass holds each block in a whole slot of the atlas.
        let slots = (layout.draw.single_pass()).then(|| super::atlas::slot_bytes(&grid, layout));
        let block_bytes = |b: BlockIndex, level: u32| -> u64 {
            if let Some(slots) = &slots {
                return slots[level as usize];
            }
            block_images(&grid, b, level, layout.block_kind(), &scalars)
                .iter()
                .map(|k| costs[k])
                .sum()
        };
        let shown: Vec<bool> = self.view.channels.iter().map(|c| c.visible).collect();
        let errors = &*self.analysis.errors_shown(&shown);
        let controls = held_by_controls(self.gpu);
        let plan_with = |extra: Vec<(String, u64)>| -> Result<Plan, Error> {
            let mut fixed = fixed.clone();
            fixed.items.extend(extra);
            blocking::plan(
                &grid,
                errors,
                self.empty,
                budget.saturating_sub(controls),
                fixed.clone(),
                &block_bytes,
            )
            .map_err(|e| {
                let mut detail: Vec<String> = fixed
                    .items
                    .iter()
                    .map(|(n, b)| format!("{n} {}", format_bytes(*b)))
                    .collect();
                detail.push(format!(
                    "blocks at their coarsest {}",
                    format_bytes(e.minimum - fixed.total())
                ));
                if controls > 0 {
                    detail.push(format!("the viewer's controls {}", format_bytes(controls)));
                }
                Error::BudgetTooSmall {
                    budget,
                    minimum: e.minimum + controls,
                    detail: detail.join(", "),
                }
            })
        };
        match slots {
            Some(_) => {
                let planning = super::atlas::SinglePassPlanning {
                    grid: &grid,
                    empty: self.empty,
                    room: budget.saturating_sub(controls),
                    fixed: fixed.total(),
                };
                super::atlas::plan_single_pass(self.gpu, layout, &planning, &plan_with)
            }
            None => plan_with(Vec::new()),
        }
    }

    /// Asks the device what every image of every non-empty block costs at every level (once per
    /// extent), and returns the largest layer any of them uploads.
    fn probe_costs(
        &self,
        grid: &BlockGrid,
        costs: &mut HashMap<(Role, [usize; 3]), u64>,
    ) -> Result<u64, Error> {
        let layout = self.layout;
        let scalars = layout.scalar_roles(self.view);
        let mut largest_layer = 0u64;
        for id in (0..grid.len()).filter(|&id| !self.empty[id]) {
            let b = grid.index(id);
            for level in 0..=grid.log2() {
                for (role, e) in block_images(grid, b, level, layout.block_kind(), &scalars) {
                    if let std::collections::hash_map::Entry::Vacant(slot) = costs.entry((role, e))
                    {
                        let desc = image_desc(
                            role,
                            e,
                            layout.draw.mode(),
                            layout.encoding.format,
                            "cost probe",
                        );
                        slot.insert(self.gpu.image_bytes(&desc)?);
                    }
                    let texel = texel_bytes(role, &layout.encoding) as u64;
                    largest_layer = largest_layer.max((e[0] * e[1]) as u64 * texel);
                }
            }
        }
        Ok(largest_layer)
    }
}
