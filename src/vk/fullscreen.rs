//! The pipeline of a pass that draws one triangle over the whole target (`fullscreen.vert`) with
//! a fragment shader of its own: the early-termination mark (depth only) and the max/min
//! resolve (one colour attachment, written without blending).

use super::device::Gpu;
use super::pipeline::shader_module;
use super::spirv;
use super::GpuError;
use ash::vk;

/// What a fullscreen pass writes.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Writes {
    /// Depth 0 wherever the fragment shader keeps the fragment (no colour attachment).
    Depth,
    /// The fragment shader's colour into the one colour attachment, replacing it.
    Colour,
}

/// Makes the pipeline of `frag` (SPIR-V and name) over `fullscreen.vert` for `render_pass`.
pub(super) fn fullscreen_pipeline(
    gpu: &Gpu,
    frag: (&[u8], &str),
    layout: vk::PipelineLayout,
    render_pass: vk::RenderPass,
    writes: Writes,
) -> Result<vk::Pipeline, GpuError> {
    let raw = &gpu.raw;
    let vert = shader_module(gpu, spirv::FULLSCREEN_VERT, "fullscreen.vert")?;
    let frag = match shader_module(gpu, frag.0, frag.1) {
        Ok(m) => m,
        Err(e) => {
            // SAFETY: `vert` is unused.
            unsafe { raw.destroy_shader_module(vert, None) };
            return Err(e);
        }
    };
    let result = create(gpu, (vert, frag), layout, render_pass, writes);
    // SAFETY: the modules are not needed once the pipeline exists (or failed).
    unsafe { raw.destroy_shader_module(vert, None) };
    // SAFETY: as above.
    unsafe { raw.destroy_shader_module(frag, None) };
    result
}

fn create(
    gpu: &Gpu,
    (vert, frag): (vk::ShaderModule, vk::ShaderModule),
    layout: vk::PipelineLayout,
    render_pass: vk::RenderPass,
    writes: Writes,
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
    let vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport_state = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(true)
        .depth_compare_op(vk::CompareOp::ALWAYS);
    let replace = [vk::PipelineColorBlendAttachmentState::default()
        .blend_enable(false)
        .color_write_mask(vk::ColorComponentFlags::RGBA)];
    let blend = match writes {
        Writes::Depth => vk::PipelineColorBlendStateCreateInfo::default(),
        Writes::Colour => vk::PipelineColorBlendStateCreateInfo::default().attachments(&replace),
    };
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
        .layout(layout)
        .render_pass(render_pass)
        .subpass(0);
    if writes == Writes::Depth {
        info = info.depth_stencil_state(&depth);
    }
    // SAFETY: every state struct borrows locals; layout and render pass are alive.
    let pipelines = unsafe {
        gpu.raw
            .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
    }
    .map_err(|(_, result)| GpuError::Vulkan {
        call: "vkCreateGraphicsPipelines",
        result,
    })?;
    Ok(pipelines[0])
}

/// One fullscreen pass to record: its render pass and framebuffer over `extent`, what it clears
/// the attachment to (`None`: it loads it), the scissor, and the pipeline with its set and
/// fragment push constants.
pub(super) struct FullscreenDraw<'a> {
    pub render_pass: vk::RenderPass,
    pub framebuffer: vk::Framebuffer,
    pub extent: vk::Extent2D,
    pub clear: Option<[f32; 4]>,
    pub scissor: vk::Rect2D,
    pub pipeline: vk::Pipeline,
    pub layout: vk::PipelineLayout,
    pub set: vk::DescriptorSet,
    pub push: &'a [u8],
}

/// Records `draw` into `cmd`: the pass, the triangle, the end of the pass.
pub(super) fn record_fullscreen(gpu: &Gpu, cmd: vk::CommandBuffer, draw: &FullscreenDraw) {
    let raw = &gpu.raw;
    let area = vk::Rect2D {
        offset: vk::Offset2D { x: 0, y: 0 },
        extent: draw.extent,
    };
    let clear = draw.clear.map(|float32| vk::ClearValue {
        color: vk::ClearColorValue { float32 },
    });
    let clears: &[vk::ClearValue] = clear.as_slice();
    let begin = vk::RenderPassBeginInfo::default()
        .render_pass(draw.render_pass)
        .framebuffer(draw.framebuffer)
        .render_area(area)
        .clear_values(clears);
    // SAFETY: recording; the render pass and framebuffer are alive and compatible.
    unsafe { raw.cmd_begin_render_pass(cmd, &begin, vk::SubpassContents::INLINE) };
    // SAFETY: recording inside the render pass the pipeline was made for.
    unsafe { raw.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, draw.pipeline) };
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: draw.extent.width as f32,
        height: draw.extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    // SAFETY: recording; viewport and scissor are dynamic states of the pipeline.
    unsafe { raw.cmd_set_viewport(cmd, 0, &[viewport]) };
    // SAFETY: as above.
    unsafe { raw.cmd_set_scissor(cmd, 0, &[draw.scissor]) };
    // SAFETY: recording; the set matches the layout and its images are in SHADER_READ_ONLY
    // layout (the caller's barrier).
    unsafe {
        raw.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::GRAPHICS,
            draw.layout,
            0,
            &[draw.set],
            &[],
        )
    };
    // SAFETY: recording; the bytes lie within the layout's fragment push-constant range.
    unsafe {
        raw.cmd_push_constants(
            cmd,
            draw.layout,
            vk::ShaderStageFlags::FRAGMENT,
            0,
            draw.push,
        )
    };
    // SAFETY: recording with a bound pipeline that takes no vertex input.
    unsafe { raw.cmd_draw(cmd, 3, 1, 0, 0) };
    // SAFETY: recording inside the render pass begun above.
    unsafe { raw.cmd_end_render_pass(cmd) };
}
