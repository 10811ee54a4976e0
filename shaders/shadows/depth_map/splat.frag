// The depth-function maps' accumulation (app/shadows/depth_map.py): a particle's optical depth
// at this texel, tau = -ln(1 - alpha * falloff), turned into MAP_CHANNELS values by the
// technique's map_contribution() (shadows/depth_map/contribution.glsl is renamed to the
// technique's file), written to MAP_TARGETS float targets; the blend unit adds them.
#include "common/particle.glsl"
#include "shadows/psm/optical_depth.glsl"
#include "gen/shadows/depth_map/constants.glsl"
#include "shadows/depth_map/contribution.glsl"

flat in float f_alpha;
flat in float f_depth;
in vec2 f_offset;

layout(location = 0) out vec4 out_values[MAP_TARGETS];

void main() {
    float q = dot(f_offset, f_offset);
    if (q >= 1.0) discard;
    float tau = min(psm_optical_depth(f_alpha * particle_falloff(q)), MAP_TAU_MAX_LOCAL);
    float v[MAP_TARGETS * 4];
    for (int i = 0; i < MAP_TARGETS * 4; ++i) v[i] = 0.0;
    map_contribution(clamp(f_depth, 0.0, 1.0), tau, v);
    for (int t = 0; t < MAP_TARGETS; ++t) out_values[t] = vec4(v[4 * t], v[4 * t + 1], v[4 * t + 2], v[4 * t + 3]);
}
