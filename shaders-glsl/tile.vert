#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// 2^{2N} tiles: in_tex = (u, v) in the first layer's tile image, (u, v) in the second's;
// in_slices = (slot in the first image, slot in the second, mix weight t, unused).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec4 in_tex;
layout(location = 2) in vec4 in_slices;
layout(location = 0) out vec3 out_world;
layout(location = 1) out vec4 out_tex;
layout(location = 2) out vec4 out_slices;
layout(location = 3) out float out_steps;

void main() {
    out_world = in_position;
    out_tex = in_tex;
    out_slices = in_slices;
    out_steps = ray_steps(in_position);
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
    gl_Position.z = 0.5 * gl_Position.w;
}
