// What a PSM voxel stores, for both psm.format values (a define, not a copy of the pass):
//   PSM_OPTICAL_DEPTH 0 (rgba8, the talk's): transmittance T, multiplicative blending,
//                        propagation is a running product; empty space is 1.
//   PSM_OPTICAL_DEPTH 1 (optical_depth, RGBA16F): tau = -ln T, additive blending,
//                        propagation is a prefix sum; empty space is 0.
// The coverage mask (reserved layer, see shadows/raster_splat/splat.geom) uses the same blending: a covered
// tile moves away from PSM_EMPTY by a whole unit.
// (included whatever the format: #include ignores #if, and a file is included once per program)
#include "shadows/psm/optical_depth.glsl"

#ifndef PSM_OPTICAL_DEPTH
#define PSM_OPTICAL_DEPTH 0
#endif

#if PSM_OPTICAL_DEPTH
#define PSM_IMAGE_FORMAT rgba16f
const float PSM_EMPTY = 0.0;
const float PSM_COVERED = 1.0;
// One particle's tau is capped at 16 (T = 1e-7; -ln 0 is undefined in GLSL) and a ray's at
// 1e4, far below half-float's 65504, so blending overflow (inf) never survives propagation.
const float PSM_TAU_MAX_LOCAL = 16.0;
const float PSM_TAU_MAX = 1.0e4;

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
const float PSM_EMPTY = 1.0;
const float PSM_COVERED = 0.0;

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

// The ray's running optical depth in the compute voxelization's propagation (T = 0 in float32
// long before; keeps sums of saturated voxels finite).
const float PSM_TAU_MAX_RAY = 1.0e4;

bool psm_tile_covered(float mask_value) {
    return abs(mask_value - PSM_EMPTY) > 0.5;
}
