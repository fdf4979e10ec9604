#version 450
// Max and min: the projected value w each pixel's ray kept (alpha 1 where the ray met the
// volume) through the TF's LUT, as premultiplied colour a·rgb with the TF's own opacity a (no
// correction: one value, not a length of ray). The background is added where the target is
// read back or presented, as for composited frames.
layout(set = 0, binding = 0) uniform sampler2D projected;
layout(set = 0, binding = 1) uniform sampler1D lut;
layout(push_constant) uniform Resolve {
    // x: 1 for min (v = 1 - w), 0 for max (v = w); zw: LUT entry = int(v * z + w).
    vec4 map;
} resolve;
layout(location = 0) out vec4 out_colour;

void main() {
    vec4 p = texelFetch(projected, ivec2(gl_FragCoord.xy), 0);
    if (p.a < 0.5) {
        out_colour = vec4(0.0);
        return;
    }
    float v = resolve.map.x > 0.5 ? 1.0 - p.r : p.r;
    // The LUT's w is the optical depth of one smallest spacing, -log2(1 - a).
    vec4 tf = texelFetch(lut, int(v * resolve.map.z + resolve.map.w), 0);
    float a = 1.0 - exp2(-tf.a);
    out_colour = vec4(tf.rgb * a, a);
}
