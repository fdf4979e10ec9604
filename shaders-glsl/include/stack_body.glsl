// Object-aligned slices from one of a block's three 2D-array stacks. A stored slice is one
// bilinear fetch; an intermediate slice at layer i + t mixes layers i and i + 1 with the
// constant weight t (paper eq. 8: two fetches in one pass, no extra memory). Shaded, the
// gradient stack is mixed the same way. Included by stack.frag and stack_shaded.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

layout(set = 0, binding = 0) uniform sampler2DArray stack_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;
#ifdef SHADED
layout(set = 0, binding = 2) uniform sampler2DArray gradient_tex;
#include "shading.glsl"
#endif

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 3) in float steps;
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

void main() {
    int axis = int(pc.eye.w + 0.5);
    // Each stack's layers are images of the other two axes in cyclic order (x: yz, y: zx, z: xy).
    vec2 uv = axis == 0 ? tex.yz : (axis == 1 ? tex.zx : tex.xy);
    float base = floor(tex.w + 1e-4);
    float t = clamp(tex.w - base, 0.0, 1.0);
    float s0 = texture(stack_tex, vec3(uv, base)).r;
    float s1 = t > 0.0 ? texture(stack_tex, vec3(uv, base + 1.0)).r : s0;
    vec4 tf = transfer(mix(s0, s1, t), lut_tex);
#ifdef SHADED
    vec4 g0 = texture(gradient_tex, vec3(uv, base));
    vec4 g1 = t > 0.0 ? texture(gradient_tex, vec3(uv, base + 1.0)) : g0;
    tf.rgb = shade(tf.rgb, mix(g0, g1, t), world);
#endif
    out_colour = premultiply(tf.rgb, tf.a, steps);
}
