// Marched blocks: the image-aligned slices of one block (and depth slab) composited in the
// fragment shader instead of blended one by one. The samples are exactly the slices' (plane k
// at offset k * spacing along step_axis, cut by the pixel's ray), so the image is the slices'
// image, composited in 32-bit floats; front to back, a ray stops once the block's own samples
// reach the stop opacity. Included by march.frag and march_shaded.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"

layout(set = 0, binding = 0) uniform sampler3D volume_tex;
layout(set = 0, binding = 1) uniform sampler1D lut_tex;
#ifdef SHADED
layout(set = 0, binding = 2) uniform sampler3D gradient_tex;
#include "shading.glsl"
#endif

layout(location = 1) flat in vec4 box_lo;      // xyz: least corner; w: first plane index
layout(location = 2) flat in vec4 box_hi;      // xyz: greatest corner; w: last plane index
layout(location = 3) flat in vec4 tex_scale;   // w: front to back, the opacity a ray stops at; > 1: back to front
layout(location = 4) flat in vec4 tex_offset;  // w: world distance between planes
layout(location = 5) flat in vec4 ray_right;   // xyz: the ray's change per unit of NDC x; w: 2 / width
layout(location = 6) flat in vec4 ray_down;    // xyz: per unit of NDC y (down); w: 2 / height
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;

void main() {
    vec3 eye = pc.eye.xyz;
    vec3 n = pc.step_axis.xyz;
    float spacing = tex_offset.w;
    // The pixel's ray from its centre alone, so every box drawn at this pixel computes the same
    // ray to the bit: a face two boxes share then gives both the same crossing, and each plane
    // sample belongs to exactly one of them (half-open: [t_in, t_out)).
    vec2 ndc = gl_FragCoord.xy * vec2(ray_right.w, ray_down.w) - 1.0;
    vec3 dir = n + ndc.x * ray_right.xyz + ndc.y * ray_down.xyz;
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
    // Plane k is at t = (k * spacing - eye.n) / along.
    float eye_n = dot(eye, n);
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
    // Smallest spacings the ray covers between planes: the slices' spacing over cos(theta).
    float steps = pc.step_axis.w * length(dir) / along;
#ifdef SHADED
    vec3 world_first = eye + dir * t_first;
    vec3 world_step = dir * (spacing / along);
#endif
    float stop = tex_scale.w;
    vec4 sum = vec4(0.0);
    int count = last - first;
    if (stop <= 1.0) {
        // Front to back, "under": each sample behind what the block has gathered so far.
        for (int i = 0; i <= count; ++i) {
            vec3 tex = tex_first + float(i) * tex_step;
            vec4 tf = transfer(texture(volume_tex, tex).r, lut_tex);
#ifdef SHADED
            tf.rgb = shade(tf.rgb, texture(gradient_tex, tex), world_first + float(i) * world_step);
#endif
            vec4 c = premultiply(tf.rgb, tf.a, steps);
            sum += (1.0 - sum.a) * c;
            if (sum.a >= stop) {
                break;
            }
        }
    } else {
        // Back to front, "over": each nearer sample in front of what is gathered.
        for (int i = count; i >= 0; --i) {
            vec3 tex = tex_first + float(i) * tex_step;
            vec4 tf = transfer(texture(volume_tex, tex).r, lut_tex);
#ifdef SHADED
            tf.rgb = shade(tf.rgb, texture(gradient_tex, tex), world_first + float(i) * world_step);
#endif
            vec4 c = premultiply(tf.rgb, tf.a, steps);
            sum = c + (1.0 - c.a) * sum;
        }
    }
    out_colour = sum;
}
