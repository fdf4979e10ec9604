// Image-aligned slices through a block's 3D image: one trilinear fetch (and, shaded, one of the
// gradient image). CHANNELS: up to four channels (channel_fetch.glsl). PREINTEGRATED: a second fetch where the pixel's ray meets the next plane
// behind this one, and the segment between the two through the pre-integration table.
// Included by slice*.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"

layout(set = 0, binding = BINDING_VOLUME) uniform sampler3D volume_tex;
#ifdef CHANNELS
#define CHANNEL_SAMPLER sampler3D
#include "channel_fetch.glsl"
#endif
#if defined(PREINTEGRATED) || defined(CHANNELS)
layout(set = 0, binding = BINDING_LUT) uniform sampler2D lut_tex;
#else
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
#endif
#ifdef SHADED
layout(set = 0, binding = BINDING_SECOND) uniform sampler3D gradient_tex;
#include "shading.glsl"
#endif

layout(location = 0) in vec3 world;
layout(location = 1) in vec4 tex;
layout(location = 3) in float steps;
#ifdef PREINTEGRATED
// xyz: the texture coordinate where the pixel's ray meets the next plane behind this one.
layout(location = 2) in vec4 back_tex;
#endif
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

void main() {
#if defined(CHANNELS) && defined(PROJECT)
    out_colour = clipped(world) ? vec4(0.0) : projected_channels(channels_at(volume_tex, tex.xyz));
#elif defined(CHANNELS)
    out_colour = clipped(world) ? vec4(0.0)
                                : composite_channels(channels_at(volume_tex, tex.xyz), lut_tex, steps);
#elif defined(PROJECT)
    // A clipped fragment leaves the MAX blend's result as it is.
    out_colour = clipped(world) ? vec4(0.0) : projected(texture(volume_tex, tex.xyz).r);
#else
#ifdef PREINTEGRATED
    // This plane owns the segment behind it, as far as the next plane (`steps` long).
    float front = texture(volume_tex, tex.xyz).r;
    vec4 tf = segment_table(front, texture(volume_tex, back_tex.xyz).r, lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, texture(gradient_tex, 0.5 * (tex.xyz + back_tex.xyz)), world);
#endif
#else
    vec4 tf = transfer(texture(volume_tex, tex.xyz).r, lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, texture(gradient_tex, tex.xyz), world);
#endif
#endif
    // A clipped fragment adds nothing in either blend order (premultiplied zero).
    out_colour = clipped(world) ? vec4(0.0) : premultiply(tf.rgb, tf.a, steps);
#endif
}
