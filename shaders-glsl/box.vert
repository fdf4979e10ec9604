#version 450
// Block occlusion queries: the box of the block given as instance data (world corners lo, hi),
// as 12 triangles from gl_VertexIndex, at the slices' depth of 0.5. Drawn depth-test-only against
// the early-termination mask: no sample passes exactly when every pixel the box covers (and so
// every pixel its slices could cover) is already opaque.
layout(push_constant) uniform Box {
    mat4 view_proj;
} pc;
layout(location = 0) in vec3 in_lo;
layout(location = 1) in vec3 in_hi;

// Corner c has x = bit 0, y = bit 1, z = bit 2; two triangles per face.
const uint CORNERS[36] = uint[36](
    0u, 2u, 6u, 0u, 6u, 4u,  // -x
    1u, 5u, 7u, 1u, 7u, 3u,  // +x
    0u, 4u, 5u, 0u, 5u, 1u,  // -y
    2u, 3u, 7u, 2u, 7u, 6u,  // +y
    0u, 1u, 3u, 0u, 3u, 2u,  // -z
    4u, 6u, 7u, 4u, 7u, 5u   // +z
);

void main() {
    uint c = CORNERS[gl_VertexIndex];
    vec3 pick = vec3(float(c & 1u), float((c >> 1) & 1u), float((c >> 2) & 1u));
    gl_Position = pc.view_proj * vec4(mix(in_lo, in_hi, pick), 1.0);
    gl_Position.z = 0.5 * gl_Position.w;
}
