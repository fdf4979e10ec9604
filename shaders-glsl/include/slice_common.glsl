// Shared by the slice shaders: the push-constant block, mirrored by
// `vk::pipeline::SlicePushConstants` (128 bytes, the guaranteed minimum).
layout(push_constant) uniform SlicePush {
    mat4 view_proj;    // world -> Vulkan clip space
    vec4 eye;          // xyz: eye in world space
    vec4 view_dir;     // xyz: unit view direction; w: plane spacing in smallest-spacing units
    vec4 inv_extent;   // xyz: 1 / box extent
    vec4 value_map;    // v = clamp(raw * x + y, 0, 1); LUT coordinate = v * z + w
} pc;
