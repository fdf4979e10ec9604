//! The slice pipeline of each `SliceShader` with its blend state (composite in an order, or
//! MAX for projections), its two render passes over the target (clearing and keeping it) and
//! the mask, its descriptor sets (one per block image, each with the LUT and, shaded, the
//! gradient image and the frame's slot of the lighting buffer), and its recording: a run of
//! draws in one render pass.

use super::bindings;
use super::blend::SliceBlend;
use super::commands::{Frame, PassBegin};
use super::device::Gpu;
use super::error::GpuError;
use super::graphics::{pipeline_layout, Depth, GraphicsPipelineDesc};
use super::memory::{GpuBuffer, GpuImage};
use super::owned::Owned;
use super::render_pass::{KeptTarget, TargetPasses};
use super::sampled::{allocate_sets, sampler, set_layout};
use super::shader::{spirv, Shader};
use super::vertices::{vertex_layout, VertexKind};
use crate::draw::{SlicePushConstants, MARCH_RECORD_SLOTS};
use ash::vk;
use std::sync::Arc;

/// The vertex and fragment shaders of a variant.
fn shader_code(
    shader: SliceShader,
    shaded: bool,
    blend: SliceBlend,
    channels: Channels,
) -> Result<(Shader, Shader), GpuError> {
    let vert = match shader {
        SliceShader::Tiles => Shader::new(spirv::TILE_VERT, "tile.vert"),
        _ if shader.marched() => Shader::new(spirv::MARCH_VERT, "march.vert"),
        SliceShader::Volume3dPre | SliceShader::StackPre => {
            Shader::new(spirv::SLICE_PRE_VERT, "slice_pre.vert")
        }
        _ => Shader::new(spirv::SLICE_VERT, "slice.vert"),
    };
    let project = blend == SliceBlend::Max;
    match channels {
        Channels::One => {}
        Channels::Packed => return Ok((vert, channels_fragment(shader, project, false)?)),
        Channels::Separate { count, shown } => {
            let frag = channels_fragment(shader, project, true)?
                .with_constant(Channels::constant(count, shown));
            return Ok((vert, frag));
        }
    }
    if blend == SliceBlend::Max {
        let frag = match (shader, shaded) {
            (SliceShader::Volume3d, false) => {
                Shader::new(spirv::SLICE_PROJECT_FRAG, "slice_project.frag")
            }
            (SliceShader::Stack, false) => {
                Shader::new(spirv::STACK_PROJECT_FRAG, "stack_project.frag")
            }
            (SliceShader::Marched, false) => {
                Shader::new(spirv::MARCH_PROJECT_FRAG, "march_project.frag")
            }
            (SliceShader::MarchedStack, false) => {
                Shader::new(spirv::MARCH_STACK_PROJECT_FRAG, "march_stack_project.frag")
            }
            _ => {
                return Err(GpuError::Unsupported(format!(
                    "max and min are built for unshaded post-classified 3D blocks, not {shader:?}"
                )))
            }
        };
        return Ok((vert, frag));
    }
    let frag = match (shader, shaded) {
        (SliceShader::Volume3d, false) => Shader::new(spirv::SLICE_FRAG, "slice.frag"),
        (SliceShader::Volume3d, true) => Shader::new(spirv::SLICE_SHADED_FRAG, "slice_shaded.frag"),
        (SliceShader::Stack, false) => Shader::new(spirv::STACK_FRAG, "stack.frag"),
        (SliceShader::Stack, true) => Shader::new(spirv::STACK_SHADED_FRAG, "stack_shaded.frag"),
        (SliceShader::Volume3dPre, false) => Shader::new(spirv::SLICE_PRE_FRAG, "slice_pre.frag"),
        (SliceShader::Volume3dPre, true) => {
            Shader::new(spirv::SLICE_PRE_SHADED_FRAG, "slice_pre_shaded.frag")
        }
        (SliceShader::StackPre, false) => Shader::new(spirv::STACK_PRE_FRAG, "stack_pre.frag"),
        (SliceShader::StackPre, true) => {
            Shader::new(spirv::STACK_PRE_SHADED_FRAG, "stack_pre_shaded.frag")
        }
        (SliceShader::Tiles, false) => Shader::new(spirv::TILE_FRAG, "tile.frag"),
        (SliceShader::Marched, false) => Shader::new(spirv::MARCH_FRAG, "march.frag"),
        (SliceShader::Marched, true) => Shader::new(spirv::MARCH_SHADED_FRAG, "march_shaded.frag"),
        (SliceShader::MarchedStack, false) => {
            Shader::new(spirv::MARCH_STACK_FRAG, "march_stack.frag")
        }
        (SliceShader::MarchedStack, true) => {
            Shader::new(spirv::MARCH_STACK_SHADED_FRAG, "march_stack_shaded.frag")
        }
        (SliceShader::MarchedPre, false) => Shader::new(spirv::MARCH_PRE_FRAG, "march_pre.frag"),
        (SliceShader::MarchedPre, true) => {
            Shader::new(spirv::MARCH_PRE_SHADED_FRAG, "march_pre_shaded.frag")
        }
        (SliceShader::MarchedStackPre, false) => {
            Shader::new(spirv::MARCH_STACK_PRE_FRAG, "march_stack_pre.frag")
        }
        (SliceShader::MarchedStackPre, true) => Shader::new(
            spirv::MARCH_STACK_PRE_SHADED_FRAG,
            "march_stack_pre_shaded.frag",
        ),
        (SliceShader::MarchedLeap, false) => Shader::new(spirv::MARCH_LEAP_FRAG, "march_leap.frag"),
        (SliceShader::MarchedLeap, true) => {
            Shader::new(spirv::MARCH_LEAP_SHADED_FRAG, "march_leap_shaded.frag")
        }
        (SliceShader::MarchedStackLeap, false) => {
            Shader::new(spirv::MARCH_STACK_LEAP_FRAG, "march_stack_leap.frag")
        }
        (SliceShader::MarchedStackLeap, true) => Shader::new(
            spirv::MARCH_STACK_LEAP_SHADED_FRAG,
            "march_stack_leap_shaded.frag",
        ),
        (SliceShader::Tiles, true) => {
            return Err(GpuError::Unsupported(
                "shading with 2^{2N} tiles is not built: use 3n blocking".into(),
            ));
        }
    };
    Ok((vert, frag))
}

/// The fragment shader drawing several channels together (unshaded, post-classified), composited
/// or projected: packed as one image's components, or (`separate`) one image a channel, as
/// many as specialisation constant 0 says. Leaping pipelines take the plain one: their records
/// leap nowhere.
fn channels_fragment(
    shader: SliceShader,
    project: bool,
    separate: bool,
) -> Result<Shader, GpuError> {
    use SliceShader::*;
    // (packed, separate) for each sampling and blend.
    let (packed, apart) = match (shader, project) {
        (Volume3d, false) => (
            (spirv::SLICE_CHANNELS_FRAG, "slice_channels.frag"),
            (spirv::SLICE_SEPARATE_FRAG, "slice_separate.frag"),
        ),
        (Volume3d, true) => (
            (spirv::SLICE_CHANNELS_PROJECT_FRAG, "slice_channels_project.frag"),
            (spirv::SLICE_SEPARATE_PROJECT_FRAG, "slice_separate_project.frag"),
        ),
        (Stack, false) => (
            (spirv::STACK_CHANNELS_FRAG, "stack_channels.frag"),
            (spirv::STACK_SEPARATE_FRAG, "stack_separate.frag"),
        ),
        (Stack, true) => (
            (spirv::STACK_CHANNELS_PROJECT_FRAG, "stack_channels_project.frag"),
            (spirv::STACK_SEPARATE_PROJECT_FRAG, "stack_separate_project.frag"),
        ),
        (Marched | MarchedLeap, false) => (
            (spirv::MARCH_CHANNELS_FRAG, "march_channels.frag"),
            (spirv::MARCH_SEPARATE_FRAG, "march_separate.frag"),
        ),
        (Marched | MarchedLeap, true) => (
            (spirv::MARCH_CHANNELS_PROJECT_FRAG, "march_channels_project.frag"),
            (spirv::MARCH_SEPARATE_PROJECT_FRAG, "march_separate_project.frag"),
        ),
        (MarchedStack | MarchedStackLeap, false) => (
            (spirv::MARCH_STACK_CHANNELS_FRAG, "march_stack_channels.frag"),
            (spirv::MARCH_STACK_SEPARATE_FRAG, "march_stack_separate.frag"),
        ),
        (MarchedStack | MarchedStackLeap, true) => (
            (spirv::MARCH_STACK_CHANNELS_PROJECT_FRAG, "march_stack_channels_project.frag"),
            (spirv::MARCH_STACK_SEPARATE_PROJECT_FRAG, "march_stack_separate_project.frag"),
        ),
        _ => {
            return Err(GpuError::Unsupported(format!(
                "several channels are drawn from 3D blocks, post-classified and unshaded, not {shader:?}"
            )))
        }
    };
    let (code, name) = if separate { apart } else { packed };
    Ok(Shader::new(code, name))
}

/// How a slice pipeline reads the channels drawn together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channels {
    /// One value a texel: a plain volume, or one channel chosen.
    One,
    /// Layout A: up to four channels as the components of one image.
    Packed,
    /// Layout B: `count` channels (2 to 4), each in an image of its own (channel 0 at the
    /// volume binding, the others at `bindings::CHANNELS`), of which those in the bit mask
    /// `shown` are fetched (a hidden one's LUT row shows nothing: it needs no fetch).
    Separate { count: u32, shown: u32 },
}

impl Channels {
    /// Specialisation constant 0 of the separate shaders: the count, and the mask above it
    /// (channel_fetch.glsl).
    fn constant(count: u32, shown: u32) -> i32 {
        (count | shown << 4) as i32
    }
}

/// What a slice render pass draws with.
pub struct SlicePass<'a> {
    pub sets: &'a SourceSets,
    /// The vertex buffer and the byte offset the pass's vertices start at.
    pub vertices: (&'a GpuBuffer, u64),
    pub push: &'a SlicePushConstants,
    /// The frame's first pass clears the target to `clear`; later ones keep what it holds.
    pub first: bool,
    pub clear: [f32; 4],
    /// Shaded: the byte offset of this frame's slot of the lighting buffer.
    pub lighting_offset: u32,
}

/// Which sampling a slice pipeline does; everything else (target, blend, TF path) is shared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SliceShader {
    /// Image-aligned planes through one 3D image.
    Volume3d,
    /// Object-aligned quads from a 2D-array stack, with intermediate slices (eq. 8).
    Stack,
    /// Object-aligned quads under 2^{2N} blocking: each mixes two tile images (eq. 8).
    Tiles,
    /// `Volume3d` with pre-integrated classification: each plane takes the segment behind it,
    /// to where the ray meets the next plane (the vertices' `back`); the LUT binding holds the
    /// 2D table.
    Volume3dPre,
    /// `Stack` with pre-integrated classification, the segment to the next slice behind.
    StackPre,
    /// Image-aligned slices through one 3D image, composited in the fragment shader: one
    /// instance (a `MarchRecord`) per block and depth slab, drawn as its box's back faces.
    Marched,
    /// Object-aligned slices (stored and intermediate, eq. 8) from a 2D-array stack,
    /// composited in the fragment shader like `Marched`.
    MarchedStack,
    /// `Marched` with pre-integrated classification: the LUT binding holds the 2D table.
    MarchedPre,
    /// `MarchedStack` with pre-integrated classification.
    MarchedStackPre,
    /// `Marched` leaping over clear cells (`LEAP`).
    MarchedLeap,
    /// `MarchedStack` leaping over clear cells.
    MarchedStackLeap,
}

impl SliceShader {
    /// What its vertex buffer holds.
    pub(super) fn vertex_kind(self) -> VertexKind {
        match self {
            _ if self.marched() => VertexKind::Records,
            SliceShader::Tiles => VertexKind::Tiles,
            // Only these pipelines read the back point (an unread attribute draws a warning).
            SliceShader::Volume3dPre | SliceShader::StackPre => VertexKind::SlicesWithBack,
            _ => VertexKind::Slices,
        }
    }

    /// Whether the vertex buffer holds `MarchRecord`s (instances) rather than triangles.
    pub fn marched(self) -> bool {
        matches!(
            self,
            SliceShader::Marched
                | SliceShader::MarchedStack
                | SliceShader::MarchedPre
                | SliceShader::MarchedStackPre
                | SliceShader::MarchedLeap
                | SliceShader::MarchedStackLeap
        )
    }
}

/// Vertices a marched block draws: the 12 triangles of its box.
pub const MARCH_BOX_VERTICES: u32 = 36;

/// One descriptor set per source image (each with the LUT), from a pool of their own, so that a
/// re-plan can replace them without touching the pipeline. A set made for images that are then
/// dropped is never bound again: the renderer makes new sets before its next frame.
pub struct SourceSets {
    /// Destroying the pool frees the sets.
    _pool: Owned<vk::DescriptorPool>,
    sets: Vec<vk::DescriptorSet>,
}

/// What one descriptor set points at: a block image and, when shaded, its gradient image (the
/// lighting uniform buffer is shared); for 2^{2N} tiles, the first and second layer's images.
pub struct SetSources<'a> {
    pub image: &'a GpuImage,
    pub gradient: Option<&'a GpuImage>,
    /// Layout B: the images of channels 1 to 3, in order (a channel hidden or absent takes any
    /// other image of the block: its LUT row shows nothing).
    pub channels: Option<[&'a GpuImage; 3]>,
}

/// Everything needed to draw slices into one target: render passes, framebuffer, sampler,
/// descriptor layout and the pipeline.
pub struct SlicePipeline {
    gpu: Arc<Gpu>,
    /// Clearing the target (a frame's first pass) and keeping it (later passes of a frame
    /// whose slices did not fit the vertex ring at once, the outlines).
    passes: TargetPasses,
    sampler: Owned<vk::Sampler>,
    set_layout: Owned<vk::DescriptorSetLayout>,
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
    shaded: bool,
    shader: SliceShader,
    /// Early termination: the depth mask is part of the slice passes.
    depth_mask: bool,
    channels: Channels,
}

const PUSH_STAGES: vk::ShaderStageFlags = vk::ShaderStageFlags::from_raw(
    vk::ShaderStageFlags::VERTEX.as_raw() | vk::ShaderStageFlags::FRAGMENT.as_raw(),
);

impl SlicePipeline {
    /// Builds the pipeline for `target` (colour attachment, left in TRANSFER_SRC layout) with the
    /// sampling of `shader`; descriptor sets come from `make_sets`.
    pub fn new(
        gpu: &Arc<Gpu>,
        target: &GpuImage,
        depth: Option<&GpuImage>,
        shader: SliceShader,
        shaded: bool,
        blend: SliceBlend,
        channels: Channels,
    ) -> Result<SlicePipeline, GpuError> {
        let [width, height, _] = target.desc().extent;
        let extent = vk::Extent2D { width, height };
        let mut views = vec![target.view];
        views.extend(depth.map(|d| d.view));
        let formats = (target.desc().format, depth.map(|d| d.desc().format));
        let passes = TargetPasses::new(gpu, formats, &views, extent)?;
        let sampler = sampler(gpu, vk::Filter::LINEAR)?;
        let image = vk::DescriptorType::COMBINED_IMAGE_SAMPLER;
        let mut list = vec![(bindings::VOLUME, image), (bindings::LUT, image)];
        if shaded || shader == SliceShader::Tiles {
            list.push((bindings::SECOND, image));
        }
        if shaded {
            list.push((
                bindings::LIGHTING,
                vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC,
            ));
        }
        if let Channels::Separate { .. } = channels {
            list.extend(bindings::CHANNELS.map(|b| (b, image)));
        }
        let set_layout = set_layout(gpu, &list)?;
        let push_bytes = std::mem::size_of::<SlicePushConstants>() as u32;
        let layout = pipeline_layout(gpu, &[set_layout.raw()], (PUSH_STAGES, push_bytes))?;
        let (vertex, fragment) = shader_code(shader, shaded, blend, channels)?;
        let (vertex_bindings, attributes) = vertex_layout(shader.vertex_kind());
        let pipeline = GraphicsPipelineDesc {
            vertex,
            fragment,
            layout: layout.raw(),
            render_pass: passes.clearing(),
            bindings: &vertex_bindings,
            attributes: &attributes,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
            // A marched box keeps only its back faces (wound counter-clockwise from outside,
            // which the y-down projection shows counter-clockwise on screen when they face the
            // eye).
            cull: match shader.marched() {
                true => vk::CullModeFlags::FRONT,
                false => vk::CullModeFlags::NONE,
            },
            blend: Some(blend.state()),
            // Slices test against the mask (LESS than 0.5 fails where it holds 0) and never
            // write it.
            depth: match depth {
                Some(_) => Depth::TestLess,
                None => Depth::Absent,
            },
            name: "slice pipeline",
        }
        .create(gpu)?;
        Ok(SlicePipeline {
            gpu: gpu.clone(),
            passes,
            sampler,
            set_layout,
            layout,
            pipeline,
            shaded,
            shader,
            depth_mask: depth.is_some(),
            channels,
        })
    }

    /// How the pipeline reads the channels drawn together.
    pub fn channels(&self) -> Channels {
        self.channels
    }

    /// The sampling the pipeline does.
    pub fn shader(&self) -> SliceShader {
        self.shader
    }

    /// The pass that keeps the target, its framebuffer and extent: what the outlines draw in.
    pub fn kept_target(&self) -> KeptTarget {
        self.passes.kept()
    }

    /// One descriptor set per source, each pointing at its image, `lut` and (shaded) its
    /// gradient image and `lighting` (images in SHADER_READ_ONLY layout when drawn; the
    /// lighting bound at each frame's slot by a dynamic offset of `lighting_slot` bytes).
    pub fn make_sets(
        &self,
        sources: &[SetSources],
        lut: &GpuImage,
        lighting: Option<(&GpuBuffer, u64)>,
    ) -> Result<SourceSets, GpuError> {
        let count = sources.len() as u32;
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                descriptor_count: 6 * count.max(1),
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC,
                descriptor_count: count.max(1),
            },
        ];
        let (pool, sets) = allocate_sets(&self.gpu, self.set_layout.raw(), count, &sizes)?;
        for (set, source) in sets.iter().zip(sources) {
            self.write_set(*set, source, lut, lighting)?;
        }
        Ok(SourceSets { _pool: pool, sets })
    }

    fn write_set(
        &self,
        set: vk::DescriptorSet,
        source: &SetSources,
        lut: &GpuImage,
        lighting: Option<(&GpuBuffer, u64)>,
    ) -> Result<(), GpuError> {
        // In binding order: VOLUME, LUT, then SECOND where there is one.
        let mut images: Vec<&GpuImage> = vec![source.image, lut];
        const _: () = assert!(bindings::VOLUME == 0 && bindings::LUT == 1 && bindings::SECOND == 2);
        let mut buffer_info = [vk::DescriptorBufferInfo::default()];
        if self.shader == SliceShader::Tiles {
            images.push(source.gradient.ok_or_else(|| {
                GpuError::Unsupported("a tile set needs its second image".into())
            })?);
        } else if self.shaded {
            let (Some(gradient), Some((lighting, slot))) = (source.gradient, lighting) else {
                return Err(GpuError::Unsupported(
                    "a shaded pipeline needs gradient images and the lighting buffer".into(),
                ));
            };
            images.push(gradient);
            buffer_info[0] = vk::DescriptorBufferInfo {
                buffer: lighting.raw,
                offset: 0,
                range: slot,
            };
        }
        let info = |image: &&GpuImage| {
            [vk::DescriptorImageInfo {
                sampler: self.sampler.raw(),
                image_view: image.view,
                image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            }]
        };
        let infos: Vec<[vk::DescriptorImageInfo; 1]> = images.iter().map(info).collect();
        let mut writes: Vec<vk::WriteDescriptorSet> = infos
            .iter()
            .enumerate()
            .map(|(i, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(i as u32)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(info)
            })
            .collect();
        if self.shaded {
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(bindings::LIGHTING)
                    .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC)
                    .buffer_info(&buffer_info),
            );
        }
        let channel_infos: Vec<[vk::DescriptorImageInfo; 1]> =
            match (self.channels, source.channels) {
                (Channels::Separate { .. }, Some(channels)) => channels.iter().map(info).collect(),
                (Channels::Separate { .. }, None) => {
                    return Err(GpuError::Unsupported(
                        "a pipeline of channels in images of their own needs each channel's image"
                            .into(),
                    ))
                }
                _ => Vec::new(),
            };
        writes.extend(
            channel_infos
                .iter()
                .zip(bindings::CHANNELS)
                .map(|(info, binding)| {
                    vk::WriteDescriptorSet::default()
                        .dst_set(set)
                        .dst_binding(binding)
                        .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                        .image_info(info)
                }),
        );
        // SAFETY: the set, sampler, views and buffer are alive, and the set is new: no
        // submission uses it yet.
        unsafe { self.gpu.raw.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    /// Records, in order, each (set, first vertex, vertex count) of `draws` from the pass's
    /// vertices into the pipeline's target, after clearing it (`first`) or onto what the
    /// previous pass left; with timing on, counts the samples that pass the depth test. The
    /// target ends in TRANSFER_SRC layout.
    pub fn record(&self, frame: &mut Frame, pass: &SlicePass, draws: &[(usize, u32, u32)]) {
        // The caller's colour, and (with early termination) a mask that rejects nothing.
        let clears = [
            vk::ClearValue {
                color: vk::ClearColorValue {
                    float32: pass.clear,
                },
            },
            vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            },
        ];
        let clears = match (pass.first, self.depth_mask) {
            (true, true) => &clears[..],
            (true, false) => &clears[..1],
            (false, _) => &[],
        };
        let (render_pass, framebuffer, extent) = self.passes.begin(pass.first);
        frame.begin_pass(PassBegin {
            render_pass,
            framebuffer,
            extent,
            pipeline: self.pipeline.raw(),
            clears,
            scissor: None,
        });
        let counted = frame.begin_sample_query();
        frame.push(
            self.layout.raw(),
            PUSH_STAGES,
            bytemuck::bytes_of(pass.push),
        );
        if !draws.is_empty() {
            frame.bind_vertices(pass.vertices.0, pass.vertices.1);
        }
        let offsets = [pass.lighting_offset];
        let offsets: &[u32] = if self.shaded { &offsets } else { &[] };
        for &(set, first, count) in draws {
            frame.bind_set(self.layout.raw(), pass.sets.sets[set], offsets);
            // A marched draw's `first` and `count` are in slice-vertex slots, a record's worth
            // each.
            let slots = MARCH_RECORD_SLOTS as u32;
            match self.shader.marched() {
                true => frame.draw((MARCH_BOX_VERTICES, count / slots), (0, first / slots)),
                false => frame.draw((count, 1), (first, 0)),
            }
        }
        if counted {
            frame.end_sample_query();
        }
        frame.end_pass();
    }
}
