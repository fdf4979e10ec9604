//! Recording a frame's draws in passes: as many submissions as the vertex buffer needs, the
//! early-termination marks between runs of draws, the totals over submissions, merged draws,
//! slab order, and the reversal of prebuilt geometry for front-to-back compositing.

use super::cull::footprint;
use super::geometry::{Draw, DrawList, VERTICES_PER_QUAD};
use super::images::VERTEX_BYTES;
use crate::error::Error;
use crate::vk::{
    Frame, GpuBuffer, GpuImage, MarkPass, SlicePipeline, SlicePushConstants, SliceVertex,
    SourceSets,
};
use std::time::Instant;

/// Mark passes per frame with early termination over 2^{2N} tiles: each costs about one slice
/// over the footprint of what was drawn since the last.
pub(super) const MARKS_PER_FRAME: u64 = 16;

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
    pub(super) view_proj: glam::Mat4,
    pub(super) size: [u32; 2],
    /// The vertices are marched blocks' records, `MARCH_RECORD_SLOTS` slots each.
    pub(super) marched: bool,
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
        self.frame.draw_slices(
            self.pipeline,
            self.sets,
            self.vertices,
            run,
            self.push,
            first,
            self.clear,
        );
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
            drawn_area = footprint(&chunk.vertices[a.1 as usize..(z.1 + z.2) as usize], totals);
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
    vertices: &'a [SliceVertex],
    /// Per draw: whether a mark follows it.
    ends: &'a [bool],
    /// Draws of the frame after this submission.
    more_after: usize,
}

/// Puts the draws of `list` (one per block and slab, blocks in visibility order) in slab
/// order, blocks still in order within a slab, with their vertices moved to match (through
/// `reordered`), and returns after which draws a slab ends. Slabs are depth ranges: drawing
/// every block's part of one slab before the next is a valid front-to-back order (the cells
/// slab ∩ block, by slab then by block, are in visibility order), and lets a mark between
/// slabs stop rays inside blocks.
pub(super) fn order_by_slab(list: &mut DrawList, reordered: &mut Vec<SliceVertex>) -> Vec<bool> {
    let (draws, slabs) = (&list.draws, &list.slabs);
    let mut by_slab: Vec<usize> = (0..draws.len()).collect();
    by_slab.sort_by_key(|&i| slabs[i]);
    reordered.clear();
    let mut sorted = Vec::with_capacity(draws.len());
    let mut ends = vec![false; draws.len()];
    for (n, &i) in by_slab.iter().enumerate() {
        let (set, first, count) = draws[i];
        let at = reordered.len() as u32;
        reordered.extend_from_slice(&list.vertices[first as usize..(first + count) as usize]);
        sorted.push((set, at, count));
        ends[n] = by_slab.get(n + 1).is_none_or(|&j| slabs[j] != slabs[i]);
    }
    std::mem::swap(&mut list.vertices, reordered);
    list.draws = sorted;
    ends
}

/// Marks every 1/`MARKS_PER_FRAME` of the vertices (2^{2N} tiles, which have no slabs).
pub(super) fn marks_by_share(list: &DrawList) -> Vec<bool> {
    let chunk = (list.vertices.len() as u64 / MARKS_PER_FRAME).max(3 * 64) as u32;
    let mut since = 0;
    list.draws
        .iter()
        .map(|d| {
            since += d.2;
            let end = since >= chunk;
            if end {
                since = 0;
            }
            end
        })
        .collect()
}

/// Merges each run of draws of the same descriptor set over adjacent vertices (no mark between
/// them) into one draw: lavapipe charges tens of microseconds a draw, whatever its size.
/// Returns `mark_after` for the merged draws.
pub(super) fn coalesce_draws(draws: &mut Vec<Draw>, mark_after: Vec<bool>) -> Vec<bool> {
    let mut merged: Vec<Draw> = Vec::with_capacity(draws.len());
    let mut marks: Vec<bool> = Vec::with_capacity(draws.len());
    for (&(set, first, count), &mark) in draws.iter().zip(&mark_after) {
        match (merged.last_mut(), marks.last_mut()) {
            (Some(last), Some(last_mark))
                if last.0 == set && last.1 + last.2 == first && !*last_mark =>
            {
                last.2 += count;
                *last_mark = mark;
            }
            _ => {
                merged.push((set, first, count));
                marks.push(mark);
            }
        }
    }
    *draws = merged;
    marks
}

/// Reverses the drawing order of the draws (and the quads within each) in place, for
/// front-to-back compositing of geometry that was built back to front. Quads are 6 vertices.
pub(super) fn reverse_draws(list: &mut DrawList) {
    let mut reordered = Vec::with_capacity(list.vertices.len());
    let mut new_draws = Vec::with_capacity(list.draws.len());
    for &(set, first, count) in list.draws.iter().rev() {
        let start = reordered.len() as u32;
        let quads = &list.vertices[first as usize..(first + count) as usize];
        for quad in quads.chunks_exact(VERTICES_PER_QUAD as usize).rev() {
            reordered.extend_from_slice(quad);
        }
        new_draws.push((set, start, count));
    }
    list.vertices = reordered;
    list.draws = new_draws;
}
