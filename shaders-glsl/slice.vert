#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Both modes: xyz is the world position, w the fractional stack layer (object-aligned only).
layout(location = 0) in vec4 in_vertex;
layout(location = 0) out vec3 out_world;
layout(location = 1) out float out_layer;

void main() {
    out_world = in_vertex.xyz;
    out_layer = in_vertex.w;
    gl_Position = pc.view_proj * vec4(in_vertex.xyz, 1.0);
}
