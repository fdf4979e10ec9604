//! Uploads through budgeted staging: block images (scalar and gradient texels) and the TF's
//! LUT, many layers per submission. Nothing waits for its uploads: the copies are submitted
//! ahead of the frames that sample the images (the queue orders them), the staging ring is
//! refilled only where the device has finished copying, and the staging buffer is let go at
//! the end (the deletion queue holds it until the last copy is done).

use super::blocks::ResidentBlock;
use super::images::{staging_desc, texel_bytes, Role};
use super::layout::Layout;
use crate::blocking::{self, BlockIndex, Plan};
use crate::error::Error;
use crate::scene::{Mode, View};
use crate::source::{BlockVoxels, VolumeSource};
use crate::vk::{Frame, Gpu, GpuError, GpuImage, ImageKind, Ring};
use rayon::prelude::*;
use std::sync::Arc;

/// Upload staging is never larger than this, whatever the budget allows.
const MAX_STAGING: u64 = 64 << 20;
/// Staging offsets of each image's data are aligned to this (a multiple of every texel size).
const STAGING_ALIGN: u64 = 16;

/// Where an upload's layers go: the whole of an image, or a region of one (a block's slot in
/// the single pass's atlas: its first texel and extent).
#[derive(Clone, Copy)]
pub(super) struct Destination<'a> {
    pub(super) image: &'a GpuImage,
    pub(super) region: Option<([u32; 3], [u32; 3])>,
}

impl<'a> Destination<'a> {
    pub(super) fn whole(image: &'a GpuImage) -> Destination<'a> {
        Destination {
            image,
            region: None,
        }
    }
}

/// Where a batch's blocks go: each into its own images, or into its slot of the atlas
/// (`origins`: each block's slot's first texel, by block id).
#[derive(Clone, Copy)]
pub(super) enum UploadInto<'a> {
    BlockImages,
    Atlas {
        scalar: &'a GpuImage,
        gradient: Option<&'a GpuImage>,
        origins: &'a std::collections::HashMap<usize, [usize; 3]>,
    },
}

/// One image to fill: which block and stack axis it holds, and its layers.
struct BlockJob<'a> {
    into: Destination<'a>,
    block: BlockIndex,
    /// Which of the batch's blocks (and voxels) it is.
    entry: usize,
    axis: usize,
    role: Role,
    /// Which of the block's scalar roles (and, in layout B, channels read) the image holds.
    scalar: usize,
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
    (blocks, into): (&[(&ResidentBlock, usize)], UploadInto),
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
        let voxel = (volume.kind().bytes() * volume.channel_count()) as u64;
        (side(0) * side(1) * side(2)).min(1 << 40) * voxel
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
        // Each block's voxels, one `BlockVoxels` per channel its images hold (`read_channels`).
        let voxels: Vec<Vec<BlockVoxels>> = batch
            .par_iter()
            .map(|(block, _)| {
                let b = grid.index(block.id);
                let shift = grid
                    .step(plan.levels[block.id].expect("resident"))
                    .trailing_zeros();
                read_channels(block, volume.channel_count())
                    .map(|c| volume.channel_block_voxels(c, grid, b, shift, layout.draw.shaded))
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<_, _>>()?;
        let jobs = match into {
            UploadInto::BlockImages => image_jobs(batch, plan, layout),
            UploadInto::Atlas {
                scalar,
                gradient,
                origins,
            } => slot_jobs(batch, (scalar, gradient, origins), plan, layout),
        };
        uploaded += upload_batch(gpu, frame, &jobs, &voxels, plan, layout, volume.spacing())?;
        start = end;
    }
    Ok(uploaded)
}

/// The channels whose voxels block `block`'s images are made from, in order: in layout B its
/// images' channels (a hidden channel is not read), else every one of `count`.
fn read_channels(block: &ResidentBlock, count: usize) -> impl Iterator<Item = usize> + '_ {
    let separate: Vec<usize> = block
        .scalars
        .iter()
        .filter_map(|r| match r {
            Role::Channel(c) => Some(*c as usize),
            _ => None,
        })
        .collect();
    let all = separate.is_empty();
    separate.into_iter().chain((0..count).filter(move |_| all))
}

/// The jobs that fill each block's own images, from each one's given image on.
fn image_jobs<'a>(
    blocks: &[(&'a ResidentBlock, usize)],
    plan: &Plan,
    layout: &Layout,
) -> Vec<BlockJob<'a>> {
    let grid = &plan.grid;
    let (mode, axes) = (layout.draw.mode(), layout.draw.axes());
    blocks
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
                    let role = block
                        .scalars
                        .get(n / axes)
                        .copied()
                        .unwrap_or(Role::Gradient);
                    let layers = match mode {
                        Mode::ImageAligned => desc.extent[2],
                        Mode::ObjectAligned => desc.layers,
                    } as usize;
                    let texel = texel_bytes(role, &layout.encoding) as u64;
                    BlockJob {
                        into: Destination::whole(image),
                        block: grid.index(block.id),
                        entry,
                        axis: if mode == Mode::ImageAligned { 2 } else { n % 3 },
                        role,
                        scalar: n / axes,
                        layers,
                        layer_bytes: (desc.extent[0] * desc.extent[1]) as u64 * texel,
                    }
                })
        })
        .collect()
}

/// The jobs that fill each block's slot in the atlas (image-aligned: one 3D region a role): its
/// scalar texels, and shaded, its gradients in the gradient atlas's same slot.
fn slot_jobs<'a>(
    blocks: &[(&'a ResidentBlock, usize)],
    (scalar, gradient, origins): (
        &'a GpuImage,
        Option<&'a GpuImage>,
        &std::collections::HashMap<usize, [usize; 3]>,
    ),
    plan: &Plan,
    layout: &Layout,
) -> Vec<BlockJob<'a>> {
    let grid = &plan.grid;
    let roles = [(Role::Scalar, Some(scalar)), (Role::Gradient, gradient)];
    let mut jobs = Vec::with_capacity(blocks.len() * 2);
    for (entry, &(block, _)) in blocks.iter().enumerate() {
        let b = grid.index(block.id);
        let e = grid.extent(b, block.level);
        let origin = origins[&block.id].map(|o| o as u32);
        for &(role, image) in &roles {
            let Some(image) = image else { continue };
            let texel = texel_bytes(role, &layout.encoding) as u64;
            jobs.push(BlockJob {
                into: Destination {
                    image,
                    region: Some((origin, e.map(|n| n as u32))),
                },
                block: b,
                entry,
                axis: 2,
                role,
                scalar: 0,
                layers: e[2],
                layer_bytes: (e[0] * e[1]) as u64 * texel,
            });
        }
    }
    jobs
}

/// `upload_blocks` for one batch whose voxels are read.
fn upload_batch(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    jobs: &[BlockJob],
    voxels: &[Vec<BlockVoxels>],
    plan: &Plan,
    layout: &Layout,
    spacing: [f64; 3],
) -> Result<u64, Error> {
    let layouts: Vec<(Destination, usize, u64)> = jobs
        .iter()
        .map(|j| (j.into, j.layers, j.layer_bytes))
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

/// What one block's texels are made from: its voxels, one `BlockVoxels` per channel.
struct Texels<'a> {
    voxels: &'a [BlockVoxels<'a>],
    spacing: [f64; 3],
    plan: &'a Plan,
    layout: &'a Layout,
}

/// The fewest texels one task of `fill_layer` encodes.
const MIN_TEXELS_PER_TASK: usize = 4096;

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
    // Rows are short (a block's side): a task of one row costs rayon more than its texels do.
    let rows_per_task = (MIN_TEXELS_PER_TASK / e[u].max(1)).max(1);
    out.par_chunks_mut(e[u] * bpt)
        .with_min_len(rows_per_task)
        .enumerate()
        .for_each(|(row, bytes)| {
            for (col, texel) in bytes.chunks_exact_mut(bpt).enumerate() {
                let mut j = [0usize; 3];
                j[job.axis] = layer;
                j[u] = col;
                j[v] = row;
                match job.role {
                    Role::Scalar => {
                        for (c, channel) in voxels.iter().enumerate() {
                            layout
                                .encoding
                                .write_component(c, scalars.at(channel, j), texel)
                        }
                        // Three channels in four components: the fourth is written too (its
                        // LUT row shows nothing), so no staging byte of before is uploaded.
                        for c in voxels.len()..layout.encoding.components {
                            layout.encoding.write_component(c, 0.0, texel)
                        }
                    }
                    // The block's k-th image of a channel holds the k-th channel read.
                    Role::Channel(_) => layout
                        .encoding
                        .write(scalars.at(&voxels[job.scalar], j), texel),
                    Role::Gradient => {
                        // Shading draws one channel (`create` refuses it for several).
                        let g = crate::gradient::quantise(blocking::gradient_texel(
                            &voxels[0],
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

/// Uploads every (image, layers, bytes per layer) of `jobs` through a staging ring as large as
/// the budget allows (at most `MAX_STAGING`, at least one layer), packing many layers per
/// submission: one batch is filled while the device copies the one before. `fill(job, layer,
/// out)` encodes one layer. Returns the bytes uploaded.
pub(super) fn upload_jobs(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    jobs: &[(Destination, usize, u64)],
    fill: &(dyn Fn(usize, usize, &mut [u8]) + Sync),
) -> Result<u64, Error> {
    let Some(largest) = jobs.iter().map(|j| j.2).max() else {
        return Ok(0);
    };
    let total: u64 = jobs
        .iter()
        .map(|j| j.1 as u64 * j.2.next_multiple_of(STAGING_ALIGN))
        .sum();
    let mut staging = staging_ring(gpu, total, largest)?;
    // Half the ring a batch, so that the next one fills while the device copies it.
    let batch_bytes = (staging.capacity() / 2).max(largest);
    let mut batch = Batch::default();
    for (index, &(_, layers, layer_bytes)) in jobs.iter().enumerate() {
        let mut layer = 0;
        while layer < layers {
            // The run of this image's layers that fits the batch, at least one.
            let room = batch_bytes.saturating_sub(batch.bytes) / layer_bytes.max(1);
            if room == 0 {
                batch.submit(frame, &mut staging, jobs)?;
                continue;
            }
            let count = (layers - layer).min(room as usize).max(1);
            let bytes = count as u64 * layer_bytes;
            let Some((offset, out)) = staging.allocate(bytes)? else {
                // The ring holds this batch's regions: send them, then go on.
                batch.submit(frame, &mut staging, jobs)?;
                continue;
            };
            // Layers in parallel: a layer of a block is a few thousand texels, one task.
            out.par_chunks_exact_mut(layer_bytes as usize)
                .enumerate()
                .for_each(|(n, chunk)| fill(index, layer + n, chunk));
            batch.runs.push((index, layer, count, offset));
            batch.bytes += bytes;
            layer += count;
        }
    }
    batch.submit(frame, &mut staging, jobs)?;
    Ok(jobs.iter().map(|j| j.1 as u64 * j.2).sum())
}

/// A staging ring for `total` bytes as far as the budget allows, at least twice `largest` (one
/// layer a batch) where it has room, and never less than `largest`.
fn staging_ring(gpu: &Arc<Gpu>, total: u64, largest: u64) -> Result<Ring, Error> {
    let mut size = gpu
        .available_bytes()
        .min(MAX_STAGING)
        .min(total.max(2 * largest))
        .max(largest);
    loop {
        match Ring::new(gpu, staging_desc(size)) {
            Ok(ring) => return Ok(ring),
            // Alignment can push the request just past what is left: shrink until it fits.
            Err(GpuError::OverBudget(_)) if size > largest => size = (size / 2).max(largest),
            Err(e) => return Err(e.into()),
        }
    }
}

/// One submission's copies: (job, first layer, layers, staging offset) runs, and their bytes.
#[derive(Default)]
struct Batch {
    runs: Vec<(usize, usize, usize, u64)>,
    bytes: u64,
}

impl Batch {
    /// Records and submits the copies (with each image's layout transitions around its first
    /// and last layer) without waiting, and empties the batch.
    fn submit(
        &mut self,
        frame: &mut Frame,
        staging: &mut Ring,
        jobs: &[(Destination, usize, u64)],
    ) -> Result<(), Error> {
        if self.runs.is_empty() {
            return Ok(());
        }
        frame.begin()?;
        // A shared image (the atlas) is readied once for the batch's copies into its regions,
        // keeping its other slots, and handed back to sampling once after them.
        let mut shared: Vec<&GpuImage> = Vec::new();
        for &(job, ..) in &self.runs {
            let (into, ..) = jobs[job];
            if into.region.is_some() && !shared.iter().any(|i| std::ptr::eq(*i, into.image)) {
                shared.push(into.image);
            }
        }
        for image in &shared {
            frame.prepare_update(image);
        }
        for &(job, first, count, offset) in &self.runs {
            let (into, layers, _) = jobs[job];
            match into.region {
                Some((origin, [w, h, _])) => frame.copy_to_region(
                    staging.buffer(),
                    offset,
                    into.image,
                    [origin[0], origin[1], origin[2] + first as u32],
                    [w, h, count as u32],
                ),
                None => {
                    if first == 0 {
                        frame.prepare_upload(into.image);
                    }
                    frame.copy_to_image(
                        staging.buffer(),
                        offset,
                        into.image,
                        first as u32,
                        count as u32,
                    );
                    if first + count == layers {
                        frame.finish_upload(into.image);
                    }
                }
            }
        }
        for image in &shared {
            frame.finish_upload(image);
        }
        match frame.submit() {
            Ok(value) => staging.submitted(value),
            Err(e) => {
                staging.forget_pending();
                return Err(e.into());
            }
        }
        self.runs.clear();
        self.bytes = 0;
        Ok(())
    }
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
    let [_, rows, _] = lut.desc().extent;
    let entries = match lut.desc().kind {
        // Several channels: one LUT row each (`Layout::fixed_images`).
        ImageKind::D2 if !view.channels.is_empty() => crate::transfer::bake_channel_luts(
            &view.channels,
            view.range,
            entries_per_side as usize,
            rows as usize,
        ),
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
    // The staging buffer goes with this call: the deletion queue keeps it until the copy is
    // done, and the frames after it sample the new LUT in queue order.
    frame.submit()?;
    Ok(size)
}
