//! The block-outline pipeline: lines drawn onto the target after the slices, in a pass that
//! keeps the target, coloured by level; its recording.

use super::commands::{Frame, PassBegin};
use super::device::Gpu;
use super::error::GpuError;
use super::graphics::{over, pipeline_layout, Depth, GraphicsPipelineDesc};
use super::memory::GpuBuffer;
use super::owned::Owned;
use super::render_pass::KeptTarget;
use super::shader::{spirv, Shader};
use crate::draw::OutlineVertex;
use ash::vk;
use std::sync::Arc;

/// Lines drawn onto the target after the slices (block outlines).
pub struct OutlinePipeline {
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
}

impl OutlinePipeline {
    /// For passes compatible with `kept` (the slice pipeline's keep-the-target pass).
    pub fn new(gpu: &Arc<Gpu>, kept: KeptTarget) -> Result<OutlinePipeline, GpuError> {
        let layout = pipeline_layout(gpu, &[], (vk::ShaderStageFlags::VERTEX, 64))?;
        let (bindings, attributes) = vertex_layout();
        let pipeline = GraphicsPipelineDesc {
            vertex: Shader::new(spirv::OUTLINE_VERT, "outline.vert"),
            fragment: Shader::new(spirv::OUTLINE_FRAG, "outline.frag"),
            layout: layout.raw(),
            render_pass: kept.render_pass,
            bindings: &bindings,
            attributes: &attributes,
            topology: vk::PrimitiveTopology::LINE_LIST,
            cull: vk::CullModeFlags::NONE,
            blend: Some(over()),
            depth: match kept.depth {
                true => Depth::Ignored,
                false => Depth::Absent,
            },
            name: "outline pipeline",
        }
        .create(gpu)?;
        Ok(OutlinePipeline { layout, pipeline })
    }

    /// Draws `count` line vertices from `vertices` onto the target of `into` (kept, blended
    /// over).
    pub fn record(
        &self,
        frame: &mut Frame,
        into: KeptTarget,
        (vertices, count): (&GpuBuffer, u32),
        view_proj: &[[f32; 4]; 4],
    ) {
        frame.begin_pass(PassBegin {
            render_pass: into.render_pass,
            framebuffer: into.framebuffer,
            extent: into.extent,
            pipeline: self.pipeline.raw(),
            clears: &[],
            scissor: None,
        });
        frame.push(
            self.layout.raw(),
            vk::ShaderStageFlags::VERTEX,
            bytemuck::cast_slice(view_proj),
        );
        if count > 0 {
            frame.bind_vertices(vertices, 0);
            frame.draw((count, 1), (0, 0));
        }
        frame.end_pass();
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
