#version 450
// Max and min of several channels (the fluorescence convention, as napari blends them
// additively): each channel's projected value (lifted above 0 by CHANNELS_MET, see
// slice_common.glsl) through its own LUT row, as premultiplied colour a_c rgb_c with its own
// opacity (no correction), the channels' colours and opacities added and clamped to 1.
layout(set = 0, binding = 0) uniform sampler2D projected;
layout(set = 0, binding = 1) uniform sampler2D lut;
layout(push_constant) uniform Resolve {
    // x: 1 for min (v = 1 - w), 0 for max (v = w); zw: LUT entry = int(v * z + w).
    vec4 map;
} resolve;
layout(location = 0) out vec4 out_colour;

const float CHANNELS_MET = 1.0 / 1024.0;

void main() {
    vec4 p = texelFetch(projected, ivec2(gl_FragCoord.xy), 0);
    if (p.r <= 0.5 * CHANNELS_MET) {
        out_colour = vec4(0.0);
        return;
    }
    vec4 w = clamp((p - CHANNELS_MET) / (1.0 - CHANNELS_MET), 0.0, 1.0);
    vec4 v = resolve.map.x > 0.5 ? 1.0 - w : w;
    ivec4 entry = ivec4(v * resolve.map.z + resolve.map.w);
    vec4 sum = vec4(0.0);
    for (int c = 0; c < 4; ++c) {
        // The LUT's w is the optical depth of one smallest spacing, -log2(1 - a).
        vec4 tf = texelFetch(lut, ivec2(entry[c], c), 0);
        float a = 1.0 - exp2(-tf.a);
        sum += vec4(tf.rgb * a, a);
    }
    out_colour = min(sum, vec4(1.0));
}
