// Object-aligned slices from one of a block's three 2D-array stacks. A stored slice is one
// bilinear fetch; an intermediate slice at layer i + t mixes layers i and i + 1 with the
// constant weight t (paper eq. 8: two fetches in one pass, no extra memory). Shaded, the
// gradient stack is mixed the same way. PREINTEGRATED: a second such fetch where the pixel's ray
// meets the next slice behind this one, and the segment between the two through the
// pre-integration table. CHANNELS: up to four channels (channel_fetch.glsl).
// Included by stack*.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"
#include "stack_fetch.glsl"

layout(set = 0, binding = BINDING_VOLUME) uniform sampler2DArray stack_tex;
#ifdef CHANNELS
#define CHANNEL_SAMPLER sampler2DArray
#define STACK_CHANNELS
#include "channel_fetch.glsl"
#endif
#if defined(PREINTEGRATED) || defined(CHANNELS)
layout(set = 0, binding = BINDING_LUT) uniform sampler2D lut_tex;
#else
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
#endif
#ifdef SHADED
layout(set = 0, binding = BINDING_SECOND) uniform sampler2DArray gradient_tex;
#include "shading.glsl"
#endif

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 3) in float steps;
#ifdef PREINTEGRATED
// Where the pixel's ray meets the next slice behind this one: xyz its 3D texture coordinate,
// w its fractional layer.
layout(location = 2) in vec4 back_tex;
#endif
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

void main() {
    vec2 uv = stack_uv(tex.xyz, int(pc.eye.w + 0.5));
#if defined(CHANNELS) && defined(PROJECT)
    out_colour = clipped(world) ? vec4(0.0) : projected_channels(channels_at(stack_tex, uv, tex.w));
#elif defined(CHANNELS)
    out_colour = clipped(world) ? vec4(0.0)
                                : composite_channels(channels_at(stack_tex, uv, tex.w), lut_tex, steps);
#elif defined(PROJECT)
    out_colour = clipped(world) ? vec4(0.0) : projected(fetch_mixed(stack_tex, uv, tex.w).r);
#else
#ifdef PREINTEGRATED
    // This slice owns the segment behind it, as far as the next slice (`steps` long).
    vec2 back_uv = stack_uv(back_tex.xyz, int(pc.eye.w + 0.5));
    float front = fetch_mixed(stack_tex, uv, tex.w).r;
    vec4 tf = segment_table(front, fetch_mixed(stack_tex, back_uv, back_tex.w).r, lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, fetch_mixed(gradient_tex, 0.5 * (uv + back_uv),
                                       0.5 * (tex.w + back_tex.w)), world);
#endif
#else
    vec4 tf = transfer(fetch_mixed(stack_tex, uv, tex.w).r, lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, fetch_mixed(gradient_tex, uv, tex.w), world);
#endif
#endif
    out_colour = clipped(world) ? vec4(0.0) : premultiply(tf.rgb, tf.a, steps);
#endif
}
