//! The viewer's on-screen controls, drawn by volslice's own Vulkan code: one pipeline, the font
//! atlas (with its staging copy) and fixed vertex and index buffers, all in the ledger's `ui`
//! category, drawn into the render target over the frame before it is presented. The meshes
//! come from egui through the viewer; this layer knows only triangles, one texture and clips.

use super::commands::Frame;
use super::device::Gpu;
use super::memory::{BufferDesc, BufferLocation, GpuBuffer, GpuImage, ImageDesc};
use super::outline::{overlay_pipeline, Overlay};
use super::pipeline::{make_render_pass, shader_module};
use super::sampled::SampledSet;
use super::spirv;
use super::GpuError;
use crate::residency::Category;
use ash::vk;
use std::sync::Arc;

/// One vertex as egui writes it: position in points, atlas coordinate, premultiplied sRGBA.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct UiVertex {
    pub position: [f32; 2],
    pub uv: [f32; 2],
    pub colour: [u8; 4],
}

/// One clipped mesh: indices into `vertices`, and the clip rectangle in pixels (x, y, w, h).
pub struct UiMesh<'a> {
    pub vertices: &'a [UiVertex],
    pub indices: &'a [u32],
    pub clip: [u32; 4],
}

/// The painter. Field order is drop order.
pub struct UiPainter {
    frame: Frame,
    vertices: GpuBuffer,
    indices: GpuBuffer,
    atlas: Option<(GpuImage, GpuBuffer)>,
    gpu: Arc<Gpu>,
    render_pass: vk::RenderPass,
    /// The framebuffer over the target it was made for (image and extent).
    framebuffer: Option<(vk::Framebuffer, vk::Image, vk::Extent2D)>,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    /// The atlas as a texture (dropped after the pipeline, by field order).
    sampled: SampledSet,
}

/// Vertices and indices the painter holds room for; a frame that needs more draws what fits.
pub const UI_VERTICES: u64 = 1 << 16;
pub const UI_INDICES: u64 = 3 << 16;

impl UiPainter {
    /// A painter for targets of `format`; the atlas comes with the first `set_atlas`.
    pub fn new(gpu: &Arc<Gpu>, format: vk::Format) -> Result<UiPainter, GpuError> {
        let buffer = |size: u64, usage, name: &str| {
            gpu.create_buffer(BufferDesc {
                size,
                usage,
                location: BufferLocation::Upload,
                category: Category::Ui,
                name: name.into(),
            })
        };
        let vertex_bytes = UI_VERTICES * std::mem::size_of::<UiVertex>() as u64;
        let mut this = UiPainter {
            frame: Frame::new(gpu)?,
            vertices: buffer(
                vertex_bytes,
                vk::BufferUsageFlags::VERTEX_BUFFER,
                "ui vertices",
            )?,
            indices: buffer(
                UI_INDICES * 4,
                vk::BufferUsageFlags::INDEX_BUFFER,
                "ui indices",
            )?,
            atlas: None,
            gpu: gpu.clone(),
            render_pass: vk::RenderPass::null(),
            framebuffer: None,
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            sampled: SampledSet::new(gpu, 1, vk::Filter::LINEAR)?,
        };
        // Drop destroys whatever a step made if a later one fails.
        this.render_pass = make_render_pass(gpu, format, None, true)?;
        this.create_pipeline()?;
        Ok(this)
    }

    /// Bytes the painter holds in the ledger (all of category `ui`).
    pub fn held_bytes(&self) -> u64 {
        let atlas = self
            .atlas
            .as_ref()
            .map_or(0, |(i, s)| i.bytes() + s.bytes());
        self.vertices.bytes() + self.indices.bytes() + atlas
    }

    fn create_pipeline(&mut self) -> Result<(), GpuError> {
        let (gpu, raw) = (&self.gpu, &self.gpu.raw);
        let layouts = [self.sampled.layout];
        let ranges = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::VERTEX,
            offset: 0,
            size: 8,
        }];
        let layout_info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&ranges);
        // SAFETY: the set layout is alive.
        self.layout = unsafe { raw.create_pipeline_layout(&layout_info, None) }
            .map_err(GpuError::vk("vkCreatePipelineLayout"))?;
        let vert = shader_module(gpu, spirv::UI_VERT, "ui.vert")?;
        let frag = match shader_module(gpu, spirv::UI_FRAG, "ui.frag") {
            Ok(m) => m,
            Err(e) => {
                // SAFETY: `vert` is unused.
                unsafe { raw.destroy_shader_module(vert, None) };
                return Err(e);
            }
        };
        let (bindings, attributes) = vertex_layout();
        // egui writes premultiplied colour: "over", as the outlines blend.
        let overlay = Overlay {
            modules: (vert, frag),
            layout: self.layout,
            render_pass: self.render_pass,
            bindings: &bindings,
            attributes: &attributes,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
            depth_attachment: false,
        };
        let result = overlay_pipeline(gpu, &overlay);
        // SAFETY: the modules are not needed once the pipeline exists (or failed).
        unsafe { raw.destroy_shader_module(vert, None) };
        // SAFETY: as above.
        unsafe { raw.destroy_shader_module(frag, None) };
        self.pipeline = result?;
        gpu.name_object(self.pipeline, "ui pipeline");
        Ok(())
    }

    /// Replaces the atlas with `rgba` (premultiplied, `size` texels, rows packed). A new size
    /// frees the old atlas and its staging copy before it makes the new ones.
    pub fn set_atlas(&mut self, size: [u32; 2], rgba: &[u8]) -> Result<(), GpuError> {
        if rgba.len() as u64 != size[0] as u64 * size[1] as u64 * 4 {
            return Err(GpuError::Unsupported("a ui atlas of the wrong size".into()));
        }
        if self
            .atlas
            .as_ref()
            .map(|(i, _)| [i.desc().extent[0], i.desc().extent[1]])
            != Some(size)
        {
            self.atlas = None;
            let image = self.gpu.create_image(ImageDesc::new_2d(
                vk::Format::R8G8B8A8_UNORM,
                size,
                Category::Ui,
                "ui atlas",
            ))?;
            let staging = self.gpu.create_buffer(BufferDesc {
                size: rgba.len() as u64,
                usage: vk::BufferUsageFlags::TRANSFER_SRC,
                location: BufferLocation::Upload,
                category: Category::Ui,
                name: "ui atlas staging".into(),
            })?;
            self.sampled.write(&[image.view]);
            self.atlas = Some((image, staging));
        }
        let (image, staging) = self.atlas.as_mut().expect("made above");
        staging.mapped_mut()[..rgba.len()].copy_from_slice(rgba);
        self.frame.begin()?;
        self.frame.prepare_upload(image);
        self.frame.copy_to_image(staging, 0, image, 0, 1);
        self.frame.finish_upload(image);
        self.frame.submit_and_wait()?;
        Ok(())
    }

    /// The framebuffer over `target`, made again when the target is another image or size.
    fn framebuffer_for(
        &mut self,
        target: &GpuImage,
    ) -> Result<(vk::Framebuffer, vk::Extent2D), GpuError> {
        let [width, height, _] = target.desc().extent;
        let extent = vk::Extent2D { width, height };
        if let Some((fb, image, at)) = self.framebuffer {
            if image == target.raw && at == extent {
                return Ok((fb, extent));
            }
            self.framebuffer = None;
            // SAFETY: every submission that used it was waited for.
            unsafe { self.gpu.raw.destroy_framebuffer(fb, None) };
        }
        let views = [target.view];
        let info = vk::FramebufferCreateInfo::default()
            .render_pass(self.render_pass)
            .attachments(&views)
            .width(width)
            .height(height)
            .layers(1);
        // SAFETY: the render pass and the target's view are alive.
        let fb = unsafe { self.gpu.raw.create_framebuffer(&info, None) }
            .map_err(GpuError::vk("vkCreateFramebuffer"))?;
        self.framebuffer = Some((fb, target.raw, extent));
        Ok((fb, extent))
    }

    /// Draws `meshes` over `target` (in TRANSFER_SRC layout, left so) for a window of `screen`
    /// points; what does not fit the buffers is left out. Waits for the device.
    pub fn paint(
        &mut self,
        target: &GpuImage,
        screen: [f32; 2],
        meshes: &[UiMesh],
    ) -> Result<(), GpuError> {
        if self.atlas.is_none() {
            return Ok(());
        }
        let (framebuffer, extent) = self.framebuffer_for(target)?;
        let draws = self.fill_buffers(meshes);
        self.frame.begin()?;
        self.record(framebuffer, extent, screen, &draws);
        self.frame.submit_and_wait()?;
        Ok(())
    }

    /// Copies the meshes into the buffers: per mesh, (first index, index count, vertex offset,
    /// clip), as many as fit.
    fn fill_buffers(&mut self, meshes: &[UiMesh]) -> Vec<(u32, u32, i32, [u32; 4])> {
        let (mut vertex_at, mut index_at) = (0usize, 0usize);
        let mut draws = Vec::new();
        for mesh in meshes {
            let (nv, ni) = (mesh.vertices.len(), mesh.indices.len());
            if vertex_at + nv > UI_VERTICES as usize || index_at + ni > UI_INDICES as usize {
                log::warn!(
                    "the controls need more than {UI_VERTICES} vertices: some are not drawn"
                );
                break;
            }
            let vbytes: &[u8] = bytemuck::cast_slice(mesh.vertices);
            let at = vertex_at * std::mem::size_of::<UiVertex>();
            self.vertices.mapped_mut()[at..at + vbytes.len()].copy_from_slice(vbytes);
            let ibytes: &[u8] = bytemuck::cast_slice(mesh.indices);
            self.indices.mapped_mut()[index_at * 4..index_at * 4 + ibytes.len()]
                .copy_from_slice(ibytes);
            draws.push((index_at as u32, ni as u32, vertex_at as i32, mesh.clip));
            vertex_at += nv;
            index_at += ni;
        }
        draws
    }

    fn record(
        &self,
        framebuffer: vk::Framebuffer,
        extent: vk::Extent2D,
        screen: [f32; 2],
        draws: &[(u32, u32, i32, [u32; 4])],
    ) {
        let (raw, cmd) = (&self.gpu.raw, self.frame.cmd);
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent,
        };
        let begin = vk::RenderPassBeginInfo::default()
            .render_pass(self.render_pass)
            .framebuffer(framebuffer)
            .render_area(area);
        // SAFETY: recording; the render pass and framebuffer are alive and compatible.
        unsafe { raw.cmd_begin_render_pass(cmd, &begin, vk::SubpassContents::INLINE) };
        // SAFETY: recording inside the render pass the pipeline was made for.
        unsafe { raw.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.pipeline) };
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: extent.width as f32,
            height: extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; the viewport is a dynamic state of the pipeline.
        unsafe { raw.cmd_set_viewport(cmd, 0, &[viewport]) };
        // SAFETY: recording; the set matches the layout and the atlas is uploaded.
        unsafe {
            raw.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.layout,
                0,
                &[self.sampled.set],
                &[],
            )
        };
        // SAFETY: recording; 8 bytes within the layout's push-constant range.
        unsafe {
            raw.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::VERTEX,
                0,
                bytemuck::cast_slice(&screen),
            )
        };
        // SAFETY: recording; both buffers are alive.
        unsafe { raw.cmd_bind_vertex_buffers(cmd, 0, &[self.vertices.raw], &[0]) };
        // SAFETY: as above.
        unsafe { raw.cmd_bind_index_buffer(cmd, self.indices.raw, 0, vk::IndexType::UINT32) };
        for &(first, count, offset, [x, y, w, h]) in draws {
            let x0 = x.min(extent.width);
            let y0 = y.min(extent.height);
            let scissor = vk::Rect2D {
                offset: vk::Offset2D {
                    x: x0 as i32,
                    y: y0 as i32,
                },
                extent: vk::Extent2D {
                    width: w.min(extent.width - x0),
                    height: h.min(extent.height - y0),
                },
            };
            if scissor.extent.width == 0 || scissor.extent.height == 0 || count == 0 {
                continue;
            }
            // SAFETY: recording; the scissor is a dynamic state and lies within the target.
            unsafe { raw.cmd_set_scissor(cmd, 0, &[scissor]) };
            // SAFETY: recording with the buffers bound; the indices were written above.
            unsafe { raw.cmd_draw_indexed(cmd, count, 1, first, offset, 0) };
        }
        // SAFETY: recording inside the render pass begun above.
        unsafe { raw.cmd_end_render_pass(cmd) };
    }
}

/// `UiVertex` as the vertex shader's three inputs.
fn vertex_layout() -> (
    [vk::VertexInputBindingDescription; 1],
    [vk::VertexInputAttributeDescription; 3],
) {
    let at =
        |location: u32, offset: usize, format: vk::Format| vk::VertexInputAttributeDescription {
            location,
            binding: 0,
            format,
            offset: offset as u32,
        };
    let vec2 = vk::Format::R32G32_SFLOAT;
    (
        [vk::VertexInputBindingDescription {
            binding: 0,
            stride: std::mem::size_of::<UiVertex>() as u32,
            input_rate: vk::VertexInputRate::VERTEX,
        }],
        [
            at(0, std::mem::offset_of!(UiVertex, position), vec2),
            at(1, std::mem::offset_of!(UiVertex, uv), vec2),
            at(
                2,
                std::mem::offset_of!(UiVertex, colour),
                vk::Format::R8G8B8A8_UNORM,
            ),
        ],
    )
}

impl Drop for UiPainter {
    fn drop(&mut self) {
        let raw = &self.gpu.raw;
        // Each object was made from this device, is destroyed once, and no pending submission
        // uses it (every paint waits). Null handles are ignored.
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline(self.pipeline, None) };
        // SAFETY: see above.
        unsafe { raw.destroy_pipeline_layout(self.layout, None) };
        if let Some((fb, _, _)) = self.framebuffer {
            // SAFETY: see above.
            unsafe { raw.destroy_framebuffer(fb, None) };
        }
        // SAFETY: see above.
        unsafe { raw.destroy_render_pass(self.render_pass, None) };
    }
}
