#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Image-aligned slices through one 3D image: one trilinear fetch.
layout(set = 0, binding = 0) uniform sampler3D volume_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;

layout(location = 0) in vec3 world;
layout(location = 1) in float layer;
layout(location = 0) out vec4 out_colour;

void main() {
    vec3 tex = world * pc.inv_extent.xyz + 0.5;
    out_colour = classify(texture(volume_tex, tex).r, world, lut_tex);
}
