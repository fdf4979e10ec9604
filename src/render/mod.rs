//! The slice renderer: turns a `Volume` and a `View` into resident device images and per-frame
//! commands, and reads frames back as images. One renderer, two geometries: image-aligned planes
//! through a 3D image, or object-aligned quads from three 2D-array stacks with intermediate
//! slices; the target, blending and TF path are shared. Composes the CPU modules with `vk`;
//! holds no `unsafe`.

pub mod report;

use crate::error::Error;
use crate::residency::Category;
use crate::scene::{Mode, View};
use crate::slicing;
use crate::transfer::LUT_ENTRIES;
use crate::vk::{
    BufferDesc, BufferLocation, BufferUsageFlags, Compositing, Format, FormatFeatureFlags, Frame,
    Gpu, GpuBuffer, GpuError, GpuImage, ImageDesc, ImageUsageFlags, SlicePipeline,
    SlicePushConstants, SliceShader,
};
use crate::volume::{Volume, VoxelData};
use glam::DVec3;
use image::RgbImage;
use std::sync::Arc;
use std::time::Instant;

/// Vertices per image-aligned slice at most: a hexagon is four triangles.
const VERTICES_PER_SLICE: u64 = 12;
/// An object-aligned slice is a quad: two triangles.
const VERTICES_PER_QUAD: u64 = 6;
/// x, y, z, layer as f32.
const VERTEX_BYTES: u64 = 16;
/// How much more parallel another axis must be before object-aligned mode switches stacks.
pub const STACK_HYSTERESIS: f64 = 0.05;
/// Upload staging is never larger than this, whatever the budget allows.
const MAX_STAGING: u64 = 64 << 20;

/// How the renderer draws, beyond the scene.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions {
    pub compositing: Compositing,
    pub mode: Mode,
}

/// What one frame did and how long it took.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameStats {
    pub slices: usize,
    /// Object-aligned mode: the stack drawn (0 = x, 1 = y, 2 = z).
    pub axis: Option<usize>,
    /// Object-aligned mode: slices drawn per stored slice (1 = no intermediate slices).
    pub subdivision: u32,
    pub vertices: u32,
    /// Device time between the frame's first and last command, where timestamps exist.
    pub gpu_ms: Option<f64>,
    /// CPU time to cut slices, fill the vertex buffer and record commands.
    pub cpu_ms: f64,
    /// Wall time from the start of the frame until its fence signalled.
    pub wall_ms: f64,
}

/// How voxels are stored on the device and turned back into data values:
/// value = texel · scale + offset.
#[derive(Clone, Copy, Debug)]
struct Encoding {
    format: Format,
    bytes_per_voxel: usize,
    scale: f64,
    offset: f64,
    /// f32 data on a device that cannot filter R32_SFLOAT: quantised to R16_UNORM over [min, max].
    quantise: Option<(f64, f64)>,
}

fn choose_encoding(gpu: &Gpu, volume: &Volume) -> Result<Encoding, Error> {
    let filterable = |format| {
        gpu.format_supports(
            format,
            FormatFeatureFlags::SAMPLED_IMAGE
                | FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR
                | FormatFeatureFlags::TRANSFER_DST,
        )
    };
    let encoding = match volume.data() {
        VoxelData::U8(_) => Encoding {
            format: Format::R8_UNORM,
            bytes_per_voxel: 1,
            scale: 255.0,
            offset: 0.0,
            quantise: None,
        },
        VoxelData::U16(_) => Encoding {
            format: Format::R16_UNORM,
            bytes_per_voxel: 2,
            scale: 65535.0,
            offset: 0.0,
            quantise: None,
        },
        // Shifted by 2^15 into R16_UNORM: exact, and linear filtering commutes with the shift.
        VoxelData::I16(_) => Encoding {
            format: Format::R16_UNORM,
            bytes_per_voxel: 2,
            scale: 65535.0,
            offset: -32768.0,
            quantise: None,
        },
        VoxelData::F32(_) if filterable(Format::R32_SFLOAT) => Encoding {
            format: Format::R32_SFLOAT,
            bytes_per_voxel: 4,
            scale: 1.0,
            offset: 0.0,
            quantise: None,
        },
        VoxelData::F32(_) => {
            let (lo, hi) = volume.value_range();
            let span = (hi - lo).max(f64::MIN_POSITIVE);
            log::warn!("R32_SFLOAT cannot be filtered on this device: float voxels are quantised to 16 bits over {lo}..{hi}");
            Encoding {
                format: Format::R16_UNORM,
                bytes_per_voxel: 2,
                scale: span,
                offset: lo,
                quantise: Some((lo, hi)),
            }
        }
    };
    if !filterable(encoding.format) {
        return Err(GpuError::Unsupported(format!(
            "{:?} cannot be sampled with linear filtering on {}",
            encoding.format,
            gpu.info().name
        ))
        .into());
    }
    Ok(encoding)
}

/// Writes voxels `first..first + out.len() / bytes_per_voxel` in the device's encoding.
fn encode_voxels(data: &VoxelData, encoding: &Encoding, first: usize, out: &mut [u8]) {
    let count = out.len() / encoding.bytes_per_voxel;
    let range = first..first + count;
    match (data, encoding.quantise) {
        (VoxelData::U8(v), _) => out.copy_from_slice(&v[range]),
        (VoxelData::U16(v), _) => {
            for (dst, x) in out.chunks_exact_mut(2).zip(&v[range]) {
                dst.copy_from_slice(&x.to_ne_bytes());
            }
        }
        (VoxelData::I16(v), _) => {
            for (dst, &x) in out.chunks_exact_mut(2).zip(&v[range]) {
                dst.copy_from_slice(&((x as i32 + 32768) as u16).to_ne_bytes());
            }
        }
        (VoxelData::F32(v), None) => {
            for (dst, x) in out.chunks_exact_mut(4).zip(&v[range]) {
                dst.copy_from_slice(&x.to_ne_bytes());
            }
        }
        (VoxelData::F32(v), Some((lo, hi))) => {
            let span = (hi - lo).max(f64::MIN_POSITIVE);
            for (dst, &x) in out.chunks_exact_mut(2).zip(&v[range]) {
                let q = (((x as f64 - lo) / span).clamp(0.0, 1.0) * 65535.0).round() as u16;
                dst.copy_from_slice(&q.to_ne_bytes());
            }
        }
    }
}

/// Writes one voxel in the device's encoding.
fn encode_voxel(data: &VoxelData, encoding: &Encoding, index: usize, out: &mut [u8]) {
    match (data, encoding.quantise) {
        (VoxelData::U8(v), _) => out[0] = v[index],
        (VoxelData::U16(v), _) => out.copy_from_slice(&v[index].to_ne_bytes()),
        (VoxelData::I16(v), _) => {
            out.copy_from_slice(&((v[index] as i32 + 32768) as u16).to_ne_bytes())
        }
        (VoxelData::F32(v), None) => out.copy_from_slice(&v[index].to_ne_bytes()),
        (VoxelData::F32(v), Some((lo, hi))) => {
            let span = (hi - lo).max(f64::MIN_POSITIVE);
            let q = (((v[index] as f64 - lo) / span).clamp(0.0, 1.0) * 65535.0).round() as u16;
            out.copy_from_slice(&q.to_ne_bytes());
        }
    }
}

/// The layer size (width, height) of stack `axis`: the other two axes in cyclic order, as
/// stack.frag samples them (x: yz, y: zx, z: xy).
fn stack_layer_size(dims: [usize; 3], axis: usize) -> [usize; 2] {
    [dims[(axis + 1) % 3], dims[(axis + 2) % 3]]
}

/// Writes layers `first..` of stack `axis` (as many as fit in `out`) in the device's encoding.
fn encode_stack_layers(
    volume: &Volume,
    encoding: &Encoding,
    axis: usize,
    first: usize,
    out: &mut [u8],
) {
    let dims = volume.dims();
    if axis == 2 {
        // The z stack is the volume's own memory order.
        encode_voxels(volume.data(), encoding, first * dims[0] * dims[1], out);
        return;
    }
    let [w, h] = stack_layer_size(dims, axis);
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let bpv = encoding.bytes_per_voxel;
    for (n, texel) in out.chunks_exact_mut(bpv).enumerate() {
        let (layer, row, col) = (first + n / (w * h), (n / w) % h, n % w);
        let mut ijk = [0usize; 3];
        ijk[axis] = layer;
        ijk[u] = col;
        ijk[v] = row;
        encode_voxel(
            volume.data(),
            encoding,
            volume.index(ijk[0], ijk[1], ijk[2]),
            texel,
        );
    }
}

/// Render-target formats in order of preference: all blendable, at least 16 bits a channel.
const TARGET_FORMATS: [(Format, usize); 3] = [
    (Format::R32G32B32A32_SFLOAT, 16),
    (Format::R16G16B16A16_UNORM, 8),
    (Format::R16G16B16A16_SFLOAT, 8),
];

fn choose_target_format(gpu: &Gpu) -> Result<(Format, usize), Error> {
    TARGET_FORMATS
        .into_iter()
        .find(|&(format, _)| {
            gpu.format_supports(
                format,
                FormatFeatureFlags::COLOR_ATTACHMENT
                    | FormatFeatureFlags::COLOR_ATTACHMENT_BLEND
                    | FormatFeatureFlags::TRANSFER_SRC,
            )
        })
        .ok_or_else(|| {
            GpuError::Unsupported("no blendable 16- or 32-bit RGBA render-target format".into())
                .into()
        })
}

/// The most slices any view can need at this spacing: planes Δ apart across the box diagonal.
fn max_slices(extent: [f64; 3], spacing: f64) -> u64 {
    (DVec3::from(extent).length() / spacing).floor() as u64 + 2
}

/// The most quads any object-aligned view can need: the longest stack at the finest subdivision.
fn max_quads(dims: [usize; 3]) -> u64 {
    dims.iter()
        .map(|&n| ((n - 1) as u64) * slicing::MAX_SUBDIVISION as u64 + 1)
        .max()
        .unwrap_or(1)
}

/// What holds the voxels on the device.
enum Residency {
    /// Image-aligned mode: one 3D image.
    Volume3d(GpuImage),
    /// Object-aligned mode: one 2D-array image per axis, all three resident.
    Stacks([GpuImage; 3]),
}

impl Residency {
    fn bytes(&self) -> u64 {
        match self {
            Residency::Volume3d(image) => image.bytes(),
            Residency::Stacks(stacks) => stacks.iter().map(GpuImage::bytes).sum(),
        }
    }
}

/// The slice renderer over a 3D image (image-aligned) or three stacks (object-aligned).
///
/// Field order is drop order: the pipeline (whose framebuffer names the target) goes first.
pub struct SliceRenderer {
    frame: Frame,
    pipeline: SlicePipeline,
    vertices: GpuBuffer,
    target: GpuImage,
    lut: GpuImage,
    residency: Residency,
    gpu: Arc<Gpu>,
    mode: Mode,
    dims: [usize; 3],
    spacing: [f64; 3],
    last_axis: Option<usize>,
    encoding: Encoding,
    target_bytes_per_pixel: usize,
    extent: [f64; 3],
    min_spacing: f64,
    size: [u32; 2],
    compositing: Compositing,
    scratch: Vec<[f32; 4]>,
}

impl SliceRenderer {
    /// Makes every resource the scene needs, or none: a budget that cannot hold them is an
    /// error naming the minimum, checked before anything is allocated.
    pub fn new(
        gpu: &Arc<Gpu>,
        volume: &Volume,
        view: &View,
        options: RenderOptions,
    ) -> Result<SliceRenderer, Error> {
        let encoding = choose_encoding(gpu, volume)?;
        let (target_format, target_bytes_per_pixel) = choose_target_format(gpu)?;
        let dims = volume.dims();
        let [width, height] = [view.camera.width, view.camera.height];
        let source_descs: Vec<ImageDesc> = match options.mode {
            Mode::ImageAligned => vec![ImageDesc::new_3d(
                encoding.format,
                dims.map(|d| d as u32),
                Category::Volume,
                "volume 3d",
            )],
            Mode::ObjectAligned => (0..3)
                .map(|axis| {
                    let [w, h] = stack_layer_size(dims, axis);
                    let name = format!("stack {}", ["x", "y", "z"][axis]);
                    ImageDesc::new_2d_array(
                        encoding.format,
                        [w as u32, h as u32],
                        dims[axis] as u32,
                        Category::Stacks,
                        &name,
                    )
                })
                .collect(),
        };
        let lut_desc = ImageDesc::new_1d(
            Format::R16G16B16A16_SFLOAT,
            LUT_ENTRIES as u32,
            Category::Lut,
            "tf lut",
        );
        let target_desc = ImageDesc::new_2d(
            target_format,
            [width, height],
            Category::Target,
            "render target",
        )
        .usage(ImageUsageFlags::COLOR_ATTACHMENT | ImageUsageFlags::TRANSFER_SRC);
        let spacing = view.step_voxels * volume.min_spacing();
        let vertex_count = match options.mode {
            Mode::ImageAligned => max_slices(volume.extent(), spacing) * VERTICES_PER_SLICE,
            Mode::ObjectAligned => max_quads(dims) * VERTICES_PER_QUAD,
        };
        let vertex_desc = vertex_buffer_desc(vertex_count);
        // The largest single layer an upload stages: a z-slice, or the largest stack layer.
        let staged_axes = match options.mode {
            Mode::ImageAligned => 2..3,
            Mode::ObjectAligned => 0..3,
        };
        let slice_bytes = staged_axes
            .map(|axis| stack_layer_size(dims, axis).iter().product::<usize>())
            .max()
            .unwrap_or(0) as u64
            * encoding.bytes_per_voxel as u64;

        let mut source_bytes = 0;
        for desc in &source_descs {
            source_bytes += gpu.image_bytes(desc)?;
        }
        let persistent = [
            (
                if options.mode == Mode::ImageAligned {
                    "volume"
                } else {
                    "stacks"
                },
                source_bytes,
            ),
            ("lut", gpu.image_bytes(&lut_desc)?),
            ("target", gpu.image_bytes(&target_desc)?),
            ("geometry", gpu.buffer_bytes(&vertex_desc)?),
        ];
        let transient = [
            (
                "one-slice upload staging",
                gpu.buffer_bytes(&staging_desc(slice_bytes))?,
            ),
            (
                "lut staging",
                gpu.buffer_bytes(&staging_desc((LUT_ENTRIES * 8) as u64))?,
            ),
            (
                "readback",
                gpu.buffer_bytes(&readback_desc(width, height, target_bytes_per_pixel))?,
            ),
        ];
        let persistent_sum: u64 = persistent.iter().map(|(_, b)| b).sum();
        let transient_max = transient.iter().map(|(_, b)| *b).max().unwrap_or(0);
        let minimum = persistent_sum + transient_max;
        let budget = gpu.memory_stats().budget;
        if minimum > budget {
            let detail = persistent
                .iter()
                .chain(&transient)
                .map(|(name, bytes)| format!("{name} {}", crate::units::format_bytes(*bytes)))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(Error::BudgetTooSmall {
                budget,
                minimum,
                detail,
            });
        }

        let target = gpu.create_image(target_desc)?;
        let lut = gpu.create_image(lut_desc)?;
        let mut sources = Vec::with_capacity(3);
        for desc in source_descs {
            sources.push(gpu.create_image(desc)?);
        }
        let vertices = gpu.create_buffer(vertex_desc)?;
        let mut frame = Frame::new(gpu)?;
        upload_lut(gpu, &mut frame, &lut, view)?;
        let [nx, ny, nz] = dims;
        let residency = match options.mode {
            Mode::ImageAligned => {
                let image = sources.pop().expect("one 3D image");
                upload_layers(
                    gpu,
                    &mut frame,
                    &image,
                    nz,
                    (nx * ny * encoding.bytes_per_voxel) as u64,
                    |first, out| encode_voxels(volume.data(), &encoding, first * nx * ny, out),
                )?;
                Residency::Volume3d(image)
            }
            Mode::ObjectAligned => {
                for (axis, image) in sources.iter().enumerate() {
                    let layer_bytes = stack_layer_size(dims, axis).iter().product::<usize>()
                        * encoding.bytes_per_voxel;
                    upload_layers(
                        gpu,
                        &mut frame,
                        image,
                        dims[axis],
                        layer_bytes as u64,
                        |first, out| encode_stack_layers(volume, &encoding, axis, first, out),
                    )?;
                }
                let stacks: [GpuImage; 3] = sources
                    .try_into()
                    .map_err(|_| GpuError::Unsupported("three stacks".into()))?;
                Residency::Stacks(stacks)
            }
        };
        let (shader, source_refs): (SliceShader, Vec<&GpuImage>) = match &residency {
            Residency::Volume3d(image) => (SliceShader::Volume3d, vec![image]),
            Residency::Stacks(stacks) => (SliceShader::Stack, stacks.iter().collect()),
        };
        let pipeline = SlicePipeline::new(
            gpu,
            &target,
            shader,
            &source_refs,
            &lut,
            options.compositing,
        )?;
        Ok(SliceRenderer {
            frame,
            pipeline,
            vertices,
            target,
            lut,
            residency,
            gpu: gpu.clone(),
            mode: options.mode,
            dims,
            spacing: volume.spacing(),
            last_axis: None,
            encoding,
            target_bytes_per_pixel,
            extent: volume.extent(),
            min_spacing: volume.min_spacing(),
            size: [width, height],
            compositing: options.compositing,
            scratch: Vec::new(),
        })
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    /// Re-bakes the LUT from `view.tf` (through a small staging buffer); nothing else moves.
    pub fn set_transfer_function(&mut self, view: &View) -> Result<(), Error> {
        upload_lut(&self.gpu, &mut self.frame, &self.lut, view)
    }

    /// Draws one frame of `view` into the target. The camera and step may change freely; the
    /// image size is fixed at creation.
    pub fn render(&mut self, view: &View) -> Result<FrameStats, Error> {
        let start = Instant::now();
        let cam = &view.camera;
        if [cam.width, cam.height] != self.size {
            return Err(Error::Scene(format!(
                "the renderer was made for {}×{}, not {}×{}",
                self.size[0], self.size[1], cam.width, cam.height
            )));
        }
        let basis = cam.basis();
        let step = view.step_voxels * self.min_spacing;
        let radius = 0.5 * DVec3::from(self.extent).length();
        let (mut slices, axis, subdivision, step_axis) = match self.mode {
            Mode::ImageAligned => {
                // Planes behind the near plane are clipped anyway; a margin keeps them out.
                let near_limit = basis.forward.dot(cam.eye) + 1e-6 * radius;
                let slices = slicing::image_aligned(self.extent, basis.forward, step, near_limit);
                (slices, None, 1, basis.forward.extend(view.step_voxels))
            }
            Mode::ObjectAligned => {
                let axis = slicing::choose_axis(basis.forward, self.last_axis, STACK_HYSTERESIS);
                self.last_axis = Some(axis);
                let footprint = cam.pixel_footprint();
                let k = slicing::subdivision(view.inter, self.spacing[axis], footprint, step);
                let slices = slicing::object_aligned(
                    self.dims,
                    self.spacing,
                    axis,
                    k,
                    cam.eye,
                    basis.forward,
                );
                let mut unit = DVec3::ZERO;
                unit[axis] = 1.0;
                (
                    slices,
                    Some(axis),
                    k,
                    unit.extend(self.spacing[axis] / k as f64 / self.min_spacing),
                )
            }
        };
        if self.compositing == Compositing::FrontToBack {
            slices.reverse();
        }
        slicing::triangulate(&slices, &mut self.scratch);
        let needed = self.scratch.len() as u64 * VERTEX_BYTES;
        if needed > self.vertices.size() {
            // A finer step than the renderer was made for: grow the vertex buffer (under budget).
            let capacity = max_slices(self.extent, step) * VERTICES_PER_SLICE;
            self.vertices = self.gpu.create_buffer(vertex_buffer_desc(capacity))?;
        }
        let bytes: &[u8] = bytemuck::cast_slice(&self.scratch);
        self.vertices.mapped_mut()[..bytes.len()].copy_from_slice(bytes);

        let (lo, hi) = view.range;
        let span = hi - lo;
        let push = SlicePushConstants {
            view_proj: cam.view_projection(radius).to_cols_array_2d(),
            eye: cam
                .eye
                .as_vec3()
                .extend(axis.unwrap_or(0) as f32)
                .to_array(),
            step_axis: step_axis.as_vec4().to_array(),
            inv_extent: self
                .extent
                .map(|e| (1.0 / e) as f32)
                .into_iter()
                .chain([0.0])
                .collect::<Vec<_>>()
                .try_into()
                .expect("four components"),
            value_map: [
                (self.encoding.scale / span) as f32,
                ((self.encoding.offset - lo) / span) as f32,
                ((LUT_ENTRIES - 1) as f64 / LUT_ENTRIES as f64) as f32,
                (0.5 / LUT_ENTRIES as f64) as f32,
            ],
        };
        self.frame.begin()?;
        self.frame.begin_timing();
        self.frame.draw_slices(
            &self.pipeline,
            axis.unwrap_or(0),
            &self.vertices,
            self.scratch.len() as u32,
            &push,
        );
        self.frame.end_timing();
        let cpu_ms = start.elapsed().as_secs_f64() * 1e3;
        let timing = self.frame.submit_and_wait()?;
        Ok(FrameStats {
            slices: slices.len(),
            axis,
            subdivision,
            vertices: self.scratch.len() as u32,
            gpu_ms: timing.gpu_ms,
            cpu_ms,
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// Reads the last frame back and composites it over `background`: rgb = C + (1 − A)·bg.
    /// The readback buffer exists only during this call.
    pub fn read_back(&mut self, background: [f64; 3]) -> Result<RgbImage, Error> {
        let [width, height] = self.size;
        let mut buffer =
            self.gpu
                .create_buffer(readback_desc(width, height, self.target_bytes_per_pixel))?;
        self.frame.begin()?;
        self.frame.copy_to_buffer(&self.target, &buffer);
        self.frame.submit_and_wait()?;
        let bytes = buffer.mapped_mut();
        let format = self.target.desc().format;
        let texel = |i: usize| -> [f32; 4] {
            let b = &bytes[i * self.target_bytes_per_pixel..(i + 1) * self.target_bytes_per_pixel];
            std::array::from_fn(|c| match format {
                Format::R32G32B32A32_SFLOAT => {
                    f32::from_ne_bytes(b[c * 4..c * 4 + 4].try_into().expect("4 bytes"))
                }
                Format::R16G16B16A16_UNORM => {
                    u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]]) as f32 / 65535.0
                }
                _ => half::f16::from_bits(u16::from_ne_bytes([b[c * 2], b[c * 2 + 1]])).to_f32(),
            })
        };
        let mut out = RgbImage::new(width, height);
        for (i, pixel) in out.pixels_mut().enumerate() {
            let [r, g, b, a] = texel(i);
            let a = a.clamp(0.0, 1.0) as f64;
            let rgb = [r, g, b];
            pixel.0 = std::array::from_fn(|c| {
                let v = rgb[c] as f64 + (1.0 - a) * background[c];
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            });
        }
        Ok(out)
    }

    /// Bytes of the voxel images (the 3D image, or all three stacks) as the device charged them.
    pub fn volume_bytes(&self) -> u64 {
        self.residency.bytes()
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }
}

fn vertex_buffer_desc(vertices: u64) -> BufferDesc {
    BufferDesc {
        size: vertices * VERTEX_BYTES,
        usage: BufferUsageFlags::VERTEX_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: "slice vertices".into(),
    }
}

fn staging_desc(size: u64) -> BufferDesc {
    BufferDesc {
        size,
        usage: BufferUsageFlags::TRANSFER_SRC,
        location: BufferLocation::Upload,
        category: Category::Staging,
        name: "upload staging".into(),
    }
}

fn readback_desc(width: u32, height: u32, bytes_per_pixel: usize) -> BufferDesc {
    BufferDesc {
        size: width as u64 * height as u64 * bytes_per_pixel as u64,
        usage: BufferUsageFlags::TRANSFER_DST,
        location: BufferLocation::Readback,
        category: Category::Staging,
        name: "readback".into(),
    }
}

fn upload_lut(gpu: &Arc<Gpu>, frame: &mut Frame, lut: &GpuImage, view: &View) -> Result<(), Error> {
    let mut staging = gpu.create_buffer(staging_desc((LUT_ENTRIES * 8) as u64))?;
    let bytes = staging.mapped_mut();
    for (i, rgba) in view.tf.bake_lut(LUT_ENTRIES).into_iter().enumerate() {
        for (c, value) in rgba.into_iter().enumerate() {
            let at = i * 8 + c * 2;
            bytes[at..at + 2].copy_from_slice(&half::f16::from_f32(value).to_bits().to_ne_bytes());
        }
    }
    frame.begin()?;
    frame.prepare_upload(lut);
    frame.copy_to_image(&staging, lut, 0, 1);
    frame.finish_upload(lut);
    frame.submit_and_wait()?;
    Ok(())
}

/// Uploads `layers` layers (z-slices of a 3D image, or array layers) of `layer_bytes` each
/// through one staging buffer as large as the budget allows (at most `MAX_STAGING`, at least
/// one layer), freed before returning. `fill(first, out)` encodes layers `first..` into `out`.
fn upload_layers(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    image: &GpuImage,
    layers: usize,
    layer_bytes: u64,
    fill: impl Fn(usize, &mut [u8]),
) -> Result<(), Error> {
    let fit = (gpu.available_bytes().min(MAX_STAGING) / layer_bytes).clamp(1, layers as u64);
    let mut slab = fit;
    let mut staging = loop {
        match gpu.create_buffer(staging_desc(slab * layer_bytes)) {
            Ok(buffer) => break buffer,
            // Alignment can push the request just past what is left: shrink until it fits.
            Err(GpuError::OverBudget(_)) if slab > 1 => slab = slab.div_ceil(2).min(slab - 1),
            Err(e) => return Err(e.into()),
        }
    };
    log::debug!("uploading {} in slabs of {slab} layers", image.desc().name);
    frame.begin()?;
    frame.prepare_upload(image);
    let mut first = 0usize;
    loop {
        let count = (slab as usize).min(layers - first);
        let bytes = count as u64 * layer_bytes;
        fill(first, &mut staging.mapped_mut()[..bytes as usize]);
        frame.copy_to_image(&staging, image, first as u32, count as u32);
        first += count;
        if first == layers {
            frame.finish_upload(image);
            frame.submit_and_wait()?;
            break;
        }
        frame.submit_and_wait()?;
        frame.begin()?;
    }
    drop(staging);
    Ok(())
}
