//! The slice renderer: turns a `Volume` and a `View` into resident per-block device images and
//! per-frame commands, and reads frames back as images. One renderer, two geometries:
//! image-aligned planes through each block's 3D image, or object-aligned quads from each block's
//! three 2D-array stacks with intermediate slices; the target, blending and TF path are shared.
//! Without blocking the volume is one block at full resolution. Composes the CPU modules
//! (`blocking` plans, `slicing` cuts) with `vk`; holds no `unsafe`.

pub mod report;
mod tiles;

use crate::blocking::{self, BlockGrid, BlockIndex, FixedCosts, Level, Plan};
pub use crate::config::{
    Compositing, Drawing, EarlyTermination, Order, RenderConfig, Units, DEFAULT_BLOCK_LOG2,
    MAX_GEOMETRY,
};
use crate::error::Error;
use crate::residency::Category;
use crate::scene::{Mode, View};
use crate::slicing::{self, Slice};
use crate::transfer::LUT_ENTRIES;
use crate::vk::{
    BufferDesc, BufferLocation, BufferUsageFlags, Format, FormatFeatureFlags, Frame, Gpu,
    GpuBuffer, GpuError, GpuImage, ImageDesc, ImageUsageFlags, MarkPass, OutlinePipeline,
    OutlineVertex, SetSources, SlicePipeline, SlicePushConstants, SliceShader, SliceVertex,
    SourceSets, MARCH_RECORD_SLOTS,
};
use crate::volume::{Volume, VoxelData};
use glam::DVec3;
use image::RgbImage;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// Vertices per image-aligned slice piece at most: a hexagon is four triangles.
const VERTICES_PER_SLICE: u64 = 12;
/// An object-aligned slice is a quad: two triangles.
const VERTICES_PER_QUAD: u64 = 6;
const VERTEX_BYTES: u64 = std::mem::size_of::<SliceVertex>() as u64;
/// Upload staging is never larger than this, whatever the budget allows.
const MAX_STAGING: u64 = 64 << 20;
/// Staging offsets of each image's data are aligned to this (a multiple of every texel size).
const STAGING_ALIGN: u64 = 16;
/// Allocations kept free for everything that is not a block image.
const ALLOCATION_RESERVE: u32 = 64;
/// How much more parallel another axis must be before object-aligned mode switches stacks.
pub const STACK_HYSTERESIS: f64 = 0.05;

/// What one frame did and how long it took.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameStats {
    /// Slice pieces drawn (a plane cut by several blocks counts once per block).
    pub slices: usize,
    /// Object-aligned mode: the stack drawn (0 = x, 1 = y, 2 = z).
    pub axis: Option<usize>,
    /// Object-aligned mode: slices drawn per stored slice (1 = no intermediate slices).
    pub subdivision: u32,
    pub vertices: u32,
    /// Render passes the frame took (more than one when its slices outgrew the vertex buffer).
    pub passes: usize,
    /// Blocks drawn (resident and in front of the near plane).
    pub blocks_drawn: usize,
    /// Blocks not drawn because the occlusion queries found them behind opaque pixels.
    pub blocks_occluded: usize,
    /// Submissions the frame took for occlusion culling (waves of blocks).
    pub waves: usize,
    /// Device time between the frame's first and last command, where timestamps exist.
    pub gpu_ms: Option<f64>,
    /// Fragment-shader invocations of the frame (slices and mark passes), where the device has
    /// pipeline-statistics queries (lavapipe counts fragments before the early depth test).
    pub fragments: Option<u64>,
    /// Slice fragments that passed the depth test: those shaded and blended.
    pub fragments_shaded: Option<u64>,
    /// CPU time to cut slices, fill the vertex buffer and record commands.
    pub cpu_ms: f64,
    /// Wall time from the start of the frame until its fence signalled.
    pub wall_ms: f64,
}

/// The plan as the residency report shows it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BlockSummary {
    /// Block side in voxels; `null` without blocking.
    pub block_size: Option<usize>,
    pub blocks: usize,
    /// Resident blocks per level (index = level; the last is full resolution).
    pub per_level: Vec<usize>,
    /// Blocks empty under the TF: neither resident nor drawn.
    pub empty: usize,
    pub resident_images: usize,
    pub resident_bytes: u64,
    /// What the plan counted besides the blocks (target, LUT, geometry, largest staging).
    pub fixed_bytes: u64,
    /// RMS error of the plan against the original, in the data's units.
    pub rms_error: f64,
    /// Milliseconds spent on eq. 10 and the greedy plan.
    pub planner_ms: f64,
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

impl Encoding {
    /// Writes one value (in the data's units) in the device's encoding.
    fn write(&self, value: f32, out: &mut [u8]) {
        match self.format {
            Format::R8_UNORM => out[0] = value.round().clamp(0.0, 255.0) as u8,
            Format::R32_SFLOAT => out.copy_from_slice(&value.to_ne_bytes()),
            _ => {
                let unorm = match self.quantise {
                    Some((lo, hi)) => {
                        ((value as f64 - lo) / (hi - lo).max(f64::MIN_POSITIVE)).clamp(0.0, 1.0)
                            * 65535.0
                    }
                    None => value as f64 - self.offset,
                };
                out.copy_from_slice(&(unorm.round().clamp(0.0, 65535.0) as u16).to_ne_bytes());
            }
        }
    }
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

/// Render-target formats in order of preference: all blendable, at least 16 bits a channel.
const TARGET_FORMATS: [(Format, usize); 3] = [
    (Format::R32G32B32A32_SFLOAT, 16),
    (Format::R16G16B16A16_UNORM, 8),
    (Format::R16G16B16A16_SFLOAT, 8),
];

fn target_bytes_per_pixel(format: Format) -> usize {
    TARGET_FORMATS
        .iter()
        .find(|(f, _)| *f == format)
        .map_or(16, |(_, b)| *b)
}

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

/// The layer size (width, height) of stack `axis` of an image of `extent`: the other two axes in
/// cyclic order, as stack.frag samples them (x: yz, y: zx, z: xy).
fn stack_layer_size(extent: [usize; 3], axis: usize) -> [usize; 2] {
    [extent[(axis + 1) % 3], extent[(axis + 2) % 3]]
}

/// One resident block: its level, what its texels depend on, its images (one 3D image, or three
/// stacks), and its world box.
struct ResidentBlock {
    id: usize,
    level: u32,
    signature: Vec<Level>,
    images: Vec<GpuImage>,
    lo: DVec3,
    hi: DVec3,
}

/// Where a block sits and how world points map into its images.
#[derive(Clone, Copy, Debug)]
struct BlockFrame {
    origin: [f64; 3],
    step: f64,
    extent: [f64; 3],
}

/// What one attempt at building a renderer gave.
enum Built {
    Renderer(Box<SliceRenderer>),
    /// The plan needs more block images than the device allows allocations.
    TooManyImages {
        larger: Units,
    },
}

/// The slice renderer over per-block images.
///
/// Field order is drop order: descriptor sets and the pipeline (whose framebuffer names the
/// target) go first.
pub struct SliceRenderer {
    /// Block outlines (B in the viewer): their pipeline, vertices and vertex count.
    outlines: Option<(OutlinePipeline, GpuBuffer, u32)>,
    frame: Frame,
    sets: SourceSets,
    pipeline: SlicePipeline,
    /// 2^{2N} blocking: the tile images (then `blocks` stays empty).
    tiles: Option<tiles::Tiles>,
    /// Early termination: the depth mask and the pass that marks it.
    early: Option<(GpuImage, MarkPass)>,
    /// Occlusion culling: the host's copy of the mask after each wave, and a summed-area table
    /// of its unmarked pixels (reused from frame to frame).
    mask_readback: Option<GpuBuffer>,
    unmarked: Vec<u32>,
    vertices: GpuBuffer,
    blocks: Vec<ResidentBlock>,
    target: GpuImage,
    lut: GpuImage,
    gpu: Arc<Gpu>,
    mode: Mode,
    compositing: Order,
    /// Marched blocks: the opacity a front-to-back ray stops at inside a block (1: only when
    /// fully opaque), or above 1 for back to front (march.vert's `in_tex_scale.w`).
    march_stop: Option<f32>,
    encoding: Encoding,
    target_bytes_per_pixel: usize,
    dims: [usize; 3],
    spacing: [f64; 3],
    extent: [f64; 3],
    min_spacing: f64,
    size: [u32; 2],
    shaded: bool,
    max_geometry_bytes: u64,
    /// A lower budget the next re-plan applies once it has freed what no longer fits.
    pending_budget: Option<u64>,
    lighting: Option<GpuBuffer>,
    /// The value range the gradient images were made for.
    gradient_range: (f64, f64),
    plan: Plan,
    errors: Vec<Vec<f64>>,
    ranges: Vec<(f32, f32)>,
    /// Per block: value ranges of its sub-boxes, and (by block id, for the current TF) the world
    /// box of the part that can be visible, which its slices are cut against.
    sub_ranges: Vec<blocking::SubRanges>,
    occupied: Vec<Option<(DVec3, DVec3)>>,
    /// Marched blocks: by block id, the visible parts (index in the block's part grid, world
    /// box), each drawn as its own instance so that rays skip the empty parts of a block.
    parts: Vec<Vec<([i64; 3], DVec3, DVec3)>>,
    /// The drawing order of one block's parts (reused from block to block).
    part_order: Vec<(i64, usize)>,
    planner_ms: f64,
    image_costs: HashMap<(Role, [usize; 3]), u64>,
    last_axis: Option<usize>,
    scratch: Vec<SliceVertex>,
    /// Where `order_by_slab` moves the vertices (swapped with `scratch`).
    reordered: Vec<SliceVertex>,
    slices: Vec<Slice>,
}

/// The world box of block `b`: from voxel centre to voxel centre, except that blocks on the
/// volume's faces reach the box's faces (the outer half voxel, sampled clamp-to-edge).
fn block_box(
    grid: &BlockGrid,
    b: BlockIndex,
    spacing: [f64; 3],
    extent: [f64; 3],
) -> (DVec3, DVec3) {
    let o = grid.origin(b);
    let c = grid.cells(b);
    let counts = grid.counts();
    let world = |a: usize, i: usize| (i as f64 + 0.5) * spacing[a] - extent[a] / 2.0;
    let lo = DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
        if b[a] == 0 {
            -extent[a] / 2.0
        } else {
            world(a, o[a])
        }
    }));
    let hi = DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
        if b[a] + 1 == counts[a] {
            extent[a] / 2.0
        } else {
            world(a, o[a] + c[a])
        }
    }));
    (lo, hi)
}

/// What a block image holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Role {
    Scalar,
    /// Gradient direction and magnitude (RGBA8_SNORM), for shading.
    Gradient,
}

const GRADIENT_FORMAT: Format = Format::R8G8B8A8_SNORM;
/// The early-termination mask: only 0 and 1 are ever stored; D16 is the depth format every
/// device supports.
const DEPTH_FORMAT: Format = Format::D16_UNORM;

/// The images a block at `level` needs, scalar first: one 3D image, or three stacks (as 2D
/// arrays: width, height, layers), and as many gradient images when shaded.
fn block_images(
    grid: &BlockGrid,
    b: BlockIndex,
    level: u32,
    mode: Mode,
    shaded: bool,
) -> Vec<(Role, [usize; 3])> {
    let e = grid.extent(b, level);
    let extents: Vec<[usize; 3]> = match mode {
        Mode::ImageAligned => vec![e],
        Mode::ObjectAligned => (0..3)
            .map(|axis| {
                let [w, h] = stack_layer_size(e, axis);
                [w, h, e[axis]]
            })
            .collect(),
    };
    let roles: &[Role] = if shaded {
        &[Role::Scalar, Role::Gradient]
    } else {
        &[Role::Scalar]
    };
    roles
        .iter()
        .flat_map(|&role| extents.iter().map(move |&e| (role, e)))
        .collect()
}

fn image_desc(
    role: Role,
    extent: [usize; 3],
    mode: Mode,
    scalar_format: Format,
    name: &str,
) -> ImageDesc {
    let [w, h, d] = extent.map(|x| x as u32);
    let (format, category) = match (role, mode) {
        (Role::Scalar, Mode::ImageAligned) => (scalar_format, Category::Volume),
        (Role::Scalar, Mode::ObjectAligned) => (scalar_format, Category::Stacks),
        (Role::Gradient, _) => (GRADIENT_FORMAT, Category::Gradients),
    };
    match mode {
        Mode::ImageAligned => ImageDesc::new_3d(format, [w, h, d], category, name),
        Mode::ObjectAligned => ImageDesc::new_2d_array(format, [w, h], d, category, name),
    }
}

fn texel_bytes(role: Role, encoding: &Encoding) -> usize {
    match role {
        Role::Scalar => encoding.bytes_per_voxel,
        Role::Gradient => 4,
    }
}

/// The images the renderer holds besides the blocks, for the plan to count.
struct FixedImages<'a> {
    target: &'a ImageDesc,
    lut: &'a ImageDesc,
    /// The early-termination depth mask.
    depth: Option<&'a ImageDesc>,
    /// Occlusion culling: the host's copy of the mask.
    mask_readback: bool,
}

/// Mark passes per frame with early termination over 2^{2N} tiles: each costs about one slice
/// over the footprint of what was drawn since the last.
const MARKS_PER_FRAME: u64 = 16;
/// Early termination over blocks draws the frame in this many depth slabs, a mark after each:
/// finer slabs stop rays sooner but each mark costs about one slice (8 measured best on
/// lavapipe, against 2, 4, 16, 32 and 64).
const SLABS_PER_FRAME: f64 = 8.0;
/// Marched blocks are drawn in parts of this many occupancy sub-boxes a side
/// (`blocking::OCCUPANCY_CELLS` voxels each).
const MARCH_PART: usize = 4;
/// A marched block is drawn in parts only when they hold less than this share of its visible
/// box; otherwise as that one box.
const MARCH_SPLIT_SHARE: f64 = 0.5;
/// Occlusion culling draws the blocks in this many waves (one submission each): more waves cull
/// more finely and wait on the device more often.
const CULL_WAVES: usize = 8;
/// Below this share of the volume's footprint marked opaque, the next wave is twice as large.
const CULL_MIN_MARKED: f64 = 0.02;

/// The host's copy of the early-termination mask (D16, rows packed).
fn mask_readback_desc(width: u32, height: u32) -> BufferDesc {
    BufferDesc {
        size: width as u64 * height as u64 * 2,
        usage: BufferUsageFlags::TRANSFER_DST,
        location: BufferLocation::Readback,
        category: Category::Target,
        name: "opacity mask readback".into(),
    }
}

/// The lighting uniform buffer: light direction and the four terms (shading.glsl).
const LIGHTING_BYTES: u64 = 32;

fn lighting_desc() -> BufferDesc {
    BufferDesc {
        size: LIGHTING_BYTES,
        usage: BufferUsageFlags::UNIFORM_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: "lighting".into(),
    }
}

/// The most vertices any view can need for the non-empty blocks of `grid`.
#[allow(clippy::too_many_arguments)] // the plan's inputs, also used apart
fn vertex_capacity(
    grid: &BlockGrid,
    empty: &[bool],
    mode: Mode,
    marched: bool,
    spacing: [f64; 3],
    extent: [f64; 3],
    step: f64,
    max_bytes: u64,
) -> u64 {
    let per_piece = match mode {
        _ if marched => MARCH_RECORD_SLOTS as u64,
        Mode::ImageAligned => VERTICES_PER_SLICE,
        Mode::ObjectAligned => VERTICES_PER_QUAD,
    };
    // A marched block: a record per visible part and depth slab (a part spans at most two more
    // slab planes than its share).
    let part_side = blocking::OCCUPANCY_CELLS * MARCH_PART;
    let per_block: Vec<u64> = (0..grid.len())
        .filter(|&id| !empty[id])
        .map(|id| {
            let b = grid.index(id);
            let pieces = match mode {
                _ if marched => {
                    let parts: u64 = grid
                        .cells(b)
                        .iter()
                        .map(|&c| c.div_ceil(part_side) as u64)
                        .product();
                    parts * (SLABS_PER_FRAME as u64 + 2)
                }
                Mode::ImageAligned => {
                    let (lo, hi) = block_box(grid, b, spacing, extent);
                    ((hi - lo).length() / step).floor() as u64 + 2
                }
                Mode::ObjectAligned => {
                    let c = grid.cells(b);
                    (0..3)
                        .map(|a| c[a] as u64 * slicing::MAX_SUBDIVISION as u64 + 2)
                        .max()
                        .unwrap_or(2)
                }
            };
            pieces * per_piece
        })
        .collect();
    // Enough for every block at once, but no more than `max_bytes` (frames that need more are
    // drawn in several passes), and never less than the largest single block.
    let total: u64 = per_block.iter().sum();
    let largest = per_block.iter().copied().max().unwrap_or(per_piece);
    total.min(max_bytes / VERTEX_BYTES).max(largest).max(1)
}

impl SliceRenderer {
    /// Plans the blocks under the GPU's budget and makes every resource the scene needs, or
    /// none: a budget that cannot hold the coarsest plan is an error naming its minimum, known
    /// before anything is allocated.
    pub fn new(
        gpu: &Arc<Gpu>,
        volume: &Volume,
        view: &View,
        config: RenderConfig,
    ) -> Result<SliceRenderer, Error> {
        config.validate(view.shading.enabled)?;
        // Dedicated allocations are capped by the device (4096 on many GPUs): a plan that needs
        // more block images moves to the next block size, before anything is allocated.
        let mut config = config;
        loop {
            match Self::with_config(gpu, volume, view, config)? {
                Built::Renderer(r) => return Ok(*r),
                Built::TooManyImages { larger } => config.units = larger,
            }
        }
    }

    fn with_config(
        gpu: &Arc<Gpu>,
        volume: &Volume,
        view: &View,
        options: RenderConfig,
    ) -> Result<Built, Error> {
        let encoding = choose_encoding(gpu, volume)?;
        let (target_format, target_bytes_per_pixel) = choose_target_format(gpu)?;
        let dims = volume.dims();
        let [width, height] = [view.camera.width, view.camera.height];
        let grid = match options.units.log2() {
            Some(n) => BlockGrid::new(dims, n),
            None => BlockGrid::single(dims),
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
        .usage(
            ImageUsageFlags::COLOR_ATTACHMENT
                | ImageUsageFlags::TRANSFER_SRC
                | if options.early_termination().is_some() {
                    ImageUsageFlags::SAMPLED
                } else {
                    ImageUsageFlags::empty()
                },
        );
        let culling = options.cull_blocks();
        let depth_desc = options.early_termination().map(|_| {
            ImageDesc::new_2d(
                DEPTH_FORMAT,
                [width, height],
                Category::Target,
                "early-termination mask",
            )
            .usage(
                ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                    | if culling {
                        ImageUsageFlags::TRANSFER_SRC
                    } else {
                        ImageUsageFlags::empty()
                    },
            )
        });

        let started = Instant::now();
        let shaded = view.shading.enabled;
        let marched = options.marched();
        let fixed_images = FixedImages {
            target: &target_desc,
            lut: &lut_desc,
            depth: depth_desc.as_ref(),
            mask_readback: false,
        };
        let tiles = match options.units {
            Units::Tiles2n { log2, decimate } => {
                let mut t = tiles::Tiles::analyse(volume, log2, decimate);
                t.plan(
                    gpu,
                    view,
                    &encoding,
                    &fixed_images,
                    options.max_geometry_bytes,
                    gpu.memory_stats().budget,
                )?;
                Some(t)
            }
            Units::Whole | Units::Blocks3n { .. } => None,
        };
        let (ranges, sub_ranges) = if tiles.is_some() {
            (Vec::new(), Vec::new())
        } else {
            (
                blocking::block_ranges(volume, &grid),
                blocking::sub_ranges(volume, &grid),
            )
        };
        let errors = match (options.units.log2(), options.units.decimate()) {
            _ if tiles.is_some() => Vec::new(),
            (Some(_), true) => blocking::level_errors(volume, &grid),
            // Without blocking or decimation every block stays at full resolution: its lower
            // levels are never candidates.
            _ => {
                let mut e = vec![f64::INFINITY; grid.log2() as usize + 1];
                e[grid.log2() as usize] = 0.0;
                vec![e; grid.len()]
            }
        };
        let mut image_costs = HashMap::new();
        let plan = if tiles.is_some() {
            Plan::nothing(&grid)
        } else {
            plan_blocks(
                gpu,
                &grid,
                &errors,
                &ranges,
                view,
                options.mode,
                marched,
                shaded,
                options.max_geometry_bytes,
                &encoding,
                volume,
                &FixedImages {
                    target: &target_desc,
                    lut: &lut_desc,
                    depth: depth_desc.as_ref(),
                    mask_readback: culling,
                },
                &mut image_costs,
                gpu.memory_stats().budget,
            )?
        };
        let planner_ms = started.elapsed().as_secs_f64() * 1e3;
        let images_per_block = if options.mode == Mode::ObjectAligned {
            3
        } else {
            1
        } * if shaded { 2 } else { 1 };
        let resident_images = plan.levels.iter().flatten().count() * images_per_block;
        let allowed = gpu
            .info()
            .max_memory_allocation_count
            .saturating_sub(ALLOCATION_RESERVE) as usize;
        if let (true, Units::Blocks3n { log2: n, .. }) = (resident_images > allowed, options.units)
        {
            if n < blocking::MAX_LOG2 {
                log::warn!(
                    "{resident_images} block images exceed the {allowed} allocations {} allows: using {}³ blocks instead of {}³",
                    gpu.info().name,
                    1 << (n + 1),
                    1 << n
                );
                return Ok(Built::TooManyImages {
                    larger: options.units.with_log2(n + 1),
                });
            }
        }
        log::info!(
            "plan: {} blocks, per level {:?}, {} empty, {} bytes of blocks, {planner_ms:.0} ms",
            grid.len(),
            plan.per_level,
            plan.empty,
            plan.block_bytes
        );

        let target = gpu.create_image(target_desc)?;
        let depth = depth_desc.map(|d| gpu.create_image(d)).transpose()?;
        let lut = gpu.create_image(lut_desc)?;
        let empty: Vec<bool> = plan.levels.iter().map(Option::is_none).collect();
        let capacity = match &tiles {
            Some(t) => t.vertex_capacity(options.max_geometry_bytes),
            None => vertex_capacity(
                &grid,
                &empty,
                options.mode,
                marched,
                volume.spacing(),
                volume.extent(),
                view.step_voxels * volume.min_spacing(),
                options.max_geometry_bytes,
            ),
        };
        let vertices = gpu.create_buffer(vertex_buffer_desc(capacity))?;
        let mut frame = Frame::new(gpu)?;
        upload_lut(gpu, &mut frame, &lut, view)?;
        let shader = match options.mode {
            _ if tiles.is_some() => SliceShader::Tiles,
            Mode::ImageAligned if marched => SliceShader::Marched,
            Mode::ObjectAligned if marched => SliceShader::MarchedStack,
            Mode::ImageAligned => SliceShader::Volume3d,
            Mode::ObjectAligned => SliceShader::Stack,
        };
        let lighting = if shaded {
            Some(gpu.create_buffer(lighting_desc())?)
        } else {
            None
        };
        let pipeline = SlicePipeline::new(
            gpu,
            &target,
            depth.as_ref(),
            shader,
            shaded,
            options.compositing.order(),
        )?;
        let early = match (depth, options.early_termination()) {
            (Some(depth), Some(threshold)) => {
                let mark = MarkPass::new(gpu, &target, &depth, threshold)?;
                Some((depth, mark))
            }
            _ => None,
        };
        let mask_readback = if culling {
            Some(gpu.create_buffer(mask_readback_desc(width, height))?)
        } else {
            None
        };
        let sets = pipeline.make_sets(&[], &lut, lighting.as_ref())?;
        let mut renderer = SliceRenderer {
            outlines: None,
            frame,
            sets,
            pipeline,
            early,
            mask_readback,
            unmarked: Vec::new(),
            vertices,
            blocks: Vec::new(),
            tiles,
            target,
            lut,
            gpu: gpu.clone(),
            mode: options.mode,
            compositing: options.compositing.order(),
            march_stop: shader.marched().then(|| match options.compositing {
                Compositing::BackToFront => 2.0,
                Compositing::FrontToBack { early } => early.map_or(1.0, |e| e.threshold),
            }),
            encoding,
            target_bytes_per_pixel,
            dims,
            spacing: volume.spacing(),
            extent: volume.extent(),
            min_spacing: volume.min_spacing(),
            size: [width, height],
            shaded,
            max_geometry_bytes: options.max_geometry_bytes,
            pending_budget: None,
            lighting,
            gradient_range: view.range,
            plan,
            errors,
            ranges,
            sub_ranges,
            occupied: Vec::new(),
            parts: Vec::new(),
            part_order: Vec::new(),
            planner_ms,
            image_costs,
            last_axis: None,
            scratch: Vec::new(),
            reordered: Vec::new(),
            slices: Vec::new(),
        };
        renderer.update_occupancy(view);
        renderer.make_resident(volume)?;
        Ok(Built::Renderer(Box::new(renderer)))
    }

    pub fn gpu(&self) -> &Arc<Gpu> {
        &self.gpu
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The target the last frame was drawn into (in TRANSFER_SRC layout), for presenting.
    pub fn target(&self) -> &GpuImage {
        &self.target
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The plan in figures, for the residency report.
    pub fn block_summary(&self) -> BlockSummary {
        if let Some(t) = &self.tiles {
            let (per_level, empty) = t.per_level();
            return BlockSummary {
                block_size: Some(1 << t.top()),
                blocks: t.levels.len(),
                per_level,
                empty,
                resident_images: t.groups.len(),
                resident_bytes: t.bytes(),
                fixed_bytes: t.fixed_bytes,
                rms_error: t.rms_error(),
                planner_ms: self.planner_ms,
            };
        }
        BlockSummary {
            block_size: (self.plan.grid.len() > 1).then(|| self.plan.grid.side()),
            blocks: self.plan.grid.len(),
            per_level: self.plan.per_level.clone(),
            empty: self.plan.empty,
            resident_images: self.blocks.iter().map(|b| b.images.len()).sum(),
            resident_bytes: self.volume_bytes(),
            fixed_bytes: self.plan.fixed.total(),
            rms_error: self.plan.rms_error(),
            planner_ms: self.planner_ms,
        }
    }

    /// Bytes of all block (or tile) images as the device charged them.
    pub fn volume_bytes(&self) -> u64 {
        if let Some(t) = &self.tiles {
            return t.bytes();
        }
        self.blocks
            .iter()
            .flat_map(|b| &b.images)
            .map(GpuImage::bytes)
            .sum()
    }

    /// Brings the resident blocks in line with `self.plan`: frees the blocks whose texels
    /// changed first, then makes and uploads the new ones, so the budget holds throughout.
    /// Returns how many blocks were uploaded.
    fn make_resident(&mut self, volume: &Volume) -> Result<usize, Error> {
        if let Some(t) = self.tiles.as_mut() {
            // Drop the descriptor sets before any image they name.
            self.sets = self.pipeline.make_sets(&[], &self.lut, None)?;
            let pending = self.pending_budget.take();
            let uploaded =
                t.make_resident(&self.gpu, &mut self.frame, volume, &self.encoding, pending)?;
            let sources: Vec<SetSources> = t
                .pairs
                .iter()
                .map(|&(a, b)| SetSources {
                    image: &t.groups[a].image,
                    gradient: Some(&t.groups[b].image),
                })
                .collect();
            self.sets = self.pipeline.make_sets(&sources, &self.lut, None)?;
            if self.outlines.is_some() {
                self.set_outlines(true)?;
            }
            return Ok(uploaded);
        }
        let grid = self.plan.grid.clone();
        let wanted: Vec<(usize, u32, Vec<Level>)> = (0..grid.len())
            .filter_map(|id| {
                self.plan.levels[id]
                    .map(|l| (id, l, blocking::signature(&self.plan, grid.index(id))))
            })
            .collect();
        // Drop the descriptor sets before any image they name.
        self.sets = self
            .pipeline
            .make_sets(&[], &self.lut, self.lighting.as_ref())?;
        let keep: HashMap<usize, &Vec<Level>> = wanted.iter().map(|(id, _, s)| (*id, s)).collect();
        self.blocks
            .retain(|b| keep.get(&b.id).is_some_and(|s| **s == b.signature));
        self.apply_pending_budget()?;
        let present: HashMap<usize, ()> = self.blocks.iter().map(|b| (b.id, ())).collect();
        let max_images = self
            .gpu
            .info()
            .max_memory_allocation_count
            .saturating_sub(ALLOCATION_RESERVE) as usize;
        let axes = if self.mode == Mode::ObjectAligned {
            3
        } else {
            1
        };
        let images_per_block = axes * if self.shaded { 2 } else { 1 };
        if wanted.len() * images_per_block > max_images {
            return Err(GpuError::Unsupported(format!(
                "the plan needs {} block images and {} allows {max_images} allocations: use a larger --block-size",
                wanted.len() * images_per_block,
                self.gpu.info().name
            ))
            .into());
        }
        let mut fresh = Vec::new();
        for (id, level, signature) in wanted {
            if present.contains_key(&id) {
                continue;
            }
            let b = grid.index(id);
            let mut images = Vec::with_capacity(images_per_block);
            for (n, (role, extent)) in block_images(&grid, b, level, self.mode, self.shaded)
                .into_iter()
                .enumerate()
            {
                let what = if role == Role::Gradient {
                    " gradient"
                } else {
                    ""
                };
                let name = match self.mode {
                    Mode::ImageAligned => {
                        format!("block({},{},{}) level {level}{what}", b[0], b[1], b[2])
                    }
                    Mode::ObjectAligned => format!(
                        "block({},{},{}) level {level}{what} stack {}",
                        b[0],
                        b[1],
                        b[2],
                        ["x", "y", "z"][n % 3]
                    ),
                };
                images.push(self.gpu.create_image(image_desc(
                    role,
                    extent,
                    self.mode,
                    self.encoding.format,
                    &name,
                ))?);
            }
            let (lo, hi) = block_box(&grid, b, self.spacing, self.extent);
            fresh.push(ResidentBlock {
                id,
                level,
                signature,
                images,
                lo,
                hi,
            });
        }
        let uploaded = fresh.len();
        upload_blocks(
            &self.gpu,
            &mut self.frame,
            &fresh,
            volume,
            &self.plan,
            self.mode,
            self.gradient_range,
            &self.encoding,
        )?;
        self.blocks.extend(fresh);
        self.blocks.sort_by_key(|b| b.id);
        // One set per block and axis: its scalar image and, shaded, the matching gradient image.
        let sources: Vec<SetSources> = self
            .blocks
            .iter()
            .flat_map(|b| {
                (0..axes).map(move |axis| SetSources {
                    image: &b.images[axis],
                    gradient: b.images.get(axes + axis),
                })
            })
            .collect();
        self.sets = self
            .pipeline
            .make_sets(&sources, &self.lut, self.lighting.as_ref())?;
        Ok(uploaded)
    }

    /// Draws every resident block's box after the slices, coloured by level (red coarsest,
    /// yellow, green full resolution), or stops. The lines' vertex buffer is held under the
    /// budget like everything else.
    pub fn set_outlines(&mut self, on: bool) -> Result<(), Error> {
        self.outlines = None;
        if !on {
            return Ok(());
        }
        let top = self.plan.grid.log2().max(1) as f32;
        let mut lines: Vec<OutlineVertex> = Vec::new();
        let mut boxes: Vec<(DVec3, DVec3, f32)> = self
            .blocks
            .iter()
            .map(|b| (b.lo, b.hi, b.level as f32 / top))
            .collect();
        if let Some(t) = &self.tiles {
            boxes.extend(t.column_boxes(self.spacing, self.extent));
        }
        for (lo, hi, t) in boxes {
            let (r, g) = if t < 0.5 {
                (1.0, 2.0 * t)
            } else {
                (2.0 * (1.0 - t), 1.0)
            };
            for (a, b) in slicing::BOX_EDGES {
                for p in [
                    slicing::box_corner(lo, hi, a),
                    slicing::box_corner(lo, hi, b),
                ] {
                    lines.push([p.x as f32, p.y as f32, p.z as f32, 0.0, r, g, 0.15, 0.4]);
                }
            }
        }
        let bytes: &[u8] = bytemuck::cast_slice(&lines);
        let mut buffer = self.gpu.create_buffer(BufferDesc {
            size: bytes.len().max(32) as u64,
            usage: BufferUsageFlags::VERTEX_BUFFER,
            location: BufferLocation::Upload,
            category: Category::Geometry,
            name: "block outlines".into(),
        })?;
        buffer.mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        let pipeline = OutlinePipeline::new(&self.gpu, &self.pipeline)?;
        self.outlines = Some((pipeline, buffer, lines.len() as u32));
        Ok(())
    }

    /// Sets the GPU's budget and re-plans under it, uploading only the blocks whose texels
    /// change. A larger budget applies at once; a smaller one once the blocks it has no room
    /// for are freed, before anything new is allocated, so no allocation ever passes it.
    /// Returns how many blocks (or tile images) were uploaded.
    pub fn set_budget(
        &mut self,
        volume: &Volume,
        view: &View,
        budget: u64,
    ) -> Result<usize, Error> {
        let current = self.gpu.memory_stats().budget;
        if budget >= current {
            self.gpu.set_budget(budget);
        } else {
            self.pending_budget = Some(budget);
        }
        let result = self.set_transfer_function(volume, view);
        // Still pending only if the re-plan failed before it freed anything: the budget stays.
        self.pending_budget = None;
        result
    }

    fn apply_pending_budget(&mut self) -> Result<(), Error> {
        if let Some(budget) = self.pending_budget.take() {
            if !self.gpu.set_budget(budget) {
                let held = self.gpu.memory_stats().held;
                return Err(Error::BudgetTooSmall {
                    budget,
                    minimum: held,
                    detail: "what stays resident after the re-plan".into(),
                });
            }
        }
        Ok(())
    }

    /// Re-bakes the LUT from `view.tf`, re-plans (blocks empty under the new TF are dropped,
    /// their bytes go to the others) and uploads only the blocks whose texels changed.
    /// Returns how many blocks were uploaded.
    pub fn set_transfer_function(&mut self, volume: &Volume, view: &View) -> Result<usize, Error> {
        upload_lut(&self.gpu, &mut self.frame, &self.lut, view)?;
        if self.tiles.is_some() {
            let target_desc = self.target.desc().clone();
            let lut_desc = self.lut.desc().clone();
            let depth_desc = self.early.as_ref().map(|(depth, _)| depth.desc().clone());
            let images = FixedImages {
                target: &target_desc,
                lut: &lut_desc,
                depth: depth_desc.as_ref(),
                mask_readback: false,
            };
            let budget = self
                .pending_budget
                .unwrap_or(self.gpu.memory_stats().budget);
            if let Some(t) = self.tiles.as_mut() {
                t.plan(
                    &self.gpu,
                    view,
                    &self.encoding,
                    &images,
                    self.max_geometry_bytes,
                    budget,
                )?;
            }
            return self.make_resident(volume);
        }
        let target_desc = self.target.desc().clone();
        let lut_desc = self.lut.desc().clone();
        let depth_desc = self.early.as_ref().map(|(depth, _)| depth.desc().clone());
        let grid = self.plan.grid.clone();
        let plan = plan_blocks(
            &self.gpu,
            &grid,
            &self.errors,
            &self.ranges,
            view,
            self.mode,
            self.march_stop.is_some(),
            self.shaded,
            self.max_geometry_bytes,
            &self.encoding,
            volume,
            &FixedImages {
                target: &target_desc,
                lut: &lut_desc,
                depth: depth_desc.as_ref(),
                mask_readback: self.mask_readback.is_some(),
            },
            &mut self.image_costs,
            self.pending_budget
                .unwrap_or(self.gpu.memory_stats().budget),
        )?;
        self.plan = plan;
        self.update_occupancy(view);
        let empty: Vec<bool> = self.plan.levels.iter().map(Option::is_none).collect();
        let capacity = vertex_capacity(
            &grid,
            &empty,
            self.mode,
            self.march_stop.is_some(),
            self.spacing,
            self.extent,
            view.step_voxels * self.min_spacing,
            self.max_geometry_bytes,
        );
        if capacity * VERTEX_BYTES != self.vertices.size() {
            // Free the old buffer before the new one is made: the plan counted only the new one.
            self.vertices = self.gpu.create_buffer(vertex_buffer_desc(1))?;
            self.vertices = self.gpu.create_buffer(vertex_buffer_desc(capacity))?;
        }
        self.make_resident(volume)
    }

    /// Draws one frame of `view` into the target. The camera may move freely; the image size is
    /// fixed at creation.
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
        let grid = self.plan.grid.clone();
        let (axis, subdivision, step_axis) = match self.mode {
            Mode::ImageAligned => (None, 1, basis.forward.extend(view.step_voxels)),
            Mode::ObjectAligned => {
                let axis = slicing::choose_axis(basis.forward, self.last_axis, STACK_HYSTERESIS);
                self.last_axis = Some(axis);
                let k = slicing::subdivision(
                    view.inter,
                    self.spacing[axis],
                    cam.pixel_footprint(),
                    step,
                );
                // Signed to point away from the eye: marched blocks walk along it. (Slices
                // take |cos| against it, so they do not mind.)
                let mut unit = DVec3::ZERO;
                unit[axis] = if basis.forward[axis] < 0.0 { -1.0 } else { 1.0 };
                (
                    Some(axis),
                    k,
                    unit.extend(self.spacing[axis] / k as f64 / self.min_spacing),
                )
            }
        };
        // Back to front over blocks, and within each block; reversed for front to back.
        let eye_index: [f64; 3] =
            std::array::from_fn(|a| (cam.eye[a] + self.extent[a] / 2.0) / self.spacing[a] - 0.5);
        let mut ids: Vec<usize> = self.blocks.iter().map(|b| b.id).collect();
        blocking::back_to_front(&grid, &mut ids, eye_index);
        let position: HashMap<usize, usize> = self
            .blocks
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id, i))
            .collect();
        let mut order: Vec<usize> = ids.iter().map(|id| position[id]).collect();
        if self.compositing == Order::FrontToBack {
            order.reverse();
        }
        let tan_half = (cam.fov_y_deg.to_radians() / 2.0).tan();
        let aspect = cam.width as f64 / cam.height as f64;
        let right = basis.right * (tan_half * aspect);
        let down = -basis.up * tan_half;
        let near_limit = basis.forward.dot(cam.eye) + 1e-6 * radius;
        let planes = match axis {
            None => MarchPlanes {
                normal: basis.forward,
                spacing: step,
                origin: 0.0,
                range: ((near_limit / step).floor() as i64 + 1, i64::MAX),
            },
            Some(a) => {
                // Stored and intermediate planes at voxel index i + j/k, from the first voxel
                // centre to the last; plane k' = sign·p for p = (i + j/k)·k. Behind the eye a
                // ray's t < 0 leaves them out.
                let sign = step_axis[a];
                let spacing = self.spacing[a] / subdivision as f64;
                let last = ((self.dims[a] - 1) * subdivision as usize) as i64;
                MarchPlanes {
                    normal: step_axis.truncate(),
                    spacing,
                    origin: sign * (0.5 * self.spacing[a] - self.extent[a] / 2.0),
                    range: if sign > 0.0 { (0, last) } else { (-last, 0) },
                }
            }
        };
        let setup = SliceSetup {
            planes,
            ray_right: [
                right.x as f32,
                right.y as f32,
                right.z as f32,
                (2.0 / cam.width as f64) as f32,
            ],
            ray_down: [
                down.x as f32,
                down.y as f32,
                down.z as f32,
                (2.0 / cam.height as f64) as f32,
            ],
            axis,
            subdivision,
            forward: basis.forward,
            eye: cam.eye,
            step,
            near_limit,
            // Marched blocks with culling are marked only between waves: a ray stops inside a
            // block by itself, and more marks cost more than they save (measured: 1 or 2 slabs a
            // frame were best, 4 to 32 slower).
            slab: (self.early.is_some()
                && self.tiles.is_none()
                && !(self.march_stop.is_some() && self.mask_readback.is_some()))
            .then(|| {
                // SLABS_PER_FRAME slabs across the volume's depth.
                let along = match axis {
                    None => basis.forward,
                    Some(a) => DVec3::from(std::array::from_fn(|i| f64::from(u8::from(i == a)))),
                };
                let depth: f64 = (0..3).map(|a| along[a].abs() * self.extent[a]).sum();
                (depth / SLABS_PER_FRAME).max(1e-9)
            }),
        };

        let (lo, hi) = view.range;
        let span = hi - lo;
        let view_proj = cam.view_projection(radius);
        let push = SlicePushConstants {
            view_proj: view_proj.to_cols_array_2d(),
            eye: cam
                .eye
                .as_vec3()
                .extend(axis.unwrap_or(0) as f32)
                .to_array(),
            step_axis: step_axis.as_vec4().to_array(),
            value_map: [
                (self.encoding.scale / span) as f32,
                ((self.encoding.offset - lo) / span) as f32,
                // The nearest LUT entry: round(v · (entries − 1)).
                (LUT_ENTRIES - 1) as f32,
                0.5,
            ],
        };
        if let Some(lighting) = &mut self.lighting {
            // The light and the constants live in a uniform buffer: changing them uploads nothing.
            let light = view.shading.light(cam.eye, cam.target);
            let s = &view.shading;
            let values: [f32; 8] = [
                light.x as f32,
                light.y as f32,
                light.z as f32,
                0.0,
                s.ambient as f32,
                s.diffuse as f32,
                s.specular as f32,
                s.shininess as f32,
            ];
            lighting
                .mapped_mut()
                .copy_from_slice(bytemuck::cast_slice(&values));
        }
        // Back to front, the target starts as the opaque background: "over" then leaves
        // C + (1 − A)·background in it, what the window shows and what read_back returns. Front
        // to back ("under") must start transparent; read_back composites the background then.
        let clear = match self.compositing {
            Order::BackToFront => {
                let [r, g, b] = view.background.map(|c| c as f32);
                [r, g, b, 1.0]
            }
            Order::FrontToBack => [0.0; 4],
        };
        let mut totals = PassTotals {
            gpu_ms: None,
            fragments: None,
            shaded: None,
            cpu: std::time::Duration::ZERO,
            mark: start,
            passes: 0,
            vertices: 0,
            scissor: volume_scissor(&view_proj, self.extent, self.size),
            view_proj,
            size: self.size,
            marched: self.march_stop.is_some(),
        };

        self.scratch.clear();
        let mut draws = Vec::with_capacity(order.len());
        let mut pieces = 0;
        if let (Some(t), Some(axis)) = (&self.tiles, axis) {
            pieces = t.geometry(
                axis,
                subdivision,
                self.spacing,
                self.extent,
                cam.eye,
                basis.forward,
                &mut self.scratch,
                &mut draws,
            );
            if self.compositing == Order::FrontToBack {
                reverse_draws(&mut self.scratch, &mut draws);
            }
        }
        // Occlusion culling draws the blocks in waves, each ending with a mark and a readback
        // of the mask that decides which of the next wave's blocks are drawn; without it the
        // whole frame is one wave.
        let culling = self.mask_readback.is_some() && self.tiles.is_none() && !order.is_empty();
        let (mut blocks_drawn, mut blocks_occluded) = (0, 0);
        let mut slabs: Vec<i64> = Vec::new();
        let mut drawn: Vec<usize> = Vec::with_capacity(order.len());
        let mut wave_len = if culling {
            order.len().div_ceil(CULL_WAVES).max(1)
        } else {
            order.len()
        };
        let (mut next_block, mut w) = (0, 0);
        while w == 0 || next_block < order.len() {
            drawn.clear();
            let wave: &[usize];
            if w == 0 {
                wave = &order[..wave_len];
                drawn.extend_from_slice(wave);
            } else {
                let readback = self
                    .mask_readback
                    .as_mut()
                    .expect("culling reads the mask back");
                let opaque = OpaqueMask::new(
                    readback.mapped_mut(),
                    self.size,
                    totals.scissor,
                    &mut self.unmarked,
                );
                // While almost nothing is opaque, a test can hide almost nothing: take bigger
                // waves, so that a nearly transparent volume pays for few submissions.
                if opaque.marked_share() < CULL_MIN_MARKED {
                    wave_len *= 2;
                }
                wave = &order[next_block..(next_block + wave_len).min(order.len())];
                for &i in wave.iter() {
                    let hidden = self.occupied[self.blocks[i].id]
                        .is_none_or(|(lo, hi)| opaque.hides(lo, hi, &view_proj));
                    if !hidden {
                        drawn.push(i);
                    }
                }
            }
            blocks_occluded += wave.len() - drawn.len();
            if w > 0 {
                self.scratch.clear();
                draws.clear();
            }
            slabs.clear();
            slabs.resize(draws.len(), 0);
            let (cut, with_slices) =
                self.block_geometry(&grid, &setup, &drawn, &mut draws, &mut slabs);
            pieces += cut;
            blocks_drawn += with_slices;
            // Where marks go: between slabs, or (2^{2N} tiles) every 1/MARKS_PER_FRAME of the
            // vertices.
            let mark_after = match (&self.early, setup.slab) {
                (None, _) => vec![false; draws.len()],
                (Some(_), Some(_)) => self.order_by_slab(&mut draws, &slabs),
                (Some(_), None) if self.march_stop.is_some() => vec![false; draws.len()],
                (Some(_), None) => {
                    let chunk = (self.scratch.len() as u64 / MARKS_PER_FRAME).max(3 * 64) as u32;
                    let mut since = 0;
                    draws
                        .iter()
                        .map(|d| {
                            since += d.2;
                            let end = since >= chunk;
                            if end {
                                since = 0;
                            }
                            end
                        })
                        .collect()
                }
            };
            let mark_after = coalesce_draws(&mut draws, mark_after);
            next_block += wave.len();
            w += 1;
            let readback = match (&self.early, &self.mask_readback) {
                (Some((depth, _)), Some(buffer)) if culling && next_block < order.len() => {
                    Some((depth, buffer))
                }
                _ => None,
            };
            Self::draw_passes(
                &mut self.frame,
                &mut self.vertices,
                &self.pipeline,
                &self.sets,
                self.early.as_ref().map(|(_, m)| m),
                &self.target,
                &self.scratch,
                &draws,
                &mark_after,
                &push,
                clear,
                readback,
                &mut totals,
            )?;
        }
        let mut cpu = totals.cpu;
        let mark = totals.mark;
        if let Some((outline_pipeline, lines, count)) = &self.outlines {
            self.frame.begin()?;
            self.frame.draw_outlines(
                &self.pipeline,
                outline_pipeline,
                lines,
                *count,
                &push.view_proj,
            );
            cpu += mark.elapsed();
            self.frame.submit_and_wait()?;
        }
        let cpu_ms = cpu.as_secs_f64() * 1e3;
        Ok(FrameStats {
            slices: pieces,
            axis,
            subdivision,
            vertices: totals.vertices,
            blocks_drawn,
            blocks_occluded,
            waves: if culling { w } else { 0 },
            gpu_ms: totals.gpu_ms,
            fragments: totals.fragments,
            fragments_shaded: totals.shaded,
            cpu_ms,
            passes: totals.passes,
            wall_ms: start.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// The visible part of every block under `view`'s TF, and (marched) its visible parts.
    fn update_occupancy(&mut self, view: &View) {
        let grid = &self.plan.grid;
        let (spacing, extent) = (self.spacing, self.extent);
        self.occupied = self
            .sub_ranges
            .iter()
            .enumerate()
            .map(|(id, sub)| {
                let b = grid.index(id);
                let (from, to) = blocking::occupied_cells(grid, b, sub, &view.tf, view.range)?;
                Some(cells_box(grid, b, from, to, spacing, extent))
            })
            .collect();
        if self.march_stop.is_none() {
            return;
        }
        self.parts = self
            .sub_ranges
            .iter()
            .enumerate()
            .map(|(id, sub)| {
                let Some((lo, hi)) = self.occupied[id] else {
                    return Vec::new();
                };
                let b = grid.index(id);
                let parts: Vec<([i64; 3], DVec3, DVec3)> =
                    blocking::occupied_parts(grid, b, sub, &view.tf, view.range, MARCH_PART)
                        .into_iter()
                        .map(|(part, from, to)| {
                            let (lo, hi) = cells_box(grid, b, from, to, spacing, extent);
                            (part.map(|p| p as i64), lo, hi)
                        })
                        .collect();
                // Parts cost a fragment each per pixel: worth it only where they skip much.
                let volume = |lo: DVec3, hi: DVec3| (hi - lo).element_product();
                let in_parts: f64 = parts.iter().map(|&(_, lo, hi)| volume(lo, hi)).sum();
                if in_parts > MARCH_SPLIT_SHARE * volume(lo, hi) {
                    vec![([0; 3], lo, hi)]
                } else {
                    parts
                }
            })
            .collect();
    }

    /// Cuts the slices of the blocks `indices` (into `self.blocks`, in drawing order) into
    /// `self.scratch` and appends one draw per block and slab that has any, with its slab in
    /// `slabs`. Returns the slice pieces and the blocks that had any.
    fn block_geometry(
        &mut self,
        grid: &BlockGrid,
        setup: &SliceSetup,
        indices: &[usize],
        draws: &mut Vec<(usize, u32, u32)>,
        slabs: &mut Vec<i64>,
    ) -> (usize, usize) {
        let images_per_block = if self.mode == Mode::ObjectAligned {
            3
        } else {
            1
        };
        let (mut pieces, mut with_slices) = (0, 0);
        for &index in indices {
            let block = &self.blocks[index];
            let b = grid.index(block.id);
            // Only the part of the block that can be visible is sliced.
            let Some(occupied) = self.occupied.get(block.id).copied().flatten() else {
                continue;
            };
            let frame = BlockFrame {
                origin: grid.origin(b).map(|o| o as f64),
                step: grid.step(block.level) as f64,
                extent: grid.extent(b, block.level).map(|e| e as f64),
            };
            if let Some(stop) = self.march_stop {
                // The parts in visibility order: a rectilinear grid, so by Manhattan distance
                // from the eye's part (as `blocking::back_to_front`), nearest first front to back.
                let side: [f64; 3] = std::array::from_fn(|a| {
                    (blocking::OCCUPANCY_CELLS * MARCH_PART) as f64 * self.spacing[a]
                });
                let origin: [f64; 3] = std::array::from_fn(|a| {
                    (grid.origin(b)[a] as f64 + 0.5) * self.spacing[a] - self.extent[a] / 2.0
                });
                let eye_part: [i64; 3] = std::array::from_fn(|a| {
                    ((setup.eye[a] - origin[a]) / side[a])
                        .floor()
                        .clamp(-1.0, 1e6) as i64
                });
                let distance =
                    |p: &[i64; 3]| -> i64 { (0..3).map(|a| (p[a] - eye_part[a]).abs()).sum() };
                let parts = &self.parts[block.id];
                let order = &mut self.part_order;
                order.clear();
                order.extend(
                    parts
                        .iter()
                        .enumerate()
                        .map(|(i, (p, _, _))| (distance(p), i)),
                );
                order.sort_unstable();
                if self.compositing == Order::BackToFront {
                    order.reverse();
                }
                let mut planes = 0;
                for &(_, i) in order.iter() {
                    let (_, lo, hi) = parts[i];
                    planes += march_records(
                        (lo, hi),
                        &frame,
                        self.spacing,
                        self.extent,
                        setup,
                        stop,
                        index * images_per_block + setup.axis.unwrap_or(0),
                        &mut self.scratch,
                        draws,
                        slabs,
                    );
                }
                pieces += planes;
                with_slices += usize::from(planes > 0);
                continue;
            }
            self.slices.clear();
            match setup.axis {
                None => slicing::image_aligned_in(
                    occupied.0,
                    occupied.1,
                    setup.forward,
                    setup.step,
                    setup.near_limit,
                    &mut self.slices,
                ),
                Some(axis) => object_slices(
                    grid,
                    b,
                    occupied,
                    axis,
                    setup.subdivision,
                    self.dims,
                    self.spacing,
                    self.extent,
                    setup.eye,
                    setup.forward,
                    &mut self.slices,
                ),
            }
            if self.compositing == Order::FrontToBack {
                self.slices.reverse();
            }
            if self.slices.is_empty() {
                continue;
            }
            pieces += self.slices.len();
            with_slices += 1;
            let (spacing, extent, axis) = (self.spacing, self.extent, setup.axis);
            // One draw per run of slices in the same slab (one run without slabs).
            let eye_depth = setup.forward.dot(setup.eye);
            let slab_of = |s: &Slice| match setup.slab {
                None => 0,
                Some(thickness) => {
                    let depth = if axis.is_none() {
                        s.offset - eye_depth
                    } else {
                        s.offset
                    };
                    (depth / thickness).floor() as i64
                }
            };
            let mut start = 0;
            while start < self.slices.len() {
                let slab = slab_of(&self.slices[start]);
                let mut end = start + 1;
                while end < self.slices.len() && slab_of(&self.slices[end]) == slab {
                    end += 1;
                }
                let first = self.scratch.len() as u32;
                slicing::triangulate(&self.slices[start..end], &mut self.scratch, |p, _| {
                    block_vertex(p, &frame, spacing, extent, axis)
                });
                let count = self.scratch.len() as u32 - first;
                draws.push((index * images_per_block + axis.unwrap_or(0), first, count));
                slabs.push(slab);
                start = end;
            }
        }
        (pieces, with_slices)
    }

    /// Puts `draws` (one per block and slab, blocks in visibility order) in slab order, blocks
    /// still in order within a slab, with their vertices moved to match, and returns after which
    /// draws a slab ends. Slabs are depth ranges: drawing every block's part of one slab before
    /// the next is a valid front-to-back order (the cells slab ∩ block, by slab then by block,
    /// are in visibility order), and lets a mark between slabs stop rays inside blocks.
    fn order_by_slab(&mut self, draws: &mut Vec<(usize, u32, u32)>, slabs: &[i64]) -> Vec<bool> {
        let mut by_slab: Vec<usize> = (0..draws.len()).collect();
        by_slab.sort_by_key(|&i| slabs[i]);
        self.reordered.clear();
        let mut sorted = Vec::with_capacity(draws.len());
        let mut ends = vec![false; draws.len()];
        for (n, &i) in by_slab.iter().enumerate() {
            let (set, first, count) = draws[i];
            let at = self.reordered.len() as u32;
            self.reordered
                .extend_from_slice(&self.scratch[first as usize..(first + count) as usize]);
            sorted.push((set, at, count));
            ends[n] = by_slab.get(n + 1).is_none_or(|&j| slabs[j] != slabs[i]);
        }
        std::mem::swap(&mut self.scratch, &mut self.reordered);
        *draws = sorted;
        ends
    }

    /// Draws `draws` (whose vertices are in `scratch`) in as many submissions as the vertex
    /// buffer needs. The frame's first pass clears the target. With a mark pass, a mark follows
    /// every draw `mark_after` names but the last, and `readback` (a mark, and the mask copied
    /// to the host) follows the last.
    #[allow(clippy::too_many_arguments)] // the renderer's fields, borrowed apart
    fn draw_passes(
        frame: &mut Frame,
        vertices: &mut GpuBuffer,
        pipeline: &SlicePipeline,
        sets: &SourceSets,
        marker: Option<&MarkPass>,
        target: &GpuImage,
        scratch: &[SliceVertex],
        draws: &[(usize, u32, u32)],
        mark_after: &[bool],
        push: &SlicePushConstants,
        clear: [f32; 4],
        readback: Option<(&GpuImage, &GpuBuffer)>,
        totals: &mut PassTotals,
    ) -> Result<(), Error> {
        if draws.is_empty() && totals.passes > 0 {
            return Ok(());
        }
        let capacity = vertices.size() / VERTEX_BYTES;
        let mut next = 0;
        let mut first_round = true;
        while next < draws.len() || first_round {
            first_round = false;
            let base = draws.get(next).map_or(0, |d| d.1);
            let mut end = next;
            while end < draws.len() && (draws[end].1 + draws[end].2 - base) as u64 <= capacity {
                end += 1;
            }
            if end == next && next < draws.len() {
                return Err(Error::Scene(format!(
                    "one block's {} slice vertices exceed the vertex buffer of {capacity} (a finer step than the renderer was made for?)",
                    draws[next].2
                )));
            }
            let count = draws[next..end].iter().map(|d| d.2).sum::<u32>() as usize;
            let bytes: &[u8] = bytemuck::cast_slice(&scratch[base as usize..base as usize + count]);
            vertices.mapped_mut()[..bytes.len()].copy_from_slice(bytes);
            let pass: Vec<(usize, u32, u32)> = draws[next..end]
                .iter()
                .map(|&(set, first, n)| (set, first - base, n))
                .collect();
            let last_pass = end == draws.len();
            frame.begin()?;
            frame.begin_timing();
            match marker {
                None => frame.draw_slices(
                    pipeline,
                    sets,
                    vertices,
                    &pass,
                    push,
                    totals.passes == 0,
                    clear,
                ),
                Some(marker) => {
                    if pass.is_empty() && totals.passes == 0 {
                        frame.draw_slices(pipeline, sets, vertices, &[], push, true, clear);
                    }
                    // Runs of draws up to a mark; each mark looks only where its run drew.
                    let ends = &mark_after[next..end];
                    let mut drawn_area = totals.scissor;
                    let mut start = 0;
                    while start < pass.len() {
                        let mut stop = start;
                        while stop + 1 < pass.len() && !ends[stop] {
                            stop += 1;
                        }
                        let run = &pass[start..=stop];
                        let first = totals.passes == 0 && start == 0;
                        frame.draw_slices(pipeline, sets, vertices, run, push, first, clear);
                        let (a, z) = (run[0], run[run.len() - 1]);
                        drawn_area = footprint(
                            &scratch[(base + a.1) as usize..(base + z.1 + z.2) as usize],
                            totals,
                        );
                        if ends[stop] && next + stop + 1 < draws.len() {
                            frame.mark_opaque(marker, target, drawn_area);
                        }
                        start = stop + 1;
                    }
                    if let (true, Some((depth, buffer))) = (last_pass, readback) {
                        frame.mark_opaque(marker, target, drawn_area);
                        frame.copy_mask_to_buffer(depth, buffer);
                    }
                }
            }
            frame.end_timing();
            totals.cpu += totals.mark.elapsed();
            let timing = frame.submit_and_wait()?;
            totals.mark = Instant::now();
            if let Some(ms) = timing.gpu_ms {
                totals.gpu_ms = Some(totals.gpu_ms.unwrap_or(0.0) + ms);
            }
            if let Some(n) = timing.fragments {
                totals.fragments = Some(totals.fragments.unwrap_or(0) + n);
            }
            if let Some(n) = timing.samples_passed {
                totals.shaded = Some(totals.shaded.unwrap_or(0) + n);
            }
            totals.vertices += count as u32;
            totals.passes += 1;
            next = end;
        }
        Ok(())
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
}

/// How a frame cuts its slices.
struct SliceSetup {
    /// Object-aligned: the stack.
    axis: Option<usize>,
    subdivision: u32,
    forward: DVec3,
    eye: DVec3,
    /// World distance between image-aligned slices.
    step: f64,
    /// Slices nearer than this (along `forward`) are dropped.
    near_limit: f64,
    /// Early termination: the depth (world units from the eye along the slicing direction) of
    /// the slabs the frame is drawn in, a mark after each.
    slab: Option<f64>,
    /// Marched blocks: the pixel ray's change per unit of NDC x and y (y down), each with
    /// 2 / the image's side in pixels in w.
    ray_right: [f32; 4],
    ray_down: [f32; 4],
    /// Marched blocks: which planes exist.
    planes: MarchPlanes,
}

/// The planes marched blocks sample: plane k at offset `origin + k·spacing` along `normal`
/// (which points away from the eye), for k in `range`.
#[derive(Clone, Copy, Debug)]
struct MarchPlanes {
    normal: DVec3,
    spacing: f64,
    origin: f64,
    range: (i64, i64),
}

/// What a frame's submissions add up to.
struct PassTotals {
    gpu_ms: Option<f64>,
    fragments: Option<u64>,
    shaded: Option<u64>,
    /// CPU time, everything but waiting for the device.
    cpu: std::time::Duration,
    /// When the CPU last started working (after a wait).
    mark: Instant,
    passes: usize,
    vertices: u32,
    /// The volume box's footprint on screen: what a mark must cover when a chunk's own
    /// footprint is unknown.
    scissor: [u32; 4],
    view_proj: glam::Mat4,
    size: [u32; 2],
    /// The vertices are marched blocks' records, two slots each.
    marched: bool,
}

/// The early-termination mask as the host read it back, held as a summed-area table of the
/// pixels not (yet) marked opaque within the volume's footprint, so that a box's footprint is
/// tested in constant time.
struct OpaqueMask<'a> {
    unmarked: &'a [u32],
    size: [u32; 2],
    /// The footprint rectangle (x, y, width, height) the table covers.
    area: [usize; 4],
}

impl<'a> OpaqueMask<'a> {
    /// From `mask` (D16 texels of a `size` target, rows packed: 0 where marked), over `area`
    /// (nothing is drawn outside it); `table` is reused storage.
    fn new(mask: &[u8], size: [u32; 2], area: [u32; 4], table: &'a mut Vec<u32>) -> OpaqueMask<'a> {
        let width = size[0] as usize;
        let [ax, ay, aw, ah] = area.map(|a| a as usize);
        table.clear();
        table.resize((aw + 1) * (ah + 1), 0);
        for y in 0..ah {
            let mut row = 0;
            for x in 0..aw {
                let at = 2 * ((ay + y) * width + ax + x);
                row += u32::from(mask[at] != 0 || mask[at + 1] != 0);
                table[(y + 1) * (aw + 1) + x + 1] = table[y * (aw + 1) + x + 1] + row;
            }
        }
        OpaqueMask {
            unmarked: table,
            size,
            area: [ax, ay, aw, ah],
        }
    }

    /// The share of the area's pixels marked opaque.
    fn marked_share(&self) -> f64 {
        let [_, _, aw, ah] = self.area;
        let unmarked = self.unmarked[ah * (aw + 1) + aw] as f64;
        1.0 - unmarked / (aw * ah).max(1) as f64
    }

    /// Whether nothing drawn inside the world box [lo, hi] could show: every pixel of its
    /// footprint's bounding rectangle (a pixel wider each way) is opaque, or it is off the
    /// image. A box reaching behind the eye is never hidden.
    fn hides(&self, lo: DVec3, hi: DVec3, view_proj: &glam::Mat4) -> bool {
        let corners = (0..8).map(|i| slicing::box_corner(lo, hi, i));
        let Some((from, to)) = pixel_bounds(&view_proj.as_dmat4(), corners, self.size) else {
            return false;
        };
        // In table coordinates: the footprint rectangle's pixels, clipped to the area.
        let [ax, ay, aw, ah] = self.area;
        let ([x0, y0], [x1, y1]) =
            pixel_span(from, to, [ax as f64, ay as f64], [aw as f64, ah as f64]);
        if x0 >= x1 || y0 >= y1 {
            return true;
        }
        let t = |x: usize, y: usize| self.unmarked[y * (aw + 1) + x];
        t(x1, y1) + t(x0, y0) - t(x1, y0) - t(x0, y1) == 0
    }
}

/// Where `points` fall in a `size` image under `view_proj`, in pixels: the least and greatest
/// x and y, or `None` if a point is at or behind the eye.
fn pixel_bounds(
    view_proj: &glam::DMat4,
    points: impl IntoIterator<Item = DVec3>,
    size: [u32; 2],
) -> Option<([f64; 2], [f64; 2])> {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in points {
        let clip = *view_proj * p.extend(1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        for a in 0..2 {
            let pixel = (clip[a] / clip.w * 0.5 + 0.5) * size[a] as f64;
            lo[a] = lo[a].min(pixel);
            hi[a] = hi[a].max(pixel);
        }
    }
    Some((lo, hi))
}

/// The pixels [from, to) of bounds (lo, hi), a pixel wider each way (rasterisation covers pixel
/// centres inside), relative to `origin` and clipped to `limit`.
fn pixel_span(
    lo: [f64; 2],
    hi: [f64; 2],
    origin: [f64; 2],
    limit: [f64; 2],
) -> ([usize; 2], [usize; 2]) {
    let from =
        std::array::from_fn(|a| (lo[a].floor() - 1.0 - origin[a]).clamp(0.0, limit[a]) as usize);
    let to =
        std::array::from_fn(|a| (hi[a].ceil() + 1.0 - origin[a]).clamp(0.0, limit[a]) as usize);
    (from, to)
}

/// The scissor (x, y, width, height) that holds every pixel `points` can cover; the whole image
/// if one is behind the eye.
fn scissor_around(
    view_proj: &glam::Mat4,
    points: impl IntoIterator<Item = DVec3>,
    size: [u32; 2],
) -> [u32; 4] {
    let Some((lo, hi)) = pixel_bounds(&view_proj.as_dmat4(), points, size) else {
        return [0, 0, size[0], size[1]];
    };
    let (from, to) = pixel_span(lo, hi, [0.0; 2], size.map(f64::from));
    if to[0] <= from[0] || to[1] <= from[1] {
        return [0, 0, 1, 1];
    }
    [from[0], from[1], to[0] - from[0], to[1] - from[1]].map(|v| v as u32)
}

/// Where the triangles `vertices` can draw: a mark after them need look nowhere else.
fn footprint(vertices: &[SliceVertex], totals: &PassTotals) -> [u32; 4] {
    if totals.marched {
        // Records: the corners of each visible box.
        let points = vertices.chunks_exact(MARCH_RECORD_SLOTS).flat_map(|r| {
            let lo = DVec3::new(r[0][0] as f64, r[0][1] as f64, r[0][2] as f64);
            let hi = DVec3::new(r[0][4] as f64, r[0][5] as f64, r[0][6] as f64);
            (0..8).map(move |i| slicing::box_corner(lo, hi, i))
        });
        return scissor_around(&totals.view_proj, points, totals.size);
    }
    let points = vertices
        .iter()
        .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64));
    scissor_around(&totals.view_proj, points, totals.size)
}

/// Where the volume box can draw: slices lie inside it, so no mark need look elsewhere.
fn volume_scissor(view_proj: &glam::Mat4, extent: [f64; 3], size: [u32; 2]) -> [u32; 4] {
    let half = DVec3::from(extent) / 2.0;
    scissor_around(
        view_proj,
        (0..8).map(|i| slicing::box_corner(-half, half, i)),
        size,
    )
}

/// Merges each run of draws of the same descriptor set over adjacent vertices (no mark between
/// them) into one draw: lavapipe charges tens of microseconds a draw, whatever its size.
/// Returns `mark_after` for the merged draws.
fn coalesce_draws(draws: &mut Vec<(usize, u32, u32)>, mark_after: Vec<bool>) -> Vec<bool> {
    let mut merged: Vec<(usize, u32, u32)> = Vec::with_capacity(draws.len());
    let mut marks: Vec<bool> = Vec::with_capacity(draws.len());
    for (&(set, first, count), &mark) in draws.iter().zip(&mark_after) {
        match (merged.last_mut(), marks.last_mut()) {
            (Some(last), Some(last_mark))
                if last.0 == set && last.1 + last.2 == first && !*last_mark =>
            {
                last.2 += count;
                *last_mark = mark;
            }
            _ => {
                merged.push((set, first, count));
                marks.push(mark);
            }
        }
    }
    *draws = merged;
    marks
}

/// Reverses the drawing order of `draws` (and the quads within each) in place, for front-to-back
/// compositing of geometry that was built back to front. Quads are 6 vertices.
fn reverse_draws(vertices: &mut Vec<SliceVertex>, draws: &mut Vec<(usize, u32, u32)>) {
    let mut reordered = Vec::with_capacity(vertices.len());
    let mut new_draws = Vec::with_capacity(draws.len());
    for &(set, first, count) in draws.iter().rev() {
        let start = reordered.len() as u32;
        let quads = &vertices[first as usize..(first + count) as usize];
        for quad in quads.chunks_exact(VERTICES_PER_QUAD as usize).rev() {
            reordered.extend_from_slice(quad);
        }
        new_draws.push((set, start, count));
    }
    *vertices = reordered;
    *draws = new_draws;
}

/// Object-aligned quads of block `b` perpendicular to `axis`: every global slice position
/// x = i + j/k (in voxel indices, from the first to the last voxel centre) that the block owns
/// (half-open, the last block closed) and its visible part (lo, hi) holds, far to near, each
/// spanning that part.
#[allow(clippy::too_many_arguments)]
fn object_slices(
    grid: &BlockGrid,
    b: BlockIndex,
    (lo, hi): (DVec3, DVec3),
    axis: usize,
    k: u32,
    dims: [usize; 3],
    spacing: [f64; 3],
    extent: [f64; 3],
    eye: DVec3,
    forward: DVec3,
    out: &mut Vec<Slice>,
) {
    let o = grid.origin(b)[axis];
    let c = grid.cells(b)[axis];
    let last = b[axis] + 1 == grid.counts()[axis] || dims[axis] == 1;
    let (first, end) = (o * k as usize, (o + c) * k as usize + usize::from(last));
    let direction = if forward[axis] >= 0.0 { 1.0 } else { -1.0 };
    for n in first..end {
        let x = n as f64 / k as f64;
        let coordinate = (x + 0.5) * spacing[axis] - extent[axis] / 2.0;
        // Positions the block owns outside its visible part would draw nothing.
        let slack = 1e-9 * spacing[axis];
        if coordinate < lo[axis] - slack || coordinate > hi[axis] + slack {
            continue;
        }
        let mut quad = slicing::axis_quad(lo, hi, axis, coordinate, 0.0);
        quad.offset = (coordinate - eye[axis]) * direction;
        out.push(quad);
    }
    out.sort_by(|a, b| b.offset.total_cmp(&a.offset));
}

/// Marched blocks: appends one record (`MARCH_RECORD_SLOTS` vertex slots) per depth slab that
/// the planes through the visible box `(lo, hi)` fall in (one without slabs), front to back,
/// with a draw of descriptor set `set` and its slab each, and returns how many planes the box
/// holds.
#[allow(clippy::too_many_arguments)]
fn march_records(
    (lo, hi): (DVec3, DVec3),
    frame: &BlockFrame,
    spacing: [f64; 3],
    extent: [f64; 3],
    setup: &SliceSetup,
    stop: f32,
    set: usize,
    out: &mut Vec<SliceVertex>,
    draws: &mut Vec<(usize, u32, u32)>,
    slabs: &mut Vec<i64>,
) -> usize {
    // The planes whose offsets lie in [min, max) over the box's corners (what slicing cuts),
    // and one more each way: which box a plane sample belongs to is decided per pixel, where
    // neighbours agree to the bit; this range only has to hold it.
    let MarchPlanes {
        normal: n,
        spacing: step,
        origin,
        range: (lowest, highest),
    } = setup.planes;
    let depths = (0..8).map(|i| n.dot(slicing::box_corner(lo, hi, i)) - origin);
    let (t_min, t_max) = depths.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    });
    let exact = ((t_min / step).ceil() as i64).max(lowest)
        ..=((t_max / step).ceil() as i64 - 1).min(highest);
    if exact.is_empty() {
        return 0;
    }
    let (first, last) = (
        (exact.start() - 1).max(lowest),
        (exact.end() + 1).min(highest),
    );
    // tex = world · scale + offset: block_vertex's map, which is affine per axis.
    let scale: [f64; 3] =
        std::array::from_fn(|a| 1.0 / (spacing[a] * frame.step * frame.extent[a]));
    let offset: [f64; 3] = std::array::from_fn(|a| {
        ((extent[a] / 2.0 / spacing[a] - 0.5 - frame.origin[a]) / frame.step + 0.5)
            / frame.extent[a]
    });
    let eye_depth = n.dot(setup.eye) - origin;
    let slab_of = |k: i64| match setup.slab {
        None => 0,
        Some(thickness) => ((k as f64 * step - eye_depth) / thickness).floor() as i64,
    };
    // Stacks: the block's layers along the axis (stack_coordinate in march_body.glsl).
    let layers = setup.axis.map_or(0.0, |a| frame.extent[a]);
    let mut record = |from: i64, to: i64| {
        let at = out.len() as u32;
        out.push([
            lo.x as f32,
            lo.y as f32,
            lo.z as f32,
            from as f32,
            hi.x as f32,
            hi.y as f32,
            hi.z as f32,
            to as f32,
            scale[0] as f32,
            scale[1] as f32,
            scale[2] as f32,
            stop,
        ]);
        let ([rx, ry, rz, sx], [dx, dy, dz, sy]) = (setup.ray_right, setup.ray_down);
        out.push([
            offset[0] as f32,
            offset[1] as f32,
            offset[2] as f32,
            step as f32,
            rx,
            ry,
            rz,
            sx,
            dx,
            dy,
            dz,
            sy,
        ]);
        let f = setup.forward;
        let mut planes = [0.0; 12];
        planes[..5].copy_from_slice(&[
            f.x as f32,
            f.y as f32,
            f.z as f32,
            origin as f32,
            layers as f32,
        ]);
        out.push(planes);
        draws.push((set, at, MARCH_RECORD_SLOTS as u32));
        slabs.push(slab_of(from));
    };
    let mut from = first;
    while from <= last {
        let slab = slab_of(from);
        let mut to = from;
        while to < last && slab_of(to + 1) == slab {
            to += 1;
        }
        record(from, to);
        from = to + 1;
    }
    (exact.end() - exact.start() + 1) as usize
}

/// The world box of block `b`'s cells [from, to) (block-relative voxels): from voxel centre to
/// voxel centre, except that the volume's outer half voxel belongs to the blocks on its faces.
/// Boxes that share a face compute it the same way, so their faces are equal to the bit.
fn cells_box(
    grid: &BlockGrid,
    b: BlockIndex,
    from: [usize; 3],
    to: [usize; 3],
    spacing: [f64; 3],
    extent: [f64; 3],
) -> (DVec3, DVec3) {
    let (lo, hi) = block_box(grid, b, spacing, extent);
    let (o, c) = (grid.origin(b), grid.cells(b));
    let world = |a: usize, i: usize| (i as f64 + 0.5) * spacing[a] - extent[a] / 2.0;
    let lo = DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
        if from[a] == 0 {
            lo[a]
        } else {
            world(a, o[a] + from[a])
        }
    }));
    let hi = DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
        if to[a] == c[a] {
            hi[a]
        } else {
            world(a, o[a] + to[a])
        }
    }));
    (lo, hi)
}

/// A slice vertex at world point `p` of a block: its texture coordinate in the block's image
/// (texel j sits at voxel index origin + j·step) and, for stacks, its fractional layer.
fn block_vertex(
    p: DVec3,
    frame: &BlockFrame,
    spacing: [f64; 3],
    extent: [f64; 3],
    axis: Option<usize>,
) -> SliceVertex {
    let local: [f64; 3] = std::array::from_fn(|a| {
        ((p[a] + extent[a] / 2.0) / spacing[a] - 0.5 - frame.origin[a]) / frame.step
    });
    let tex: [f64; 3] = std::array::from_fn(|a| (local[a] + 0.5) / frame.extent[a]);
    let layer = axis.map_or(0.0, |a| local[a]);
    [
        p.x as f32,
        p.y as f32,
        p.z as f32,
        0.0,
        tex[0] as f32,
        tex[1] as f32,
        tex[2] as f32,
        layer as f32,
        0.0,
        0.0,
        0.0,
        0.0,
    ]
}

/// Everything the renderer holds besides the block (or tile) images, as the device charges it:
/// target, depth mask, LUT, geometry, lighting, and the largest transient buffer (one layer of
/// upload staging, the LUT staging or the readback).
fn fixed_costs(
    gpu: &Gpu,
    images: &FixedImages,
    vertices: u64,
    largest_layer: u64,
    shaded: bool,
) -> Result<FixedCosts, Error> {
    let [width, height, _] = images.target.extent;
    let transient = [
        gpu.buffer_bytes(&staging_desc(largest_layer.max(1)))?,
        gpu.buffer_bytes(&staging_desc((LUT_ENTRIES * 8) as u64))?,
        gpu.buffer_bytes(&readback_desc(
            width,
            height,
            target_bytes_per_pixel(images.target.format),
        ))?,
    ];
    Ok(FixedCosts {
        items: vec![
            ("target".into(), gpu.image_bytes(images.target)?),
            (
                "depth mask".into(),
                images
                    .depth
                    .map(|d| gpu.image_bytes(d))
                    .transpose()?
                    .unwrap_or(0),
            ),
            ("lut".into(), gpu.image_bytes(images.lut)?),
            (
                "geometry".into(),
                gpu.buffer_bytes(&vertex_buffer_desc(vertices))?,
            ),
            (
                "opacity mask readback".into(),
                if images.mask_readback {
                    gpu.buffer_bytes(&mask_readback_desc(width, height))?
                } else {
                    0
                },
            ),
            (
                "lighting".into(),
                if shaded {
                    gpu.buffer_bytes(&lighting_desc())?
                } else {
                    0
                },
            ),
            (
                "staging (largest transient)".into(),
                transient.into_iter().max().unwrap_or(0),
            ),
        ],
    })
}

/// Plans the blocks of `grid` for `view` under the GPU's budget, counting everything that
/// will be resident. `costs` caches the device's charge per image extent.
#[allow(clippy::too_many_arguments)]
fn plan_blocks(
    gpu: &Arc<Gpu>,
    grid: &BlockGrid,
    errors: &[Vec<f64>],
    ranges: &[(f32, f32)],
    view: &View,
    mode: Mode,
    marched: bool,
    shaded: bool,
    max_geometry_bytes: u64,
    encoding: &Encoding,
    volume: &Volume,
    images: &FixedImages,
    costs: &mut HashMap<(Role, [usize; 3]), u64>,
    budget: u64,
) -> Result<Plan, Error> {
    let empty = blocking::empty_blocks(ranges, &view.tf, view.range);
    let mut largest_layer = 0u64;
    for id in (0..grid.len()).filter(|&id| !empty[id]) {
        let b = grid.index(id);
        for level in 0..=grid.log2() {
            for (role, e) in block_images(grid, b, level, mode, shaded) {
                if let std::collections::hash_map::Entry::Vacant(slot) = costs.entry((role, e)) {
                    slot.insert(gpu.image_bytes(&image_desc(
                        role,
                        e,
                        mode,
                        encoding.format,
                        "cost probe",
                    ))?);
                }
                largest_layer =
                    largest_layer.max((e[0] * e[1] * texel_bytes(role, encoding)) as u64);
            }
        }
    }
    let capacity = vertex_capacity(
        grid,
        &empty,
        mode,
        marched,
        volume.spacing(),
        volume.extent(),
        view.step_voxels * volume.min_spacing(),
        max_geometry_bytes,
    );
    let fixed = fixed_costs(gpu, images, capacity, largest_layer, shaded)?;
    let costs_ref = &*costs;
    let block_bytes = |b: BlockIndex, level: u32| -> u64 {
        block_images(grid, b, level, mode, shaded)
            .iter()
            .map(|k| costs_ref[k])
            .sum()
    };
    blocking::plan(grid, errors, &empty, budget, fixed.clone(), &block_bytes).map_err(|e| {
        let mut detail: Vec<String> = fixed
            .items
            .iter()
            .map(|(n, b)| format!("{n} {}", crate::units::format_bytes(*b)))
            .collect();
        detail.push(format!(
            "blocks at their coarsest {}",
            crate::units::format_bytes(e.minimum - fixed.total())
        ));
        Error::BudgetTooSmall {
            budget,
            minimum: e.minimum,
            detail: detail.join(", "),
        }
    })
}

/// Uploads every image of `blocks` through one staging buffer as large as the budget allows
/// (at most `MAX_STAGING`, at least one layer), packing many layers per submission, and frees it.
#[allow(clippy::too_many_arguments)] // one call site; the arguments are the renderer's own state
fn upload_blocks(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    blocks: &[ResidentBlock],
    volume: &Volume,
    plan: &Plan,
    mode: Mode,
    range: (f64, f64),
    encoding: &Encoding,
) -> Result<(), Error> {
    struct Job<'a> {
        image: &'a GpuImage,
        block: BlockIndex,
        axis: usize,
        role: Role,
        layers: usize,
        layer_bytes: u64,
    }
    let grid = &plan.grid;
    let axes = if mode == Mode::ObjectAligned { 3 } else { 1 };
    let jobs: Vec<Job> = blocks
        .iter()
        .flat_map(|block| {
            block.images.iter().enumerate().map(move |(n, image)| {
                let desc = image.desc();
                let role = if n < axes {
                    Role::Scalar
                } else {
                    Role::Gradient
                };
                let layers = if mode == Mode::ImageAligned {
                    desc.extent[2]
                } else {
                    desc.layers
                } as usize;
                let layer_bytes =
                    (desc.extent[0] * desc.extent[1]) as u64 * texel_bytes(role, encoding) as u64;
                let axis = if mode == Mode::ImageAligned { 2 } else { n % 3 };
                Job {
                    image,
                    block: grid.index(block.id),
                    axis,
                    role,
                    layers,
                    layer_bytes,
                }
            })
        })
        .collect();
    let layouts: Vec<(&GpuImage, usize, u64)> = jobs
        .iter()
        .map(|j| (j.image, j.layers, j.layer_bytes))
        .collect();
    let fill = |index: usize, layer: usize, out: &mut [u8]| {
        let job = &jobs[index];
        let level = plan.levels[grid.id(job.block)].expect("resident");
        let e = grid.extent(job.block, level);
        let (u, v) = ((job.axis + 1) % 3, (job.axis + 2) % 3);
        let w = e[u];
        let bpt = texel_bytes(job.role, encoding);
        use rayon::prelude::*;
        out.par_chunks_mut(w * bpt)
            .enumerate()
            .for_each(|(row, bytes)| {
                for (col, texel) in bytes.chunks_exact_mut(bpt).enumerate() {
                    let mut j = [0usize; 3];
                    j[job.axis] = layer;
                    j[u] = col;
                    j[v] = row;
                    match job.role {
                        Role::Scalar => {
                            encoding.write(blocking::texel(volume, plan, job.block, j), texel)
                        }
                        Role::Gradient => {
                            let g = crate::gradient::quantise(blocking::gradient_texel(
                                volume, plan, job.block, j, range,
                            ));
                            texel.copy_from_slice(&g.map(|c| c as u8));
                        }
                    }
                }
            });
    };
    upload_jobs(gpu, frame, &layouts, &fill)
}

/// Uploads every (image, layers, bytes per layer) of `jobs` through one staging buffer as large
/// as the budget allows (at most `MAX_STAGING`, at least one layer), packing many layers per
/// submission, and frees it. `fill(job, layer, out)` encodes one layer.
fn upload_jobs(
    gpu: &Arc<Gpu>,
    frame: &mut Frame,
    jobs: &[(&GpuImage, usize, u64)],
    fill: &dyn Fn(usize, usize, &mut [u8]),
) -> Result<(), Error> {
    let Some(largest) = jobs.iter().map(|j| j.2).max() else {
        return Ok(());
    };
    let total: u64 = jobs
        .iter()
        .map(|j| j.1 as u64 * j.2.next_multiple_of(STAGING_ALIGN))
        .sum();
    let mut size = gpu
        .available_bytes()
        .min(MAX_STAGING)
        .min(total)
        .max(largest);
    let mut staging = loop {
        match gpu.create_buffer(staging_desc(size)) {
            Ok(buffer) => break buffer,
            // Alignment can push the request just past what is left: shrink until it fits.
            Err(GpuError::OverBudget(_)) if size > largest => size = (size / 2).max(largest),
            Err(e) => return Err(e.into()),
        }
    };
    let capacity = staging.size();
    // (job, first layer, layers, staging offset) of the current batch.
    let mut batch: Vec<(usize, usize, usize, u64)> = Vec::new();
    let mut cursor = 0u64;
    let flush = |frame: &mut Frame,
                 staging: &GpuBuffer,
                 batch: &mut Vec<(usize, usize, usize, u64)>|
     -> Result<(), Error> {
        frame.begin()?;
        for &(job, first, count, offset) in batch.iter() {
            let (image, layers, _) = jobs[job];
            if first == 0 {
                frame.prepare_upload(image);
            }
            frame.copy_to_image(staging, offset, image, first as u32, count as u32);
            if first + count == layers {
                frame.finish_upload(image);
            }
        }
        frame.submit_and_wait()?;
        batch.clear();
        Ok(())
    };
    for (index, &(_, layers, layer_bytes)) in jobs.iter().enumerate() {
        for layer in 0..layers {
            let continues = batch
                .last()
                .is_some_and(|&(j, f, c, _)| j == index && f + c == layer);
            let start = if continues {
                cursor
            } else {
                cursor.next_multiple_of(STAGING_ALIGN)
            };
            if start + layer_bytes > capacity {
                flush(frame, &staging, &mut batch)?;
                batch.push((index, layer, 1, 0));
            } else if continues {
                batch.last_mut().expect("continuing a run").2 += 1;
            } else {
                batch.push((index, layer, 1, start));
            }
            let (_, first, _, offset) = *batch.last().expect("just pushed");
            let at = offset + (layer - first) as u64 * layer_bytes;
            fill(
                index,
                layer,
                &mut staging.mapped_mut()[at as usize..(at + layer_bytes) as usize],
            );
            cursor = at + layer_bytes;
        }
    }
    if !batch.is_empty() {
        flush(frame, &staging, &mut batch)?;
    }
    drop(staging);
    Ok(())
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
    for (i, rgba) in crate::transfer::bake_optical_lut(&view.tf, LUT_ENTRIES)
        .into_iter()
        .enumerate()
    {
        for (c, value) in rgba.into_iter().enumerate() {
            let at = i * 8 + c * 2;
            bytes[at..at + 2].copy_from_slice(&half::f16::from_f32(value).to_bits().to_ne_bytes());
        }
    }
    frame.begin()?;
    frame.prepare_upload(lut);
    frame.copy_to_image(&staging, 0, lut, 0, 1);
    frame.finish_upload(lut);
    frame.submit_and_wait()?;
    Ok(())
}
