#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Marched blocks (both modes): one instance per block (or part) and depth slab, drawn as the 36
// vertices of its visible box. Only the box's back faces are rasterised (the pipeline culls
// front faces), so every pixel whose ray meets the box gets exactly one fragment, also when the
// eye is inside the box. The instance's data go to the fragment shader unchanged; the
// fragment shader takes its ray from the pixel, not from the face.
layout(location = 0) in vec4 in_box_lo;      // xyz: the visible box's least corner; w: first plane
layout(location = 1) in vec4 in_box_hi;      // xyz: its greatest corner; w: last plane
layout(location = 2) in vec4 in_tex_scale;   // tex = world * xyz + offset; w: the opacity to stop at (> 1: back to front)
layout(location = 3) in vec4 in_tex_offset;  // xyz: the offset; w: world distance between planes
layout(location = 4) in vec4 in_ray_right;   // the pixel ray's change per NDC x; w: 2 / width
layout(location = 5) in vec4 in_ray_down;    // per NDC y (downwards); w: 2 / height
layout(location = 6) in vec4 in_forward;     // xyz: the camera's forward; w: offset of plane 0
layout(location = 7) in uvec4 in_layers;     // x: (stacks) the block's layers along the axis; y: the plane stride; zw: the leap cells' bits
layout(location = 1) flat out vec4 out_box_lo;
layout(location = 2) flat out vec4 out_box_hi;
layout(location = 3) flat out vec4 out_tex_scale;
layout(location = 4) flat out vec4 out_tex_offset;
layout(location = 5) flat out vec4 out_ray_right;
layout(location = 6) flat out vec4 out_ray_down;
layout(location = 7) flat out vec4 out_forward;
layout(location = 8) flat out uvec4 out_layers;

// Corner bits (x = 1, y = 2, z = 4) of the box's 12 triangles, each face wound counter-clockwise
// seen from outside.
const int CORNERS[36] = int[36](
    0, 4, 6, 0, 6, 2,   // x = lo
    1, 3, 7, 1, 7, 5,   // x = hi
    0, 1, 5, 0, 5, 4,   // y = lo
    2, 6, 7, 2, 7, 3,   // y = hi
    0, 2, 3, 0, 3, 1,   // z = lo
    4, 5, 7, 4, 7, 6    // z = hi
);

void main() {
    int c = CORNERS[gl_VertexIndex];
    vec3 pick = vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1));
    vec3 world = mix(in_box_lo.xyz, in_box_hi.xyz, pick);
    out_box_lo = in_box_lo;
    out_box_hi = in_box_hi;
    out_tex_scale = in_tex_scale;
    out_tex_offset = in_tex_offset;
    out_ray_right = in_ray_right;
    out_ray_down = in_ray_down;
    out_forward = in_forward;
    out_layers = in_layers;
    gl_Position = pc.view_proj * vec4(world, 1.0);
    // At depth 0.5 like the slices, so the early-termination mask rejects it where opaque.
    gl_Position.z = 0.5 * gl_Position.w;
}
