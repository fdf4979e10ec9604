#version 450
// The viewer's controls (egui meshes): positions in points, y down, to Vulkan clip space.
layout(push_constant) uniform Ui {
    vec2 screen;  // the window in points
} ui;
layout(location = 0) in vec2 position;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 colour;  // premultiplied, as egui writes it
layout(location = 0) out vec2 out_uv;
layout(location = 1) out vec4 out_colour;

void main() {
    gl_Position = vec4(2.0 * position / ui.screen - 1.0, 0.0, 1.0);
    out_uv = uv;
    out_colour = colour;
}
