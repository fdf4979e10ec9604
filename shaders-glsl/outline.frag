#version 450
layout(location = 0) in vec4 colour;
layout(location = 0) out vec4 out_colour;

void main() {
    // Premultiplied, like the slices, so the same "over" blend applies.
    out_colour = vec4(colour.rgb * colour.a, colour.a);
}
