#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Image-aligned slices through a block's 3D image: one trilinear fetch.
layout(set = 0, binding = 0) uniform sampler3D volume_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 0) out vec4 out_colour;

void main() {
    out_colour = classify(texture(volume_tex, tex.xyz).r, world, lut_tex);
}
