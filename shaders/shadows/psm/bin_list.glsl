// Reading the bins shadows/psm/bin.comp wrote, for the work groups that consume one tile each
// (shadows/psm/binned.comp, shadows/depth_map/binned.comp): a tile's particles in one slice
// chunk are its bin [a, b) followed by the chunk's shared list [g, h) of particles too large to
// bin tile by tile, every offset clamped to the entries' capacity.
// Needs gen/shadows/psm/params.glsl before it (footprint.glsl's grid).
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/bins.glsl"
#include "shadows/psm/footprint.glsl"

layout(std430, binding = PSM_BIN_OFFSETS_BUFFER) restrict readonly buffer Offsets { uint bin_offsets[]; };
layout(std430, binding = PSM_BIN_ENTRIES_BUFFER) restrict readonly buffer Entries { uint bin_entries[]; };

struct BinList {
    uint a, b;   // the tile's bin
    uint g;      // the chunk's shared list from here
    uint count;  // (b - a) + the shared list's length: the same for the whole group
};

BinList bin_list(int tile, int chunk) {
    uint capacity = uint(u_bin_capacity);
    int shared_list = u_bin_tiles * u_bin_tiles * u_bin_chunks + chunk;
    BinList l;
    l.a = min(bin_offsets[tile * u_bin_chunks + chunk], capacity);
    l.b = min(bin_offsets[tile * u_bin_chunks + chunk + 1], capacity);
    l.g = min(bin_offsets[shared_list], capacity);
    l.count = (l.b - l.a) + (min(bin_offsets[shared_list + 1], capacity) - l.g);
    return l;
}

// The particle index of entry j < l.count.
uint bin_entry(BinList l, uint j) {
    return bin_entries[j < l.b - l.a ? l.a + j : l.g + (j - (l.b - l.a))];
}

// A staged particle's disc: centre and 1 / radius in texels. bin.comp binned it with the same
// psm_footprint, but in another program, which a driver may compile differently (an FMA in one
// and not the other): should they disagree (binned false), a disc no texel is inside (q = inf)
// and alpha 0, whatever f holds after psm_footprint's early return.
void bin_staged_disc(bool binned, PsmFootprint f, out vec4 disc, out float alpha) {
    disc = binned ? vec4(f.centre_texels, f.inv_radius_texels) : vec4(-1e30, -1e30, 1.0, 1.0);
    alpha = binned ? f.alpha : 0.0;
}
