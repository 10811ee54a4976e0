// The compute voxelizations' coverage mask (voxelize.comp, bin.comp): 1 in every
// psm.coverage_tiles^2 tile that a particle's texel box touches (exact, hence conservative).
// The mask is one of a pair that alternates by frame; the pass that reads it zeroes the other.
layout(r32ui, binding = PSM_IMAGE_MASK) uniform writeonly uimage2D u_mask;

// Marks tiles first, first + stride, ... of the box (a work group shares the loop, a thread
// alone passes 0 and 1).
void psm_mark_coverage(ivec2 lo, ivec2 hi, int first, int stride) {
    ivec2 tile_lo = lo / u_tile_texels, tiles = hi / u_tile_texels - tile_lo + 1;
    for (int t = first; t < tiles.x * tiles.y; t += stride)
        imageStore(u_mask, tile_lo + ivec2(t % tiles.x, t / tiles.x), uvec4(1u));
}
