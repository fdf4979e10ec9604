// Marched blocks: the slices of one block (and depth slab) composited in the fragment shader
// instead of blended one by one. The samples are exactly the slices' (plane k at offset
// forward.w + k * spacing along step_axis, cut by the pixel's ray), so the image is the slices'
// image, composited in 32-bit floats; front to back, a ray stops once the block's own samples
// reach the stop opacity. Image-aligned planes sample the block's 3D image; with STACK,
// object-aligned planes sample its 2D-array stack, two layers mixed (eq. 8). CHANNELS: up to
// four channels (channel_fetch.glsl). Included by march*.frag.
#extension GL_GOOGLE_include_directive : require
#include "slice_common.glsl"
#include "bindings.glsl"
#include "stack_fetch.glsl"

#ifdef STACK
layout(set = 0, binding = BINDING_VOLUME) uniform sampler2DArray volume_tex;
#define CHANNEL_SAMPLER sampler2DArray
#define STACK_CHANNELS
#else
layout(set = 0, binding = BINDING_VOLUME) uniform sampler3D volume_tex;
#define CHANNEL_SAMPLER sampler3D
#endif
#ifdef CHANNELS
#include "channel_fetch.glsl"
#endif
#if defined(PREINTEGRATED) || defined(CHANNELS)
layout(set = 0, binding = BINDING_LUT) uniform sampler2D lut_tex;
#else
layout(set = 0, binding = BINDING_LUT) uniform sampler1D lut_tex;
#endif
#ifdef SHADED
#ifdef STACK
layout(set = 0, binding = BINDING_SECOND) uniform sampler2DArray gradient_tex;
#else
layout(set = 0, binding = BINDING_SECOND) uniform sampler3D gradient_tex;
#endif
#include "shading.glsl"
#endif

#ifdef SINGLE_PASS
// The single pass (single_body.glsl) walks the blocks itself and sets these for each box it
// marches, as a marched record's instance data would: the same names, the same meaning.
vec4 box_lo;
vec4 box_hi;
vec4 tex_scale;
vec4 tex_offset;
vec4 forward;
uvec4 layers;
// Where the block's slot lies in the atlas (normalised): samples are clamped to its texel
// centres, as a block image's clamp-to-edge sampler clamps them, so no sample reads a
// neighbouring slot.
vec3 slot_lo;
vec3 slot_hi;
#define IN_SLOT(tex) clamp(tex, slot_lo, slot_hi)
layout(location = 0) out vec4 out_colour;
#else
layout(location = 1) flat in vec4 box_lo;      // xyz: least corner; w: first plane index
layout(location = 2) flat in vec4 box_hi;      // xyz: greatest corner; w: last plane index
layout(location = 3) flat in vec4 tex_scale;   // w: front to back, the opacity a ray stops at; > 1: back to front
layout(location = 4) flat in vec4 tex_offset;  // w: world distance between planes
layout(location = 5) flat in vec4 ray_right;   // xyz: the ray's change per unit of NDC x; w: 2 / width
layout(location = 6) flat in vec4 ray_down;    // xyz: per unit of NDC y (down); w: 2 / height
layout(location = 7) flat in vec4 forward;     // xyz: the camera's forward; w: offset of plane 0
layout(location = 8) flat in uvec4 layers;     // x: (stacks) the block's layers along the axis; y: the plane stride; zw: the leap cells' bits
layout(location = 0) out vec4 out_colour;
// No discard and no depth write: depth tests can run before shading.
layout(early_fragment_tests) in;
#define IN_SLOT(tex) (tex)
#endif

#ifdef STACK
// A point of the block in its normalised 3D texture coordinate, as the stack of the axis in
// eye.w holds it: the other two axes in cyclic order, and the fractional layer.
vec3 stack_coordinate(vec3 tex) {
    int axis = int(pc.eye.w + 0.5);
    vec2 uv = stack_uv(tex, axis);
    float along_axis = axis == 0 ? tex.x : (axis == 1 ? tex.y : tex.z);
    return vec3(uv, along_axis * float(layers.x) - 0.5);
}
#endif

// a / b rounded towards −∞ (plane indices are negative in front of plane 0); b > 0.
int floor_div(int a, int b) {
    return a >= 0 ? a / b : -((b - 1 - a) / b);
}

// Per-block sampling: the stride between the global planes a block samples (1: every plane).
int block_stride() {
    return max(int(layers.y), 1);
}

// Leaping: whether the leap cell of the record's box (4³ equal cells) that holds world point `p`
// may be visible, from its bit in layers.zw; `cell` is that cell.
// `cell_scale` is 4 / the box's size.
bool may_be_visible(vec3 p, vec3 cell_scale, out ivec3 cell) {
    cell = clamp(ivec3(floor((p - box_lo.xyz) * cell_scale)), ivec3(0), ivec3(3));
    int bit = (cell.z * 4 + cell.y) * 4 + cell.x;
    uint word = bit < 32 ? layers.z : layers.w;
    return ((word >> uint(bit & 31)) & 1u) != 0u;
}

// The ray parameters (x: entry, y: exit) of leap cell `cell` along the ray eye + t dir.
vec2 leap_cell_bounds(ivec3 cell, vec3 dir, vec3 eye) {
    vec3 size = (box_hi.xyz - box_lo.xyz) * 0.25;
    vec3 lo = box_lo.xyz + vec3(cell) * size;
    vec3 hi = lo + size;
    vec3 safe = dir + vec3(equal(dir, vec3(0.0))) * 1e-20;
    vec3 ta = (lo - eye) / safe;
    vec3 tb = (hi - eye) / safe;
    vec3 near = min(ta, tb);
    vec3 far = max(ta, tb);
    return vec2(max(max(near.x, near.y), near.z), min(min(far.x, far.y), far.z));
}

// One plane's sample at `tex` (the block's 3D texture coordinate; `at` its stack coordinate).
// CHANNELS: every channel's value, one per component (SAMPLE_VALUES).
#ifdef STACK
#define SAMPLE_VALUES(tex, at) fetch_mixed(volume_tex, at.xy, at.z)
#define SAMPLE_CHANNELS(tex, at) channels_at(volume_tex, at.xy, at.z)
#define SAMPLE_GRADIENT(tex, at) fetch_mixed(gradient_tex, at.xy, at.z)
#else
#define SAMPLE_VALUES(tex, at) texture(volume_tex, IN_SLOT(tex))
#define SAMPLE_CHANNELS(tex, at) channels_at(volume_tex, IN_SLOT(tex))
#define SAMPLE_GRADIENT(tex, at) texture(gradient_tex, IN_SLOT(tex))
#endif
#define SAMPLE_VALUE(tex, at) SAMPLE_VALUES(tex, at).r

// One plane's premultiplied colour and opacity for a ray spanning `steps` smallest spacings
// between planes (eq. 4, 6); `world` only for shading.
#ifndef PREINTEGRATED
vec4 plane_sample(vec3 tex, vec3 at, vec3 world, float steps) {
#ifdef CHANNELS
    return composite_channels(SAMPLE_CHANNELS(tex, at), lut_tex, steps);
#else
    vec4 tf = transfer(SAMPLE_VALUE(tex, at), lut_tex);
#ifdef SHADED
    tf.rgb = shade(tf.rgb, SAMPLE_GRADIENT(tex, at), world);
#endif
    return premultiply(tf.rgb, tf.a, steps);
#endif
}
#endif

#ifdef PREINTEGRATED
// The block's stack coordinate of texture coordinate `tex` (stacks), else `tex` itself.
vec3 sample_at(vec3 tex) {
#ifdef STACK
    return stack_coordinate(tex);
#else
    return tex;
#endif
}

// The block's value at texture coordinate `tex`.
float value_at(vec3 tex) {
    return SAMPLE_VALUE(tex, sample_at(tex));
}

// Pre-integrated classification (Engel, Kraus & Ertl 2001): the segment whose value runs
// linearly from `front` to `back` through the table of `transfer::preintegration_table`
// (colour, and the mean optical depth of one smallest spacing), shaded with the gradient at
// its middle, ray parameter (t_front + t_back) / 2, and corrected for its length of `steps`
// smallest spacings (eq. 4 holds exactly for a mean optical depth).
vec4 segment_sample(float front, float back, vec3 eye, vec3 dir, float t_front, float t_back,
                    float steps) {
    vec4 tf = segment_table(front, back, lut_tex);
#ifdef SHADED
    vec3 world = eye + dir * (0.5 * (t_front + t_back));
    vec3 tex = world * tex_scale.xyz + tex_offset.xyz;
    tf.rgb = shade(tf.rgb, SAMPLE_GRADIENT(tex, sample_at(tex)), world);
#endif
    return premultiply(tf.rgb, tf.a, max(steps, 0.0));
}

// The ray through the box is cut at the planes into segments; plane k owns the segment from
// plane k - 1 to plane k, clipped to [t_in, t_out]. Boxes that share a face agree on its t to
// the bit, so every stretch of the ray inside the volume is integrated exactly once, the
// pieces between a face and the nearest plane included. `planes` is the record's range of k,
// `along` the ray's rate along the plane normal, `eye_n` the eye's offset from plane 0.
vec4 integrate_segments(vec3 eye, vec3 dir, float t_in, float t_out, vec2 planes,
                        float eye_n, float spacing, float along) {
    int first = int(planes.x);
    int last = int(planes.y);
    vec4 sum = vec4(0.0);
    if (last < first || t_out <= t_in) {
        return sum;
    }
    float dt = spacing / along;
    // Smallest spacings a whole segment covers: the planes' spacing over cos(theta).
    float steps = pc.step_axis.w * length(dir) / along;
    float stop = tex_scale.w;
    // Per-block sampling: the segments end at the multiples of the stride (and at `last`).
    int stride = block_stride();
    if (stop <= 1.0) {
        // Front to back, "under"; each segment's front value is the one before's back value.
        float t_front = max((float(first - 1) * spacing - eye_n) / along, t_in);
        float front = value_at((eye + dir * t_front) * tex_scale.xyz + tex_offset.xyz);
        int k = first - 1;
        int multiple = (floor_div(k, stride) + 1) * stride;
        while (k < last) {
            k = min(multiple, last);
            multiple += stride;
            float t_back = min((float(k) * spacing - eye_n) / along, t_out);
            float back = value_at((eye + dir * t_back) * tex_scale.xyz + tex_offset.xyz);
            vec4 c = segment_sample(front, back, eye, dir, t_front, t_back,
                                    steps * (t_back - t_front) / dt);
            sum += (1.0 - sum.a) * c;
            if (sum.a >= stop) {
                break;
            }
            front = back;
            t_front = t_back;
        }
    } else {
        // Back to front, "over"; each segment's back value is the one after's front value.
        float t_back = min((float(last) * spacing - eye_n) / along, t_out);
        float back = value_at((eye + dir * t_back) * tex_scale.xyz + tex_offset.xyz);
        int k = last;
        // Only `last` may lie off the multiples of the stride; below it, k - stride.
        int below = floor_div(last - 1, stride) * stride;
        while (k >= first) {
            int before = max(below, first - 1);
            below -= stride;
            float t_front = max((float(before) * spacing - eye_n) / along, t_in);
            float front = value_at((eye + dir * t_front) * tex_scale.xyz + tex_offset.xyz);
            vec4 c = segment_sample(front, back, eye, dir, t_front, t_back,
                                    steps * (t_back - t_front) / dt);
            sum = c + (1.0 - c.a) * sum;
            back = front;
            t_back = t_front;
            k = before;
        }
    }
    return sum;
}
#endif

#ifdef PROJECT
// Max and min: the projected value at world point `p` of the block (CHANNELS: each channel's,
// as `projected_channels` lifts them).
#ifdef CHANNELS
#define PROJECTED vec4
#else
#define PROJECTED float
#endif
PROJECTED projected_at(vec3 p) {
    vec3 tex = p * tex_scale.xyz + tex_offset.xyz;
#ifdef STACK
    vec3 at = stack_coordinate(tex);
#else
    vec3 at = tex;
#endif
#ifdef CHANNELS
    return projected_channels(SAMPLE_CHANNELS(tex, at));
#else
    return projected_value(SAMPLE_VALUE(tex, at));
#endif
}

// The most extreme value of the ray in the box, [t_in, t_out], and alpha 1 if it is there: at
// the planes from `first` to `last` (per-block sampling: the first, then the multiples of the
// stride), and at the ray's entry and exit. A ray that grazes the box between two planes still
// meets the volume, and for a maximum a point sampled twice (a face two boxes share) changes
// nothing.
vec4 project_ray(vec3 eye, vec3 dir, vec2 t, int first, int last, float eye_n, float spacing,
                 float along) {
    if (t.y < t.x) {
        return vec4(0.0);
    }
    PROJECTED extreme = max(projected_at(eye + dir * t.x), projected_at(eye + dir * t.y));
    int stride = block_stride();
    int k = first;
    int multiple = (floor_div(first, stride) + 1) * stride;
    while (k <= last) {
        extreme = max(extreme, projected_at(eye + dir * ((float(k) * spacing - eye_n) / along)));
        k = multiple;
        multiple += stride;
    }
#ifdef CHANNELS
    return extreme;
#else
    return vec4(vec3(extreme), 1.0);
#endif
}
#endif

// Where the pixel's ray eye + t dir is inside the box and kept by the clip plane: t = (t_in,
// t_out), with eye_n (the eye's offset from plane 0 along the planes' normal) and along (the
// ray's rate along it). False where the ray runs along the planes or the clip plane keeps none
// of it.
bool box_span(vec3 dir, out vec2 t, out float eye_n, out float along) {
    vec3 eye = pc.eye.xyz;
    vec3 n = pc.step_axis.xyz;
    along = dot(dir, n);
    eye_n = 0.0;
    t = vec2(0.0);
    if (along <= 1e-6 * length(dir)) {
        return false;
    }
    // Where the ray is inside the box (slab method; a zero component never bounds it).
    vec3 safe = dir + vec3(equal(dir, vec3(0.0))) * 1e-20;
    vec3 ta = (box_lo.xyz - eye) / safe;
    vec3 tb = (box_hi.xyz - eye) / safe;
    vec3 near = min(ta, tb);
    vec3 far = max(ta, tb);
    float t_in = max(max(max(near.x, near.y), near.z), 0.0);
    float t_out = min(min(far.x, far.y), far.z);
    // The clip plane keeps dot(n, eye + t dir) >= d: a half-line of t.
    float toward = dot(pc.clip.xyz, dir);
    float need = pc.clip.w - dot(pc.clip.xyz, eye);
    if (toward > 0.0) {
        t_in = max(t_in, need / toward);
    } else if (toward < 0.0) {
        t_out = min(t_out, need / toward);
    } else if (need > 0.0) {
        return false;
    }
    // Plane k is at t = (k * spacing - eye.n) / along, eye.n measured from plane 0.
    eye_n = dot(eye, n) - forward.w;
    t = vec2(t_in, t_out);
    return true;
}

// The first and last plane (x, y) the ray takes in the box over span t: those at or after
// t_in and before t_out (half-open, so a face two boxes share gives each sample to one).
vec2 box_planes(vec2 t, float eye_n, float along) {
    float spacing = tex_offset.w;
    float k_in = ceil((eye_n + t.x * along) / spacing);
    float k_out = ceil((eye_n + t.y * along) / spacing) - 1.0;
    return vec2(k_in, k_out);
}

// Post-classified planes from plane `first` on: where the first lies in the block's texture,
// world, and (stacks) the stack, and the change per plane; `steps`, the smallest spacings the
// ray covers between planes (the slices' spacing over cos(theta)).
struct PlaneWalk {
    vec3 tex_first;
    vec3 tex_step;
    vec3 at_first;
    vec3 at_step;
    vec3 world_first;
    vec3 world_step;
    float steps;
};

PlaneWalk plane_walk(vec3 dir, int first, float eye_n, float along) {
    vec3 eye = pc.eye.xyz;
    float spacing = tex_offset.w;
    PlaneWalk w;
    float t_first = (float(first) * spacing - eye_n) / along;
    w.tex_first = (eye + dir * t_first) * tex_scale.xyz + tex_offset.xyz;
    w.tex_step = dir * (spacing / along) * tex_scale.xyz;
#ifdef STACK
    w.at_first = stack_coordinate(w.tex_first);
    w.at_step = stack_coordinate(w.tex_first + w.tex_step) - w.at_first;
#else
    w.at_first = vec3(0.0);
    w.at_step = vec3(0.0);
#endif
    w.steps = pc.step_axis.w * length(dir) / along;
    w.world_first = eye + dir * t_first;
    w.world_step = dir * (spacing / along);
    return w;
}

// The box's samples along the pixel's ray eye + t dir, composited (front to back, stopping at
// tex_scale.w; above 1, back to front), or its extreme value (PROJECT): what one marched record
// adds at this pixel.
vec4 march_box(vec3 dir) {
    vec3 eye = pc.eye.xyz;
    float spacing = tex_offset.w;
    vec2 span;
    float eye_n;
    float along;
    if (!box_span(dir, span, eye_n, along)) {
        return vec4(0.0);
    }
    float t_in = span.x;
    float t_out = span.y;
    vec2 k = box_planes(span, eye_n, along);
    float k_in = k.x;
    float k_out = k.y;
#ifdef PROJECT
    return project_ray(eye, dir, vec2(t_in, t_out), int(max(k_in, box_lo.w)),
                       int(min(k_out, box_hi.w)), eye_n, spacing, along);
#elif defined(PREINTEGRATED)
    // Plane k_out + 1 owns the piece from the last plane to where the ray leaves the box.
    vec2 planes = vec2(max(k_in, box_lo.w), min(k_out + 1.0, box_hi.w));
    return integrate_segments(eye, dir, t_in, t_out, planes, eye_n, spacing, along);
#else
    int first = int(max(k_in, box_lo.w));
    int last = int(min(k_out, box_hi.w));
    if (last < first) {
        return vec4(0.0);
    }
    PlaneWalk w = plane_walk(dir, first, eye_n, along);
    vec3 tex_first = w.tex_first;
    vec3 tex_step = w.tex_step;
    vec3 at_first = w.at_first;
    vec3 at_step = w.at_step;
    float steps = w.steps;
    vec3 world_first = w.world_first;
    vec3 world_step = w.world_step;
    float stop = tex_scale.w;
    vec4 sum = vec4(0.0);
    // Per-block sampling: a coarse block takes the global planes that are multiples of its
    // stride (and the first plane the ray meets in it), each sample standing for the planes up
    // to the next one, so neighbours share plane positions and every plane is counted once.
    int stride = block_stride();
    // Leaping: a sample in a leap cell the TF makes transparent adds nothing, and neither do
    // the planes after (before) it in the same cell, so the walk goes on at the first sample
    // position past the cell: the samples taken are the same, less those that add nothing.
#ifdef LEAP
    bool leaps = (layers.z & layers.w) != 0xFFFFFFFFu;
#else
    // Compiled out where leaping is off: its per-sample test costs even when never taken.
    const bool leaps = false;
#endif
    vec3 cell_scale = 4.0 / max(box_hi.xyz - box_lo.xyz, vec3(1e-30));
    int count = last - first;
    if (stride == 1 && !leaps) {
        // Every plane, nothing to leap: the plain walk (no integer division per sample).
        if (stop <= 1.0) {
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
            for (int i = count; i >= 0; --i) {
                float f = float(i);
                vec4 c = plane_sample(tex_first + f * tex_step, at_first + f * at_step,
                                      world_first + f * world_step, steps);
                sum = c + (1.0 - c.a) * sum;
            }
        }
    } else if (stop <= 1.0) {
        // Front to back, "under": each sample behind what the block has gathered so far.
        // `multiple` is the next multiple of the stride after k, kept without dividing.
        int k = first;
        int multiple = (floor_div(first, stride) + 1) * stride;
        while (k <= last) {
            int next = min(multiple, last + 1);
            float f = float(k - first);
            vec3 world = world_first + f * world_step;
            ivec3 cell;
            if (leaps && !may_be_visible(world, cell_scale, cell)) {
                float exit = leap_cell_bounds(cell, dir, eye).y;
                int beyond = int(floor((eye_n + exit * along) / spacing)) + 1;
                k = max(next, -floor_div(-beyond, stride) * stride);
                multiple = k + stride;
                continue;
            }
            vec4 c = plane_sample(tex_first + f * tex_step, at_first + f * at_step, world,
                                  steps * float(next - k));
            sum += (1.0 - sum.a) * c;
            if (sum.a >= stop) {
                break;
            }
            k = next;
            multiple = next + stride;
        }
    } else {
        // Back to front, "over": each nearer sample in front of what is gathered.
        int next = last + 1;
        int k = max(floor_div(last, stride) * stride, first);
        while (true) {
            float f = float(k - first);
            vec3 world = world_first + f * world_step;
            ivec3 cell;
            if (leaps && !may_be_visible(world, cell_scale, cell)) {
                float entry = leap_cell_bounds(cell, dir, eye).x;
                int before = min(int(ceil((eye_n + entry * along) / spacing)) - 1, k - 1);
                if (before < first) {
                    break;
                }
                k = max(floor_div(before, stride) * stride, first);
                next = min((floor_div(k, stride) + 1) * stride, last + 1);
                continue;
            }
            vec4 c = plane_sample(tex_first + f * tex_step, at_first + f * at_step, world,
                                  steps * float(next - k));
            sum = c + (1.0 - c.a) * sum;
            if (k == first) {
                break;
            }
            next = k;
            k = max(k - stride, first);
        }
    }
    return sum;
#endif
}

#ifndef SINGLE_PASS
void main() {
    // The pixel's ray from its centre alone, so every box drawn at this pixel computes the same
    // ray to the bit: a face two boxes share then gives both the same crossing, and each plane
    // sample belongs to exactly one of them (half-open: [t_in, t_out)).
    vec2 ndc = gl_FragCoord.xy * vec2(ray_right.w, ray_down.w) - 1.0;
    out_colour = march_box(forward.xyz + ndc.x * ray_right.xyz + ndc.y * ray_down.xyz);
}
#endif
