// Shared by the slice shaders: the push-constant block, mirrored by
// `vk::pipeline::SlicePushConstants`, and classification.
layout(push_constant) uniform SlicePush {
    mat4 view_proj;    // world -> Vulkan clip space
    vec4 eye;          // xyz: eye in world space; w: the stack axis (object-aligned mode)
    vec4 step_axis;    // xyz: unit vector the slices are perpendicular to; w: their spacing in smallest-spacing units
    vec4 value_map;    // v = clamp(raw * x + y, 0, 1); LUT entry = int(v * z + w)
    vec4 clip;         // the clip plane: points p with dot(xyz, p) >= w are kept ((0, 0, 0, -1): all)
} pc;

// Whether the clip plane cuts `world` away.
bool clipped(vec3 world) {
    return dot(pc.clip.xyz, world) < pc.clip.w;
}

// Post-classification through the LUT: colour, and in w the optical depth of one smallest
// voxel spacing, tau = -log2(1 - alpha) (baked on the CPU, so no logarithm per fragment).
vec4 transfer(float raw, sampler1D lut) {
    float v = clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    // The nearest of the LUT's 4096 entries: v is then off by at most 1/8190, far below what an
    // 8-bit image shows, and lavapipe fetches one texel for about 10 % less frame time than it
    // filters two (measured on the bench scene).
    return texelFetch(lut, int(v * pc.value_map.z + pc.value_map.w), 0);
}

// Pre-integrated classification (Engel, Kraus & Ertl 2001): the table entry of the segment
// whose value runs linearly from `front` to `back` (`transfer::preintegration_table`: colour,
// and the mean optical depth of one smallest spacing), filtered between the table's entries.
vec4 segment_table(float front, float back, sampler2D table) {
    vec2 v = clamp(vec2(front, back) * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    vec2 size = vec2(textureSize(table, 0));
    return texture(table, (v * (size - 1.0) + 0.5) / size);
}

// Max and min (PROJECT): the projected value w = clamp(raw * x + y, 0, 1) of a sample. The host
// sets value_map so that the more extreme value has the larger w (for min, w = 1 - v), so one
// MAX blend serves both; the resolve pass maps w back and through the TF.
float projected_value(float raw) {
    return clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
}

// A projected sample for the MAX blend: w, and alpha 1 to say that the ray met the volume.
vec4 projected(float raw) {
    return vec4(vec3(projected_value(raw)), 1.0);
}

#ifdef CHANNELS
// Several channels (up to 4), one per component of the texel, each through its own row of the
// LUT (its range, colour and visibility baked in: a hidden channel's row has no optical depth).
// Composite (VTK's independent components, as the scene contract states it): eq. 4 per channel,
// a_c = 1 - 2^(-tau_c steps); the sample's opacity is 1 - prod_c (1 - a_c), which is
// 1 - 2^(-steps sum_c tau_c), and its colour the mean of the channels' colours weighted by a_c.
vec4 composite_channels(vec4 raw, sampler2D lut, float steps) {
    vec4 v = clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    ivec4 entry = ivec4(v * pc.value_map.z + pc.value_map.w);
    vec3 weighted = vec3(0.0);
    float weights = 0.0;
    float depth = 0.0;
    for (int c = 0; c < 4; ++c) {
        vec4 tf = texelFetch(lut, ivec2(entry[c], c), 0);
        float a = 1.0 - exp2(-tf.a * steps);
        weighted += a * tf.rgb;
        weights += a;
        depth += tf.a;
    }
    float alpha = 1.0 - exp2(-depth * steps);
    vec3 rgb = weights > 0.0 ? weighted / weights : vec3(0.0);
    return vec4(rgb * alpha, alpha);
}

// Max and min per channel: each component's projected value w, lifted above 0 (MET + (1 - MET)
// w) so that the resolve tells a ray that met the volume (every component > 0) from one that
// did not (0, as cleared): the alpha flag of one channel has no component left to live in.
const float CHANNELS_MET = 1.0 / 1024.0;
vec4 projected_channels(vec4 raw) {
    vec4 w = clamp(raw * pc.value_map.x + pc.value_map.y, 0.0, 1.0);
    return CHANNELS_MET + (1.0 - CHANNELS_MET) * w;
}
#endif

// How many smallest voxel spacings the ray covers between this slice and the next at `world`:
// the slices are step_axis.w apart along step_axis, so step_axis.w over cos(theta) along the
// ray. Computed per vertex: it varies slowly over a block's slice.
float ray_steps(vec3 world) {
    vec3 ray = normalize(world - pc.eye.xyz);
    return pc.step_axis.w / max(abs(dot(ray, pc.step_axis.xyz)), 1e-3);
}

// Eq. 4 for this fragment's distance between slices, 1 - (1 - alpha)^steps = 1 - 2^(-tau steps),
// and premultiplied colour for the blend (eq. 6-7).
vec4 premultiply(vec3 rgb, float tau, float steps) {
    float alpha = 1.0 - exp2(-tau * steps);
    return vec4(rgb * alpha, alpha);
}
