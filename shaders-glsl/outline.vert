#version 450
// Block outlines: box edges in world space, coloured by the block's level.
layout(push_constant) uniform Outline {
    mat4 view_proj;
} pc;
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec4 in_colour;
layout(location = 0) out vec4 out_colour;

void main() {
    out_colour = in_colour;
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
    gl_Position.z = 0.5 * gl_Position.w;
}
