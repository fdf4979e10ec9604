//! Drawing one frame: the frame's slicing setup and push constants from the view, the blocks
//! in visibility order, and (with culling) the waves of blocks, each tested against the opacity
//! mask the previous wave left, then recorded in passes.

use super::cull::volume_scissor;
use super::geometry::{
    CutScratch, Cutter, DrawList, MarchPlanes, SliceSetup, SLABS_PER_FRAME, VERTICES_PER_QUAD,
};
use super::passes::{PassTotals, Recorder};
use super::{FrameStats, Order, SliceRenderer, STACK_HYSTERESIS};
use crate::blocking;
use crate::error::Error;
use crate::scene::{Blend, Mode, View};
use crate::schedule::{
    coalesce_draws, marks_by_share, order_by_slab, reverse_draws, OpaqueMask, Waves,
};
use crate::slicing;
use crate::transfer::LUT_ENTRIES;
use crate::vk::{ResolvePush, SlicePushConstants};
use glam::{DVec3, DVec4, Mat4};
use std::time::Instant;

/// How one frame is drawn, from its view.
struct FrameSetup {
    slices: SliceSetup,
    push: SlicePushConstants,
    clear: [f32; 4],
    view_proj: Mat4,
}

/// What a frame's waves add up to.
#[derive(Default)]
struct WaveCounts {
    pieces: usize,
    drawn: usize,
    occluded: usize,
    waves: usize,
}

impl SliceRenderer {
    /// Draws one frame of `view` into the target. The camera may move freely; the image size is
    /// fixed at creation.
    pub fn render(&mut self, view: &View) -> Result<FrameStats, Error> {
        let start = Instant::now();
        let cam = &view.camera;
        let size = self.layout.size;
        if [cam.width, cam.height] != size {
            return Err(Error::Scene(format!(
                "the renderer was made for {}×{}, not {}×{}",
                size[0], size[1], cam.width, cam.height
            )));
        }
        if view.blend != self.layout.config.blend {
            return Err(Error::Scene(format!(
                "the renderer was made for \"blend\": \"{}\", not \"{}\"",
                self.layout.config.blend.label(),
                view.blend.label()
            )));
        }
        let voxels = self.layout.voxels;
        slicing::check_plane_count(voxels.extent, voxels.spacing, view.step_voxels)
            .map_err(Error::Scene)?;
        let setup = self.frame_setup(view);
        self.write_lighting(view);
        let order = self.visibility_order(cam.eye);
        let mut totals = PassTotals {
            gpu_ms: None,
            fragments: None,
            shaded: None,
            cpu: std::time::Duration::ZERO,
            mark: start,
            passes: 0,
            vertices: 0,
            scissor: volume_scissor(&setup.view_proj, self.layout.voxels.extent, size),
            view_proj: setup.view_proj,
            size,
            marched: self.layout.marched(),
        };
        let mut list = std::mem::take(&mut self.scratch.list);
        list.clear();
        let mut counts = WaveCounts::default();
        if let (Some(t), Some(axis)) = (&self.tiles, setup.slices.axis) {
            let v = &self.layout.voxels;
            let (eye, forward) = (setup.slices.eye, setup.slices.forward);
            let k = setup.slices.subdivision;
            counts.pieces = t.geometry(axis, k, v, eye, forward, &mut list);
            if self.layout.order == Order::FrontToBack {
                reverse_draws(&mut list, VERTICES_PER_QUAD as usize);
            }
        }
        let drawn = self.draw_waves(&setup, &order, &mut list, &mut totals, &mut counts);
        self.scratch.list = list;
        drawn?;
        self.resolve_projection(&setup.push, &mut totals)?;
        let cpu = self.draw_outlines(&setup.push, &totals)?;
        Ok(FrameStats {
            slices: counts.pieces,
            axis: setup.slices.axis,
            subdivision: setup.slices.subdivision,
            vertices: totals.vertices,
            blocks_drawn: counts.drawn,
            blocks_occluded: counts.occluded,
            waves: counts.waves,
            gpu_ms: totals.gpu_ms,
            fragments: totals.fragments,
            fragments_shaded: totals.shaded,
            cpu_ms: cpu.as_secs_f64() * 1e3,
            passes: totals.passes,
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// The stack, subdivision, slicing direction and planes of this frame's view.
    fn frame_setup(&mut self, view: &View) -> FrameSetup {
        let cam = &view.camera;
        let basis = cam.basis();
        let voxels = self.layout.voxels;
        let min_spacing = voxels.min_spacing();
        let step = view.step_voxels * min_spacing;
        let radius = 0.5 * DVec3::from(voxels.extent).length();
        let (axis, subdivision, step_axis) = match self.layout.mode() {
            Mode::ImageAligned => (None, 1, basis.forward.extend(view.step_voxels)),
            Mode::ObjectAligned => {
                let axis = slicing::choose_axis(basis.forward, self.last_axis, STACK_HYSTERESIS);
                self.last_axis = Some(axis);
                let s = voxels.spacing[axis];
                // A stack of one layer is one slice for the whole slab: it has no neighbour to
                // interpolate towards, so its opacity is corrected for the voxel's thickness.
                let k = match voxels.dims[axis] {
                    1 => 1,
                    _ => slicing::subdivision(view.inter, s, cam.pixel_footprint(), step),
                };
                // Signed to point away from the eye: marched blocks walk along it. (Slices
                // take |cos| against it, so they do not mind.)
                let mut unit = DVec3::ZERO;
                unit[axis] = if basis.forward[axis] < 0.0 { -1.0 } else { 1.0 };
                (Some(axis), k, unit.extend(s / k as f64 / min_spacing))
            }
        };
        let near_limit = basis.forward.dot(cam.eye) + 1e-6 * radius;
        let tan_half = (cam.fov_y_deg.to_radians() / 2.0).tan();
        let aspect = cam.width as f64 / cam.height as f64;
        let right = basis.right * (tan_half * aspect);
        let down = -basis.up * tan_half;
        let slices = SliceSetup {
            planes: self.march_planes(axis, subdivision, step_axis, step, near_limit),
            ray_right: right.extend(2.0 / cam.width as f64).as_vec4().to_array(),
            ray_down: down.extend(2.0 / cam.height as f64).as_vec4().to_array(),
            axis,
            subdivision,
            forward: basis.forward,
            eye: cam.eye,
            step,
            near_limit,
            slab: self.slab_thickness(axis, basis.forward),
        };
        let view_proj = cam.view_projection(radius);
        FrameSetup {
            push: self.push_constants(view, view_proj, axis, step_axis),
            clear: match self.layout.order {
                // Max and min start from "no sample" (alpha 0), below every projected value.
                _ if self.projection.is_some() => [0.0; 4],
                // Back to front, the target starts as the opaque background: "over" then
                // leaves C + (1 − A)·background in it, what the window shows and what
                // read_back returns. Front to back ("under") must start transparent;
                // read_back composites the background then.
                Order::BackToFront => {
                    let [r, g, b] = view.background.map(|c| c as f32);
                    [r, g, b, 1.0]
                }
                Order::FrontToBack => [0.0; 4],
            },
            slices,
            view_proj,
        }
    }

    /// The planes marched blocks walk: image-aligned planes along the view direction, or the
    /// stack's stored and intermediate planes.
    fn march_planes(
        &self,
        axis: Option<usize>,
        subdivision: u32,
        step_axis: DVec4,
        step: f64,
        near_limit: f64,
    ) -> MarchPlanes {
        let voxels = &self.layout.voxels;
        match axis {
            None => {
                // Pre-integrated, the planes pass through a voxel centre: along an axis-aligned
                // ray at a whole step the trilinear values then run linearly between samples,
                // as a segment's table entry assumes (colin27 seen along z at step 1: 43.9 dB
                // against the reference from the box centre, 54.3 dB from a voxel centre).
                let normal = step_axis.truncate();
                let origin = match self.layout.preintegrated() {
                    true => normal.dot(voxels.central_voxel()),
                    false => 0.0,
                };
                MarchPlanes {
                    normal,
                    spacing: step,
                    origin,
                    range: (((near_limit - origin) / step).floor() as i64 + 1, i64::MAX),
                }
            }
            Some(a) => {
                // Stored and intermediate planes at voxel index i + j/k, from the first voxel
                // centre to the last; plane k' = sign·p for p = (i + j/k)·k. Behind the eye a
                // ray's t < 0 leaves them out.
                let sign = step_axis[a];
                let last = ((voxels.dims[a] - 1) * subdivision as usize) as i64;
                // Pre-integrated, plane k owns the segment from plane k − 1 to it, so the
                // segment past the last plane (to the volume's far face) needs one index more.
                let tail = self.layout.preintegrated() as i64;
                MarchPlanes {
                    normal: step_axis.truncate(),
                    spacing: voxels.spacing[a] / subdivision as f64,
                    origin: sign * voxels.world(a, 0.0),
                    range: if sign > 0.0 {
                        (0, last + tail)
                    } else {
                        (-last, tail)
                    },
                }
            }
        }
    }

    /// Early termination over blocks: the thickness of the frame's `SLABS_PER_FRAME` depth
    /// slabs. Marched blocks with culling are marked only between waves: a ray stops inside a
    /// block by itself, and more marks cost more than they save (measured: 1 or 2 slabs a
    /// frame were best, 4 to 32 slower).
    fn slab_thickness(&self, axis: Option<usize>, forward: DVec3) -> Option<f64> {
        let culling = self.culls();
        if self.early.is_none() || self.tiles.is_some() || (self.layout.marched() && culling) {
            return None;
        }
        let along = match axis {
            None => forward,
            Some(a) => DVec3::from(std::array::from_fn(|i| f64::from(u8::from(i == a)))),
        };
        let extent = self.layout.voxels.extent;
        let depth: f64 = (0..3).map(|a| along[a].abs() * extent[a]).sum();
        Some((depth / SLABS_PER_FRAME).max(1e-9))
    }

    fn push_constants(
        &self,
        view: &View,
        view_proj: Mat4,
        axis: Option<usize>,
        step_axis: DVec4,
    ) -> SlicePushConstants {
        let (lo, hi) = view.range;
        let span = hi - lo;
        let encoding = &self.layout.encoding;
        let (scale, offset) = (
            (encoding.scale / span) as f32,
            ((encoding.offset - lo) / span) as f32,
        );
        // Min is drawn as the max of 1 − v (`projected_value` in slice_common.glsl).
        let (scale, offset) = match self.layout.config.blend {
            Blend::Min => (-scale, 1.0 - offset),
            Blend::Composite | Blend::Max => (scale, offset),
        };
        SlicePushConstants {
            view_proj: view_proj.to_cols_array_2d(),
            eye: view
                .camera
                .eye
                .as_vec3()
                .extend(axis.unwrap_or(0) as f32)
                .to_array(),
            step_axis: step_axis.as_vec4().to_array(),
            value_map: [
                scale,
                offset,
                // The nearest LUT entry: round(v · (entries − 1)).
                (LUT_ENTRIES - 1) as f32,
                0.5,
            ],
            clip: view
                .clip_plane
                .map_or([0.0, 0.0, 0.0, -1.0], |p| p.map(|c| c as f32)),
        }
    }

    /// The light and the constants live in a uniform buffer: changing them uploads nothing.
    fn write_lighting(&mut self, view: &View) {
        let Some(lighting) = &mut self.lighting else {
            return;
        };
        let cam = &view.camera;
        let light = view.shading.light(cam.eye, cam.target);
        let s = &view.shading;
        let values: [f32; 8] = [
            light.x as f32,
            light.y as f32,
            light.z as f32,
            0.0,
            s.ambient as f32,
            s.diffuse as f32,
            s.specular as f32,
            s.shininess as f32,
        ];
        lighting
            .mapped_mut()
            .copy_from_slice(bytemuck::cast_slice(&values));
    }

    /// Indices into `blocks`, back to front over blocks (reversed for front to back).
    fn visibility_order(&self, eye: DVec3) -> Vec<usize> {
        let eye_index = self.layout.voxels.index_of(eye);
        let mut ids: Vec<usize> = self.blocks.iter().map(|b| b.id).collect();
        blocking::back_to_front(&self.plan.grid, &mut ids, eye_index);
        let position: std::collections::HashMap<usize, usize> = self
            .blocks
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id, i))
            .collect();
        let mut order: Vec<usize> = ids.iter().map(|id| position[id]).collect();
        if self.layout.order == Order::FrontToBack {
            order.reverse();
        }
        order
    }

    /// Draws the blocks of `order` in waves (one without culling): each wave's blocks that
    /// the mask does not hide are cut and recorded, and (culling) the wave ends with a mark and
    /// the mask's readback that decides the next wave.
    fn draw_waves(
        &mut self,
        frame: &FrameSetup,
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
        while let Some(wave) = self.next_wave(
            &mut waves,
            order,
            first,
            scissor,
            &frame.view_proj,
            &mut drawn,
        ) {
            counts.occluded += wave.len() - drawn.len();
            counts.waves += 1;
            if !first {
                list.clear();
            }
            first = false;
            list.slabs.clear();
            list.slabs.resize(list.draws.len(), 0);
            let read_mask = culling && !waves.done();
            match self.record_wave(frame, &drawn, list, &mut cut, read_mask, totals) {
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
        let opaque = OpaqueMask::new(mask, self.layout.size, scissor, &mut self.scratch.unmarked);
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
        frame: &FrameSetup,
        drawn: &[usize],
        list: &mut DrawList,
        cut: &mut CutScratch,
        read_mask: bool,
        totals: &mut PassTotals,
    ) -> Result<(usize, usize), Error> {
        let cutter = Cutter {
            grid: &self.plan.grid,
            blocks: &self.blocks,
            classes: &self.classes,
            layout: &self.layout,
            setup: &frame.slices,
        };
        let (pieces, with_slices) = cutter.cut(drawn, cut, list);
        let mark_after = match (&self.early, frame.slices.slab) {
            (None, _) => vec![false; list.draws.len()],
            (Some(_), Some(_)) => order_by_slab(list, &mut self.scratch.reordered),
            (Some(_), None) if self.layout.marched() => vec![false; list.draws.len()],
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
        let min = self.layout.config.blend == Blend::Min;
        let resolve = ResolvePush {
            map: [
                f32::from(u8::from(min)),
                0.0,
                push.value_map[2],
                push.value_map[3],
            ],
        };
        totals.cpu += totals.mark.elapsed();
        self.frame.begin()?;
        self.frame.begin_timing();
        self.frame.resolve_projection(&projection.resolve, &resolve);
        self.frame.end_timing();
        let timing = self.frame.submit_and_wait()?;
        totals.mark = Instant::now();
        if let Some(ms) = timing.gpu_ms {
            totals.gpu_ms = Some(totals.gpu_ms.unwrap_or(0.0) + ms);
        }
        Ok(())
    }

    /// The block outlines over the frame, if on; returns the frame's CPU time.
    fn draw_outlines(
        &mut self,
        push: &SlicePushConstants,
        totals: &PassTotals,
    ) -> Result<std::time::Duration, Error> {
        let mut cpu = totals.cpu;
        if let Some(o) = &self.outlines {
            self.frame.begin()?;
            match &self.projection {
                // Over the resolved colour, not into the projected values.
                Some(p) => self.frame.draw_outlines(
                    &p.resolve,
                    &o.pipeline,
                    &o.lines,
                    o.count,
                    &push.view_proj,
                ),
                None => self.frame.draw_outlines(
                    &self.pipeline,
                    &o.pipeline,
                    &o.lines,
                    o.count,
                    &push.view_proj,
                ),
            }
            cpu += totals.mark.elapsed();
            self.frame.submit_and_wait()?;
        }
        Ok(cpu)
    }
}
