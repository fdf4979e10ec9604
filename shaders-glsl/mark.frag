#version 450
// Early termination: where the slices composited so far (front to back) are at least
// `threshold` opaque, keep the fragment so its depth of 0 is written; later slices, drawn at
// depth 0.5 with a LESS test, then fail the early depth test there and are never shaded.
layout(set = 0, binding = 0) uniform sampler2D accumulated;
layout(push_constant) uniform Mark {
    float threshold;
} mark;

void main() {
    if (texelFetch(accumulated, ivec2(gl_FragCoord.xy), 0).a < mark.threshold) {
        discard;
    }
}
