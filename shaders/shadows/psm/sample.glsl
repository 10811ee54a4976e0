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

float psm_voxel(vec2 uv, int s) {
    if (s < 0) return u_psm_optical_depth != 0 ? 0.0 : 1.0;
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
    float near_side = psm_voxel(p.xy, s - 1);
    float far_side = psm_voxel(p.xy, s);
    if (u_psm_optical_depth != 0) return exp(-max(mix(near_side, far_side, f), 0.0));
    return clamp(mix(near_side, far_side, f), 0.0, 1.0);
}
