// psm.map_accumulate=binned (app/shadows/depth_map.py): a depth-function map (FOM, moments)
// summed in compute instead of by the raster units' blending. shaders/shadows/psm/bin.comp
// bins the particles by PSM_BIN_TILE^2-texel tile of the map (one slice chunk: the map has no
// slices); here one work group per tile, one thread per texel. The group stages its particles
// (the tile's bin, then the shared list of particles too large to bin tile by tile) in shared
// memory: footprint, and the technique's values at tau = 1 (map_contribution is linear in tau
// for every technique: shadows/fom/contribution.glsl, shadows/moments/contribution.glsl). Each
// thread adds tau x those values to its texel's channels in 64-bit fixed point, 2^-40 units in
// two 32-bit words with a carry, in registers: integer sums, so the order of a bin's entries
// (bin.comp's atomics) does not matter and two runs are bit-identical; then it writes every
// channel once, rounded to the map's float format. No blending, no clear: an empty tile writes
// zeros without reading anything.
//
// The texels and values are the raster splat's (shadows/depth_map/splat.frag): texel centres
// inside the disc (shadows/psm/footprint.glsl), tau = -ln(1 - alpha falloff) capped at
// MAP_TAU_MAX_LOCAL, the centre's depth clamped to [0, 1].
#include "common/particle.glsl"
#include "shadows/psm/optical_depth.glsl"
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "gen/shadows/psm/bins.glsl"
#include "gen/shadows/depth_map/constants.glsl"
#include "shadows/psm/bin_list.glsl"
#include "shadows/depth_map/contribution.glsl"
#include "shadows/depth_map/fixed.glsl"

layout(local_size_x = PSM_BIN_TILE, local_size_y = PSM_BIN_TILE, local_size_z = 1) in;

layout(std430, binding = PSM_PARTICLES_BUFFER) readonly buffer Particles { ParticleRecord particles[]; };

// The map's targets (MAP_TARGETS of them, formats MAP_FORMAT_<t> from app/shadows/depth_map.py).
layout(MAP_FORMAT_0, binding = 0) uniform restrict writeonly image2D u_target0;
#if MAP_TARGETS > 1
layout(MAP_FORMAT_1, binding = 1) uniform restrict writeonly image2D u_target1;
#endif
#if MAP_TARGETS > 2
layout(MAP_FORMAT_2, binding = 2) uniform restrict writeonly image2D u_target2;
#endif
#if MAP_TARGETS > 3
layout(MAP_FORMAT_3, binding = 3) uniform restrict writeonly image2D u_target3;
#endif
#if MAP_TARGETS > 4
layout(MAP_FORMAT_4, binding = 4) uniform restrict writeonly image2D u_target4;
#endif

shared vec4 s_disc[PSM_BIN_STAGE];                   // centre (texels), 1 / radius (texels)
shared float s_alpha[PSM_BIN_STAGE];
shared float s_values[MAP_CHANNELS * PSM_BIN_STAGE];  // [channel][slot]: the values at tau = 1

void stage(uint slot, uint index) {
    ParticleRecord p = particles[index];
    PsmFootprint f;
    // the raster splat's disc (bin.comp bins the PSM deposit's box, which holds it): no disc, nothing added
    bin_staged_disc(psm_disc_footprint(p, f, 0.0), f, s_disc[slot], s_alpha[slot]);
    float depth = clamp((u_world_to_volume * vec4(p.position_radius.xyz, 1.0)).z, 0.0, 1.0);
    float v[MAP_TARGETS * 4];
    for (int c = 0; c < MAP_TARGETS * 4; ++c) v[c] = 0.0;
    map_contribution(depth, 1.0, v);
    for (int c = 0; c < MAP_CHANNELS; ++c) s_values[c * PSM_BIN_STAGE + int(slot)] = v[c];
}

void main() {
    ivec2 texel = ivec2(gl_GlobalInvocationID.xy);
    bool inside = all(lessThan(texel, ivec2(u_resolution)));
    uint me = gl_LocalInvocationIndex;
    int tile = int(gl_WorkGroupID.y) * u_bin_tiles + int(gl_WorkGroupID.x);
    BinList list = bin_list(tile, 0);  // one slice chunk
    uint count = list.count;  // the same for the whole group: uniform branches below

    int hi[MAP_CHANNELS];
    uint lo[MAP_CHANNELS];
    for (int c = 0; c < MAP_CHANNELS; ++c) { hi[c] = 0; lo[c] = 0u; }
    vec2 centre = vec2(texel) + 0.5;
    for (uint base = 0u; base < count; base += uint(PSM_BIN_STAGE)) {
        barrier();  // the previous batch is used up
        if (base + me < count) stage(me, bin_entry(list, base + me));
        barrier();
        // Texels past the map skip the sums, not the loop: every invocation reaches every barrier().
        uint batch = inside ? min(uint(PSM_BIN_STAGE), count - base) : 0u;
        for (uint k = 0u; k < batch; ++k) {
            vec4 disc = s_disc[k];
            vec2 offset = (centre - disc.xy) * disc.zw;
            float q = dot(offset, offset);
            if (q >= 1.0) continue;
            float tau = min(psm_optical_depth(s_alpha[k] * particle_falloff(q)), MAP_TAU_MAX_LOCAL);
            for (int c = 0; c < MAP_CHANNELS; ++c)
                fixed_add(hi[c], lo[c], tau * s_values[c * PSM_BIN_STAGE + int(k)]);
        }
    }
    if (!inside) return;
    float v[MAP_TARGETS * 4];
    for (int c = 0; c < MAP_TARGETS * 4; ++c) v[c] = c < MAP_CHANNELS ? fixed_value(hi[c], lo[c]) : 0.0;
    imageStore(u_target0, texel, vec4(v[0], v[1], v[2], v[3]));
#if MAP_TARGETS > 1
    imageStore(u_target1, texel, vec4(v[4], v[5], v[6], v[7]));
#endif
#if MAP_TARGETS > 2
    imageStore(u_target2, texel, vec4(v[8], v[9], v[10], v[11]));
#endif
#if MAP_TARGETS > 3
    imageStore(u_target3, texel, vec4(v[12], v[13], v[14], v[15]));
#endif
#if MAP_TARGETS > 4
    imageStore(u_target4, texel, vec4(v[16], v[17], v[18], v[19]));
#endif
}
