// Several channels drawn together, fetched as one vec4 (channel c in component c). Packed
// (layout A): the components of one image, as the texture returns them (two channels in RG
// read as (r, g, 0, 1), three in RGBA with a zero fourth). SEPARATE (layout B): a one-component
// image per channel, channel 0 at the volume binding, as many as CHANNEL_COUNT says, the missing
// components as layout A reads them; a hidden channel (not in CHANNELS_SHOWN) is not fetched
// and reads 0, which its LUT row (no optical depth) makes no different from its value. The includer defines
// CHANNEL_SAMPLER (sampler3D or sampler2DArray). Included by slice_body, stack_body and
// march_body.
#ifndef CHANNEL_FETCH_GLSL
#define CHANNEL_FETCH_GLSL
#include "bindings.glsl"
#include "stack_fetch.glsl"

#ifdef SEPARATE
// Specialisation constant 0: the channel count in bits 0-3, the mask of those shown above.
layout(constant_id = 0) const int CHANNEL_SPEC = 4 | (15 << 4);
const int CHANNEL_COUNT = CHANNEL_SPEC & 15;
const int CHANNELS_SHOWN = CHANNEL_SPEC >> 4;
#define SHOWN(c) (CHANNEL_COUNT > (c) && (CHANNELS_SHOWN & (1 << (c))) != 0)
layout(set = 0, binding = BINDING_CHANNEL1) uniform CHANNEL_SAMPLER channel1_tex;
layout(set = 0, binding = BINDING_CHANNEL2) uniform CHANNEL_SAMPLER channel2_tex;
layout(set = 0, binding = BINDING_CHANNEL3) uniform CHANNEL_SAMPLER channel3_tex;

// The components layout A leaves past the last channel.
vec4 missing_channels() {
    return vec4(0.0, 0.0, 0.0, CHANNEL_COUNT == 2 ? 1.0 : 0.0);
}
#endif

#ifdef STACK_CHANNELS
// The channels of a stack at fractional layer `layer` (eq. 8 per channel).
vec4 channels_at(sampler2DArray first, vec2 uv, float layer) {
#ifdef SEPARATE
    vec4 v = missing_channels();
    if (SHOWN(0)) v.x = fetch_mixed(first, uv, layer).r;
    if (SHOWN(1)) v.y = fetch_mixed(channel1_tex, uv, layer).r;
    if (SHOWN(2)) v.z = fetch_mixed(channel2_tex, uv, layer).r;
    if (SHOWN(3)) v.w = fetch_mixed(channel3_tex, uv, layer).r;
    return v;
#else
    return fetch_mixed(first, uv, layer);
#endif
}
#else
// The channels of a 3D block image at `tex`.
vec4 channels_at(sampler3D first, vec3 tex) {
#ifdef SEPARATE
    vec4 v = missing_channels();
    if (SHOWN(0)) v.x = texture(first, tex).r;
    if (SHOWN(1)) v.y = texture(channel1_tex, tex).r;
    if (SHOWN(2)) v.z = texture(channel2_tex, tex).r;
    if (SHOWN(3)) v.w = texture(channel3_tex, tex).r;
    return v;
#else
    return texture(first, tex);
#endif
}
#endif
#endif
