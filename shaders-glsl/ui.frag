#version 450
// The vertex colour times the font atlas (premultiplied coverage), blended "over".
layout(set = 0, binding = 0) uniform sampler2D atlas;
layout(location = 0) in vec2 uv;
layout(location = 1) in vec4 colour;
layout(location = 0) out vec4 out_colour;

void main() {
    out_colour = colour * texture(atlas, uv);
}
