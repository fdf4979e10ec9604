#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"
#include "stack_fetch.glsl"

// Object-aligned slices under 2^{2N} blocking: the two stored slices around this one are tiles
// at their own resolutions, in two (possibly different) 2D-array images; each is sampled
// bilinearly at its own coordinates and the two are mixed with the constant weight t (eq. 8).
layout(set = 0, binding = BINDING_VOLUME) uniform sampler2DArray first_tex;
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
layout(set = 0, binding = BINDING_SECOND) uniform sampler2DArray second_tex;

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 2) in vec4 slices;
layout(location = 3) in float steps;
layout(location = 0) out vec4 out_colour;
layout(early_fragment_tests) in;

void main() {
    float s0 = texture(first_tex, vec3(tex.xy, slices.x)).r;
    vec4 tf = transfer(EQ8(s0, texture(second_tex, vec3(tex.zw, slices.y)).r, slices.z), lut_tex);
    out_colour = premultiply(tf.rgb, tf.a, steps);
}
