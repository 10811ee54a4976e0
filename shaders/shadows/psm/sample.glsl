// STEP 4 of the talk: sample the PSM (psm.mode=psm). Shared by the receivers (composite) and
// the particles (self-shadowing); bound by app/shadows/psm/binding.py.
//
// Layout: slice s of the PSM lives in layer s / 4, channel s % 4 (4 slices per texel).
// Voxel convention: after propagation, voxel s holds the transmittance from the light to the
// FAR side of slice s (w = (s + 1) / D, w = 0 being the side nearest the light). So
// T(w) is the lerp of voxel s - 1 (at s / D, with voxel -1 = 1) and voxel s (at (s + 1) / D)
// where s = floor(w * D): two bilinear fetches and a lerp, never a trilinear fetch, because
// neighbouring slices of a texel sit in different channels.
#include "gen/shadows/psm/sample_params.glsl"
#include "gen/shadows/psm/volume.glsl"

uniform sampler2DArray u_psm;

// psm.format=optical_depth: the transmittance of voxel s, bilinear in T over the 4 texels
// around uv (textureGather, then exp, then the weights the filter would use), not exp of the
// filtered tau: exp of a lerped tau is the geometric mean of the texels, below their lerp, and
// darkens the lit front of a thick cloud (issue 36, item 3). The rgba8 format stores T, which
// the hardware filter already lerps.
float psm_voxel_transmittance(vec2 uv, int s) {
    if (s < 0) return 1.0;
    vec3 at = vec3(uv, float(s >> 2));
    vec4 tau;  // textureGather's component must be a constant expression
    switch (s & 3) {
        case 0: tau = textureGather(u_psm, at, 0); break;
        case 1: tau = textureGather(u_psm, at, 1); break;
        case 2: tau = textureGather(u_psm, at, 2); break;
        default: tau = textureGather(u_psm, at, 3); break;
    }
    vec4 t = exp(-max(tau, vec4(0.0)));  // (u0, v1), (u1, v1), (u1, v0), (u0, v0)
    vec2 w = fract(uv * vec2(textureSize(u_psm, 0).xy) - 0.5);
    return mix(mix(t.w, t.z, w.x), mix(t.x, t.y, w.x), w.y);
}

float psm_voxel(vec2 uv, int s) {
    if (u_psm_optical_depth != 0) return psm_voxel_transmittance(uv, s);
    if (s < 0) return 1.0;
    vec4 texel = texture(u_psm, vec3(uv, float(s >> 2)));
    return texel[s & 3];
}

float particle_transmittance(vec3 world) {
    vec3 p = (u_world_to_volume * vec4(world, 1.0)).xyz;
    if (any(lessThan(p.xy, vec2(0.0))) || any(greaterThan(p.xy, vec2(1.0)))) return 1.0;
    float x = p.z * float(u_psm_depth);  // in slices
    if (x <= 0.0) return 1.0;
    x = min(x, float(u_psm_depth));
    int s = min(int(floor(x)), u_psm_depth - 1);
    float f = x - float(s);
    // Both formats lerp the transmittance between the two voxels (psm_voxel gives T either way):
    // within a slice the particles sit at unknown depths.
    return clamp(mix(psm_voxel(p.xy, s - 1), psm_voxel(p.xy, s), f), 0.0, 1.0);
}
