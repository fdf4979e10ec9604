#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 0) out vec3 out_world;

void main() {
    out_world = in_position;
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
}
