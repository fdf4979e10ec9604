//! Drawing one frame: the frame's slicing setup and push constants from the view, the blocks
//! in visibility order, and (with culling) the waves of blocks, each tested against the opacity
//! mask the previous wave left, then recorded in passes, the max/min resolve and the outlines;
//! all submitted without waiting, but for the mask a wave's culling reads.

use super::images::FRAMES_IN_FLIGHT;
use super::passes::{PassTotals, Recorder};
use super::renderer::InFlight;
use super::{FrameStats, Order, SliceRenderer};
use crate::blocking;
use crate::draw::{
    self, volume_scissor, BlockRef, CutScratch, Cutter, DrawList, FrameSetup, Screen, SetupInputs,
    SlicePushConstants, VERTICES_PER_QUAD,
};
use crate::error::Error;
use crate::scene::{Blend, View};
use crate::schedule::{
    coalesce_draws, marks_by_share, order_by_slab, reverse_draws, OpaqueMask, Waves,
};
use crate::slicing;
use crate::vk::ResolvePush;
use glam::{DVec3, Mat4};
use std::time::Instant;

/// What a frame's waves add up to.
#[derive(Default)]
struct WaveCounts {
    pieces: usize,
    drawn: usize,
    occluded: usize,
    waves: usize,
}

impl SliceRenderer {
    /// Draws one frame of `view` into the target and waits for it: its figures, the device's
    /// time included (the headless image, the tests and the bench). The camera may move freely;
    /// the image size is fixed at creation.
    pub fn render(&mut self, view: &View) -> Result<FrameStats, Error> {
        let number = self.frames_begun;
        self.draw(view)?;
        let done = self.finish()?;
        done.into_iter()
            .find(|s| s.number == number)
            .ok_or_else(|| Error::Scene(format!("frame {number} was not seen complete")))
    }

    /// Draws one frame of `view` without waiting for the device: it is recorded while the
    /// frame before is drawn, and at most `FRAMES_IN_FLIGHT` are in flight (the oldest is
    /// waited for first). Returns the figures of the frames seen complete meanwhile, oldest
    /// first.
    pub fn draw(&mut self, view: &View) -> Result<Vec<FrameStats>, Error> {
        let done = self.finished_frames(FRAMES_IN_FLIGHT - 1)?;
        // What the device has finished with goes now, so this frame's figures see it freed.
        self.gpu.collect();
        let start = Instant::now();
        let number = self.frames_begun;
        self.frames_begun += 1;
        let cam = &view.camera;
        let size = self.layout.draw.size;
        if [cam.width, cam.height] != size {
            return Err(Error::Scene(format!(
                "the renderer was made for {}×{}, not {}×{}",
                size[0], size[1], cam.width, cam.height
            )));
        }
        if view.blend != self.layout.draw.config.blend {
            return Err(Error::Scene(format!(
                "the renderer was made for \"blend\": \"{}\", not \"{}\"",
                self.layout.draw.config.blend.label(),
                view.blend.label()
            )));
        }
        let voxels = self.layout.draw.voxels;
        slicing::check_plane_count(voxels.extent, voxels.spacing, view.step_voxels)
            .map_err(Error::Scene)?;
        let inputs = self.setup_inputs();
        let setup = FrameSetup::new(&self.layout.draw, view, &inputs, &mut self.last_axis);
        let lighting_offset = self.write_lighting(view, number);
        let order = self.visibility_order(cam.eye);
        let mut totals = PassTotals {
            started: start,
            waited: std::time::Duration::ZERO,
            submissions: Vec::new(),
            passes: 0,
            vertices: 0,
            scissor: volume_scissor(&setup.view_proj, self.layout.draw.voxels.extent, size),
            screen: Screen {
                view_proj: setup.view_proj,
                size,
                marched: self.layout.draw.marched(),
            },
        };
        let refs = &mut self.scratch.refs;
        refs.clear();
        refs.extend(self.blocks.iter().map(|b| BlockRef {
            id: b.id,
            level: b.level,
        }));
        let mut list = std::mem::take(&mut self.scratch.list);
        list.clear();
        let mut counts = WaveCounts::default();
        if let (Some(t), Some(axis)) = (&self.tiles, setup.slices.axis) {
            let v = &self.layout.draw.voxels;
            let (eye, forward) = (setup.slices.eye, setup.slices.forward);
            let k = setup.slices.subdivision;
            counts.pieces = t.geometry(axis, k, v, eye, forward, &mut list);
            if self.layout.draw.order == Order::FrontToBack {
                reverse_draws(&mut list, VERTICES_PER_QUAD as usize);
            }
        }
        let drawn = match self.single.is_some() {
            // One pass: every pixel walks the blocks itself.
            true => {
                counts.drawn = self.blocks.len();
                let scissor = totals.scissor;
                self.record_single_pass(
                    (&setup.slices, &setup.push),
                    (number, lighting_offset),
                    scissor,
                )
                .map(|submission| {
                    totals.submissions.push(submission);
                    totals.passes += 1;
                })
            }
            false => self.draw_waves(
                (&setup, lighting_offset),
                &order,
                &mut list,
                &mut totals,
                &mut counts,
            ),
        };
        self.scratch.list = list;
        drawn?;
        self.resolve_projection(&setup.push, &mut totals)?;
        self.draw_outlines(&setup.push, &mut totals)?;
        let stats = FrameStats {
            slices: counts.pieces,
            axis: setup.slices.axis,
            subdivision: setup.slices.subdivision,
            vertices: totals.vertices,
            blocks_drawn: counts.drawn,
            blocks_occluded: counts.occluded,
            waves: counts.waves,
            cpu_ms: totals.cpu().as_secs_f64() * 1e3,
            passes: totals.passes,
            number,
            ..FrameStats::default()
        };
        self.in_flight.push_back(InFlight {
            stats,
            submissions: totals.submissions,
            started: start,
        });
        Ok(done)
    }

    /// The light and the constants live in a uniform buffer: changing them uploads nothing.
    /// Frame `number` writes its own slot (the frame that last used it is complete: at most
    /// `FRAMES_IN_FLIGHT` are in flight); returns the slot's offset.
    fn write_lighting(&mut self, view: &View, number: u64) -> u32 {
        let Some(lighting) = &mut self.lighting else {
            return 0;
        };
        let at = (number % FRAMES_IN_FLIGHT as u64) * lighting.slot;
        let values = draw::lighting(view);
        let bytes: &[u8] = bytemuck::cast_slice(&values);
        lighting.buffer.mapped_mut()[at as usize..at as usize + bytes.len()].copy_from_slice(bytes);
        at as u32
    }

    /// What the frame's setup needs of the renderer besides its layout.
    fn setup_inputs(&self) -> SetupInputs {
        SetupInputs {
            projects: self.projection.is_some(),
            early_termination: self.early.is_some(),
            tiles: self.tiles.is_some(),
            culls: self.culls(),
            texel_scale: self.layout.encoding.scale,
            texel_offset: self.layout.encoding.offset,
        }
    }

    /// Indices into `blocks`, back to front over blocks (reversed for front to back).
    fn visibility_order(&self, eye: DVec3) -> Vec<usize> {
        let eye_index = self.layout.draw.voxels.index_of(eye);
        let mut ids: Vec<usize> = self.blocks.iter().map(|b| b.id).collect();
        blocking::back_to_front(&self.plan.grid, &mut ids, eye_index);
        let position: std::collections::HashMap<usize, usize> = self
            .blocks
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id, i))
            .collect();
        let mut order: Vec<usize> = ids.iter().map(|id| position[id]).collect();
        if self.layout.draw.order == Order::FrontToBack {
            order.reverse();
        }
        order
    }

    /// Draws the blocks of `order` in waves (one without culling): each wave's blocks that
    /// the mask does not hide are cut and recorded, and (culling) the wave ends with a mark and
    /// the mask's readback that decides the next wave.
    fn draw_waves(
        &mut self,
        (frame, lighting_offset): (&FrameSetup, u32),
        order: &[usize],
        list: &mut DrawList,
        totals: &mut PassTotals,
        counts: &mut WaveCounts,
    ) -> Result<(), Error> {
        let culling = self.culls() && self.tiles.is_none() && !order.is_empty();
        let mut waves = Waves::new(order.len(), culling);
        let mut drawn: Vec<usize> = Vec::with_capacity(order.len());
        let mut cut = std::mem::take(&mut self.scratch.cut);
        let mut result = Ok(());
        let mut first = true;
        let scissor = totals.scissor;
        loop {
            if !first && culling {
                // The next wave is chosen by the mask the last one read back: the one wait a
                // frame makes for its own work.
                let last = totals.submissions.last().copied().unwrap_or(0);
                let gpu = &self.gpu;
                if let Err(e) = totals.waiting(|| gpu.wait_for(last)) {
                    result = Err(e.into());
                    break;
                }
            }
            let Some(wave) = self.next_wave(
                &mut waves,
                order,
                first,
                scissor,
                &frame.view_proj,
                &mut drawn,
            ) else {
                break;
            };
            counts.occluded += wave.len() - drawn.len();
            counts.waves += 1;
            if !first {
                list.clear();
            }
            first = false;
            list.slabs.clear();
            list.slabs.resize(list.draws.len(), 0);
            let read_mask = culling && !waves.done();
            let wave = Wave {
                frame,
                lighting_offset,
                drawn: &drawn,
                read_mask,
            };
            match self.record_wave(&wave, list, &mut cut, totals) {
                Ok((pieces, with_slices)) => {
                    counts.pieces += pieces;
                    counts.drawn += with_slices;
                }
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        self.scratch.cut = cut;
        if !culling {
            counts.waves = 0;
        }
        result
    }

    /// The next wave of `order` (`None` once all are drawn), and in `drawn` its blocks that
    /// the mask read back after the last wave does not hide; after the first wave, the wave's
    /// size follows how much of the footprint the mask has marked.
    fn next_wave(
        &mut self,
        waves: &mut Waves,
        order: &[usize],
        first: bool,
        scissor: [u32; 4],
        view_proj: &Mat4,
        drawn: &mut Vec<usize>,
    ) -> Option<std::ops::Range<usize>> {
        drawn.clear();
        let readback = self.early.as_mut().and_then(|e| e.readback.as_mut());
        let Some(readback) = readback.filter(|_| !first) else {
            let wave = waves.next(None)?;
            drawn.extend_from_slice(&order[wave.clone()]);
            return Some(wave);
        };
        let mask = readback.mapped_mut();
        let opaque = OpaqueMask::new(
            mask,
            self.layout.draw.size,
            scissor,
            &mut self.scratch.unmarked,
        );
        let wave = waves.next(Some(opaque.marked_share()))?;
        for &i in &order[wave.clone()] {
            let hidden = self.classes.occupied[self.blocks[i].id]
                .is_none_or(|(lo, hi)| opaque.hides(lo, hi, view_proj));
            if !hidden {
                drawn.push(i);
            }
        }
        Some(wave)
    }

    /// Whether blocks are culled: early termination with the mask read back after each wave.
    fn culls(&self) -> bool {
        self.early.as_ref().is_some_and(|e| e.readback.is_some())
    }

    /// Cuts the geometry of the wave's `drawn` blocks into `list` (after whatever it holds),
    /// places the marks (between slabs, or every share of the vertices for 2^{2N} tiles),
    /// merges draws and records them; with `read_mask` the wave ends with the mask's readback.
    /// Returns the slice pieces and the blocks that had any.
    fn record_wave(
        &mut self,
        wave: &Wave,
        list: &mut DrawList,
        cut: &mut CutScratch,
        totals: &mut PassTotals,
    ) -> Result<(usize, usize), Error> {
        let (frame, drawn, read_mask) = (wave.frame, wave.drawn, wave.read_mask);
        let cutter = Cutter {
            grid: &self.plan.grid,
            blocks: &self.scratch.refs,
            classes: &self.classes,
            layout: &self.layout.draw,
            setup: &frame.slices,
        };
        let (pieces, with_slices) = cutter.cut(drawn, cut, list);
        let mark_after = match (&self.early, frame.slices.slab) {
            (None, _) => vec![false; list.draws.len()],
            (Some(_), Some(_)) => order_by_slab(list, &mut self.scratch.reordered),
            (Some(_), None) if self.layout.draw.marched() => vec![false; list.draws.len()],
            (Some(_), None) => marks_by_share(list),
        };
        let mark_after = coalesce_draws(&mut list.draws, mark_after);
        let readback = match (&self.early, read_mask) {
            (Some(e), true) => e.readback.as_ref().map(|buffer| (&e.depth, buffer)),
            _ => None,
        };
        let mut recorder = Recorder {
            frame: &mut self.frame,
            vertices: &mut self.vertices,
            pipeline: &self.pipeline,
            sets: &self.sets,
            marker: self.early.as_ref().map(|e| &e.mark),
            target: &self.target,
            push: &frame.push,
            clear: frame.clear,
            lighting_offset: wave.lighting_offset,
        };
        recorder.draw(list, &mark_after, readback, totals)?;
        Ok((pieces, with_slices))
    }

    /// Max and min: maps the projection through the LUT into the target, in a submission of its
    /// own after the frame's slices.
    fn resolve_projection(
        &mut self,
        push: &SlicePushConstants,
        totals: &mut PassTotals,
    ) -> Result<(), Error> {
        let Some(projection) = &self.projection else {
            return Ok(());
        };
        let min = self.layout.draw.config.blend == Blend::Min;
        let resolve = ResolvePush {
            map: [
                f32::from(u8::from(min)),
                0.0,
                push.value_map[2],
                push.value_map[3],
            ],
        };
        self.frame.begin()?;
        self.frame.begin_timing();
        projection
            .resolve
            .record(&mut self.frame, &projection.image, &resolve);
        self.frame.end_timing();
        totals.submissions.push(self.frame.submit()?);
        Ok(())
    }

    /// The block outlines over the frame, if on.
    fn draw_outlines(
        &mut self,
        push: &SlicePushConstants,
        totals: &mut PassTotals,
    ) -> Result<(), Error> {
        let Some(o) = &self.outlines else {
            return Ok(());
        };
        // Over the resolved colour, not into the projected values.
        let into = match &self.projection {
            Some(p) => p.resolve.kept_target(),
            None => self.pipeline.kept_target(),
        };
        self.frame.begin()?;
        o.pipeline
            .record(&mut self.frame, into, (&o.lines, o.count), &push.view_proj);
        totals.submissions.push(self.frame.submit()?);
        Ok(())
    }
}

/// One wave of a frame: the frame's setup and lighting slot, the blocks it draws, and whether
/// it ends by reading the mask back.
struct Wave<'a> {
    frame: &'a FrameSetup,
    lighting_offset: u32,
    drawn: &'a [usize],
    read_mask: bool,
}
