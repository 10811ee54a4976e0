// STEP 2 as a compute shader (psm.voxelize=compute): one workgroup per particle splats the
// particle's disc into its slice of the accumulator (shadows/psm/splat.glsl), one thread per texel.
// The texels and values are those the geometry-shader path rasterizes (shadows/psm/footprint.glsl).
// With PSM_COVERAGE it also marks the coverage tiles of the texels it
// touches (exact, hence conservative), psm.coverage_tiles per side.
// With PSM_COUNT_SPLATS it writes nothing but counts what the same loops would do, for the
// bench's atomics table (app/shadows/psm/compute.py: count_splats): the global atomics this
// shader issues and the particles that splat.
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "gen/shadows/psm/volume.glsl"
#include "shadows/psm/footprint.glsl"
#ifndef PSM_COUNT_SPLATS
#define PSM_COUNT_SPLATS 0
#endif

// A row of PSM_SPLAT_ROW (32) threads walks one texel row: each warp touches one contiguous run of memory.
layout(local_size_x = PSM_SPLAT_ROW, local_size_y = PSM_SPLAT_ROWS, local_size_z = 1) in;

layout(std430, binding = PSM_PARTICLES_BUFFER) readonly buffer Particles { ParticleRecord particles[]; };
layout(r32ui, binding = PSM_IMAGE_ACCUM) uniform coherent uimage2DArray u_accum;
#if PSM_COVERAGE
#include "shadows/psm/coverage_marks.glsl"
layout(r32ui, binding = PSM_IMAGE_OCCUPANCY) uniform uimage2DArray u_occupancy;  // shadows/psm/splat.glsl
#endif

#if PSM_COUNT_SPLATS
layout(std430, binding = PSM_SPLAT_COUNTS_BUFFER) buffer SplatCounts { uint splat_counts[PSM_SPLAT_COUNTS]; };
#define PSM_ADD(at, units) adds++
#define PSM_OR(at, bits) ors++
#else
#define PSM_ADD(at, units) imageAtomicAdd(u_accum, at, units)
#define PSM_OR(at, bits) imageAtomicOr(u_occupancy, at, bits)
#endif

uniform int u_count;             // particles
// False when no voxel can reach PSM_ACCUM_SAT this frame: particles x the units of the most
// opaque one stays below it (each particle adds to a voxel at most once). app/shadows/psm/compute.py.
uniform bool u_may_saturate;

void main() {
    // 2D grid of workgroups: more than 65535 particles do not fit one dimension.
    int index = int(gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x);
    if (index >= u_count) return;
    PsmFootprint f;
    if (!psm_footprint(particles[index], f)) return;
    ivec2 lo = f.lo, hi = f.hi;
    int slice = f.slice;
    uint adds = 0u, ors = 0u;  // PSM_COUNT_SPLATS only
#if PSM_COVERAGE
#if !PSM_COUNT_SPLATS
    psm_mark_coverage(lo, hi, int(gl_LocalInvocationIndex), PSM_SPLAT_ROW * PSM_SPLAT_ROWS);
#endif
    ivec2 occ_lo = lo / PSM_OCCUPANCY_TILE, occ = hi / PSM_OCCUPANCY_TILE - occ_lo + 1;
    for (int t = int(gl_LocalInvocationIndex); t < occ.x * occ.y; t += PSM_SPLAT_ROW * PSM_SPLAT_ROWS)
        PSM_OR(ivec3(occ_lo + ivec2(t % occ.x, t / occ.x), slice >> 5), 1u << uint(slice & 31));
#endif
    for (int y = lo.y + int(gl_LocalInvocationID.y); y <= hi.y; y += PSM_SPLAT_ROWS) {
        for (int x = lo.x + int(gl_LocalInvocationID.x); x <= hi.x; x += PSM_SPLAT_ROW) {
            uint units = psm_texel_units(f.centre_texels, f.inv_radius_texels, f.alpha, ivec2(x, y));
            if (units == 0u) continue;
            ivec3 at = ivec3(x, y, slice);
#if PSM_COUNT_SPLATS
            PSM_ADD(at, units);  // the saturating clamp's rare second atomic is not counted
#else
            if (u_may_saturate) {
                uint before = imageAtomicAdd(u_accum, at, units);
                if (before >= PSM_ACCUM_SAT - units) imageAtomicMin(u_accum, at, PSM_ACCUM_SAT);
            } else {
                // The common case: the result is not read, so the atomic is fire-and-forget
                // (no round trip to wait for before the next texel).
                PSM_ADD(at, units);
            }
#endif
        }
    }
#if PSM_COUNT_SPLATS
    if (adds > 0u) atomicAdd(splat_counts[0], adds);
    if (ors > 0u) atomicAdd(splat_counts[1], ors);
    if (gl_LocalInvocationIndex == 0u) atomicAdd(splat_counts[2], 1u);
#endif
}
