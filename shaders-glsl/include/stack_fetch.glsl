// The stack fetch of object-aligned slices: which two axes a stack's layers hold, and eq. 8's
// intermediate slice mixed from the two stored slices around it. Included by stack_body.glsl,
// march_body.glsl and tile.frag, so all three mix the same way.
#ifndef STACK_FETCH_GLSL
#define STACK_FETCH_GLSL

// Eq. 8: at weight t between two stored slices' samples, their mix; at t = 0 the first alone
// (the second need not even be fetched then).
#define EQ8(first, second, t) mix((first), (t) > 0.0 ? (second) : (first), (t))

// Each stack's layers are images of the other two axes in cyclic order (x: yz, y: zx, z: xy).
vec2 stack_uv(vec3 tex, int axis) {
    return axis == 0 ? tex.yz : (axis == 1 ? tex.zx : tex.xy);
}

// The sample of a stack at fractional layer `layer`: a stored layer, or eq. 8 between the two
// around it.
vec4 fetch_mixed(sampler2DArray images, vec2 uv, float layer) {
    float base = floor(layer + 1e-4);
    float t = clamp(layer - base, 0.0, 1.0);
    return EQ8(texture(images, vec3(uv, base)), texture(images, vec3(uv, base + 1.0)), t);
}
#endif
