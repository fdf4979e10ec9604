//! Recording a frame's draws in passes: as many submissions as the vertex ring needs, each from
//! its own region of the ring, the early-termination marks between runs of draws (placed by
//! `schedule`), and what the frame's submissions add up to. Nothing here waits for the device
//! but the ring, when it needs a region the frame before still reads.

use super::images::VERTEX_BYTES;
use crate::draw::{footprint, DrawList, Screen, SlicePushConstants, Slot};
use crate::error::Error;
use crate::schedule::Draw;
use crate::vk::{Frame, GpuBuffer, GpuImage, MarkPass, Ring, SlicePass, SlicePipeline, SourceSets};
use std::time::{Duration, Instant};

/// What a frame's submissions add up to while it is recorded.
pub(super) struct PassTotals {
    /// When the frame began, and how long it waited for the device meanwhile: its CPU time
    /// is the difference.
    pub(super) started: Instant,
    pub(super) waited: Duration,
    pub(super) passes: usize,
    pub(super) vertices: u32,
    /// The volume box's footprint on screen: what a mark must cover when a chunk's own
    /// footprint is unknown.
    pub(super) scissor: [u32; 4],
    /// What the footprints of the frame's runs are measured on.
    pub(super) screen: Screen,
    /// The timeline values of the frame's submissions so far.
    pub(super) submissions: Vec<u64>,
}

impl PassTotals {
    /// The CPU time so far: everything but waiting for the device.
    pub(super) fn cpu(&self) -> Duration {
        self.started.elapsed().saturating_sub(self.waited)
    }

    /// Runs `wait` (a wait for the device), counting its time as waiting.
    pub(super) fn waiting<R>(&mut self, wait: impl FnOnce() -> R) -> R {
        let from = Instant::now();
        let result = wait();
        self.waited += from.elapsed();
        result
    }
}

/// Everything a pass records with, borrowed from the renderer for one frame.
pub(super) struct Recorder<'a> {
    pub(super) frame: &'a mut Frame,
    pub(super) vertices: &'a mut Ring,
    pub(super) pipeline: &'a SlicePipeline,
    pub(super) sets: &'a SourceSets,
    pub(super) marker: Option<&'a MarkPass>,
    pub(super) target: &'a GpuImage,
    pub(super) push: &'a SlicePushConstants,
    pub(super) clear: [f32; 4],
    /// Shaded: this frame's slot of the lighting buffer, in bytes.
    pub(super) lighting_offset: u32,
}

impl Recorder<'_> {
    /// Draws `list` in as many submissions as the vertex ring needs, none waited for. The
    /// frame's first pass clears the target. With a mark pass, a mark follows every draw
    /// `mark_after` names but the last, and `readback` (a mark, and the mask copied to the
    /// host) follows the last.
    pub(super) fn draw(
        &mut self,
        list: &DrawList,
        mark_after: &[bool],
        readback: Option<(&GpuImage, &GpuBuffer)>,
        totals: &mut PassTotals,
    ) -> Result<(), Error> {
        let draws = &list.draws;
        if draws.is_empty() && totals.passes > 0 {
            return Ok(());
        }
        let capacity = self.vertices.capacity() / VERTEX_BYTES;
        let mut next = 0;
        let mut first_round = true;
        while next < draws.len() || first_round {
            first_round = false;
            let base = draws.get(next).map_or(0, |d| d.1);
            let mut end = next;
            while end < draws.len() && (draws[end].1 + draws[end].2 - base) as u64 <= capacity {
                end += 1;
            }
            if end == next && next < draws.len() {
                return Err(Error::Scene(format!(
                    "one block's {} slice vertices exceed the vertex buffer of {capacity} (a finer step than the renderer was made for?)",
                    draws[next].2
                )));
            }
            let count = draws[next..end].iter().map(|d| d.2).sum::<u32>() as usize;
            let vertices = &list.vertices[base as usize..base as usize + count];
            let offset = self.write_vertices(vertices, totals)?;
            let pass: Vec<Draw> = draws[next..end]
                .iter()
                .map(|&(set, first, n)| (set, first - base, n))
                .collect();
            let last = end == draws.len();
            self.frame.begin()?;
            self.frame.begin_timing();
            let chunk = Chunk {
                pass: &pass,
                vertices,
                offset,
                ends: &mark_after[next..end],
                more_after: draws.len() - end,
            };
            match self.marker {
                None => self.draw_run(&pass, offset, totals.passes == 0),
                Some(marker) => {
                    self.draw_marked(marker, &chunk, last.then_some(readback).flatten(), totals)
                }
            }
            self.frame.end_timing();
            let value = match self.frame.submit() {
                Ok(value) => value,
                Err(e) => {
                    self.vertices.forget_pending();
                    return Err(e.into());
                }
            };
            self.vertices.submitted(value);
            totals.submissions.push(value);
            totals.passes += 1;
            totals.vertices += count as u32;
            next = end;
        }
        Ok(())
    }

    /// Copies one pass's vertices into a region of the ring (waiting, if the frame before
    /// still reads that room); returns the region's byte offset.
    fn write_vertices(&mut self, vertices: &[Slot], totals: &mut PassTotals) -> Result<u64, Error> {
        let bytes: &[u8] = bytemuck::cast_slice(vertices);
        let ring = &mut *self.vertices;
        let region = totals.waiting(|| ring.allocate(bytes.len() as u64))?;
        let Some((offset, out)) = region else {
            return Err(Error::Scene(format!(
                "{} bytes of slice vertices do not fit the vertex ring of {}",
                bytes.len(),
                ring.capacity()
            )));
        };
        out.copy_from_slice(bytes);
        Ok(offset)
    }

    fn draw_run(&mut self, run: &[Draw], offset: u64, first: bool) {
        let pass = SlicePass {
            sets: self.sets,
            vertices: (self.vertices.buffer(), offset),
            push: self.push,
            first,
            clear: self.clear,
            lighting_offset: self.lighting_offset,
        };
        self.pipeline.record(self.frame, &pass, run);
    }

    /// One submission's draws in runs up to each mark; each mark looks only where its run
    /// drew. After the frame's last draw, `readback` marks once more and copies the mask.
    fn draw_marked(
        &mut self,
        marker: &MarkPass,
        chunk: &Chunk,
        readback: Option<(&GpuImage, &GpuBuffer)>,
        totals: &PassTotals,
    ) {
        let pass = chunk.pass;
        if pass.is_empty() && totals.passes == 0 {
            self.draw_run(&[], chunk.offset, true);
        }
        let mut drawn_area = totals.scissor;
        let mut start = 0;
        while start < pass.len() {
            let mut stop = start;
            while stop + 1 < pass.len() && !chunk.ends[stop] {
                stop += 1;
            }
            let run = &pass[start..=stop];
            self.draw_run(run, chunk.offset, totals.passes == 0 && start == 0);
            let (a, z) = (run[0], run[run.len() - 1]);
            drawn_area = footprint(
                &chunk.vertices[a.1 as usize..(z.1 + z.2) as usize],
                &totals.screen,
            );
            if chunk.ends[stop] && (stop + 1 < pass.len() || chunk.more_after > 0) {
                marker.record(self.frame, self.target, drawn_area);
            }
            start = stop + 1;
        }
        if let Some((depth, buffer)) = readback {
            marker.record(self.frame, self.target, drawn_area);
            self.frame.copy_mask_to_buffer(depth, buffer);
        }
    }
}

/// One submission's share of a frame's draws.
struct Chunk<'a> {
    /// The draws, relative to the vertices copied for this submission.
    pass: &'a [Draw],
    vertices: &'a [Slot],
    /// Where those vertices start in the ring, in bytes.
    offset: u64,
    /// Per draw: whether a mark follows it.
    ends: &'a [bool],
    /// Draws of the frame after this submission.
    more_after: usize,
}
