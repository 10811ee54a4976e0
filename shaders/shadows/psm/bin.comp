// psm.voxelize=binned, steps 1 and 3 of the binning (app/shadows/psm/binned.py), one thread
// per particle: the particle goes into the bin of each PSM_BIN_TILE^2-ray tile its texel box
// touches, in the slice chunk (PSM_BIN_CHUNK slices) of its centre. A particle over more than
// u_bin_split tiles takes one entry of its chunk's shared list instead (bin tiles^2 * chunks
// + chunk), which every tile reads: the storage stays bounded for particles that cover most
// of the grid.
//   BIN_SCATTER 0: count the particles of every bin (and, with PSM_COVERAGE, mark the mask);
//   BIN_SCATTER 1: write each particle's index at its bins' next free entries.
// Integer atomics on the bin counters only; the entries' order within a bin varies from run
// to run, which binned.comp's integer sums do not see.
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "gen/shadows/psm/bins.glsl"
#include "shadows/psm/footprint.glsl"

layout(local_size_x = PSM_BIN_STAGE, local_size_y = 1, local_size_z = 1) in;

layout(std430, binding = PSM_PARTICLES_BUFFER) readonly buffer Particles { ParticleRecord particles[]; };
#if BIN_SCATTER
layout(std430, binding = PSM_BIN_CURSOR_BUFFER) restrict buffer Cursor { uint bin_cursor[]; };
layout(std430, binding = PSM_BIN_ENTRIES_BUFFER) restrict writeonly buffer Entries { uint bin_entries[]; };
#else
layout(std430, binding = PSM_BIN_COUNTS_BUFFER) restrict buffer Counts { uint bin_counts[]; };
#if PSM_COVERAGE
#include "shadows/psm/coverage_marks.glsl"
#endif
#endif

void add(uint bin, uint index) {
#if BIN_SCATTER
    uint at = atomicAdd(bin_cursor[bin], 1u);
    if (at < uint(u_bin_capacity)) bin_entries[at] = index;  // app/shadows/psm/binned.py bounds it
#else
    atomicAdd(bin_counts[bin], 1u);
#endif
}

void main() {
    // 2D grid of work groups: a million particles do not fit one dimension.
    uint index = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * PSM_BIN_STAGE;
    if (index >= uint(u_bin_count)) return;
    PsmFootprint f;
    if (!psm_footprint(particles[index], f)) return;
#if PSM_COVERAGE && !BIN_SCATTER
    psm_mark_coverage(f.lo, f.hi, 0, 1);
#endif
    int chunk = f.slice / PSM_BIN_CHUNK;
    ivec2 lo = f.lo / PSM_BIN_TILE, tiles = f.hi / PSM_BIN_TILE - lo + 1;
    if (tiles.x * tiles.y > u_bin_split) {
        add(uint(u_bin_tiles * u_bin_tiles * u_bin_chunks + chunk), index);
        return;
    }
    for (int y = lo.y; y < lo.y + tiles.y; ++y)
        for (int x = lo.x; x < lo.x + tiles.x; ++x)
            add(uint((y * u_bin_tiles + x) * u_bin_chunks + chunk), index);
}
