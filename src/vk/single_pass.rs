//! The single pass (`--drawing single-pass`): one triangle over the target whose fragment shader
//! (single*.frag) walks the page table and marches the atlas; its pipeline, its descriptor set
//! (atlas, LUT, gradient atlas and lighting when shaded, the frame's uniform, the three tables)
//! and its recording. The set is made anew whenever a table or the atlas is.

use super::bindings;
use super::commands::Frame;
use super::device::Gpu;
use super::error::GpuError;
use super::fullscreen::{fullscreen_pipeline, record_fullscreen, FullscreenDraw, Writes};
use super::graphics::pipeline_layout;
use super::memory::{GpuBuffer, GpuImage};
use super::owned::Owned;
use super::render_pass::{KeptTarget, TargetPasses};
use super::sampled::{allocate_sets, sampler, set_layout};
use super::shader::{spirv, Shader};
use crate::draw::SlicePushConstants;
use ash::vk;
use std::sync::Arc;

/// What the single pass computes per pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SinglePassShader {
    pub shaded: bool,
    pub preintegrated: bool,
    /// Max and min: the extreme value, into the projection image.
    pub projects: bool,
    /// Several channels packed in one atlas texel (layout A), one LUT row each.
    pub channels: bool,
}

impl SinglePassShader {
    fn fragment(self) -> Result<Shader, GpuError> {
        if self.channels {
            return match (self.projects, self.preintegrated || self.shaded) {
                (_, true) => Err(GpuError::Unsupported(
                    "channels drawn together are post-classified and unshaded".into(),
                )),
                (true, false) => Ok(Shader::new(
                    spirv::SINGLE_CHANNELS_PROJECT_FRAG,
                    "single_channels_project.frag",
                )),
                (false, false) => Ok(Shader::new(
                    spirv::SINGLE_CHANNELS_FRAG,
                    "single_channels.frag",
                )),
            };
        }
        Ok(match (self.projects, self.preintegrated, self.shaded) {
            (true, false, false) => Shader::new(spirv::SINGLE_PROJECT_FRAG, "single_project.frag"),
            (true, ..) => {
                return Err(GpuError::Unsupported(
                    "max and min take one value per ray: no shading or pre-integration".into(),
                ))
            }
            (false, false, false) => Shader::new(spirv::SINGLE_FRAG, "single.frag"),
            (false, false, true) => Shader::new(spirv::SINGLE_SHADED_FRAG, "single_shaded.frag"),
            (false, true, false) => Shader::new(spirv::SINGLE_PRE_FRAG, "single_pre.frag"),
            (false, true, true) => {
                Shader::new(spirv::SINGLE_PRE_SHADED_FRAG, "single_pre_shaded.frag")
            }
        })
    }
}

/// The buffers and images one set names.
pub struct SinglePassSources<'a> {
    pub atlas: &'a GpuImage,
    /// Shaded: the gradient atlas, and the lighting buffer with its slot's size.
    pub gradient: Option<(&'a GpuImage, &'a GpuBuffer, u64)>,
    pub lut: &'a GpuImage,
    /// The frame uniform buffer and its slot's size.
    pub frame: (&'a GpuBuffer, u64),
    /// Pages, boxes, blocks.
    pub tables: [&'a GpuBuffer; 3],
}

/// One descriptor set and its pool.
pub struct SinglePassSet {
    _pool: Owned<vk::DescriptorPool>,
    set: vk::DescriptorSet,
}

/// The pipeline into one target, its passes and what its sets are made with.
pub struct SinglePassPipeline {
    gpu: Arc<Gpu>,
    passes: TargetPasses,
    sampler: Owned<vk::Sampler>,
    set_layout: Owned<vk::DescriptorSetLayout>,
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
    shader: SinglePassShader,
}

impl SinglePassPipeline {
    /// For `target` (a colour attachment, cleared by each frame's pass and left in
    /// TRANSFER_SRC layout).
    pub fn new(
        gpu: &Arc<Gpu>,
        target: &GpuImage,
        shader: SinglePassShader,
    ) -> Result<SinglePassPipeline, GpuError> {
        let [width, height, _] = target.desc().extent;
        let extent = vk::Extent2D { width, height };
        let passes = TargetPasses::new(gpu, (target.desc().format, None), &[target.view], extent)?;
        let sampler = sampler(gpu, vk::Filter::LINEAR)?;
        let image = vk::DescriptorType::COMBINED_IMAGE_SAMPLER;
        let storage = vk::DescriptorType::STORAGE_BUFFER;
        let uniform = vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC;
        let mut list = vec![
            (bindings::VOLUME, image),
            (bindings::LUT, image),
            (bindings::FRAME, uniform),
            (bindings::PAGES, storage),
            (bindings::BOXES, storage),
            (bindings::BLOCKS, storage),
        ];
        if shader.shaded {
            list.extend([(bindings::SECOND, image), (bindings::LIGHTING, uniform)]);
        }
        let set_layout = set_layout(gpu, &list)?;
        let push = std::mem::size_of::<SlicePushConstants>() as u32;
        let layout = pipeline_layout(
            gpu,
            &[set_layout.raw()],
            (vk::ShaderStageFlags::FRAGMENT, push),
        )?;
        let pipeline = fullscreen_pipeline(
            gpu,
            shader.fragment()?,
            layout.raw(),
            passes.clearing(),
            Writes::Colour,
        )?;
        Ok(SinglePassPipeline {
            gpu: gpu.clone(),
            passes,
            sampler,
            set_layout,
            layout,
            pipeline,
            shader,
        })
    }

    /// The pass that keeps the target: what the outlines draw in.
    pub fn kept_target(&self) -> KeptTarget {
        self.passes.kept()
    }

    /// A set naming `sources` (images in SHADER_READ_ONLY layout when drawn; the uniforms bound
    /// at each frame's slot by dynamic offsets).
    pub fn make_set(&self, sources: &SinglePassSources) -> Result<SinglePassSet, GpuError> {
        let shaded = self.shader.shaded;
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                descriptor_count: 3,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC,
                descriptor_count: 2,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: 3,
            },
        ];
        let (pool, sets) = allocate_sets(&self.gpu, self.set_layout.raw(), 1, &sizes)?;
        let set = sets[0];
        let gradient = match (shaded, sources.gradient) {
            (false, _) => None,
            (true, Some(g)) => Some(g),
            (true, None) => {
                return Err(GpuError::Unsupported(
                    "a shaded single pass needs the gradient atlas and the lighting".into(),
                ))
            }
        };
        let image_info = |image: &GpuImage| {
            [vk::DescriptorImageInfo {
                sampler: self.sampler.raw(),
                image_view: image.view,
                image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            }]
        };
        let buffer_info = |buffer: &GpuBuffer, range: u64| {
            [vk::DescriptorBufferInfo {
                buffer: buffer.raw,
                offset: 0,
                range,
            }]
        };
        let mut images = vec![
            (bindings::VOLUME, image_info(sources.atlas)),
            (bindings::LUT, image_info(sources.lut)),
        ];
        let mut uniforms = vec![(
            bindings::FRAME,
            buffer_info(sources.frame.0, sources.frame.1),
        )];
        if let Some((atlas, lighting, slot)) = gradient {
            images.push((bindings::SECOND, image_info(atlas)));
            uniforms.push((bindings::LIGHTING, buffer_info(lighting, slot)));
        }
        let storage: Vec<(u32, [vk::DescriptorBufferInfo; 1])> =
            [bindings::PAGES, bindings::BOXES, bindings::BLOCKS]
                .into_iter()
                .zip(sources.tables)
                .map(|(binding, buffer)| (binding, buffer_info(buffer, vk::WHOLE_SIZE)))
                .collect();
        let mut writes: Vec<vk::WriteDescriptorSet> = images
            .iter()
            .map(|(binding, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(*binding)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(info)
            })
            .collect();
        for (list, ty) in [
            (&uniforms, vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC),
            (&storage, vk::DescriptorType::STORAGE_BUFFER),
        ] {
            writes.extend(list.iter().map(|(binding, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(*binding)
                    .descriptor_type(ty)
                    .buffer_info(info)
            }));
        }
        // SAFETY: the set is new (no submission uses it) and every view and buffer it names is
        // alive.
        unsafe { self.gpu.raw.update_descriptor_sets(&writes, &[]) };
        Ok(SinglePassSet { _pool: pool, set })
    }

    /// Records the pass: the target cleared to transparent, one fragment per pixel of
    /// `scissor` (x, y, width, height: the volume's footprint; nothing outside it meets the
    /// volume), the frame's uniform at `frame_offset` and (shaded) the lighting at
    /// `lighting_offset`. The target ends in TRANSFER_SRC layout.
    pub fn record(
        &self,
        frame: &mut Frame,
        set: &SinglePassSet,
        push: &SlicePushConstants,
        (frame_offset, lighting_offset): (u32, u32),
        scissor: [u32; 4],
    ) {
        let (render_pass, framebuffer, extent) = self.passes.begin(true);
        // Dynamic offsets go in binding order: LIGHTING (3) before FRAME (7).
        const _: () = assert!(bindings::LIGHTING < bindings::FRAME);
        let both = [lighting_offset, frame_offset];
        let offsets = match self.shader.shaded {
            true => &both[..],
            false => &both[1..],
        };
        let [x, y, width, height] = scissor;
        let draw = FullscreenDraw {
            render_pass,
            framebuffer,
            extent,
            clear: Some([0.0; 4]),
            scissor: vk::Rect2D {
                offset: vk::Offset2D {
                    x: x as i32,
                    y: y as i32,
                },
                extent: vk::Extent2D { width, height },
            },
            pipeline: self.pipeline.raw(),
            layout: self.layout.raw(),
            set: set.set,
            offsets,
            push: bytemuck::bytes_of(push),
        };
        record_fullscreen(frame, &draw);
    }
}
