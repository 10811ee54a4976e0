// STEP 3: one thread per light ray. Afterwards slice s (layer s / 4, channel s % 4) holds the
// product (or sum) of the local values over slices 0..s, i.e. the transmittance up to the FAR
// side of slice s (the convention of shadows/psm/sample.glsl). The running value stays in float32;
// only the stored voxels are 8-bit.
//
// PSM_FROM_ACCUM 0 (psm.voxelize=raster): in place; slice s holds its local value.
// PSM_FROM_ACCUM 1 (psm.voxelize=compute): the local optical depths come from the r32ui
//   accumulator (shadows/psm/splat.glsl); every PSM texel is written, and each non-zero accumulator
//   voxel is reset to 0 for the next frame (the clear, folded into the one pass that reads it).
//
// A ray is a chain of dependent steps: the loads of GROUP texels are issued before any of them
// is used, so their memory latencies overlap instead of adding up.
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "shadows/psm/encoding.glsl"
#if PSM_FROM_ACCUM
#include "shadows/psm/splat.glsl"
#endif

#define GROUP 8

layout(local_size_x = PSM_RAY_GROUP, local_size_y = PSM_RAY_GROUP, local_size_z = 1) in;
layout(PSM_IMAGE_FORMAT, binding = PSM_IMAGE_PSM) uniform restrict image2DArray u_psm_image;
#if PSM_COVERAGE
// Debug copy of the mask (1 = some particle in the tile), written by one thread per tile.
layout(r8, binding = PSM_IMAGE_COVERAGE_OUT) uniform writeonly image2D u_coverage_out;
#endif
#if PSM_FROM_ACCUM
layout(r32ui, binding = PSM_IMAGE_ACCUM) uniform restrict uimage2DArray u_accum;
#if PSM_COVERAGE
// The mask voxelization wrote this frame, and the other of the pair, which the next frame's
// voxelization writes: zeroed here, so the mask needs no clear step of its own.
layout(r32ui, binding = PSM_IMAGE_MASK) uniform readonly uimage2D u_mask;
layout(r32ui, binding = PSM_IMAGE_MASK_NEXT) uniform writeonly uimage2D u_mask_next;
#endif
#if PSM_KEEP_LOCAL
layout(PSM_IMAGE_FORMAT, binding = PSM_IMAGE_LOCAL) uniform writeonly image2DArray u_local;
#endif
#if PSM_COVERAGE
// Occupancy (shadows/psm/splat.glsl): bit s % 32 of word (tile, s / 32) says some particle touched
// slice s in this PSM_RAY_GROUP^2-ray tile, this workgroup's. Untouched slices hold 0 in the accumulator:
// they are neither read nor reset. The pair alternates by frame like the mask.
layout(r32ui, binding = PSM_IMAGE_OCCUPANCY) uniform readonly uimage2DArray u_occupancy;
layout(r32ui, binding = PSM_IMAGE_OCCUPANCY_NEXT) uniform writeonly uimage2DArray u_occupancy_next;
#endif
#endif

#if PSM_COVERAGE
bool tile_covered(ivec2 tile) {
#if PSM_FROM_ACCUM
    return imageLoad(u_mask, tile).r != 0u;
#else
    return psm_tile_covered(imageLoad(u_psm_image, ivec3(tile, u_mask_layer)).r);
#endif
}
#endif

void main() {
    ivec2 ray = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(ray, imageSize(u_psm_image).xy))) return;
#if PSM_FROM_ACCUM && PSM_COVERAGE
    // The next frame's occupancy bits of this workgroup's tile, zeroed before any ray of an
    // uncovered tile returns below: every tile's are, so the next frame's bits are exactly the
    // blocks its particles touch (stale bits would make propagation read untouched slices).
    ivec2 occupancy_tile = ray / PSM_OCCUPANCY_TILE;
    if (gl_LocalInvocationIndex == 0u)
        for (int w = 0; w < imageSize(u_occupancy_next).z; ++w)
            imageStore(u_occupancy_next, ivec3(occupancy_tile, w), uvec4(0u));
#endif
#if PSM_COVERAGE
    ivec2 tile = ray / u_tile_texels;
    bool covered = tile_covered(tile);
    if (all(equal(ray - tile * u_tile_texels, ivec2(0)))) {
        imageStore(u_coverage_out, tile, vec4(covered ? 1.0 : 0.0));
#if PSM_FROM_ACCUM
        imageStore(u_mask_next, tile, uvec4(0u));
#endif
    }
    if (!covered) {
#if PSM_FROM_ACCUM
        // No particle touched this ray's tile: its accumulator voxels are all 0 already.
        for (int layer = 0; layer < u_layers; ++layer) {
            imageStore(u_psm_image, ivec3(ray, layer), vec4(PSM_EMPTY));
#if PSM_KEEP_LOCAL
            imageStore(u_local, ivec3(ray, layer), vec4(PSM_EMPTY));
#endif
        }
#endif
        // (raster voxelization: still all PSM_EMPTY from the clear, transmittance 1)
        return;
    }
#endif
#if PSM_FROM_ACCUM
    float tau = 0.0;
    // GROUP layers = 32 slices = one occupancy word (fewer when D < 32).
    for (int first = 0; first < u_layers; first += GROUP) {
        uvec4 units[GROUP];
#if PSM_COVERAGE
        // The same word for every thread of the workgroup: a uniform branch.
        uint touched = imageLoad(u_occupancy, ivec3(occupancy_tile, first / GROUP)).r;
#else
        const uint touched = ~0u;
#endif
        for (int g = 0; g < GROUP; ++g) {
            int layer = min(first + g, u_layers - 1);
            for (int c = 0; c < 4; ++c) {
                bool in_word = ((touched >> uint(4 * (layer - first) + c)) & 1u) != 0u;
                units[g][c] = in_word ? imageLoad(u_accum, ivec3(ray, 4 * layer + c)).r : 0u;
            }
        }
        for (int g = 0; g < GROUP && first + g < u_layers; ++g) {
            int layer = first + g;
            vec4 v, local;
            for (int c = 0; c < 4; ++c) {
                float t = psm_accum_tau(units[g][c]);
                tau = min(tau + t, PSM_TAU_MAX_RAY);
                v[c] = psm_encode_tau(tau);
                local[c] = psm_encode_tau(t);
                if (units[g][c] != 0u) imageStore(u_accum, ivec3(ray, 4 * layer + c), uvec4(0u));
            }
            imageStore(u_psm_image, ivec3(ray, layer), v);
#if PSM_KEEP_LOCAL
            imageStore(u_local, ivec3(ray, layer), local);
#endif
        }
    }
#else
    float along_ray = PSM_EMPTY;
    for (int first = 0; first < u_layers; first += GROUP) {
        vec4 v[GROUP];
        for (int g = 0; g < GROUP; ++g)
            v[g] = imageLoad(u_psm_image, ivec3(ray, min(first + g, u_layers - 1)));
        for (int g = 0; g < GROUP && first + g < u_layers; ++g) {
            for (int c = 0; c < 4; ++c) {
                along_ray = psm_accumulate(along_ray, v[g][c]);
                v[g][c] = along_ray;
            }
            imageStore(u_psm_image, ivec3(ray, first + g), v[g]);
        }
    }
#endif
}
