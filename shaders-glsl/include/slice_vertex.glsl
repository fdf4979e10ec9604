// The slice vertex shader of both modes, included by slice.vert and (PREINTEGRATED) by
// slice_pre.vert. in_tex.xyz: the block image's normalised texture coordinate at this vertex
// (affine in world space, so interpolation is exact); in_tex.w: the fractional layer of the
// block's stack (object-aligned only). PREINTEGRATED: in_back, the same for the point where the
// ray through the vertex meets the next plane behind it: on one plane that point is affine in
// the vertex too, so it interpolates exactly as well.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec4 in_tex;
layout(location = 0) out vec3 out_world;
layout(location = 1) out vec4 out_tex;
layout(location = 3) out float out_steps;
#ifdef PREINTEGRATED
layout(location = 2) in vec4 in_back;
layout(location = 2) out vec4 out_back;
#endif

void main() {
    out_world = in_position;
    out_tex = in_tex;
#ifdef PREINTEGRATED
    out_back = in_back;
#endif
    out_steps = ray_steps(in_position);
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
    // Every slice at depth 0.5: with early termination the mark pass writes 0 where a pixel is
    // opaque, and a LESS test rejects later slices there before shading. Geometry behind the
    // eye (w < 0) still fails the 0 <= z clip test.
    gl_Position.z = 0.5 * gl_Position.w;
}
