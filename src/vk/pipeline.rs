//! Shader modules from build.rs's SPIR-V, the descriptor layout, render pass, framebuffer and the
//! slice pipeline with its blend state.

use super::device::Gpu;
use super::memory::{GpuBuffer, GpuImage};
use super::GpuError;
use ash::vk;
use std::sync::Arc;

use super::bindings;
use super::blend::SliceBlend;
use super::spirv;
use super::vertices::vertex_layout;
use crate::draw::SlicePushConstants;

pub use crate::config::Order;

/// The single-subpass render pass of the slice target: clearing it (`load` false: the previous
/// contents are discarded) or keeping what earlier passes of the frame drew (`load` true). Both
/// leave it in TRANSFER_SRC layout for the readback. With early termination the pass also has
/// the depth mask (cleared to 1, or kept).
pub(super) fn make_render_pass(
    gpu: &Gpu,
    format: vk::Format,
    depth: Option<vk::Format>,
    load: bool,
) -> Result<vk::RenderPass, GpuError> {
    let (load_op, initial, depth_initial) = if load {
        (
            vk::AttachmentLoadOp::LOAD,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        )
    } else {
        (
            vk::AttachmentLoadOp::CLEAR,
            vk::ImageLayout::UNDEFINED,
            vk::ImageLayout::UNDEFINED,
        )
    };
    let mut attachments = vec![vk::AttachmentDescription::default()
        .format(format)
        .samples(vk::SampleCountFlags::TYPE_1)
        .load_op(load_op)
        .store_op(vk::AttachmentStoreOp::STORE)
        .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
        .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
        .initial_layout(initial)
        .final_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)];
    if let Some(depth) = depth {
        attachments.push(
            vk::AttachmentDescription::default()
                .format(depth)
                .samples(vk::SampleCountFlags::TYPE_1)
                .load_op(load_op)
                .store_op(vk::AttachmentStoreOp::STORE)
                .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
                .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
                .initial_layout(depth_initial)
                .final_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL),
        );
    }
    let colour_ref = [vk::AttachmentReference {
        attachment: 0,
        layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
    }];
    let depth_ref = vk::AttachmentReference {
        attachment: 1,
        layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
    };
    let mut subpass = vk::SubpassDescription::default()
        .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
        .color_attachments(&colour_ref);
    if depth.is_some() {
        subpass = subpass.depth_stencil_attachment(&depth_ref);
    }
    let subpasses = [subpass];
    let dependencies = slice_pass_dependencies();
    let pass_info = vk::RenderPassCreateInfo::default()
        .attachments(&attachments)
        .subpasses(&subpasses)
        .dependencies(&dependencies);
    // SAFETY: `pass_info` borrows locals that outlive the call.
    unsafe { gpu.raw.create_render_pass(&pass_info, None) }
        .map_err(GpuError::vk("vkCreateRenderPass"))
}

/// What orders a slice pass against what came before and what comes after it.
fn slice_pass_dependencies() -> [vk::SubpassDependency; 2] {
    let fragment_tests =
        vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS;
    [
        // The previous frame's readback copy, the previous pass's blending or the mark pass's
        // depth writes must finish before this pass clears, blends or tests.
        vk::SubpassDependency {
            src_subpass: vk::SUBPASS_EXTERNAL,
            dst_subpass: 0,
            src_stage_mask: vk::PipelineStageFlags::TRANSFER
                | vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT
                | vk::PipelineStageFlags::FRAGMENT_SHADER
                | fragment_tests,
            dst_stage_mask: vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | fragment_tests,
            src_access_mask: vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::COLOR_ATTACHMENT_WRITE
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dst_access_mask: vk::AccessFlags::COLOR_ATTACHMENT_WRITE
                | vk::AccessFlags::COLOR_ATTACHMENT_READ
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dependency_flags: vk::DependencyFlags::empty(),
        },
        // Blending must finish before the readback copy, the next pass or the mark pass.
        vk::SubpassDependency {
            src_subpass: 0,
            dst_subpass: vk::SUBPASS_EXTERNAL,
            src_stage_mask: vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | fragment_tests,
            dst_stage_mask: vk::PipelineStageFlags::TRANSFER
                | vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT
                | vk::PipelineStageFlags::FRAGMENT_SHADER
                | fragment_tests,
            src_access_mask: vk::AccessFlags::COLOR_ATTACHMENT_WRITE
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dst_access_mask: vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::COLOR_ATTACHMENT_READ
                | vk::AccessFlags::COLOR_ATTACHMENT_WRITE
                | vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            dependency_flags: vk::DependencyFlags::empty(),
        },
    ]
}

pub(crate) fn shader_module(
    gpu: &Gpu,
    bytes: &[u8],
    name: &str,
) -> Result<vk::ShaderModule, GpuError> {
    let words = ash::util::read_spv(&mut std::io::Cursor::new(bytes))
        .map_err(|e| GpuError::Unsupported(format!("shader {name} is not SPIR-V: {e}")))?;
    let info = vk::ShaderModuleCreateInfo::default().code(&words);
    // SAFETY: `words` is valid SPIR-V from build.rs and outlives the call.
    let module = unsafe { gpu.raw.create_shader_module(&info, None) }
        .map_err(GpuError::vk("vkCreateShaderModule"))?;
    gpu.name_object(module, name);
    Ok(module)
}

/// SPIR-V and its name.
type Shader = (&'static [u8], &'static str);

/// The vertex and fragment shaders of a variant.
fn shader_code(
    shader: SliceShader,
    shaded: bool,
    blend: SliceBlend,
) -> Result<(Shader, Shader), GpuError> {
    let vert = match shader {
        SliceShader::Tiles => (spirv::TILE_VERT, "tile.vert"),
        _ if shader.marched() => (spirv::MARCH_VERT, "march.vert"),
        SliceShader::Volume3dPre | SliceShader::StackPre => {
            (spirv::SLICE_PRE_VERT, "slice_pre.vert")
        }
        _ => (spirv::SLICE_VERT, "slice.vert"),
    };
    if blend == SliceBlend::Max {
        let frag = match (shader, shaded) {
            (SliceShader::Volume3d, false) => (spirv::SLICE_PROJECT_FRAG, "slice_project.frag"),
            (SliceShader::Stack, false) => (spirv::STACK_PROJECT_FRAG, "stack_project.frag"),
            (SliceShader::Marched, false) => (spirv::MARCH_PROJECT_FRAG, "march_project.frag"),
            (SliceShader::MarchedStack, false) => {
                (spirv::MARCH_STACK_PROJECT_FRAG, "march_stack_project.frag")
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
        (SliceShader::Volume3d, false) => (spirv::SLICE_FRAG, "slice.frag"),
        (SliceShader::Volume3d, true) => (spirv::SLICE_SHADED_FRAG, "slice_shaded.frag"),
        (SliceShader::Stack, false) => (spirv::STACK_FRAG, "stack.frag"),
        (SliceShader::Stack, true) => (spirv::STACK_SHADED_FRAG, "stack_shaded.frag"),
        (SliceShader::Volume3dPre, false) => (spirv::SLICE_PRE_FRAG, "slice_pre.frag"),
        (SliceShader::Volume3dPre, true) => (spirv::SLICE_PRE_SHADED_FRAG, "slice_pre_shaded.frag"),
        (SliceShader::StackPre, false) => (spirv::STACK_PRE_FRAG, "stack_pre.frag"),
        (SliceShader::StackPre, true) => (spirv::STACK_PRE_SHADED_FRAG, "stack_pre_shaded.frag"),
        (SliceShader::Tiles, false) => (spirv::TILE_FRAG, "tile.frag"),
        (SliceShader::Marched, false) => (spirv::MARCH_FRAG, "march.frag"),
        (SliceShader::Marched, true) => (spirv::MARCH_SHADED_FRAG, "march_shaded.frag"),
        (SliceShader::MarchedStack, false) => (spirv::MARCH_STACK_FRAG, "march_stack.frag"),
        (SliceShader::MarchedStack, true) => {
            (spirv::MARCH_STACK_SHADED_FRAG, "march_stack_shaded.frag")
        }
        (SliceShader::MarchedPre, false) => (spirv::MARCH_PRE_FRAG, "march_pre.frag"),
        (SliceShader::MarchedPre, true) => (spirv::MARCH_PRE_SHADED_FRAG, "march_pre_shaded.frag"),
        (SliceShader::MarchedStackPre, false) => {
            (spirv::MARCH_STACK_PRE_FRAG, "march_stack_pre.frag")
        }
        (SliceShader::MarchedStackPre, true) => (
            spirv::MARCH_STACK_PRE_SHADED_FRAG,
            "march_stack_pre_shaded.frag",
        ),
        (SliceShader::MarchedLeap, false) => (spirv::MARCH_LEAP_FRAG, "march_leap.frag"),
        (SliceShader::MarchedLeap, true) => {
            (spirv::MARCH_LEAP_SHADED_FRAG, "march_leap_shaded.frag")
        }
        (SliceShader::MarchedStackLeap, false) => {
            (spirv::MARCH_STACK_LEAP_FRAG, "march_stack_leap.frag")
        }
        (SliceShader::MarchedStackLeap, true) => (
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

/// What a slice render pass draws with.
pub struct SlicePass<'a> {
    pub pipeline: &'a SlicePipeline,
    pub sets: &'a SourceSets,
    pub vertices: &'a GpuBuffer,
    pub push: &'a SlicePushConstants,
    /// The frame's first pass clears the target to `clear`; later ones keep what it holds.
    pub first: bool,
    pub clear: [f32; 4],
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
/// re-plan can replace them without touching the pipeline.
pub struct SourceSets {
    gpu: Arc<Gpu>,
    pool: vk::DescriptorPool,
    pub(crate) sets: Vec<vk::DescriptorSet>,
    /// Every image the sets name: they live at least as long as the sets.
    _images: Vec<Arc<GpuImage>>,
}

impl Drop for SourceSets {
    fn drop(&mut self) {
        // SAFETY: no pending submission uses the sets (frames are waited for); destroying the
        // pool frees them.
        unsafe { self.gpu.raw.destroy_descriptor_pool(self.pool, None) };
    }
}

/// Everything needed to draw slices into one target: render pass, framebuffer, sampler,
/// descriptor layout and the pipeline.
pub struct SlicePipeline {
    gpu: Arc<Gpu>,
    /// Clears the target: the first pass of a frame.
    pub(crate) render_pass: vk::RenderPass,
    /// Keeps the target: later passes of a frame whose slices did not fit one vertex buffer.
    /// Compatible with `render_pass`, so the framebuffer and pipeline serve both.
    pub(crate) render_pass_load: vk::RenderPass,
    pub(crate) framebuffer: vk::Framebuffer,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    pub(crate) layout: vk::PipelineLayout,
    pub(crate) pipeline: vk::Pipeline,
    pub(crate) extent: vk::Extent2D,
    pub(crate) blend: SliceBlend,
    shaded: bool,
    shader: SliceShader,
    /// Early termination: the depth mask is part of the slice passes.
    pub(crate) depth_mask: bool,
}

/// What one descriptor set points at: a block image and, when shaded, its gradient image (the
/// lighting uniform buffer is shared); for 2^{2N} tiles, the first and second layer's images.
pub struct SetSources<'a> {
    pub image: &'a Arc<GpuImage>,
    pub gradient: Option<&'a Arc<GpuImage>>,
}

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
    ) -> Result<SlicePipeline, GpuError> {
        // Objects are filled in as they are made, so that Drop frees exactly what exists if a
        // later step fails.
        let [width, height, _] = target.desc().extent;
        let mut this = SlicePipeline {
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            render_pass_load: vk::RenderPass::null(),
            framebuffer: vk::Framebuffer::null(),
            sampler: vk::Sampler::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            extent: vk::Extent2D { width, height },
            blend,
            shaded,
            shader,
            depth_mask: depth.is_some(),
        };
        this.create_passes(target, depth)?;
        this.create_layouts()?;
        let (vert, frag) = shader_code(shader, shaded, blend)?;
        let vert = shader_module(gpu, vert.0, vert.1)?;
        let frag = match shader_module(gpu, frag.0, frag.1) {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: `vert` is unused.
                unsafe { gpu.raw.destroy_shader_module(vert, None) };
                return Err(e);
            }
        };
        let result = this.create_pipeline(vert, frag);
        // SAFETY: modules are no longer needed once the pipeline exists (or failed).
        unsafe { gpu.raw.destroy_shader_module(vert, None) };
        // SAFETY: as above.
        unsafe { gpu.raw.destroy_shader_module(frag, None) };
        this.pipeline = result?;
        gpu.name_object(this.pipeline, "slice pipeline");
        Ok(this)
    }

    /// The two render passes (clearing and keeping the target) and the framebuffer over the
    /// target and (early termination) the depth mask.
    fn create_passes(
        &mut self,
        target: &GpuImage,
        depth: Option<&GpuImage>,
    ) -> Result<(), GpuError> {
        let gpu = &self.gpu;
        let depth_format = depth.map(|d| d.desc().format);
        self.render_pass = make_render_pass(gpu, target.desc().format, depth_format, false)?;
        self.render_pass_load = make_render_pass(gpu, target.desc().format, depth_format, true)?;
        let mut views = vec![target.view];
        views.extend(depth.map(|d| d.view));
        let fb_info = vk::FramebufferCreateInfo::default()
            .render_pass(self.render_pass)
            .attachments(&views)
            .width(self.extent.width)
            .height(self.extent.height)
            .layers(1);
        // SAFETY: the render pass and the target's view are alive.
        self.framebuffer = unsafe { gpu.raw.create_framebuffer(&fb_info, None) }
            .map_err(GpuError::vk("vkCreateFramebuffer"))?;
        Ok(())
    }

    /// The linear clamp-to-edge sampler, the set layout of the bindings this variant uses, and
    /// the pipeline layout with the push constants.
    fn create_layouts(&mut self) -> Result<(), GpuError> {
        let raw = &self.gpu.raw;
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .max_lod(0.0);
        // SAFETY: the device is alive.
        self.sampler = unsafe { raw.create_sampler(&sampler_info, None) }
            .map_err(GpuError::vk("vkCreateSampler"))?;
        let binding = |binding: u32, ty: vk::DescriptorType| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)
        };
        let image = vk::DescriptorType::COMBINED_IMAGE_SAMPLER;
        let mut bindings = vec![
            binding(bindings::VOLUME, image),
            binding(bindings::LUT, image),
        ];
        if self.shaded || self.shader == SliceShader::Tiles {
            bindings.push(binding(bindings::SECOND, image));
        }
        if self.shaded {
            bindings.push(binding(
                bindings::LIGHTING,
                vk::DescriptorType::UNIFORM_BUFFER,
            ));
        }
        let set_layout_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: `bindings` outlives the call.
        self.set_layout = unsafe { raw.create_descriptor_set_layout(&set_layout_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorSetLayout"))?;
        let set_layouts = [self.set_layout];
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
            offset: 0,
            size: std::mem::size_of::<SlicePushConstants>() as u32,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&set_layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: the set layout is alive.
        self.layout = unsafe { raw.create_pipeline_layout(&layout_info, None) }
            .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
        Ok(())
    }

    /// One descriptor set per source, each pointing at its image, `lut` and (shaded) its
    /// gradient image and `lighting` (images in SHADER_READ_ONLY layout when drawn).
    pub fn make_sets(
        &self,
        sources: &[SetSources],
        lut: &Arc<GpuImage>,
        lighting: Option<&GpuBuffer>,
    ) -> Result<SourceSets, GpuError> {
        let raw = &self.gpu.raw;
        let count = sources.len().max(1) as u32;
        let pool_sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                descriptor_count: 3 * count,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER,
                descriptor_count: count,
            },
        ];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(count)
            .pool_sizes(&pool_sizes);
        // SAFETY: the device is alive; `pool_info` borrows locals.
        let pool = unsafe { raw.create_descriptor_pool(&pool_info, None) }
            .map_err(GpuError::vk("vkCreateDescriptorPool"))?;
        let mut images = vec![lut.clone()];
        for s in sources {
            images.push(s.image.clone());
            images.extend(s.gradient.cloned());
        }
        let mut out = SourceSets {
            gpu: self.gpu.clone(),
            pool,
            sets: Vec::new(),
            _images: images,
        };
        if sources.is_empty() {
            return Ok(out);
        }
        let layouts = vec![self.set_layout; sources.len()];
        let alloc_info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool)
            .set_layouts(&layouts);
        // SAFETY: the pool has room for exactly these sets of this layout.
        out.sets = unsafe { raw.allocate_descriptor_sets(&alloc_info) }
            .map_err(GpuError::vk("vkAllocateDescriptorSets"))?;
        for (set, source) in out.sets.iter().zip(sources) {
            self.write_set(*set, source, lut, lighting)?;
        }
        Ok(out)
    }

    fn write_set(
        &self,
        set: vk::DescriptorSet,
        source: &SetSources,
        lut: &Arc<GpuImage>,
        lighting: Option<&GpuBuffer>,
    ) -> Result<(), GpuError> {
        // In binding order: VOLUME, LUT, then SECOND where there is one.
        let mut images: Vec<&GpuImage> = vec![source.image, lut];
        const _: () = assert!(bindings::VOLUME == 0 && bindings::LUT == 1 && bindings::SECOND == 2);
        let buffer_info;
        if self.shader == SliceShader::Tiles {
            images.push(source.gradient.ok_or_else(|| {
                GpuError::Unsupported("a tile set needs its second image".into())
            })?);
            buffer_info = [vk::DescriptorBufferInfo::default()];
        } else if self.shaded {
            let (Some(gradient), Some(lighting)) = (source.gradient, lighting) else {
                return Err(GpuError::Unsupported(
                    "a shaded pipeline needs gradient images and the lighting buffer".into(),
                ));
            };
            images.push(gradient);
            buffer_info = [vk::DescriptorBufferInfo {
                buffer: lighting.raw,
                offset: 0,
                range: vk::WHOLE_SIZE,
            }];
        } else {
            buffer_info = [vk::DescriptorBufferInfo::default()];
        }
        let infos: Vec<[vk::DescriptorImageInfo; 1]> = images
            .iter()
            .map(|image| {
                [vk::DescriptorImageInfo {
                    sampler: self.sampler,
                    image_view: image.view,
                    image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                }]
            })
            .collect();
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
                    .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                    .buffer_info(&buffer_info),
            );
        }
        // SAFETY: the set, sampler, views and buffer are alive and no pending submission uses
        // the set (callers update it only between waited-for frames).
        unsafe { self.gpu.raw.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    fn create_pipeline(
        &self,
        vert: vk::ShaderModule,
        frag: vk::ShaderModule,
    ) -> Result<vk::Pipeline, GpuError> {
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vert)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(frag)
                .name(c"main"),
        ];
        let marched = self.shader.marched();
        let (bindings, attributes) = vertex_layout(self.shader);
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport_state = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        // A marched box keeps only its back faces (wound counter-clockwise from outside, which
        // the y-down projection shows counter-clockwise on screen when they face the eye).
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(if marched {
                vk::CullModeFlags::FRONT
            } else {
                vk::CullModeFlags::NONE
            })
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let attachments = [self.blend.state()];
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&attachments);
        let dynamic = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
        // Slices test against the mask (LESS than 0.5 fails where it holds 0) and never write it.
        let depth_state = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(true)
            .depth_write_enable(false)
            .depth_compare_op(vk::CompareOp::LESS);
        let mut info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport_state)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic_state)
            .layout(self.layout)
            .render_pass(self.render_pass)
            .subpass(0);
        if self.depth_mask {
            info = info.depth_stencil_state(&depth_state);
        }
        // SAFETY: every state struct borrows locals that outlive the call; layout and render pass are alive.
        let pipelines = unsafe {
            self.gpu
                .raw
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, result)| GpuError::Vulkan {
            call: "vkCreateGraphicsPipelines",
            result,
        })?;
        Ok(pipelines[0])
    }

    pub(crate) fn shader(&self) -> SliceShader {
        self.shader
    }

    pub(crate) fn push_bytes(push: &SlicePushConstants) -> &[u8] {
        bytemuck::bytes_of(push)
    }
}

impl Drop for SlicePipeline {
    fn drop(&mut self) {
        let raw = &self.gpu.raw;
        // Each object below was made from this device, is destroyed once, and no pending
        // submission uses it (the renderer waits for its frames). Null handles are ignored.
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline(self.pipeline, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline_layout(self.layout, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_descriptor_set_layout(self.set_layout, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_sampler(self.sampler, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_framebuffer(self.framebuffer, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass_load, None) };
    }
}
