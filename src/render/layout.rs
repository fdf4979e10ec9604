//! What a renderer is made for, fixed for its life: the CPU side of drawing (`draw::DrawLayout`),
//! the texel encoding and the target's format; the images it holds besides the blocks, the
//! classification it asks for, and the shader variant it draws with.

use super::encoding::Encoding;
use super::images::{scalar_roles, FixedImages, Role, DEPTH_FORMAT};
use crate::blocking::{Analysis, BlockGrid};
use crate::classify::Classification;
use crate::draw::DrawLayout;
use crate::residency::Category;
use crate::scene::{Mode, View, MAX_CHANNELS};
use crate::transfer::{TransferFunction, LUT_ENTRIES, PREINTEGRATION_ENTRIES};
use crate::vk::{
    Channels, Format, Gpu, GpuError, GpuImage, ImageDesc, ImageUsageFlags, SliceBlend,
    SlicePipeline, SliceShader,
};
use std::sync::Arc;

/// What the renderer was made for: fixed for its life. `draw` is what the CPU side of drawing
/// needs; the texel encoding and the target's format are the device's.
pub(super) struct Layout {
    pub(super) draw: DrawLayout,
    pub(super) encoding: Encoding,
    pub(super) target_bytes_per_pixel: usize,
    /// Channels drawn together (1: a plain volume).
    pub(super) channels: usize,
    /// Layout B: each channel drawn together in a block image of its own.
    pub(super) separate: bool,
}

impl Layout {
    /// The scalar roles of each block's images for `view`'s shown channels.
    pub(super) fn scalar_roles(&self, view: &View) -> Vec<Role> {
        let shown: Vec<bool> = view.channels.iter().map(|c| c.visible).collect();
        scalar_roles(self.separate, &shown)
    }

    /// How the slice pipeline reads the channels drawn together, `view`'s shown ones.
    pub(super) fn channel_reads(&self, view: &View) -> Channels {
        match (self.channels, self.separate) {
            (1, _) => Channels::One,
            (_, false) => Channels::Packed,
            (count, true) => Channels::Separate {
                count: count as u32,
                shown: (view.channels.iter().enumerate())
                    .filter(|(_, c)| c.visible)
                    .fold(0, |mask, (c, _)| mask | 1 << c),
            },
        }
    }

    /// The slice pipeline drawing into `target` (the render target, or for max and min the
    /// projection image) with the early-termination mask `depth`, reading `channels`.
    pub(super) fn slice_pipeline(
        &self,
        gpu: &Arc<Gpu>,
        (target, depth): (&GpuImage, Option<&GpuImage>),
        shader: SliceShader,
        channels: Channels,
    ) -> Result<SlicePipeline, GpuError> {
        let blend = match self.draw.config.blend.projects() {
            true => SliceBlend::Max,
            false => SliceBlend::Composite(self.draw.order),
        };
        SlicePipeline::new(
            gpu,
            target,
            depth,
            shader,
            self.draw.shaded,
            blend,
            channels,
        )
    }

    /// The mode and shading, which fix the images of each scalar role (`block_images`).
    pub(super) fn block_kind(&self) -> (Mode, bool) {
        (self.draw.mode(), self.draw.shaded)
    }

    /// The images the renderer holds besides the blocks, as the plan counts them.
    pub(super) fn fixed_images(&self, target_format: Format) -> FixedImages {
        // The single pass stops each ray by itself: no mask, no culling.
        let single = self.draw.single_pass();
        let early = self.draw.config.early_termination().is_some() && !single;
        let culling = self.draw.config.cull_blocks() && !single;
        let on = |yes: bool, flags: ImageUsageFlags| match yes {
            true => flags,
            false => ImageUsageFlags::empty(),
        };
        let size = self.draw.size;
        FixedImages {
            target: ImageDesc::new_2d(target_format, size, Category::Target, "render target")
                .usage(
                    ImageUsageFlags::COLOR_ATTACHMENT
                        | ImageUsageFlags::TRANSFER_SRC
                        | on(early, ImageUsageFlags::SAMPLED),
                ),
            lut: match self.draw.preintegrated() {
                // Several channels: one row of the LUT each.
                _ if self.channels > 1 => ImageDesc::new_2d(
                    Format::R16G16B16A16_SFLOAT,
                    [LUT_ENTRIES as u32, MAX_CHANNELS as u32],
                    Category::Lut,
                    "tf lut per channel",
                ),
                false => ImageDesc::new_1d(
                    Format::R16G16B16A16_SFLOAT,
                    LUT_ENTRIES as u32,
                    Category::Lut,
                    "tf lut",
                ),
                true => ImageDesc::new_2d(
                    Format::R16G16B16A16_SFLOAT,
                    [PREINTEGRATION_ENTRIES as u32; 2],
                    Category::Lut,
                    "tf pre-integration table",
                ),
            },
            projection: self.draw.config.blend.projects().then(|| {
                ImageDesc::new_2d(target_format, size, Category::Target, "max/min projection")
                    .usage(
                        ImageUsageFlags::COLOR_ATTACHMENT
                            | ImageUsageFlags::SAMPLED
                            | ImageUsageFlags::TRANSFER_SRC,
                    )
            }),
            depth: early.then(|| {
                ImageDesc::new_2d(
                    DEPTH_FORMAT,
                    size,
                    Category::Target,
                    "early-termination mask",
                )
                .usage(
                    ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                        | on(culling, ImageUsageFlags::TRANSFER_SRC),
                )
            }),
            mask_readback: culling,
        }
    }

    /// One TF's classification of the blocks for this layout, with leap masks where it leaps;
    /// with a region (sort-last rendering), every block outside it is empty.
    pub(super) fn classify(
        &self,
        grid: &BlockGrid,
        analysis: &Analysis,
        view: &View,
    ) -> Classification {
        let mut classes = self.classify_all(grid, analysis, view);
        if let Some(region) = self.draw.config.region {
            classes.keep_region(grid, &region);
        }
        classes
    }

    fn classify_all(&self, grid: &BlockGrid, analysis: &Analysis, view: &View) -> Classification {
        // Max and min take the extreme value wherever the TF shows it: every block counts.
        let every_value;
        let view = match self.draw.config.blend.projects() {
            true => {
                every_value = View {
                    tf: shows_every_value(),
                    ..view.clone()
                };
                &every_value
            }
            false => view,
        };
        if !view.channels.is_empty() {
            return self.classify_channels(grid, analysis, view);
        }
        let classes =
            Classification::new(grid, analysis, view, &self.draw.voxels, self.draw.marched());
        // `validate` keeps leaping to post-classified marched drawing.
        match self.draw.config.leaping {
            true => classes.with_leaps(grid, analysis, view, &self.draw.voxels),
            false => classes,
        }
    }

    /// Several channels: each visible one classified under its own TF and range (under max
    /// and min, every value of it counts), and the blocks merged: a block is empty only when
    /// every visible channel leaves it empty, and its visible box holds each channel's.
    /// Marched blocks are drawn as that one box, leaping nowhere.
    fn classify_channels(
        &self,
        grid: &BlockGrid,
        analysis: &Analysis,
        view: &View,
    ) -> Classification {
        let projects = self.draw.config.blend.projects();
        let each: Vec<Classification> = view
            .channels
            .iter()
            .zip(&analysis.channels)
            .filter(|(channel, _)| channel.visible)
            .map(|(channel, own)| {
                let tf = match projects {
                    true => shows_every_value(),
                    false => channel.tf.clone(),
                };
                let single = View {
                    tf,
                    range: channel.range,
                    channels: Vec::new(),
                    ..view.clone()
                };
                Classification::new(grid, own, &single, &self.draw.voxels, false)
            })
            .collect();
        crate::classify::merged(grid, &each, self.draw.marched(), self.draw.config.leaping)
    }

    pub(super) fn shader(&self, tiles: bool) -> SliceShader {
        match self.draw.mode() {
            _ if tiles => SliceShader::Tiles,
            Mode::ImageAligned if self.draw.marched() && self.draw.preintegrated() => {
                SliceShader::MarchedPre
            }
            Mode::ObjectAligned if self.draw.marched() && self.draw.preintegrated() => {
                SliceShader::MarchedStackPre
            }
            Mode::ImageAligned if self.draw.marched() && self.draw.config.leaping => {
                SliceShader::MarchedLeap
            }
            Mode::ObjectAligned if self.draw.marched() && self.draw.config.leaping => {
                SliceShader::MarchedStackLeap
            }
            Mode::ImageAligned if self.draw.marched() => SliceShader::Marched,
            Mode::ObjectAligned if self.draw.marched() => SliceShader::MarchedStack,
            Mode::ImageAligned if self.draw.preintegrated() => SliceShader::Volume3dPre,
            Mode::ObjectAligned if self.draw.preintegrated() => SliceShader::StackPre,
            Mode::ImageAligned => SliceShader::Volume3d,
            Mode::ObjectAligned => SliceShader::Stack,
        }
    }
}

/// Max and min take the extreme value wherever it lies: classified under this TF, every block
/// counts.
fn shows_every_value() -> TransferFunction {
    TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0, 1.0]]).expect("one opaque point")
}
