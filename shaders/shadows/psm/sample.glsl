// STEP 4 of the talk: sample the particle shadow. Shared by the receivers (composite) and
// the particles (self-shadowing). The binder on the Python side is
// app/passes/particle_shadow.py (off) or the PSM / external pass.
//
// Layout: slice s of the PSM lives in layer s / 4, channel s % 4 (4 slices per texel).
// Voxel convention: after propagation, voxel s holds the transmittance from the light to the
// FAR side of slice s (w = (s + 1) / D, w = 0 being the side nearest the light). So
// T(w) is the lerp of voxel s - 1 (at s / D, with voxel -1 = 1) and voxel s (at (s + 1) / D)
// where s = floor(w * D): two bilinear fetches and a lerp, never a trilinear fetch, because
// neighbouring slices of a texel sit in different channels.
uniform int u_ps_mode;             // 0 off, 1 PSM, 2 external translucency map
uniform sampler2DArray u_psm;
uniform sampler2D u_translucency;  // external: product of (1 - alpha) of all particles, no depth
uniform mat4 u_ps_matrix;          // world -> volume coordinates, [0, 1]^3 inside
uniform int u_psm_depth;           // slices D
uniform int u_psm_optical_depth;   // 1: values are optical depth tau = -ln T (psm.format=optical_depth)
uniform float u_ps_bias_slices;    // shift toward the light, in slices (self-shadow acne)
uniform int u_ps_is_particle;      // 1 in the particle pass: the external map has no depth, so
                                   // it must not shadow the particles that made it (Crytek)

float psm_voxel(vec2 uv, int s) {
    if (s < 0) return u_psm_optical_depth != 0 ? 0.0 : 1.0;
    vec4 texel = texture(u_psm, vec3(uv, float(s >> 2)));
    return texel[s & 3];
}

float psm_to_transmittance(float v) {
    return u_psm_optical_depth != 0 ? exp(-max(v, 0.0)) : clamp(v, 0.0, 1.0);
}

float particle_transmittance(vec3 world) {
    if (u_ps_mode == 0) return 1.0;
    vec3 p = (u_ps_matrix * vec4(world, 1.0)).xyz;
    if (any(lessThan(p.xy, vec2(0.0))) || any(greaterThan(p.xy, vec2(1.0)))) return 1.0;
    if (u_ps_mode == 2) {
        // The translucency map has no depth: it shadows the receivers beyond the volume's near
        // side and never the particles (no self-shadowing, as in the talk's baseline).
        if (u_ps_is_particle != 0) return 1.0;
        return p.z <= 0.0 ? 1.0 : texture(u_translucency, p.xy).r;
    }
    float x = p.z * float(u_psm_depth) - u_ps_bias_slices;  // in slices
    if (x <= 0.0) return 1.0;
    x = min(x, float(u_psm_depth));
    int s = min(int(floor(x)), u_psm_depth - 1);
    float f = x - float(s);
    float near_side = psm_voxel(p.xy, s - 1);
    float far_side = psm_voxel(p.xy, s);
    if (u_psm_optical_depth != 0) return psm_to_transmittance(mix(near_side, far_side, f));
    return clamp(mix(near_side, far_side, f), 0.0, 1.0);
}
