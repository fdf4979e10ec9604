#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Object-aligned slices from one of a block's three 2D-array stacks. A stored slice is one
// bilinear fetch; an intermediate slice at layer i + t mixes layers i and i + 1 with the
// constant weight t (paper eq. 8: two fetches in one pass, no extra memory).
layout(set = 0, binding = 0) uniform sampler2DArray stack_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 0) out vec4 out_colour;

void main() {
    int axis = int(pc.eye.w + 0.5);
    // Each stack's layers are images of the other two axes in cyclic order (x: yz, y: zx, z: xy).
    vec2 uv = axis == 0 ? tex.yz : (axis == 1 ? tex.zx : tex.xy);
    float base = floor(tex.w + 1e-4);
    float t = clamp(tex.w - base, 0.0, 1.0);
    float s0 = texture(stack_tex, vec3(uv, base)).r;
    float s1 = t > 0.0 ? texture(stack_tex, vec3(uv, base + 1.0)).r : s0;
    out_colour = classify(mix(s0, s1, t), world, lut_tex);
}
