//! Every graphics pipeline from one description (`GraphicsPipelineDesc`): its two shaders, its
//! vertex input, how it rasterises, blends and tests depth; and the pipeline layouts. Viewport
//! and scissor are always dynamic.

use super::device::Gpu;
use super::error::GpuError;
use super::owned::Owned;
use super::shader::Shader;
use ash::vk;
use std::sync::Arc;

/// How a pipeline meets the depth attachment of its pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Depth {
    /// The pass has no depth attachment.
    Absent,
    /// The pass has one, and this pipeline neither tests nor writes it.
    Ignored,
    /// Fragments pass where the mask holds more than their depth (LESS), without writing it.
    TestLess,
    /// Every fragment writes its depth (ALWAYS): the early-termination mark.
    WriteAlways,
}

/// One graphics pipeline.
pub(super) struct GraphicsPipelineDesc<'a> {
    pub vertex: Shader,
    pub fragment: Shader,
    pub layout: vk::PipelineLayout,
    pub render_pass: vk::RenderPass,
    pub bindings: &'a [vk::VertexInputBindingDescription],
    pub attributes: &'a [vk::VertexInputAttributeDescription],
    pub topology: vk::PrimitiveTopology,
    pub cull: vk::CullModeFlags,
    /// The colour attachment's blend state; `None` for a pass without one.
    pub blend: Option<vk::PipelineColorBlendAttachmentState>,
    pub depth: Depth,
    /// For validation messages and debuggers.
    pub name: &'a str,
}

impl GraphicsPipelineDesc<'_> {
    pub(super) fn create(&self, gpu: &Arc<Gpu>) -> Result<Owned<vk::Pipeline>, GpuError> {
        let vertex = self.vertex.module(gpu)?;
        let fragment = self.fragment.module(gpu)?;
        // Specialisation constant 0 of the fragment shader, an int, where it has one.
        let value = self.fragment.constant.unwrap_or(0).to_ne_bytes();
        let entries = [vk::SpecializationMapEntry {
            constant_id: 0,
            offset: 0,
            size: value.len(),
        }];
        let specialisation = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(&value);
        let mut fragment_stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(fragment.raw())
            .name(c"main");
        if self.fragment.constant.is_some() {
            fragment_stage = fragment_stage.specialization_info(&specialisation);
        }
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vertex.raw())
                .name(c"main"),
            fragment_stage,
        ];
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(self.bindings)
            .vertex_attribute_descriptions(self.attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default().topology(self.topology);
        let viewport_state = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(self.cull)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let attachments: Vec<_> = self.blend.into_iter().collect();
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&attachments);
        let dynamic = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
        let depth_state = match self.depth {
            Depth::Absent | Depth::Ignored => vk::PipelineDepthStencilStateCreateInfo::default(),
            Depth::TestLess => vk::PipelineDepthStencilStateCreateInfo::default()
                .depth_test_enable(true)
                .depth_write_enable(false)
                .depth_compare_op(vk::CompareOp::LESS),
            Depth::WriteAlways => vk::PipelineDepthStencilStateCreateInfo::default()
                .depth_test_enable(true)
                .depth_write_enable(true)
                .depth_compare_op(vk::CompareOp::ALWAYS),
        };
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
        if self.depth != Depth::Absent {
            info = info.depth_stencil_state(&depth_state);
        }
        // SAFETY: every state struct borrows locals that outlive the call; the layout, render
        // pass and shader modules are alive.
        let made = unsafe {
            gpu.raw
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
        };
        let pipeline = made.map_err(|(_, result)| GpuError::Vulkan {
            call: "vkCreateGraphicsPipelines",
            result,
        })?[0];
        gpu.name_object(pipeline, self.name);
        Ok(Owned::new(gpu, pipeline))
    }
}

/// A pipeline layout over `sets` with one push-constant range of `push_bytes` bytes seen by
/// `stages`.
pub(super) fn pipeline_layout(
    gpu: &Arc<Gpu>,
    sets: &[vk::DescriptorSetLayout],
    (stages, push_bytes): (vk::ShaderStageFlags, u32),
) -> Result<Owned<vk::PipelineLayout>, GpuError> {
    let ranges = [vk::PushConstantRange {
        stage_flags: stages,
        offset: 0,
        size: push_bytes,
    }];
    let info = vk::PipelineLayoutCreateInfo::default()
        .set_layouts(sets)
        .push_constant_ranges(&ranges);
    // SAFETY: the set layouts are alive; `info` borrows locals.
    let layout = unsafe { gpu.raw.create_pipeline_layout(&info, None) }
        .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
    Ok(Owned::new(gpu, layout))
}

/// The blend state of premultiplied "over": what the outlines and the controls draw with.
pub(super) fn over() -> vk::PipelineColorBlendAttachmentState {
    blend_state(
        vk::BlendFactor::ONE,
        vk::BlendFactor::ONE_MINUS_SRC_ALPHA,
        vk::BlendOp::ADD,
    )
}

/// Blending with the same factors and operation for colour and alpha, all channels written.
pub(super) fn blend_state(
    src: vk::BlendFactor,
    dst: vk::BlendFactor,
    op: vk::BlendOp,
) -> vk::PipelineColorBlendAttachmentState {
    vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(true)
        .src_color_blend_factor(src)
        .dst_color_blend_factor(dst)
        .color_blend_op(op)
        .src_alpha_blend_factor(src)
        .dst_alpha_blend_factor(dst)
        .alpha_blend_op(op)
        .color_write_mask(vk::ColorComponentFlags::RGBA)
}

/// Writing the fragment's colour in place of the attachment's (the max/min resolve).
pub(super) fn replace() -> vk::PipelineColorBlendAttachmentState {
    vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(false)
        .color_write_mask(vk::ColorComponentFlags::RGBA)
}
