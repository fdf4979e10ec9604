//! Each pipeline's vertex input, mapped from the plain vertex types of `draw::vertices`: the
//! binding's stride and rate, and each attribute's location, format and offset.

use crate::draw::{MarchRecord, SliceVertex, TileVertex, SLOT_BYTES};
use ash::vk;

/// What a slice pipeline's vertex buffer holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum VertexKind {
    /// Marched records, one per instance (the box's corners come from `gl_VertexIndex`).
    Records,
    /// 2^{2N} tile vertices.
    Tiles,
    /// Slice vertices.
    Slices,
    /// Slice vertices whose back point the pre-integrated shaders read.
    SlicesWithBack,
}

/// The vertex buffer's binding and attributes for `kind`, from the proxy's vertex type.
pub(super) fn vertex_layout(
    kind: VertexKind,
) -> (
    [vk::VertexInputBindingDescription; 1],
    Vec<vk::VertexInputAttributeDescription>,
) {
    use std::mem::offset_of;
    let at =
        |location: u32, offset: usize, format: vk::Format| vk::VertexInputAttributeDescription {
            location,
            binding: 0,
            format,
            offset: offset as u32,
        };
    let (vec3, vec4) = (
        vk::Format::R32G32B32_SFLOAT,
        vk::Format::R32G32B32A32_SFLOAT,
    );
    let binding = |stride: usize, input_rate| vk::VertexInputBindingDescription {
        binding: 0,
        stride: stride as u32,
        input_rate,
    };
    match kind {
        // One record per instance; the box's corners come from gl_VertexIndex.
        VertexKind::Records => {
            let record = [
                offset_of!(MarchRecord, box_lo),
                offset_of!(MarchRecord, box_hi),
                offset_of!(MarchRecord, tex_scale),
                offset_of!(MarchRecord, tex_offset),
                offset_of!(MarchRecord, ray_right),
                offset_of!(MarchRecord, ray_down),
                offset_of!(MarchRecord, forward),
                offset_of!(MarchRecord, layers),
            ];
            let attributes = (0..8)
                .map(|i| {
                    let format = match i {
                        7 => vk::Format::R32G32B32A32_UINT,
                        _ => vec4,
                    };
                    at(i as u32, record[i], format)
                })
                .collect();
            let stride = std::mem::size_of::<MarchRecord>();
            ([binding(stride, vk::VertexInputRate::INSTANCE)], attributes)
        }
        VertexKind::Tiles => (
            [binding(SLOT_BYTES as usize, vk::VertexInputRate::VERTEX)],
            vec![
                at(0, offset_of!(TileVertex, position), vec3),
                at(1, offset_of!(TileVertex, first_uv), vec4),
                at(2, offset_of!(TileVertex, first_layer), vec4),
            ],
        ),
        VertexKind::Slices => (
            [binding(SLOT_BYTES as usize, vk::VertexInputRate::VERTEX)],
            vec![
                at(0, offset_of!(SliceVertex, position), vec3),
                at(1, offset_of!(SliceVertex, texture), vec4),
            ],
        ),
        // Only these pipelines read the back point (an unread attribute draws a warning).
        VertexKind::SlicesWithBack => (
            [binding(SLOT_BYTES as usize, vk::VertexInputRate::VERTEX)],
            vec![
                at(0, offset_of!(SliceVertex, position), vec3),
                at(1, offset_of!(SliceVertex, texture), vec4),
                at(2, offset_of!(SliceVertex, back_texture), vec4),
            ],
        ),
    }
}
