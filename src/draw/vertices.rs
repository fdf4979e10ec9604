//! What each proxy puts in the vertex buffer, as plain `#[repr(C)]` types the shaders' inputs
//! mirror: slice vertices (image- and object-aligned), 2^{2N} tile vertices, marched blocks'
//! instance records and outline vertices. The first three share one draw list of 48-byte
//! slots; `vk::vertices` maps these types to each pipeline's vertex input.

use bytemuck::{Pod, Zeroable};

/// One slot of the slice vertex buffer: a slice or tile vertex, or a third of a marched record.
pub type Slot = [f32; 12];
/// Bytes of a slot.
pub const SLOT_BYTES: u32 = std::mem::size_of::<Slot>() as u32;

/// An image- or object-aligned slice vertex (slice.vert).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SliceVertex {
    /// World position (location 0).
    pub position: [f32; 3],
    pub _pad: f32,
    /// The block's normalised texture coordinate (location 1, xyz).
    pub texture: [f32; 3],
    /// Object-aligned: the fractional stack layer (location 1, w).
    pub layer: f32,
    /// Pre-integrated: the texture coordinate where the ray through this vertex meets the next
    /// plane behind it (location 2, xyz; post-classified shaders do not read it).
    pub back_texture: [f32; 3],
    /// Pre-integrated, object-aligned: that point's fractional layer (location 2, w).
    pub back_layer: f32,
}

/// A 2^{2N} slab vertex (tile.vert): the two stored slices' tiles, each at its own coordinate.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TileVertex {
    /// World position (location 0).
    pub position: [f32; 3],
    pub _pad: f32,
    /// The first and second tile's in-plane coordinates (location 1).
    pub first_uv: [f32; 2],
    pub second_uv: [f32; 2],
    /// Their layers in their group images, and eq. 8's weight of the second (location 2).
    pub first_layer: f32,
    pub second_layer: f32,
    pub weight: f32,
    pub _unused: f32,
}

/// A marched block's instance record (march.vert's eight inputs, locations 0–7: seven vec4 and
/// one uvec4).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct MarchRecord {
    /// The visible box's least corner, and the first plane index it may hold.
    pub box_lo: [f32; 3],
    pub first_plane: f32,
    /// Its greatest corner, and the last plane index.
    pub box_hi: [f32; 3],
    pub last_plane: f32,
    /// tex = world · scale + offset; the opacity a front-to-back ray stops at (> 1: back to
    /// front).
    pub tex_scale: [f32; 3],
    pub stop: f32,
    pub tex_offset: [f32; 3],
    /// World distance between planes.
    pub plane_spacing: f32,
    /// The pixel ray's change per unit of NDC x and y (y down), each with 2 / the image's side.
    pub ray_right: [f32; 4],
    pub ray_down: [f32; 4],
    /// The ray at NDC (0, 0) (the camera's forward unless its centre is shifted), and the
    /// offset of plane 0 along the slicing direction.
    pub forward: [f32; 3],
    pub plane_origin: f32,
    /// Stacks: the block's layers along the axis (location 7 is `uvec4`).
    pub layers: u32,
    /// The stride between the global planes the block samples (`Sampling::PerBlock`: its
    /// level's voxel step; 1 samples every plane).
    pub stride: u32,
    /// Leaping: bit (z·4 + y)·4 + x says whether cell (x, y, z) of the box's 4³ leap cells may
    /// be visible (`classify::leap_mask`); all ones leaps nowhere.
    pub leap: [u32; 2],
    pub _unused: [f32; 4],
}

/// Slots a `MarchRecord` takes in the vertex buffer.
pub const MARCH_RECORD_SLOTS: usize =
    std::mem::size_of::<MarchRecord>() / std::mem::size_of::<Slot>();

const _: () = assert!(std::mem::size_of::<SliceVertex>() == std::mem::size_of::<Slot>());
const _: () = assert!(std::mem::size_of::<TileVertex>() == std::mem::size_of::<Slot>());
const _: () = assert!(std::mem::size_of::<MarchRecord>() == 3 * std::mem::size_of::<Slot>());

/// A block-outline line vertex (outline.vert).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct OutlineVertex {
    /// World position (location 0).
    pub position: [f32; 3],
    pub _pad: f32,
    /// Colour, not premultiplied (location 1).
    pub colour: [f32; 4],
}

impl SliceVertex {
    pub fn slot(self) -> Slot {
        bytemuck::cast(self)
    }
}

impl TileVertex {
    pub fn slot(self) -> Slot {
        bytemuck::cast(self)
    }
}

impl MarchRecord {
    pub fn slots(self) -> [Slot; MARCH_RECORD_SLOTS] {
        bytemuck::cast(self)
    }
}

/// The world position of a slice or tile vertex slot (both begin with it).
pub fn slot_position(slot: &Slot) -> [f32; 3] {
    bytemuck::cast::<Slot, SliceVertex>(*slot).position
}
