//! Uploads through budgeted staging: block images (scalar and gradient texels) and the TF's
//! LUT, many layers per submission.

use super::blocks::ResidentBlock;
use super::images::{staging_desc, texel_bytes, Role};
use super::layout::Layout;
use crate::blocking::{self, BlockIndex, Plan};
use crate::error::Error;
use crate::scene::{Mode, View};
use crate::source::{BlockVoxels, VolumeSource};
use crate::vk::{Frame, Gpu, GpuBuffer, GpuError, GpuImage, ImageKind};
use rayon::prelude::*;
use std::sync::Arc;

/// Upload staging is never larger than this, whatever the budget allows.
const MAX_STAGING: u64 = 64 << 20;
/// Staging offsets of each image's data are aligned to this (a multiple of every texel size).
const STAGING_ALIGN: u64 = 16;

/// One image to fill: which block and stack axis it holds, and its layers.
struct BlockJob<'a> {
    image: &'a GpuImage,
    block: BlockIndex,
    /// Which of the batch's blocks (and voxels) it is.
    entry: usize,
    axis: usize,
    role: Role,
    layers: usize,
    layer_bytes: u64,
}

/// Brick bytes a batch of streamed blocks may hold in host memory while it uploads.
const MAX_BATCH_VOXEL_BYTES: u64 = 64 << 20;

/// Uploads the images of `blocks` from each one's given image index on (all of a new block,
/// or only the gradient images added to a kept one) through one staging buffer as large as the
/// budget allows (at most `MAX_STAGING`, at least one layer), packing many layers per
/// submission, and frees it. A streamed source's blocks are read (in parallel) and uploaded in
/// batches of at most `MAX_BATCH_VOXEL_BYTES` of voxels, so host memory holds one batch.
/// Returns the bytes uploaded.
pub(super) fn upload_blocks(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    blocks: &[(&ResidentBlock, usize)],
    volume: &dyn VolumeSource,
    plan: &Plan,
    layout: &Layout,
) -> Result<u64, Error> {
    let grid = &plan.grid;
    let bytes_of = |block: &ResidentBlock| {
        let level = plan.levels[block.id].expect("resident");
        let e = grid.extent(grid.index(block.id), level);
        let border = if layout.draw.shaded { 2 } else { 0 };
        let step = grid.step(level);
        // A shaded or non-lattice block reads level 0 around it.
        let side = |a: usize| ((e[a] - 1) * step + 1 + border) as u64;
        (side(0) * side(1) * side(2)).min(1 << 40) * volume.kind().bytes() as u64
    };
    let mut uploaded = 0;
    let mut start = 0;
    while start < blocks.len() {
        let mut end = start + 1;
        let mut held = bytes_of(blocks[start].0);
        if volume.in_memory().is_some() {
            end = blocks.len();
        } else {
            while end < blocks.len() && held + bytes_of(blocks[end].0) <= MAX_BATCH_VOXEL_BYTES {
                held += bytes_of(blocks[end].0);
                end += 1;
            }
        }
        let batch = &blocks[start..end];
        let voxels: Vec<BlockVoxels> = batch
            .par_iter()
            .map(|(block, _)| {
                let b = grid.index(block.id);
                let step = grid.step(plan.levels[block.id].expect("resident"));
                volume.block_voxels(grid, b, step.trailing_zeros(), layout.draw.shaded)
            })
            .collect::<Result<_, _>>()?;
        uploaded += upload_batch(gpu, frame, batch, &voxels, plan, layout, volume.spacing())?;
        start = end;
    }
    Ok(uploaded)
}

/// `upload_blocks` for one batch whose voxels are read.
fn upload_batch(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    blocks: &[(&ResidentBlock, usize)],
    voxels: &[BlockVoxels],
    plan: &Plan,
    layout: &Layout,
    spacing: [f64; 3],
) -> Result<u64, Error> {
    let grid = &plan.grid;
    let (mode, axes) = (layout.draw.mode(), layout.draw.axes());
    let jobs: Vec<BlockJob> = blocks
        .iter()
        .enumerate()
        .flat_map(|(entry, &(block, from))| {
            block
                .images
                .iter()
                .enumerate()
                .skip(from)
                .map(move |(n, image)| {
                    let desc = image.desc();
                    let role = if n < axes {
                        Role::Scalar
                    } else {
                        Role::Gradient
                    };
                    let layers = match mode {
                        Mode::ImageAligned => desc.extent[2],
                        Mode::ObjectAligned => desc.layers,
                    } as usize;
                    let texel = texel_bytes(role, &layout.encoding) as u64;
                    BlockJob {
                        image,
                        block: grid.index(block.id),
                        entry,
                        axis: if mode == Mode::ImageAligned { 2 } else { n % 3 },
                        role,
                        layers,
                        layer_bytes: (desc.extent[0] * desc.extent[1]) as u64 * texel,
                    }
                })
        })
        .collect();
    let layouts: Vec<(&GpuImage, usize, u64)> = jobs
        .iter()
        .map(|j| (j.image, j.layers, j.layer_bytes))
        .collect();
    let fill = |index: usize, layer: usize, out: &mut [u8]| {
        let job = &jobs[index];
        let source = Texels {
            voxels: &voxels[job.entry],
            spacing,
            plan,
            layout,
        };
        fill_layer(job, layer, out, &source)
    };
    upload_jobs(gpu, frame, &layouts, &fill)
}

/// What one block's texels are made from.
struct Texels<'a> {
    voxels: &'a BlockVoxels<'a>,
    spacing: [f64; 3],
    plan: &'a Plan,
    layout: &'a Layout,
}

/// Encodes layer `layer` of one block image into `out`, rows in parallel.
fn fill_layer(job: &BlockJob, layer: usize, out: &mut [u8], source: &Texels) {
    let Texels {
        voxels,
        spacing,
        plan,
        layout,
    } = *source;
    let grid = &plan.grid;
    let level = plan.levels[grid.id(job.block)].expect("resident");
    let e = grid.extent(job.block, level);
    let (u, v) = ((job.axis + 1) % 3, (job.axis + 2) % 3);
    let bpt = texel_bytes(job.role, &layout.encoding);
    let scalars = blocking::BlockTexels::new(plan, job.block);
    out.par_chunks_mut(e[u] * bpt)
        .enumerate()
        .for_each(|(row, bytes)| {
            for (col, texel) in bytes.chunks_exact_mut(bpt).enumerate() {
                let mut j = [0usize; 3];
                j[job.axis] = layer;
                j[u] = col;
                j[v] = row;
                match job.role {
                    Role::Scalar => layout.encoding.write(scalars.at(voxels, j), texel),
                    Role::Gradient => {
                        let g = crate::gradient::quantise(blocking::gradient_texel(
                            voxels,
                            spacing,
                            plan,
                            job.block,
                            j,
                            layout.draw.gradient_range,
                        ));
                        texel.copy_from_slice(&g.map(|c| c as u8));
                    }
                }
            }
        });
}

/// One submission's copies: (job, first layer, layers, staging offset).
type Batch = Vec<(usize, usize, usize, u64)>;

/// Uploads every (image, layers, bytes per layer) of `jobs` through one staging buffer as large
/// as the budget allows (at most `MAX_STAGING`, at least one layer), packing many layers per
/// submission, and frees it. `fill(job, layer, out)` encodes one layer. Returns the bytes
/// uploaded.
pub(super) fn upload_jobs(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    jobs: &[(&GpuImage, usize, u64)],
    fill: &dyn Fn(usize, usize, &mut [u8]),
) -> Result<u64, Error> {
    let Some(largest) = jobs.iter().map(|j| j.2).max() else {
        return Ok(0);
    };
    let total: u64 = jobs
        .iter()
        .map(|j| j.1 as u64 * j.2.next_multiple_of(STAGING_ALIGN))
        .sum();
    let mut staging = staging_buffer(gpu, total, largest)?;
    let capacity = staging.size();
    let mut batch: Batch = Vec::new();
    let mut cursor = 0u64;
    for (index, &(_, layers, layer_bytes)) in jobs.iter().enumerate() {
        for layer in 0..layers {
            let continues = batch
                .last()
                .is_some_and(|&(j, f, c, _)| j == index && f + c == layer);
            let start = if continues {
                cursor
            } else {
                cursor.next_multiple_of(STAGING_ALIGN)
            };
            if start + layer_bytes > capacity {
                submit_batch(frame, &staging, jobs, &mut batch)?;
                batch.push((index, layer, 1, 0));
            } else if continues {
                batch.last_mut().expect("continuing a run").2 += 1;
            } else {
                batch.push((index, layer, 1, start));
            }
            let (_, first, _, offset) = *batch.last().expect("just pushed");
            let at = offset + (layer - first) as u64 * layer_bytes;
            let out = &mut staging.mapped_mut()[at as usize..(at + layer_bytes) as usize];
            fill(index, layer, out);
            cursor = at + layer_bytes;
        }
    }
    if !batch.is_empty() {
        submit_batch(frame, &staging, jobs, &mut batch)?;
    }
    Ok(jobs.iter().map(|j| j.1 as u64 * j.2).sum())
}

/// Staging for `total` bytes as far as the budget allows, at least `largest` (one layer).
fn staging_buffer(gpu: &Arc<Gpu>, total: u64, largest: u64) -> Result<GpuBuffer, Error> {
    let mut size = gpu
        .available_bytes()
        .min(MAX_STAGING)
        .min(total)
        .max(largest);
    loop {
        match gpu.create_buffer(staging_desc(size)) {
            Ok(buffer) => return Ok(buffer),
            // Alignment can push the request just past what is left: shrink until it fits.
            Err(GpuError::OverBudget(_)) if size > largest => size = (size / 2).max(largest),
            Err(e) => return Err(e.into()),
        }
    }
}

/// Records and submits the copies of `batch` (with each image's layout transitions around its
/// first and last layer), waits, and empties it.
fn submit_batch(
    frame: &mut Frame,
    staging: &GpuBuffer,
    jobs: &[(&GpuImage, usize, u64)],
    batch: &mut Batch,
) -> Result<(), Error> {
    frame.begin()?;
    for &(job, first, count, offset) in batch.iter() {
        let (image, layers, _) = jobs[job];
        if first == 0 {
            frame.prepare_upload(image);
        }
        frame.copy_to_image(staging, offset, image, first as u32, count as u32);
        if first + count == layers {
            frame.finish_upload(image);
        }
    }
    frame.submit_and_wait()?;
    batch.clear();
    Ok(())
}

/// Bakes the TF into `lut` (colour and optical depth, f16) and uploads it; returns the bytes
/// uploaded. The image says what it holds: a 1D LUT for post-classification, or the 2D
/// pre-integration table (`Layout::fixed_images` chose which).
pub(super) fn upload_lut(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    lut: &GpuImage,
    view: &View,
) -> Result<u64, Error> {
    let [entries_per_side, ..] = lut.desc().extent;
    let entries = match lut.desc().kind {
        ImageKind::D2 => crate::transfer::preintegration_table(&view.tf, entries_per_side as usize),
        _ => crate::transfer::bake_optical_lut(&view.tf, entries_per_side as usize),
    };
    let size = super::plan::lut_staging_bytes(lut.desc());
    debug_assert_eq!(entries.len() as u64 * 8, size);
    let mut staging = gpu.create_buffer(staging_desc(size))?;
    let bytes = staging.mapped_mut();
    for (i, rgba) in entries.into_iter().enumerate() {
        for (c, value) in rgba.into_iter().enumerate() {
            let at = i * 8 + c * 2;
            bytes[at..at + 2].copy_from_slice(&half::f16::from_f32(value).to_bits().to_ne_bytes());
        }
    }
    frame.begin()?;
    frame.prepare_upload(lut);
    frame.copy_to_image(&staging, 0, lut, 0, 1);
    frame.finish_upload(lut);
    frame.submit_and_wait()?;
    Ok(size)
}
