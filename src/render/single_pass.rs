//! The single pass at work: the atlas brought in line with the plan (slots kept, freed and
//! filled in place, or the atlas packed anew), the page tables and the set made for the
//! resident blocks, and the one pass a frame records.

use super::atlas::{packing_for, set_slack, slack_of, table_desc, Atlas, TABLE_NAMES};
use super::images::{texel_bytes, Role, FRAMES_IN_FLIGHT};
use super::renderer::SliceRenderer;
use super::upload::{upload_blocks, UploadInto};
use crate::draw::{PageSources, SinglePassFrame, SlicePushConstants, SliceSetup, SlotRef};
use crate::error::Error;
use crate::source::VolumeSource;
use crate::vk::{GpuBuffer, SinglePassSources};
use std::collections::HashMap;

impl SliceRenderer {
    /// The single pass's residency: blocks the plan drops free their slots; the atlas is kept
    /// where it has a slot for every block of the plan and the budget holds it, else packed
    /// anew for the plan (everything uploaded again); new blocks take free slots and are
    /// uploaded into them, the others stay where they are. Returns how many blocks it uploaded.
    pub(super) fn make_atlas_resident(
        &mut self,
        volume: &dyn VolumeSource,
    ) -> Result<usize, Error> {
        let wanted = super::blocks::retain_planned(
            &mut self.blocks,
            &self.plan,
            super::blocks::WantedImages::none(),
        );
        self.apply_pending_budget()?;
        let kept: Vec<usize> = self.blocks.iter().map(|b| b.id).collect();
        let budget = self.gpu.memory_stats().budget;
        let predicted = self.plan.block_bytes + slack_of(&self.plan);
        let room = budget.saturating_sub(self.plan.total_bytes());
        let single = self.single.as_mut().expect("single pass");
        let keep = single.atlas.as_ref().is_some_and(|a| {
            a.packing.holds(&self.plan.per_level) && a.bytes() <= predicted + room
        });
        match (keep, single.atlas.as_mut()) {
            (true, Some(atlas)) => atlas.release_except(&kept),
            _ => {
                // Packed anew: the old atlas goes first (to the deletion queue, which the new
                // one's reservation waits on where the budget has no room for both).
                single.set = None;
                single.atlas = None;
                self.blocks.clear();
                let packing = packing_for(
                    &self.gpu,
                    &self.layout,
                    &self.plan.grid,
                    &self.plan.per_level,
                )?;
                single.atlas = Some(Atlas::new(
                    &self.gpu,
                    &mut self.frame,
                    &self.layout,
                    packing,
                )?);
            }
        }
        let atlas = single.atlas.as_mut().expect("made above");
        let mut origins = HashMap::new();
        let mut fresh = Vec::new();
        for (id, level, signature) in wanted {
            if self.blocks.binary_search_by_key(&id, |b| b.id).is_ok() {
                continue;
            }
            origins.insert(id, atlas.take(id, level));
            let (lo, hi) =
                (self.layout.draw.voxels).block_box(&self.plan.grid, self.plan.grid.index(id));
            fresh.push(super::blocks::ResidentBlock {
                id,
                level,
                signature,
                // Its texels are in the atlas: no image of its own, so no scalar role either
                // (as `retain_planned` leaves a kept one); every channel is read for the slot.
                scalars: Vec::new(),
                images: Vec::new(),
                lo,
                hi,
            });
        }
        let atlas = single.atlas.as_ref().expect("made above");
        let uploads: Vec<_> = fresh.iter().map(|b| (b, 0)).collect();
        let into = UploadInto::Atlas {
            scalar: &atlas.scalar,
            gradient: atlas.gradient.as_ref(),
            origins: &origins,
        };
        self.uploaded_bytes += upload_blocks(
            &self.gpu,
            &mut self.frame,
            (&uploads, into),
            volume,
            &self.plan,
            &self.layout,
        )?;
        let count = fresh.len();
        let slack = atlas.bytes().saturating_sub(self.plan.block_bytes);
        set_slack(&mut self.plan, slack);
        self.blocks.extend(fresh);
        self.blocks.sort_by_key(|b| b.id);
        self.make_single_pass_set()?;
        Ok(count)
    }

    /// The tables for the resident blocks under the current classification, and the set that
    /// names them with the atlas: what a change of blocks or TF ends with.
    pub(super) fn make_single_pass_set(&mut self) -> Result<(), Error> {
        let single = self.single.as_mut().expect("single pass");
        let Some(atlas) = &single.atlas else {
            return Ok(());
        };
        let resident: Vec<SlotRef> = self
            .blocks
            .iter()
            .filter_map(|b| atlas.origin(b.id))
            .collect();
        let sources = PageSources {
            grid: &self.plan.grid,
            classes: &self.classes,
            voxels: &self.layout.draw.voxels,
            sampling: self.layout.draw.config.sampling,
            atlas: atlas.packing.extent,
        };
        let tables = sources.tables(&resident);
        let capacity = single.cells.table_bytes(self.plan.grid.len());
        let contents: [&[u8]; 3] = [
            bytemuck::cast_slice(&tables.pages),
            bytemuck::cast_slice(&tables.boxes),
            bytemuck::cast_slice(&tables.blocks),
        ];
        // The old tables and set go to the deletion queue before the new are made.
        single.set = None;
        single.tables = None;
        let mut made = Vec::with_capacity(3);
        for ((bytes, size), name) in contents.into_iter().zip(capacity).zip(TABLE_NAMES) {
            debug_assert!(bytes.len() as u64 <= size, "{name} holds {size} bytes");
            let mut buffer = self.gpu.create_buffer(table_desc(size, name))?;
            buffer.mapped_mut()[..bytes.len()].copy_from_slice(bytes);
            made.push(buffer);
        }
        let tables: [GpuBuffer; 3] = made
            .try_into()
            .map_err(|_| Error::Scene("three tables".into()))?;
        let lighting = self.lighting.as_ref();
        let set = single.pipeline.make_set(&SinglePassSources {
            atlas: &atlas.scalar,
            gradient: match (&atlas.gradient, lighting) {
                (Some(g), Some(l)) => Some((g, &l.buffer, l.slot)),
                _ => None,
            },
            lut: &self.lut,
            frame: (&single.uniform, single.slot),
            tables: [&tables[0], &tables[1], &tables[2]],
        })?;
        single.tables = Some(tables);
        single.set = Some(set);
        Ok(())
    }

    /// Records frame `number`'s single pass: its uniform written into its slot, one pass over
    /// the volume's footprint `scissor`. Returns the submission.
    pub(super) fn record_single_pass(
        &mut self,
        (setup, push): (&SliceSetup, &SlicePushConstants),
        (number, lighting_offset): (u64, u32),
        scissor: [u32; 4],
    ) -> Result<u64, Error> {
        let single = self.single.as_mut().expect("single pass");
        let uniform = SinglePassFrame::new(&self.layout.draw, setup, &single.cells);
        // The frame that last used this slot is complete: at most FRAMES_IN_FLIGHT are in flight.
        let at = (number % FRAMES_IN_FLIGHT as u64 * single.slot) as usize;
        let bytes = bytemuck::bytes_of(&uniform);
        single.uniform.mapped_mut()[at..at + bytes.len()].copy_from_slice(bytes);
        let set = single.set.as_ref().ok_or_else(|| {
            Error::Scene("the single pass has no tables: nothing was made resident".into())
        })?;
        self.frame.begin()?;
        self.frame.begin_timing();
        single.pipeline.record(
            &mut self.frame,
            set,
            push,
            (at as u32, lighting_offset),
            scissor,
        );
        self.frame.end_timing();
        Ok(self.frame.submit()?)
    }

    /// Fills every free slot of the scalar atlas with `byte`, for tests: a slot no block holds
    /// is never sampled, so what it holds never shows. Returns how many slots it filled.
    #[doc(hidden)]
    pub fn fill_free_slots(&mut self, byte: u8) -> Result<usize, Error> {
        let Some(atlas) = self.single.as_ref().and_then(|s| s.atlas.as_ref()) else {
            return Ok(0);
        };
        let texel = texel_bytes(Role::Scalar, &self.layout.encoding) as u64;
        let mut jobs = Vec::new();
        for (level, free) in atlas.free.iter().enumerate() {
            let e = atlas.packing.levels[level].slot;
            for &slot in free {
                let origin = atlas.packing.origin(level as u32, slot).map(|o| o as u32);
                let into = super::upload::Destination {
                    image: &atlas.scalar,
                    region: Some((origin, e.map(|n| n as u32))),
                };
                jobs.push((into, e[2], (e[0] * e[1]) as u64 * texel));
            }
        }
        let fill = |_: usize, _: usize, out: &mut [u8]| out.fill(byte);
        super::upload::upload_jobs(&self.gpu, &mut self.frame, &jobs, &fill)?;
        Ok(jobs.len())
    }

    /// The single pass's atlas bytes (what `volume_bytes` reports for it).
    pub(super) fn atlas_bytes(&self) -> Option<u64> {
        let single = self.single.as_ref()?;
        Some(single.atlas.as_ref().map_or(0, Atlas::bytes))
    }

    /// The single pass: block `id`'s slot (level, first texel), where it holds one.
    pub fn atlas_slot(&self, id: usize) -> Option<(u32, [usize; 3])> {
        self.single.as_ref()?.atlas.as_ref()?.slot_of(id)
    }
}
