// The single pass (--drawing single-pass): one fragment per pixel walks the page table's cells
// front to back with a 3D DDA and marches every box it meets with march_body.glsl's march_box,
// as a marched record of that box would: the same planes, ownership and per-block stride, so
// the two drawings take the same samples. The boxes' blocks live in slots of one atlas image
// (and, shaded, a gradient atlas of the same layout). An empty cell costs one read of the page
// table and no fetch; a ray stops once what is left of it can no longer show. Included by
// single*.frag.
#extension GL_GOOGLE_include_directive : require
#define SINGLE_PASS
#include "march_body.glsl"

// Mirrors `draw::SinglePassFrame`.
layout(set = 0, binding = BINDING_FRAME) uniform SinglePassFrame {
    vec4 ray_right;   // the pixel ray's change per NDC x; w: 2 / width
    vec4 ray_down;    // per NDC y (downwards); w: 2 / height
    vec4 forward;     // xyz: the ray at NDC (0, 0); w: offset of plane 0
    vec4 march;       // x: world distance between planes; y: the opacity a ray stops at (> 1: none); zw: the frame's first and last plane
    vec4 grid_lo;     // xyz: world position of the cells' lowest boundaries
    vec4 cell_size;   // xyz: a cell's world size
    uvec4 cells;      // xyz: cells along each axis
    vec4 volume_lo;   // xyz: the volume box's least corner
    vec4 volume_hi;   // xyz: its greatest corner
} frame;

// One entry a cell, x fastest: 0 where nothing of the cell can be visible, else 1 + its box.
layout(std430, set = 0, binding = BINDING_PAGES) readonly buffer Pages { uint pages[]; };
// Two vec4 a box: its least corner (w: its block's entry) and its greatest.
layout(std430, set = 0, binding = BINDING_BOXES) readonly buffer Boxes { vec4 boxes[]; };
// Four vec4 a resident block: atlas coordinate = world * scale + offset (scale.w: its plane
// stride), and its slot's first and last texel centres.
layout(std430, set = 0, binding = BINDING_BLOCKS) readonly buffer Blocks { vec4 blocks[]; };

// Makes box `box` the one march_box marches, as its record would: the box, its block's
// texture map and stride, and the slot its samples stay in.
void select_box(int box, float stop) {
    vec4 lo = boxes[2 * box];
    vec4 hi = boxes[2 * box + 1];
    int block = int(lo.w);
    vec4 scale = blocks[4 * block];
    // The frame's planes: a record's plane range is these, split only into depth slabs.
    box_lo = vec4(lo.xyz, frame.march.z);
    box_hi = vec4(hi.xyz, frame.march.w);
    tex_scale = vec4(scale.xyz, stop);
    tex_offset = vec4(blocks[4 * block + 1].xyz, frame.march.x);
    layers = uvec4(0u, uint(scale.w), 0xFFFFFFFFu, 0xFFFFFFFFu);
    slot_lo = blocks[4 * block + 2].xyz;
    slot_hi = blocks[4 * block + 3].xyz;
}

// The DDA's step: into the next cell through the face the ray leaves by. The outer cells
// reach the volume's faces (the half voxel beyond the first and last voxel centres): past a
// grid boundary the ray stays in the outer cell along that axis and may still cross into a
// neighbour along another. False once the ray has left the volume.
bool step_cell(inout ivec3 cell, inout vec3 t_next, vec3 t_delta, ivec3 go, ivec3 n,
               float t_leave) {
    for (int tries = 0; tries < 3; ++tries) {
        int axis = t_next.x <= t_next.y ? (t_next.x <= t_next.z ? 0 : 2)
                                        : (t_next.y <= t_next.z ? 1 : 2);
        if (t_next[axis] >= t_leave) {
            return false;
        }
        int next = cell[axis] + go[axis];
        if (next >= 0 && next < n[axis]) {
            cell[axis] = next;
            t_next[axis] += t_delta[axis];
            return true;
        }
        t_next[axis] = 3.0e38;
    }
    return false;
}

void main() {
    out_colour = vec4(0.0);
    vec2 ndc = gl_FragCoord.xy * vec2(frame.ray_right.w, frame.ray_down.w) - 1.0;
    vec3 dir = frame.forward.xyz + ndc.x * frame.ray_right.xyz + ndc.y * frame.ray_down.xyz;
    vec3 eye = pc.eye.xyz;
    forward = frame.forward;
    // Where the ray is inside the volume box (slab method).
    vec3 safe = dir + vec3(equal(dir, vec3(0.0))) * 1e-20;
    vec3 ta = (frame.volume_lo.xyz - eye) / safe;
    vec3 tb = (frame.volume_hi.xyz - eye) / safe;
    vec3 near = min(ta, tb);
    vec3 far = max(ta, tb);
    float t_enter = max(max(max(near.x, near.y), near.z), 0.0);
    float t_leave = min(min(far.x, far.y), far.z);
    if (t_leave <= t_enter) {
        return;
    }
    // The DDA: the cell holding the entry point, then from cell to cell through the face the
    // ray leaves by. Which samples a box owns is decided by march_box against the box itself,
    // so the walk only has to visit every cell the ray crosses, in order.
    ivec3 n = ivec3(frame.cells.xyz);
    vec3 size = frame.cell_size.xyz;
    vec3 entry = eye + dir * t_enter;
    ivec3 cell = clamp(ivec3(floor((entry - frame.grid_lo.xyz) / size)), ivec3(0), n - 1);
    ivec3 go = ivec3(sign(dir));
    bvec3 still = equal(go, ivec3(0));
    vec3 bound = frame.grid_lo.xyz + (vec3(cell) + vec3(greaterThan(go, ivec3(0)))) * size;
    vec3 t_next = mix((bound - eye) / safe, vec3(3.0e38), still);
    vec3 t_delta = mix(abs(size / safe), vec3(0.0), still);
    float stop = frame.march.y;
    vec4 sum = vec4(0.0);
    int last_box = -1;
#if defined(PREINTEGRATED) || defined(PROJECT)
    for (int left = n.x + n.y + n.z + 6; left > 0; --left) {
        int box = int(pages[(cell.z * n.y + cell.y) * n.x + cell.x]) - 1;
        // A box over several cells (a block marched whole) is marched once, at its first.
        if (box >= 0 && box != last_box) {
            last_box = box;
#ifdef PROJECT
            select_box(box, 2.0);
            sum = max(sum, march_box(dir));
#else
            // Front to back, the box stops where the whole ray would: (1 - sum.a)(1 - box.a)
            // reaching 1 - stop. Back to front (stop > 1), the box composites its own samples
            // back to front, and the boxes are joined in order: the same "over".
            select_box(box, stop > 1.0 ? 2.0 : 1.0 - (1.0 - stop) / (1.0 - sum.a));
            vec4 c = march_box(dir);
            sum += (1.0 - sum.a) * c;
            if (sum.a >= stop) {
                break;
            }
#endif
        }
        if (!step_cell(cell, t_next, t_delta, go, n, t_leave)) {
            break;
        }
    }
#else
    // Post-classified: one loop whose every turn takes one sample or moves to the next cell,
    // so that neighbouring pixels, whose rays cross different boxes at different turns, keep
    // sampling together (a loop of boxes with a loop of samples inside runs, on a SIMD
    // device, every lane's box's samples in turn). The samples are march_box's: front to
    // back, at the planes of each box from its first, at the multiples of its stride, each
    // standing for the planes up to the next.
    bool in_box = false;
    int k = 0;
    int first = 0;
    int last = -1;
    int multiple = 0;
    int stride = 1;
    PlaneWalk w;
    // Turns: a sample at each plane between where the ray enters and leaves the volume, and a
    // step per cell (twice: a cell can be met and left in a turn each), with room to spare.
    float along_n = dot(dir, pc.step_axis.xyz);
    float planes_crossed = (t_leave - t_enter) * max(along_n, 0.0) / frame.march.x;
    int turns = int(min(planes_crossed, 1.0e6)) + 2 * (n.x + n.y + n.z) + 12;
    for (; turns > 0; --turns) {
        if (!in_box) {
            int box = int(pages[(cell.z * n.y + cell.y) * n.x + cell.x]) - 1;
            bool fresh = box >= 0 && box != last_box;
            if (fresh) {
                last_box = box;
                select_box(box, stop);
                vec2 span;
                float eye_n;
                float along;
                if (box_span(dir, span, eye_n, along)) {
                    vec2 planes = box_planes(span, eye_n, along);
                    first = int(max(planes.x, box_lo.w));
                    last = int(min(planes.y, box_hi.w));
                    in_box = last >= first;
                    if (in_box) {
                        w = plane_walk(dir, first, eye_n, along);
                        stride = block_stride();
                        k = first;
                        multiple = (floor_div(first, stride) + 1) * stride;
                    }
                }
            }
            if (!in_box && !step_cell(cell, t_next, t_delta, go, n, t_leave)) {
                break;
            }
            continue;
        }
        int next = min(multiple, last + 1);
        float f = float(k - first);
        vec4 c = plane_sample(w.tex_first + f * w.tex_step, w.at_first + f * w.at_step,
                              w.world_first + f * w.world_step, w.steps * float(next - k));
        sum += (1.0 - sum.a) * c;
        if (sum.a >= stop) {
            break;
        }
        k = next;
        multiple = next + stride;
        if (k > last) {
            in_box = false;
            if (!step_cell(cell, t_next, t_delta, go, n, t_leave)) {
                break;
            }
        }
    }
#endif
    out_colour = sum;
}
