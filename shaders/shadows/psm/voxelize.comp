// STEP 2 as a compute shader (psm.voxelize=compute): one workgroup per particle splats the
// particle's disc into its slice of the accumulator (shadows/psm/splat.glsl), one thread per texel.
// The texels and values are those the geometry-shader path rasterizes: texel centres inside
// the disc of the light-facing quad, falloff at the centre's squared distance, slice
// floor(z * D). With PSM_COVERAGE it also marks the coverage tiles of the texels it
// touches (exact, hence conservative), psm.coverage_tiles per side.
#include "common/particle.glsl"
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "gen/shadows/psm/volume.glsl"
#include "shadows/psm/splat.glsl"

// A row of PSM_SPLAT_ROW (32) threads walks one texel row: each warp touches one contiguous run of memory.
layout(local_size_x = PSM_SPLAT_ROW, local_size_y = PSM_SPLAT_ROWS, local_size_z = 1) in;

struct ParticleRecord {
    vec4 position_radius;
    vec4 color_alpha;
};
layout(std430, binding = PSM_PARTICLES_BUFFER) readonly buffer Particles { ParticleRecord particles[]; };
layout(r32ui, binding = PSM_IMAGE_ACCUM) uniform coherent uimage2DArray u_accum;
#if PSM_COVERAGE
layout(r32ui, binding = PSM_IMAGE_MASK) uniform writeonly uimage2D u_mask;  // 1 = tile has a particle
layout(r32ui, binding = PSM_IMAGE_OCCUPANCY) uniform uimage2DArray u_occupancy;  // shadows/psm/splat.glsl
#endif

uniform int u_count;             // particles
// False when no voxel can reach PSM_ACCUM_SAT this frame: particles x the units of the most
// opaque one stays below it (each particle adds to a voxel at most once). app/shadows/psm/compute.py.
uniform bool u_may_saturate;

void main() {
    // 2D grid of workgroups: more than 65535 particles do not fit one dimension.
    int index = int(gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x);
    if (index >= u_count) return;
    ParticleRecord p = particles[index];
    float alpha = p.color_alpha.a;
    if (!(alpha > 0.0)) return;  // its factor is exactly 1 (tau 0)
    vec3 uvw = (u_world_to_volume * vec4(p.position_radius.xyz, 1.0)).xyz;
    vec2 radius_uv = p.position_radius.w * u_inv_extent.xy;
    if (!(radius_uv.x > 0.0 && radius_uv.y > 0.0)) return;
    float n = float(u_resolution);
    int slice = clamp(int(floor(uvw.z * float(u_depth_slices))), 0, u_depth_slices - 1);
    // Texels whose centre (i + 0.5) / n lies in [c - r, c + r]; clamped to the grid.
    ivec2 lo = max(ivec2(ceil((uvw.xy - radius_uv) * n - 0.5)), ivec2(0));
    ivec2 hi = min(ivec2(floor((uvw.xy + radius_uv) * n - 0.5)), ivec2(u_resolution - 1));
    if (any(greaterThan(lo, hi))) return;
#if PSM_COVERAGE
    ivec2 tile_lo = lo / u_tile_texels, tile_hi = hi / u_tile_texels;
    ivec2 tiles = tile_hi - tile_lo + 1;
    for (int t = int(gl_LocalInvocationIndex); t < tiles.x * tiles.y; t += PSM_SPLAT_ROW * PSM_SPLAT_ROWS)
        imageStore(u_mask, tile_lo + ivec2(t % tiles.x, t / tiles.x), uvec4(1u));
    ivec2 occ_lo = lo / PSM_OCCUPANCY_TILE, occ = hi / PSM_OCCUPANCY_TILE - occ_lo + 1;
    for (int t = int(gl_LocalInvocationIndex); t < occ.x * occ.y; t += PSM_SPLAT_ROW * PSM_SPLAT_ROWS)
        imageAtomicOr(u_occupancy, ivec3(occ_lo + ivec2(t % occ.x, t / occ.x), slice >> 5), 1u << uint(slice & 31));
#endif
    vec2 inv_radius_texels = 1.0 / (radius_uv * n);
    for (int y = lo.y + int(gl_LocalInvocationID.y); y <= hi.y; y += PSM_SPLAT_ROWS) {
        for (int x = lo.x + int(gl_LocalInvocationID.x); x <= hi.x; x += PSM_SPLAT_ROW) {
            vec2 offset = (vec2(x, y) + 0.5 - uvw.xy * n) * inv_radius_texels;
            float q = dot(offset, offset);
            if (q >= 1.0) continue;
            uint units = psm_accum_units(alpha * particle_falloff(q));
            if (units == 0u) continue;
            ivec3 at = ivec3(x, y, slice);
            if (u_may_saturate) {
                uint before = imageAtomicAdd(u_accum, at, units);
                if (before >= PSM_ACCUM_SAT - units) imageAtomicMin(u_accum, at, PSM_ACCUM_SAT);
            } else {
                // The common case: the result is not read, so the atomic is fire-and-forget
                // (no round trip to wait for before the next texel).
                imageAtomicAdd(u_accum, at, units);
            }
        }
    }
}
