//! Progressive residency (`RenderConfig::progressive`, for streamed stores): the renderer starts
//! with every planned block at its coarsest level, so that the first image needs a few texels a
//! block, and `refine` raises blocks to their planned levels within a byte allowance per call:
//! first those in the view frustum that no opaque blocks hide (`occlusion`), then by
//! screen-space error (the projected size of a voxel
//! at the block's current level, in pixels), then the rest. A block is never a hole: until it
//! is raised it is drawn from its coarse level, with the crack-free faces of any plan.

use super::images::block_images;
use super::SliceRenderer;
use crate::blocking::{Level, Plan};
use crate::error::Error;
use crate::occlusion;
use crate::scene::View;
use crate::source::VolumeSource;
use glam::{DVec3, Vec4Swizzles};
use std::collections::HashSet;

/// The most blocks one `refine_ready` passes over for want of their voxels before it stops
/// looking: the check is cheap, but not over every block of a large plan each frame.
const MAX_PASSED_OVER: usize = 1024;

/// What one `refine` call did, and what is left.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Refinement {
    /// Blocks raised to their planned level by this call.
    pub raised: usize,
    /// Blocks still below their planned level.
    pub remaining: usize,
    /// Blocks in the plan (non-empty).
    pub planned: usize,
    /// Blocks `refine_ready` passed over because their voxels had not come (being read ahead).
    pub waiting: usize,
}

impl SliceRenderer {
    /// Keeps `self.plan` as the target and draws every block at its coarsest level instead.
    pub(super) fn start_progressive(&mut self) {
        let levels: Vec<Level> = self.plan.levels.iter().map(|l| l.map(|_| 0)).collect();
        let coarse = self.plan_with_levels(levels);
        self.planned = Some(std::mem::replace(&mut self.plan, coarse));
    }

    /// Whether blocks are still below the plan.
    pub fn refining(&self) -> bool {
        self.planned.is_some()
    }

    /// Raises the blocks that matter most for `view` to their planned levels, until the texel
    /// bytes raised pass `allowance` (at least one block), and uploads them, reading what they
    /// need however long the store takes. Returns what is left; once nothing is, the plan is the
    /// target's to the bit.
    pub fn refine(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
        allowance: u64,
    ) -> Result<Refinement, Error> {
        self.refine_with(volume, view, allowance, true)
    }

    /// `refine` without waiting on the store: it raises, most urgent first, only the blocks
    /// whose voxels are at hand (`VolumeSource::block_ready`), possibly none, and asks the store
    /// to read ahead those it passed over. The viewer's step: a stalled store leaves the view
    /// drawn at coarser levels, never a frame held.
    pub fn refine_ready(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
        allowance: u64,
    ) -> Result<Refinement, Error> {
        self.refine_with(volume, view, allowance, false)
    }

    fn refine_with(
        &mut self,
        volume: &dyn VolumeSource,
        view: &View,
        allowance: u64,
        wait: bool,
    ) -> Result<Refinement, Error> {
        let Some(target) = self.planned.take() else {
            let planned = self.plan.levels.iter().flatten().count();
            return Ok(Refinement {
                raised: 0,
                remaining: 0,
                planned,
                waiting: 0,
            });
        };
        let below = self.by_priority(&target, view);
        let mut levels = self.plan.levels.clone();
        let (mut bytes, mut raised) = (0u64, 0usize);
        let (grid, shaded) = (&self.plan.grid, self.layout.draw.shaded);
        // What is passed over comes first in what is read ahead: it is the most urgent.
        let mut ahead = Vec::new();
        let mut taken = 0;
        for &id in &below {
            if (raised > 0 || !wait) && bytes >= allowance {
                break;
            }
            taken += 1;
            let level = target.levels[id].expect("planned");
            let shift = grid.step(level).trailing_zeros();
            if !wait && !volume.block_ready(grid, grid.index(id), shift, shaded) {
                ahead.push(id);
                if ahead.len() >= MAX_PASSED_OVER {
                    break;
                }
                continue;
            }
            levels[id] = target.levels[id];
            bytes += self.block_bytes(id, level);
            raised += 1;
        }
        let waiting = ahead.len();
        ahead.extend_from_slice(&below[taken..]);
        self.prefetch_next(volume, &target, &ahead, allowance);
        let remaining = below.len() - raised;
        let planned = target.levels.iter().flatten().count();
        if remaining == 0 {
            self.plan = target;
        } else {
            self.plan = self.plan_with_levels(levels);
            self.planned = Some(target);
        }
        if raised > 0 || remaining == 0 {
            self.make_resident(volume)?;
        }
        Ok(Refinement {
            raised,
            remaining,
            planned,
            waiting,
        })
    }

    /// Asks `volume` to read ahead what the next step will raise: the first blocks of `next`
    /// (most urgent first) up to `allowance` texel bytes, while this step uploads its own.
    fn prefetch_next(
        &self,
        volume: &dyn VolumeSource,
        target: &Plan,
        next: &[usize],
        allowance: u64,
    ) {
        let grid = &self.plan.grid;
        let mut bytes = 0;
        let blocks: Vec<_> = next
            .iter()
            .take_while(|&&id| {
                let level = target.levels[id].expect("planned");
                let fits = bytes < allowance;
                bytes += self.block_bytes(id, level);
                fits
            })
            .map(|&id| {
                let step = grid.step(target.levels[id].expect("planned"));
                (grid.index(id), step.trailing_zeros())
            })
            .collect();
        volume.prefetch(grid, &blocks, self.layout.draw.shaded);
    }

    /// The blocks below `target`'s level, most urgent first: those in the view frustum that no
    /// opaque blocks hide (`occlusion`), then by screen-space error, then by id.
    fn by_priority(&self, target: &Plan, view: &View) -> Vec<usize> {
        let grid = &self.plan.grid;
        let voxels = &self.layout.draw.voxels;
        let counts = grid.counts();
        let first = voxels.block_box(grid, [0, 0, 0]).0;
        let last = voxels.block_box(grid, counts.map(|c| c - 1)).1;
        let clip = view
            .camera
            .view_projection((0.5 * (last - first).length()).max(1e-6));
        let below: Vec<usize> = (0..target.levels.len())
            .filter(|&id| self.plan.levels[id] < target.levels[id])
            .collect();
        let priority: Vec<(bool, f64)> = below
            .iter()
            .map(|&id| self.priority(id, view, &clip))
            .collect();
        let in_frustum: Vec<usize> = below
            .iter()
            .zip(&priority)
            .filter(|(_, p)| p.0)
            .map(|(&id, _)| id)
            .collect();
        let density = occlusion::densities(grid, &self.analysis.ranges, view, voxels);
        let hidden = occlusion::hidden(grid, voxels, &density, view.camera.eye, &in_frustum);
        let hidden: HashSet<usize> = in_frustum
            .iter()
            .zip(hidden)
            .filter(|(_, h)| *h)
            .map(|(&id, _)| id)
            .collect();
        let mut keyed: Vec<(bool, f64, usize)> = below
            .iter()
            .zip(priority)
            .map(|(&id, (visible, error))| (visible && !hidden.contains(&id), error, id))
            .collect();
        keyed.sort_by(|a, b| b.0.cmp(&a.0).then(b.1.total_cmp(&a.1)).then(a.2.cmp(&b.2)));
        keyed.into_iter().map(|(_, _, id)| id).collect()
    }

    /// (in the view frustum, projected voxel size in pixels at the block's current level),
    /// with `clip` the view's view-projection.
    fn priority(&self, id: usize, view: &View, clip: &glam::Mat4) -> (bool, f64) {
        let grid = &self.plan.grid;
        let b = grid.index(id);
        let (lo, hi) = self.layout.draw.voxels.block_box(grid, b);
        let camera = &view.camera;
        let mut min = glam::Vec2::splat(f32::INFINITY);
        let mut max = glam::Vec2::splat(f32::NEG_INFINITY);
        let mut in_front = false;
        for corner in 0..8 {
            let p = DVec3::new(
                if corner & 1 == 0 { lo.x } else { hi.x },
                if corner & 2 == 0 { lo.y } else { hi.y },
                if corner & 4 == 0 { lo.z } else { hi.z },
            );
            let c = *clip * p.as_vec3().extend(1.0);
            if c.w > 0.0 {
                in_front = true;
                let ndc = c.xy() / c.w;
                min = min.min(ndc);
                max = max.max(ndc);
            }
        }
        let visible = in_front && min.x <= 1.0 && min.y <= 1.0 && max.x >= -1.0 && max.y >= -1.0;
        let level = self.plan.levels[id].unwrap_or(0);
        let voxel = grid.step(level) as f64 * self.layout.draw.voxels.min_spacing();
        let distance = ((lo + hi) * 0.5 - camera.eye).length().max(1e-9);
        let pixel_angle = 2.0 * (camera.fov_y_deg.to_radians() / 2.0).tan() / camera.height as f64;
        (visible, voxel / distance / pixel_angle)
    }

    /// The bytes block `id`'s images take at `level`.
    fn block_bytes(&self, id: usize, level: u32) -> u64 {
        let grid = &self.plan.grid;
        block_images(
            grid,
            grid.index(id),
            level,
            self.layout.block_kind(),
            &self.scalars,
        )
        .iter()
        .map(|k| self.image_costs.get(k).copied().unwrap_or(0))
        .sum()
    }

    /// The plan's levels replaced by `levels`, with its bytes, error and counts made again.
    fn plan_with_levels(&self, levels: Vec<Level>) -> Plan {
        let mut plan = self.plan.clone();
        plan.block_bytes = 0;
        plan.error = 0.0;
        plan.per_level = vec![0; plan.grid.log2() as usize + 1];
        for (id, level) in levels.iter().enumerate() {
            if let Some(l) = *level {
                plan.block_bytes += self.block_bytes(id, l);
                plan.error += self.analysis.errors[id][l as usize];
                plan.per_level[l as usize] += 1;
            }
        }
        plan.levels = levels;
        plan
    }
}
