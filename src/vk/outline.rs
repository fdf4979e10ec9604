//! The block-outline pipeline: lines drawn onto the slice target after the slices, in the
//! slice pipeline's keep-the-target render pass, coloured by level.

use super::blend::SliceBlend;
use super::device::Gpu;
use super::pipeline::{shader_module, Order, SlicePipeline};
use super::spirv;
use super::GpuError;
use crate::draw::OutlineVertex;
use ash::vk;
use std::sync::Arc;

/// Lines drawn onto the slice target after the slices (block outlines), in the slice
/// pipeline's keep-the-target render pass.
pub struct OutlinePipeline {
    gpu: Arc<Gpu>,
    layout: vk::PipelineLayout,
    pub(crate) pipeline: vk::Pipeline,
}

impl OutlinePipeline {
    pub fn new(gpu: &Arc<Gpu>, slices: &SlicePipeline) -> Result<OutlinePipeline, GpuError> {
        let raw = &gpu.raw;
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX,
            offset: 0,
            size: 64,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&ranges);
        // SAFETY: the device is alive.
        let layout = unsafe { raw.create_pipeline_layout(&layout_info, None) }
            .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
        let mut this = OutlinePipeline {
            gpu: gpu.clone(),
            layout,
            pipeline: vk::Pipeline::null(),
        };
        let vert = shader_module(gpu, spirv::OUTLINE_VERT, "outline.vert")?;
        let frag = match shader_module(gpu, spirv::OUTLINE_FRAG, "outline.frag") {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: `vert` is unused.
                unsafe { raw.destroy_shader_module(vert, None) };
                return Err(e);
            }
        };
        let result = create_pipeline(gpu, slices, layout, vert, frag);
        // SAFETY: the modules are not needed once the pipeline exists (or failed).
        unsafe { raw.destroy_shader_module(vert, None) };
        // SAFETY: as above.
        unsafe { raw.destroy_shader_module(frag, None) };
        this.pipeline = result?;
        Ok(this)
    }

    pub(crate) fn layout(&self) -> vk::PipelineLayout {
        self.layout
    }
}

/// One buffer of `OutlineVertex`: position (location 0) and colour (location 1).
fn vertex_layout() -> (
    [vk::VertexInputBindingDescription; 1],
    [vk::VertexInputAttributeDescription; 2],
) {
    let bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: std::mem::size_of::<OutlineVertex>() as u32,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let attributes = [
        vk::VertexInputAttributeDescription {
            location: 0,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: std::mem::offset_of!(OutlineVertex, position) as u32,
        },
        vk::VertexInputAttributeDescription {
            location: 1,
            binding: 0,
            format: vk::Format::R32G32B32A32_SFLOAT,
            offset: std::mem::offset_of!(OutlineVertex, colour) as u32,
        },
    ];
    (bindings, attributes)
}

/// The line pipeline over the slice pipeline's keep-the-target pass, blending "over".
fn create_pipeline(
    gpu: &Gpu,
    slices: &SlicePipeline,
    layout: vk::PipelineLayout,
    vert: vk::ShaderModule,
    frag: vk::ShaderModule,
) -> Result<vk::Pipeline, GpuError> {
    let (bindings, attributes) = vertex_layout();
    let overlay = Overlay {
        modules: (vert, frag),
        layout,
        render_pass: slices.render_pass_load,
        bindings: &bindings,
        attributes: &attributes,
        topology: vk::PrimitiveTopology::LINE_LIST,
        depth_attachment: slices.depth_mask,
    };
    overlay_pipeline(gpu, &overlay)
}

/// A pipeline that draws over a finished frame: its shaders and layout, the render pass it
/// keeps the target in, its vertices, and whether that pass has the early-termination mask.
pub(super) struct Overlay<'a> {
    pub modules: (vk::ShaderModule, vk::ShaderModule),
    pub layout: vk::PipelineLayout,
    pub render_pass: vk::RenderPass,
    pub bindings: &'a [vk::VertexInputBindingDescription],
    pub attributes: &'a [vk::VertexInputAttributeDescription],
    pub topology: vk::PrimitiveTopology,
    pub depth_attachment: bool,
}

/// The block outlines' and the controls' pipeline: premultiplied "over" blending, no depth
/// test, dynamic viewport and scissor.
pub(super) fn overlay_pipeline(gpu: &Gpu, overlay: &Overlay) -> Result<vk::Pipeline, GpuError> {
    let (vert, frag) = overlay.modules;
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
    let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
        .vertex_binding_descriptions(overlay.bindings)
        .vertex_attribute_descriptions(overlay.attributes);
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default().topology(overlay.topology);
    let viewport_state = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let attachments = [SliceBlend::Composite(Order::BackToFront).state()];
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&attachments);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default();
    let dynamic = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
    let mut info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport_state)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic_state)
        .layout(overlay.layout)
        .render_pass(overlay.render_pass)
        .subpass(0);
    if overlay.depth_attachment {
        info = info.depth_stencil_state(&depth);
    }
    // SAFETY: every state struct borrows locals; the layout and render pass are alive.
    let result = unsafe {
        gpu.raw
            .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
    };
    result
        .map(|p| p[0])
        .map_err(|(_, result)| GpuError::Vulkan {
            call: "vkCreateGraphicsPipelines",
            result,
        })
}

impl Drop for OutlinePipeline {
    fn drop(&mut self) {
        // SAFETY: made from this device, destroyed once, no pending submission uses it.
        unsafe { self.gpu.raw.destroy_pipeline(self.pipeline, None) };
        // SAFETY: as above.
        unsafe { self.gpu.raw.destroy_pipeline_layout(self.layout, None) };
    }
}
