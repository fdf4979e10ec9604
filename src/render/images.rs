//! What each device resource is: block image roles and descriptions, the fixed images the
//! plan counts, and the buffer descriptions (vertices, staging, readback, mask readback,
//! lighting).

use super::encoding::Encoding;
use crate::blocking::{BlockGrid, BlockIndex};
use crate::draw::SLOT_BYTES;
use crate::residency::Category;
use crate::scene::Mode;
use crate::vk::{BufferDesc, BufferLocation, BufferUsageFlags, Format, ImageDesc};

pub(super) const VERTEX_BYTES: u64 = SLOT_BYTES as u64;

/// The layer size (width, height) of stack `axis` of an image of `extent`: the other two axes in
/// cyclic order, as stack.frag samples them (x: yz, y: zx, z: xy).
pub(super) fn stack_layer_size(extent: [usize; 3], axis: usize) -> [usize; 2] {
    [extent[(axis + 1) % 3], extent[(axis + 2) % 3]]
}

/// What a block image holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Role {
    /// The volume's value (of every channel drawn together, packed as components).
    Scalar,
    /// Layout B (`ChannelLayout::Separate`): channel `c` alone, one component.
    Channel(u8),
    /// Gradient direction and magnitude (RGBA8_SNORM), for shading.
    Gradient,
}

pub(super) const GRADIENT_FORMAT: Format = Format::R8G8B8A8_SNORM;

/// The early-termination mask: only 0 and 1 are ever stored; D16 is the depth format every
/// device supports.
pub(super) const DEPTH_FORMAT: Format = Format::D16_UNORM;

/// The scalar roles each block holds: the one scalar image (a plain volume, or channels packed
/// as components), or in layout B one image for each channel of `shown`.
pub(super) fn scalar_roles(separate: bool, shown: &[bool]) -> Vec<Role> {
    match separate {
        false => vec![Role::Scalar],
        true => (0..shown.len())
            .filter(|&c| shown[c])
            .map(|c| Role::Channel(c as u8))
            .collect(),
    }
}

/// The images a block at `level` needs, scalars first (one per role of `scalars`, in order):
/// one 3D image, or three stacks (as 2D arrays: width, height, layers), and as many gradient
/// images when shaded.
pub(super) fn block_images(
    grid: &BlockGrid,
    b: BlockIndex,
    level: u32,
    (mode, shaded): (Mode, bool),
    scalars: &[Role],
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
    let gradient = shaded.then_some(Role::Gradient);
    scalars
        .iter()
        .copied()
        .chain(gradient)
        .flat_map(|role| extents.iter().map(move |&e| (role, e)))
        .collect()
}

/// Images per block: one 3D image or three stacks for each scalar role, and as many gradient
/// images when shaded.
pub(super) fn images_per_block(axes: usize, shaded: bool, scalars: &[Role]) -> usize {
    axes * (scalars.len() + shaded as usize)
}

pub(super) fn image_desc(
    role: Role,
    extent: [usize; 3],
    mode: Mode,
    scalar_format: Format,
    name: &str,
) -> ImageDesc {
    let [w, h, d] = extent.map(|x| x as u32);
    let (format, category) = match (role, mode) {
        (Role::Scalar | Role::Channel(_), Mode::ImageAligned) => (scalar_format, Category::Volume),
        (Role::Scalar | Role::Channel(_), Mode::ObjectAligned) => (scalar_format, Category::Stacks),
        (Role::Gradient, _) => (GRADIENT_FORMAT, Category::Gradients),
    };
    match mode {
        Mode::ImageAligned => ImageDesc::new_3d(format, [w, h, d], category, name),
        Mode::ObjectAligned => ImageDesc::new_2d_array(format, [w, h], d, category, name),
    }
}

pub(super) fn texel_bytes(role: Role, encoding: &Encoding) -> usize {
    match role {
        Role::Scalar | Role::Channel(_) => encoding.bytes_per_voxel,
        Role::Gradient => 4,
    }
}

/// The images the renderer holds besides the blocks, for the plan to count.
#[derive(Clone)]
pub(super) struct FixedImages {
    pub(super) target: ImageDesc,
    pub(super) lut: ImageDesc,
    /// The early-termination depth mask.
    pub(super) depth: Option<ImageDesc>,
    /// Max and min: the image the slices leave each pixel's extreme value in.
    pub(super) projection: Option<ImageDesc>,
    /// Occlusion culling: the host's copy of the mask.
    pub(super) mask_readback: bool,
}

/// The host's copy of the early-termination mask (D16, rows packed).
pub(super) fn mask_readback_desc(width: u32, height: u32) -> BufferDesc {
    BufferDesc {
        size: width as u64 * height as u64 * 2,
        usage: BufferUsageFlags::TRANSFER_DST,
        location: BufferLocation::Readback,
        category: Category::Target,
        name: "opacity mask readback".into(),
    }
}

/// Frames the renderer records ahead of the device: one drawn while the next is recorded.
pub const FRAMES_IN_FLIGHT: usize = 2;

/// The lighting uniform's bytes: light direction and the four terms (shading.glsl).
pub(super) const LIGHTING_BYTES: u64 = 32;

/// The bytes between the lighting buffer's slots: the lighting, aligned for a dynamic offset on
/// a device that wants offsets to be multiples of `alignment`.
pub(super) fn lighting_slot(alignment: u64) -> u64 {
    LIGHTING_BYTES.next_multiple_of(alignment.max(1))
}

/// The lighting uniform buffer: one slot per frame in flight.
pub(super) fn lighting_desc(alignment: u64) -> BufferDesc {
    BufferDesc {
        size: lighting_slot(alignment) * FRAMES_IN_FLIGHT as u64,
        usage: BufferUsageFlags::UNIFORM_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: "lighting".into(),
    }
}

pub(super) fn vertex_buffer_desc(vertices: u64) -> BufferDesc {
    BufferDesc {
        size: vertices * VERTEX_BYTES,
        usage: BufferUsageFlags::VERTEX_BUFFER,
        location: BufferLocation::Upload,
        category: Category::Geometry,
        name: "slice vertices".into(),
    }
}

pub(super) fn staging_desc(size: u64) -> BufferDesc {
    BufferDesc {
        size,
        usage: BufferUsageFlags::TRANSFER_SRC,
        location: BufferLocation::Upload,
        category: Category::Staging,
        name: "upload staging".into(),
    }
}

pub(super) fn readback_desc(width: u32, height: u32, bytes_per_pixel: usize) -> BufferDesc {
    BufferDesc {
        size: width as u64 * height as u64 * bytes_per_pixel as u64,
        usage: BufferUsageFlags::TRANSFER_DST,
        location: BufferLocation::Readback,
        category: Category::Staging,
        name: "readback".into(),
    }
}
