// What a PSM voxel stores, for both psm.format values (a define, not a copy of the pass):
//   PSM_OPTICAL_DEPTH 0 (rgba8, the talk's): transmittance T, multiplicative blending,
//                        propagation is a running product; empty space is 1.
//   PSM_OPTICAL_DEPTH 1 (optical_depth, RGBA16F): tau = -ln T, additive blending,
//                        propagation is a prefix sum; empty space is 0.
// The coverage mask (reserved layer, see shadows/raster_splat/splat.geom) uses the same blending: a covered
// tile moves away from PSM_EMPTY by a whole unit.
// (included whatever the format: #include ignores #if, and a file is included once per program)
#include "shadows/psm/optical_depth.glsl"
#include "gen/shadows/psm/encoding_values.glsl"

#ifndef PSM_OPTICAL_DEPTH
#define PSM_OPTICAL_DEPTH 0
#endif

#if PSM_OPTICAL_DEPTH
#define PSM_IMAGE_FORMAT rgba16f
// (caps from app/shadows/psm/constants.py: one particle's tau and a ray's, so that blending
// overflow (inf) never survives propagation)
const float PSM_EMPTY = PSM_EMPTY_OPTICAL_DEPTH;
const float PSM_COVERED = PSM_EMPTY_OPTICAL_DEPTH + 1.0;

float psm_local_value(float opacity) {
    return min(psm_optical_depth(opacity), PSM_TAU_MAX_LOCAL);
}

float psm_accumulate(float along_ray, float local) {
    return min(along_ray + max(local, 0.0), PSM_TAU_MAX);
}

// What the voxel of a slice stores given the ray's optical depth up to it (compute voxelization).
float psm_encode_tau(float tau) {
    return min(tau, PSM_TAU_MAX);
}
#else
#define PSM_IMAGE_FORMAT rgba8
const float PSM_EMPTY = PSM_EMPTY_TRANSMITTANCE;
const float PSM_COVERED = PSM_EMPTY_TRANSMITTANCE - 1.0;

float psm_local_value(float opacity) {
    return 1.0 - opacity;
}

float psm_accumulate(float along_ray, float local) {
    return along_ray * clamp(local, 0.0, 1.0);
}

float psm_encode_tau(float tau) {
    return exp(-tau);
}
#endif

// PSM_TAU_MAX_RAY (generated): the compute voxelization's running optical depth along a ray,
// which keeps sums of saturated voxels finite.

bool psm_tile_covered(float mask_value) {
    return abs(mask_value - PSM_EMPTY) > 0.5;
}
