// Image-aligned slices through a block's 3D image: one trilinear fetch (and, shaded, one of the
// gradient image). Included by slice.frag and slice_shaded.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"

layout(set = 0, binding = BINDING_VOLUME) uniform sampler3D volume_tex;
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
#ifdef SHADED
layout(set = 0, binding = BINDING_SECOND) uniform sampler3D gradient_tex;
#include "shading.glsl"
#endif

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 3) in float steps;
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

void main() {
#ifdef PROJECT
    // A clipped fragment leaves the MAX blend's result as it is.
    out_colour = clipped(world) ? vec4(0.0) : projected(texture(volume_tex, tex.xyz).r);
#else
    vec4 tf = transfer(texture(volume_tex, tex.xyz).r, lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, texture(gradient_tex, tex.xyz), world);
#endif
    // A clipped fragment adds nothing in either blend order (premultiplied zero).
    out_colour = clipped(world) ? vec4(0.0) : premultiply(tf.rgb, tf.a, steps);
#endif
}
