// Gradient shading (paper §5.2, eq. 13), included by the shaded fragment shaders after the
// gradient sampler is declared. Mirrors `gradient::Shading::shade` and `gradient::decode`.
layout(set = 0, binding = BINDING_LIGHTING) uniform Lighting {
    vec4 light;   // xyz: unit direction towards the light (world)
    vec4 terms;   // ambient, diffuse, specular, shininess
} lighting;

const float MIN_MAGNITUDE = 1e-4;

// rgb_TF * (ambient + diffuse |n.l|) + specular |n.h|^shininess; without a usable normal
// (|grad v| < 1e-4 normalised units per voxel) rgb_TF * (ambient + diffuse).
vec3 shade(vec3 rgb, vec4 g, vec3 world) {
    float magnitude = pow(max(g.w, 0.0), 4.0) * 1.7320508;
    float len = length(g.xyz);
    if (magnitude < MIN_MAGNITUDE || len < 1e-6) {
        return rgb * (lighting.terms.x + lighting.terms.y);
    }
    vec3 n = g.xyz / len;
    vec3 l = lighting.light.xyz;
    vec3 to_eye = normalize(pc.eye.xyz - world);
    vec3 h = normalize(l + to_eye);
    return rgb * (lighting.terms.x + lighting.terms.y * abs(dot(n, l)))
        + vec3(lighting.terms.z * pow(abs(dot(n, h)), lighting.terms.w));
}
