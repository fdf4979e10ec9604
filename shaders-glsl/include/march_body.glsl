// Marched blocks: the slices of one block (and depth slab) composited in the fragment shader
// instead of blended one by one. The samples are exactly the slices' (plane k at offset
// forward.w + k * spacing along step_axis, cut by the pixel's ray), so the image is the slices'
// image, composited in 32-bit floats; front to back, a ray stops once the block's own samples
// reach the stop opacity. Image-aligned planes sample the block's 3D image; with STACK,
// object-aligned planes sample its 2D-array stack, two layers mixed (eq. 8). Included by
// march*.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"
#include "stack_fetch.glsl"

#ifdef STACK
layout(set = 0, binding = BINDING_VOLUME) uniform sampler2DArray volume_tex;
#else
layout(set = 0, binding = BINDING_VOLUME) uniform sampler3D volume_tex;
#endif
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
#ifdef SHADED
#ifdef STACK
layout(set = 0, binding = BINDING_SECOND) uniform sampler2DArray gradient_tex;
#else
layout(set = 0, binding = BINDING_SECOND) uniform sampler3D gradient_tex;
#endif
#include "shading.glsl"
#endif

layout(location = 1) flat in vec4 box_lo;      // xyz: least corner; w: first plane index
layout(location = 2) flat in vec4 box_hi;      // xyz: greatest corner; w: last plane index
layout(location = 3) flat in vec4 tex_scale;   // w: front to back, the opacity a ray stops at; > 1: back to front
layout(location = 4) flat in vec4 tex_offset;  // w: world distance between planes
layout(location = 5) flat in vec4 ray_right;   // xyz: the ray's change per unit of NDC x; w: 2 / width
layout(location = 6) flat in vec4 ray_down;    // xyz: per unit of NDC y (down); w: 2 / height
layout(location = 7) flat in vec4 forward;     // xyz: the camera's forward; w: offset of plane 0
layout(location = 8) flat in vec4 layers;      // x: (stacks) the block's layers along the axis
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

#ifdef STACK
// A point of the block in its normalised 3D texture coordinate, as the stack of the axis in
// eye.w holds it: the other two axes in cyclic order, and the fractional layer.
vec3 stack_coordinate(vec3 tex) {
    int axis = int(pc.eye.w + 0.5);
    vec2 uv = stack_uv(tex, axis);
    float along_axis = axis == 0 ? tex.x : (axis == 1 ? tex.y : tex.z);
    return vec3(uv, along_axis * layers.x - 0.5);
}
#endif

// One plane's sample at `tex` (the block's 3D texture coordinate; `at` its stack coordinate).
#ifdef STACK
#define SAMPLE_VALUE(tex, at) fetch_mixed(volume_tex, at.xy, at.z).r
#define SAMPLE_GRADIENT(tex, at) fetch_mixed(gradient_tex, at.xy, at.z)
#else
#define SAMPLE_VALUE(tex, at) texture(volume_tex, tex).r
#define SAMPLE_GRADIENT(tex, at) texture(gradient_tex, tex)
#endif

// One plane's premultiplied colour and opacity for a ray spanning `steps` smallest spacings
// between planes (eq. 4, 6); `world` only for shading.
vec4 plane_sample(vec3 tex, vec3 at, vec3 world, float steps) {
    vec4 tf = transfer(SAMPLE_VALUE(tex, at), lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, SAMPLE_GRADIENT(tex, at), world);
#endif
    return premultiply(tf.rgb, tf.a, steps);
}

void main() {
    vec3 eye = pc.eye.xyz;
    vec3 n = pc.step_axis.xyz;
    float spacing = tex_offset.w;
    // The pixel's ray from its centre alone, so every box drawn at this pixel computes the same
    // ray to the bit: a face two boxes share then gives both the same crossing, and each plane
    // sample belongs to exactly one of them (half-open: [t_in, t_out)).
    vec2 ndc = gl_FragCoord.xy * vec2(ray_right.w, ray_down.w) - 1.0;
    vec3 dir = forward.xyz + ndc.x * ray_right.xyz + ndc.y * ray_down.xyz;
    float along = dot(dir, n);
    out_colour = vec4(0.0);
    if (along <= 1e-6 * length(dir)) {
        return;
    }
    // Where the ray is inside the box (slab method; a zero component never bounds it).
    vec3 safe = dir + vec3(equal(dir, vec3(0.0))) * 1e-20;
    vec3 ta = (box_lo.xyz - eye) / safe;
    vec3 tb = (box_hi.xyz - eye) / safe;
    vec3 near = min(ta, tb);
    vec3 far = max(ta, tb);
    float t_in = max(max(max(near.x, near.y), near.z), 0.0);
    float t_out = min(min(far.x, far.y), far.z);
    // Plane k is at t = (k * spacing - eye.n) / along, eye.n measured from plane 0.
    float eye_n = dot(eye, n) - forward.w;
    float k_in = ceil((eye_n + t_in * along) / spacing);
    float k_out = ceil((eye_n + t_out * along) / spacing) - 1.0;
    int first = int(max(k_in, box_lo.w));
    int last = int(min(k_out, box_hi.w));
    if (last < first) {
        return;
    }
    float t_first = (float(first) * spacing - eye_n) / along;
    vec3 tex_first = (eye + dir * t_first) * tex_scale.xyz + tex_offset.xyz;
    vec3 tex_step = dir * (spacing / along) * tex_scale.xyz;
#ifdef STACK
    vec3 at_first = stack_coordinate(tex_first);
    vec3 at_step = stack_coordinate(tex_first + tex_step) - at_first;
#else
    vec3 at_first = vec3(0.0);
    vec3 at_step = vec3(0.0);
#endif
    // Smallest spacings the ray covers between planes: the slices' spacing over cos(theta).
    float steps = pc.step_axis.w * length(dir) / along;
    vec3 world_first = eye + dir * t_first;
    vec3 world_step = dir * (spacing / along);
    float stop = tex_scale.w;
    vec4 sum = vec4(0.0);
    int count = last - first;
    if (stop <= 1.0) {
        // Front to back, "under": each sample behind what the block has gathered so far.
        for (int i = 0; i <= count; ++i) {
            float f = float(i);
            vec4 c = plane_sample(tex_first + f * tex_step, at_first + f * at_step,
                                  world_first + f * world_step, steps);
            sum += (1.0 - sum.a) * c;
            if (sum.a >= stop) {
                break;
            }
        }
    } else {
        // Back to front, "over": each nearer sample in front of what is gathered.
        for (int i = count; i >= 0; --i) {
            float f = float(i);
            vec4 c = plane_sample(tex_first + f * tex_step, at_first + f * at_step,
                                  world_first + f * world_step, steps);
            sum = c + (1.0 - c.a) * sum;
        }
    }
    out_colour = sum;
}
