#version 450
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

// Image-aligned slices through one 3D image: trilinear sample, post-classification through the
// LUT, opacity corrected (eq. 4) for this fragment's own distance between planes, premultiplied
// output for the blend (eq. 6-7).
layout(set = 0, binding = 0) uniform sampler3D volume_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;

layout(location = 0) in vec3 world;
layout(location = 0) out vec4 out_colour;

void main() {
    vec3 tex = world * pc.inv_extent.xyz + 0.5;
    float raw = texture(volume_tex, tex).r;
    float v = clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    vec4 tf = texture(lut_tex, v * pc.value_map.z + pc.value_map.w);
    // Planes are pc.view_dir.w apart along the view direction; along this ray they are that
    // over cos(theta) apart.
    vec3 ray = normalize(world - pc.eye.xyz);
    float steps = pc.view_dir.w / max(abs(dot(ray, pc.view_dir.xyz)), 1e-3);
    float alpha = 1.0 - exp2(steps * log2(max(1.0 - tf.a, 1e-7)));
    out_colour = vec4(tf.rgb * alpha, alpha);
}
