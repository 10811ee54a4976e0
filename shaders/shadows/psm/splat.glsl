// psm.voxelize=compute: the local optical depth of each voxel, accumulated with integer atomics
// in a res x res x D r32ui array ("the accumulator"), 2^-16 units of tau per step. Integer
// addition is associative, so the result does not depend on the order the GPU runs particles
// in (captures stay bit-identical), unlike float atomics. psm.voxelize=binned sums the same
// units per ray in shared memory (shadows/psm/binned.comp), with the same saturation.
//
// Why not the talk's geometry shader + blending: on a GPU whose raster units are a small part
// of the chip (the H100: a few graphics-capable SMs) the blended fill dominates the frame,
// while compute runs on every SM (docs/benchmarks.md has the measurements).
//
// Saturation: one particle adds at most tau PSM_ACCUM_TAU_MAX_LOCAL (8: T = 3.4e-4, under an
// 8-bit step) = 2^19 steps. A voxel is clamped at PSM_ACCUM_SAT = 2^31 (tau 32768) by whoever
// crosses it; wrapping past 2^32 would need more than 4096 adds landing between one add and
// its clamp. The numbers are app/shadows/psm/constants.py's.
#include "gen/shadows/psm/constants.glsl"
#include "shadows/psm/optical_depth.glsl"

const uint PSM_ACCUM_SAT = 1u << PSM_ACCUM_SAT_BITS;

uint psm_accum_units(float opacity) {
    return uint(min(psm_optical_depth(opacity), PSM_ACCUM_TAU_MAX_LOCAL) * PSM_ACCUM_SCALE + 0.5);
}

float psm_accum_tau(uint units) {
    return float(units) * (1.0 / PSM_ACCUM_SCALE);
}
