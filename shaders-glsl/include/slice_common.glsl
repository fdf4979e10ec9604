// Shared by the slice shaders: the push-constant block, mirrored by
// `vk::pipeline::SlicePushConstants`, and classification.
layout(push_constant) uniform SlicePush {
    mat4 view_proj;    // world -> Vulkan clip space
    vec4 eye;          // xyz: eye in world space; w: the stack axis (object-aligned mode)
    vec4 step_axis;    // xyz: unit vector the slices are perpendicular to; w: their spacing in smallest-spacing units
    vec4 value_map;    // v = clamp(raw * x + y, 0, 1); LUT coordinate = v * z + w
} pc;

// Post-classification through the LUT, with the opacity corrected (eq. 4) for this fragment's
// own distance between slices: they are step_axis.w apart along step_axis, so step_axis.w over
// cos(theta) apart along the ray. Returns premultiplied colour for the blend (eq. 6-7).
vec4 transfer(float raw, sampler1D lut) {
    float v = clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    return texture(lut, v * pc.value_map.z + pc.value_map.w);
}

vec4 premultiply(vec3 rgb, float a, vec3 world) {
    vec3 ray = normalize(world - pc.eye.xyz);
    float steps = pc.step_axis.w / max(abs(dot(ray, pc.step_axis.xyz)), 1e-3);
    float alpha = 1.0 - exp2(steps * log2(max(1.0 - a, 1e-7)));
    return vec4(rgb * alpha, alpha);
}
