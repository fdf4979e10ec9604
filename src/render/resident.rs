//! Residency: brings the resident blocks (or 2^{2N} tile images) in line with the plan,
//! freeing what changed before making what is new, so the budget holds throughout; the
//! descriptor sets that name them; the block outlines.

use super::blocks::{retain_planned, ResidentBlock};
use super::images::{block_images, image_desc, Role};
use super::renderer::{Outlines, SliceRenderer};
use super::upload::upload_blocks;
use crate::blocking::Level;
use crate::draw::OutlineVertex;
use crate::error::Error;
use crate::residency::Category;
use crate::scene::Mode;
use crate::slicing;
use crate::source::VolumeSource;
use crate::vk::{
    BufferDesc, BufferLocation, BufferUsageFlags, GpuError, GpuImage, OutlinePipeline, SetSources,
};
use glam::DVec3;

impl SliceRenderer {
    /// Brings the resident blocks in line with `self.plan`: frees the blocks whose texels
    /// changed (and gradient images an unshaded renderer does not need) first, then makes and
    /// uploads what is missing (new blocks whole; kept blocks only the gradient images that
    /// shading adds), so the budget holds throughout. Returns how many blocks it uploaded to.
    pub(super) fn make_resident(&mut self, volume: &dyn VolumeSource) -> Result<usize, Error> {
        if self.tiles.is_some() {
            return self.make_tiles_resident(volume);
        }
        if self.single.is_some() {
            return self.make_atlas_resident(volume);
        }
        // The blocks the plan drops go to the deletion queue here, so that what is made below
        // can wait for their bytes (`Gpu::reserve`); the sets that name them are made anew at
        // the end, before any frame binds them.
        let per_block = self.wanted_images().per_block();
        let wanted = retain_planned(
            &mut self.blocks,
            &self.plan,
            super::blocks::WantedImages::new(&self.layout, &self.scalars),
        );
        self.apply_pending_budget()?;
        self.check_allocation_count(wanted.len())?;
        let mut missing = Vec::new();
        let mut fresh = Vec::new();
        // `retain` kept the blocks in id order.
        for (id, level, signature) in wanted {
            match self.blocks.binary_search_by_key(&id, |b| b.id).ok() {
                Some(i) if self.blocks[i].images.len() < per_block => {
                    missing.push((i, self.add_missing(i)?));
                }
                Some(_) => {}
                None => fresh.push(self.create_block(id, level, signature)?),
            }
        }
        let first_fresh = self.blocks.len();
        self.blocks.extend(fresh);
        let uploads: Vec<(&ResidentBlock, usize)> = missing
            .iter()
            .map(|&(i, from)| (&self.blocks[i], from))
            .chain(self.blocks[first_fresh..].iter().map(|b| (b, 0)))
            .collect();
        let count = uploads.len();
        self.uploaded_bytes += upload_blocks(
            &self.gpu,
            &mut self.frame,
            (&uploads, super::upload::UploadInto::BlockImages),
            volume,
            &self.plan,
            &self.layout,
        )?;
        self.blocks.sort_by_key(|b| b.id);
        self.make_block_sets()?;
        Ok(count)
    }

    fn make_tiles_resident(&mut self, volume: &dyn VolumeSource) -> Result<usize, Error> {
        let wanted = self.tiles.as_mut().expect("tiles").retain_wanted();
        self.apply_pending_budget()?;
        let t = self.tiles.as_mut().expect("tiles");
        let whole = volume
            .in_memory()
            .ok_or_else(|| Error::Scene("2^{2N} tiles need the whole volume in memory".into()))?;
        let (uploaded, bytes) = t.make_resident(
            &self.gpu,
            &mut self.frame,
            whole,
            &self.layout.encoding,
            wanted,
        )?;
        self.uploaded_bytes += bytes;
        let sources: Vec<SetSources> = t
            .pairs
            .iter()
            .map(|&(a, b)| SetSources {
                image: &t.groups[a].image,
                gradient: Some(&t.groups[b].image),
                channels: None,
            })
            .collect();
        self.sets = self.pipeline.make_sets(&sources, &self.lut, None)?;
        if self.outlines.is_some() {
            self.set_outlines(true)?;
        }
        Ok(uploaded)
    }

    /// Dedicated allocations are capped by the device: a plan past the cap is an error before
    /// anything new is allocated.
    fn check_allocation_count(&self, blocks: usize) -> Result<(), Error> {
        let max_images = super::plan::image_allocations_allowed(&self.gpu);
        let images = blocks * self.wanted_images().per_block();
        if images > max_images {
            return Err(GpuError::Unsupported(format!(
                "the plan needs {images} block images and {} allows {max_images} allocations: use a larger --block-size",
                self.gpu.info().name
            ))
            .into());
        }
        Ok(())
    }

    /// Makes block `id`'s images at `level` (not yet uploaded).
    pub(super) fn create_block(
        &self,
        id: usize,
        level: u32,
        signature: Vec<Level>,
    ) -> Result<ResidentBlock, Error> {
        let b = self.plan.grid.index(id);
        let images = self.create_images(id, level, &self.scalars, self.layout.draw.shaded)?;
        let (lo, hi) = self.layout.draw.voxels.block_box(&self.plan.grid, b);
        Ok(ResidentBlock {
            id,
            level,
            signature,
            scalars: self.scalars.clone(),
            images,
            lo,
            hi,
        })
    }

    /// Block `i` (kept) gets the images it lacks, not yet uploaded: in layout B those of a
    /// channel shown again, or the gradient images shading now needs (the two never meet:
    /// channels are drawn unshaded). They go after its images; returns where they begin.
    fn add_missing(&mut self, i: usize) -> Result<usize, Error> {
        let b = &self.blocks[i];
        let (id, level, from) = (b.id, b.level, b.images.len());
        let axes = self.layout.draw.axes();
        let lacking: Vec<Role> = (self.scalars.iter())
            .filter(|r| !b.scalars.contains(r))
            .copied()
            .collect();
        let gradients = self.layout.draw.shaded && from == b.scalars.len() * axes;
        let mut added = self.create_images(id, level, &lacking, false)?;
        if gradients {
            added.extend(self.create_images(id, level, &[], true)?);
        }
        let b = &mut self.blocks[i];
        b.scalars.extend(lacking);
        b.images.extend(added);
        Ok(from)
    }

    /// Block `id`'s images at `level` for the scalar roles `scalars`, and gradients with
    /// `shaded` (`block_images`' list).
    fn create_images(
        &self,
        id: usize,
        level: u32,
        scalars: &[Role],
        shaded: bool,
    ) -> Result<Vec<GpuImage>, Error> {
        let b = self.plan.grid.index(id);
        let mode = self.layout.draw.mode();
        let format = self.layout.encoding.format;
        let all = block_images(&self.plan.grid, b, level, (mode, shaded), scalars);
        let mut images = Vec::with_capacity(all.len());
        for (n, (role, extent)) in all.into_iter().enumerate() {
            let what = match role {
                Role::Gradient => " gradient".to_string(),
                Role::Channel(c) => format!(" channel {c}"),
                Role::Scalar => String::new(),
            };
            let name = match mode {
                Mode::ImageAligned => {
                    format!("block({},{},{}) level {level}{what}", b[0], b[1], b[2])
                }
                Mode::ObjectAligned => format!(
                    "block({},{},{}) level {level}{what} stack {}",
                    b[0],
                    b[1],
                    b[2],
                    ["x", "y", "z"][n % 3]
                ),
            };
            let desc = image_desc(role, extent, mode, format, &name);
            images.push(self.gpu.create_image(desc)?);
        }
        Ok(images)
    }

    /// One set per block and axis (its scalar image and, shaded, the matching gradient image;
    /// layout B, each channel's image), and the outlines (when shown) of the blocks now
    /// resident: whatever changed the blocks (a re-plan, a time point) calls this last.
    pub(super) fn make_block_sets(&mut self) -> Result<(), Error> {
        if self.single.is_some() {
            self.make_single_pass_set()?;
            if self.outlines.is_some() {
                self.set_outlines(true)?;
            }
            return Ok(());
        }
        let axes = self.layout.draw.axes();
        let channels = self.layout.channels;
        let separate = self.layout.separate;
        let sources: Vec<SetSources> = self
            .blocks
            .iter()
            .flat_map(|b| {
                (0..axes).map(move |axis| {
                    // Layout B: channel c's image, or (hidden) the block's first: its LUT
                    // row shows nothing.
                    let of_channel = |c: usize| {
                        let at = b.scalars.iter().position(|r| *r == Role::Channel(c as u8));
                        &b.images[at.unwrap_or(0) * axes + axis]
                    };
                    SetSources {
                        image: match separate {
                            true => of_channel(0),
                            false => &b.images[axis],
                        },
                        gradient: b.images.get(b.scalars.len() * axes + axis),
                        channels: separate.then(|| {
                            [1, 2, 3].map(|c| of_channel(if c < channels { c } else { 0 }))
                        }),
                    }
                })
            })
            .collect();
        let lighting = self.lighting.as_ref().map(|l| (&l.buffer, l.slot));
        self.sets = self.pipeline.make_sets(&sources, &self.lut, lighting)?;
        if self.outlines.is_some() {
            self.set_outlines(true)?;
        }
        Ok(())
    }

    /// Draws every resident block's box after the slices, coloured by level (red coarsest,
    /// yellow, green full resolution), or stops. The lines' vertex buffer is held under the
    /// budget like everything else.
    pub fn set_outlines(&mut self, on: bool) -> Result<(), Error> {
        self.outlines = None;
        if !on {
            return Ok(());
        }
        let top = self.plan.grid.log2().max(1) as f32;
        let mut boxes: Vec<(DVec3, DVec3, f32)> = self
            .blocks
            .iter()
            .map(|b| (b.lo, b.hi, b.level as f32 / top))
            .collect();
        if let Some(t) = &self.tiles {
            let v = &self.layout.draw.voxels;
            boxes.extend(t.column_boxes(v.spacing, v.extent));
        }
        let lines = outline_vertices(&boxes);
        let bytes: &[u8] = bytemuck::cast_slice(&lines);
        let mut buffer = self.gpu.create_buffer(BufferDesc {
            size: bytes.len().max(32) as u64,
            usage: BufferUsageFlags::VERTEX_BUFFER,
            location: BufferLocation::Upload,
            category: Category::Geometry,
            name: "block outlines".into(),
        })?;
        buffer.mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        let pipeline = OutlinePipeline::new(&self.gpu, self.pipeline.kept_target())?;
        self.outlines = Some(Outlines {
            pipeline,
            lines: buffer,
            count: lines.len() as u32,
        });
        Ok(())
    }
}

/// The twelve edges of each box as line vertices, coloured by `t` (0 red … 0.5 yellow … 1 green).
fn outline_vertices(boxes: &[(DVec3, DVec3, f32)]) -> Vec<OutlineVertex> {
    let mut lines = Vec::with_capacity(boxes.len() * 24);
    for &(lo, hi, t) in boxes {
        let (r, g) = if t < 0.5 {
            (1.0, 2.0 * t)
        } else {
            (2.0 * (1.0 - t), 1.0)
        };
        for (a, b) in slicing::BOX_EDGES {
            for p in [
                slicing::box_corner(lo, hi, a),
                slicing::box_corner(lo, hi, b),
            ] {
                lines.push(OutlineVertex {
                    position: p.as_vec3().to_array(),
                    colour: [r, g, 0.15, 0.4],
                    ..OutlineVertex::default()
                });
            }
        }
    }
    lines
}
