//! The viewer's on-screen controls, drawn by volslice's own Vulkan code: one pipeline, the font
//! atlas (with its staging copy) and a ring of vertices and indices, all in the ledger's `ui`
//! category, drawn into the render target over the frame before it is presented. The meshes
//! come from egui through the viewer; this layer knows only triangles, one texture and clips.

use super::commands::{Frame, PassBegin};
use super::device::Gpu;
use super::error::GpuError;
use super::graphics::{over, pipeline_layout, Depth, GraphicsPipelineDesc};
use super::memory::{BufferDesc, BufferLocation, GpuBuffer, GpuImage, ImageDesc};
use super::owned::Owned;
use super::render_pass::{framebuffer, RenderPassDesc};
use super::ring::Ring;
use super::sampled::SampledSet;
use super::shader::{spirv, Shader};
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

/// The painter.
pub struct UiPainter {
    gpu: Arc<Gpu>,
    frame: Frame,
    /// Each paint's vertices, then its indices.
    ring: Ring,
    atlas: Option<(GpuImage, GpuBuffer)>,
    render_pass: Owned<vk::RenderPass>,
    /// The framebuffer over the target it was made for (image and extent).
    framebuffer: Option<(Owned<vk::Framebuffer>, vk::Image, vk::Extent2D)>,
    layout: Owned<vk::PipelineLayout>,
    pipeline: Owned<vk::Pipeline>,
    /// The atlas as a texture.
    sampled: SampledSet,
    /// The timeline value of the painter's last submission (0: none).
    last: u64,
}

/// Vertices and indices a paint draws at most; a frame that needs more draws what fits.
pub const UI_VERTICES: u64 = 1 << 16;
pub const UI_INDICES: u64 = 3 << 16;
const VERTEX_BYTES: u64 = std::mem::size_of::<UiVertex>() as u64;

/// One mesh's draw: (first index, index count, vertex offset, clip).
type MeshDraw = (u32, u32, i32, [u32; 4]);

impl UiPainter {
    /// A painter for targets of `format`; the atlas comes with the first `set_atlas`.
    pub fn new(gpu: &Arc<Gpu>, format: vk::Format) -> Result<UiPainter, GpuError> {
        let ring = Ring::new(
            gpu,
            BufferDesc {
                size: UI_VERTICES * VERTEX_BYTES + UI_INDICES * 4,
                usage: vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::INDEX_BUFFER,
                location: BufferLocation::Upload,
                category: Category::Ui,
                name: "ui vertices and indices".into(),
            },
        )?;
        let sampled = SampledSet::new(gpu, 1, vk::Filter::LINEAR)?;
        let render_pass = RenderPassDesc {
            colour: Some(format),
            depth: None,
            load: true,
        }
        .create(gpu)?;
        let layout = pipeline_layout(gpu, &[sampled.layout()], (vk::ShaderStageFlags::VERTEX, 8))?;
        let (bindings, attributes) = vertex_layout();
        // egui writes premultiplied colour: "over", as the outlines blend.
        let pipeline = GraphicsPipelineDesc {
            vertex: Shader::new(spirv::UI_VERT, "ui.vert"),
            fragment: Shader::new(spirv::UI_FRAG, "ui.frag"),
            layout: layout.raw(),
            render_pass: render_pass.raw(),
            bindings: &bindings,
            attributes: &attributes,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
            cull: vk::CullModeFlags::NONE,
            blend: Some(over()),
            depth: Depth::Absent,
            name: "ui pipeline",
        }
        .create(gpu)?;
        Ok(UiPainter {
            gpu: gpu.clone(),
            frame: Frame::new(gpu)?,
            ring,
            atlas: None,
            render_pass,
            framebuffer: None,
            layout,
            pipeline,
            sampled,
            last: 0,
        })
    }

    /// Bytes the painter holds in the ledger (all of category `ui`).
    pub fn held_bytes(&self) -> u64 {
        let atlas = self
            .atlas
            .as_ref()
            .map_or(0, |(i, s)| i.bytes() + s.bytes());
        self.ring.buffer().bytes() + atlas
    }

    /// Replaces the atlas with `rgba` (premultiplied, `size` texels, rows packed). A new size
    /// frees the old atlas and its staging copy before it makes the new ones. The staging copy
    /// and the atlas's descriptor are written only once the last paint is complete: egui
    /// changes its atlas in the first frames and seldom after.
    pub fn set_atlas(&mut self, size: [u32; 2], rgba: &[u8]) -> Result<(), GpuError> {
        if rgba.len() as u64 != size[0] as u64 * size[1] as u64 * 4 {
            return Err(GpuError::Unsupported("a ui atlas of the wrong size".into()));
        }
        if self.last > 0 {
            self.gpu.wait_for(self.last)?;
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
        self.last = self.frame.submit()?;
        Ok(())
    }

    /// The framebuffer over `target`, made again when the target is another image or size.
    fn framebuffer_for(
        &mut self,
        target: &GpuImage,
    ) -> Result<(vk::Framebuffer, vk::Extent2D), GpuError> {
        let [width, height, _] = target.desc().extent;
        let extent = vk::Extent2D { width, height };
        if let Some((fb, image, at)) = &self.framebuffer {
            if *image == target.raw && *at == extent {
                return Ok((fb.raw(), extent));
            }
        }
        let fb = framebuffer(&self.gpu, self.render_pass.raw(), &[target.view], extent)?;
        let raw = fb.raw();
        self.framebuffer = Some((fb, target.raw, extent));
        Ok((raw, extent))
    }

    /// Draws `meshes` over `target` (in TRANSFER_SRC layout, left so) for a window of `screen`
    /// points; what does not fit is left out. Submits without waiting.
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
        let (vertex_count, index_count) = fitting(meshes);
        let vertex_bytes = vertex_count * VERTEX_BYTES;
        let bytes = vertex_bytes + index_count * 4;
        let Some((offset, region)) = self.ring.allocate(bytes)? else {
            return Err(GpuError::Unsupported(
                "the controls' ring has no room for one paint".into(),
            ));
        };
        let draws = fill(meshes, region, vertex_bytes as usize);
        self.frame.begin()?;
        self.record(
            (framebuffer, extent),
            screen,
            (offset, offset + vertex_bytes),
            &draws,
        );
        let submitted = self.frame.submit();
        match submitted {
            Ok(value) => {
                self.ring.submitted(value);
                self.last = value;
                Ok(())
            }
            Err(e) => {
                self.ring.forget_pending();
                Err(e)
            }
        }
    }

    fn record(
        &mut self,
        (framebuffer, extent): (vk::Framebuffer, vk::Extent2D),
        screen: [f32; 2],
        (vertices_at, indices_at): (u64, u64),
        draws: &[MeshDraw],
    ) {
        let frame = &mut self.frame;
        frame.begin_pass(PassBegin {
            render_pass: self.render_pass.raw(),
            framebuffer,
            extent,
            pipeline: self.pipeline.raw(),
            clears: &[],
            scissor: None,
        });
        frame.bind_set(self.layout.raw(), self.sampled.set, &[]);
        frame.push(
            self.layout.raw(),
            vk::ShaderStageFlags::VERTEX,
            bytemuck::cast_slice(&screen),
        );
        frame.bind_vertices(self.ring.buffer(), vertices_at);
        frame.bind_indices(self.ring.buffer(), indices_at);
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
            frame.set_scissor(scissor);
            frame.draw_indexed((first, count), offset);
        }
        frame.end_pass();
    }
}

/// The vertices and indices of the meshes that fit one paint, in order.
fn fitting(meshes: &[UiMesh]) -> (u64, u64) {
    let (mut vertices, mut indices) = (0u64, 0u64);
    for mesh in meshes {
        let (nv, ni) = (mesh.vertices.len() as u64, mesh.indices.len() as u64);
        if vertices + nv > UI_VERTICES || indices + ni > UI_INDICES {
            log::warn!("the controls need more than {UI_VERTICES} vertices: some are not drawn");
            break;
        }
        vertices += nv;
        indices += ni;
    }
    (vertices, indices)
}

/// Copies the meshes that fit into `region` (vertices, then from `index_start` the indices):
/// per mesh, its draw.
fn fill(meshes: &[UiMesh], region: &mut [u8], index_start: usize) -> Vec<MeshDraw> {
    let (mut vertex_at, mut index_at) = (0usize, 0usize);
    let mut draws = Vec::new();
    for mesh in meshes {
        let (nv, ni) = (mesh.vertices.len(), mesh.indices.len());
        let vbytes: &[u8] = bytemuck::cast_slice(mesh.vertices);
        let ibytes: &[u8] = bytemuck::cast_slice(mesh.indices);
        let at = vertex_at * VERTEX_BYTES as usize;
        let index_bytes = index_start + index_at * 4;
        if at + vbytes.len() > index_start || index_bytes + ibytes.len() > region.len() {
            break;
        }
        region[at..at + vbytes.len()].copy_from_slice(vbytes);
        region[index_bytes..index_bytes + ibytes.len()].copy_from_slice(ibytes);
        draws.push((index_at as u32, ni as u32, vertex_at as i32, mesh.clip));
        vertex_at += nv;
        index_at += ni;
    }
    draws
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
