//! Recording a frame's draws in passes: as many submissions as the vertex buffer needs, the
//! early-termination marks between runs of draws (placed by `schedule`), and the totals over
//! submissions.

use super::images::VERTEX_BYTES;
use crate::draw::{footprint, DrawList, Screen, SlicePushConstants, Slot};
use crate::error::Error;
use crate::schedule::Draw;
use crate::vk::{Frame, GpuBuffer, GpuImage, MarkPass, SlicePass, SlicePipeline, SourceSets};
use std::time::Instant;

/// What a frame's submissions add up to.
pub(super) struct PassTotals {
    pub(super) gpu_ms: Option<f64>,
    pub(super) fragments: Option<u64>,
    pub(super) shaded: Option<u64>,
    /// CPU time, everything but waiting for the device.
    pub(super) cpu: std::time::Duration,
    /// When the CPU last started working (after a wait).
    pub(super) mark: Instant,
    pub(super) passes: usize,
    pub(super) vertices: u32,
    /// The volume box's footprint on screen: what a mark must cover when a chunk's own
    /// footprint is unknown.
    pub(super) scissor: [u32; 4],
    /// What the footprints of the frame's runs are measured on.
    pub(super) screen: Screen,
}

impl PassTotals {
    fn add(&mut self, timing: crate::vk::FrameTiming, vertices: u32) {
        let sum = |a: Option<u64>, b: Option<u64>| b.map(|b| a.unwrap_or(0) + b).or(a);
        if let Some(ms) = timing.gpu_ms {
            self.gpu_ms = Some(self.gpu_ms.unwrap_or(0.0) + ms);
        }
        self.fragments = sum(self.fragments, timing.fragments);
        self.shaded = sum(self.shaded, timing.samples_passed);
        self.vertices += vertices;
        self.passes += 1;
    }
}

/// Everything a pass records with, borrowed from the renderer for one frame.
pub(super) struct Recorder<'a> {
    pub(super) frame: &'a mut Frame,
    pub(super) vertices: &'a mut GpuBuffer,
    pub(super) pipeline: &'a SlicePipeline,
    pub(super) sets: &'a SourceSets,
    pub(super) marker: Option<&'a MarkPass>,
    pub(super) target: &'a GpuImage,
    pub(super) push: &'a SlicePushConstants,
    pub(super) clear: [f32; 4],
}

impl Recorder<'_> {
    /// Draws `list` in as many submissions as the vertex buffer needs. The frame's first pass
    /// clears the target. With a mark pass, a mark follows every draw `mark_after` names but
    /// the last, and `readback` (a mark, and the mask copied to the host) follows the last.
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
        let capacity = self.vertices.size() / VERTEX_BYTES;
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
            let bytes: &[u8] = bytemuck::cast_slice(vertices);
            self.vertices.mapped_mut()[..bytes.len()].copy_from_slice(bytes);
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
                ends: &mark_after[next..end],
                more_after: draws.len() - end,
            };
            match self.marker {
                None => self.draw_run(&pass, totals.passes == 0),
                Some(marker) => {
                    self.draw_marked(marker, &chunk, last.then_some(readback).flatten(), totals)
                }
            }
            self.frame.end_timing();
            totals.cpu += totals.mark.elapsed();
            let timing = self.frame.submit_and_wait()?;
            totals.mark = Instant::now();
            totals.add(timing, count as u32);
            next = end;
        }
        Ok(())
    }

    fn draw_run(&mut self, run: &[Draw], first: bool) {
        let pass = SlicePass {
            pipeline: self.pipeline,
            sets: self.sets,
            vertices: self.vertices,
            push: self.push,
            first,
            clear: self.clear,
        };
        self.frame.draw_slices(&pass, run);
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
            self.draw_run(&[], true);
        }
        let mut drawn_area = totals.scissor;
        let mut start = 0;
        while start < pass.len() {
            let mut stop = start;
            while stop + 1 < pass.len() && !chunk.ends[stop] {
                stop += 1;
            }
            let run = &pass[start..=stop];
            self.draw_run(run, totals.passes == 0 && start == 0);
            let (a, z) = (run[0], run[run.len() - 1]);
            drawn_area = footprint(
                &chunk.vertices[a.1 as usize..(z.1 + z.2) as usize],
                &totals.screen,
            );
            if chunk.ends[stop] && (stop + 1 < pass.len() || chunk.more_after > 0) {
                self.frame.mark_opaque(marker, self.target, drawn_area);
            }
            start = stop + 1;
        }
        if let Some((depth, buffer)) = readback {
            self.frame.mark_opaque(marker, self.target, drawn_area);
            self.frame.copy_mask_to_buffer(depth, buffer);
        }
    }
}

/// One submission's share of a frame's draws.
struct Chunk<'a> {
    /// The draws, relative to the vertices copied for this submission.
    pass: &'a [Draw],
    vertices: &'a [Slot],
    /// Per draw: whether a mark follows it.
    ends: &'a [bool],
    /// Draws of the frame after this submission.
    more_after: usize,
}
