// psm.voxelize=compute: the local optical depth of each voxel, accumulated with integer atomics
// in a res x res x D r32ui array ("the accumulator"), 2^-16 units of tau per step. Integer
// addition is associative, so the result does not depend on the order the GPU runs particles
// in (captures stay bit-identical), unlike float atomics.
//
// Why not the talk's geometry shader + blending: on a GPU whose raster units are a small part
// of the chip (the H100: a few graphics-capable SMs) the blended fill dominates the frame,
// while compute runs on every SM (docs/benchmarks.md has the measurements).
//
// Saturation: one particle adds at most tau 8 (T = 3.4e-4, under an 8-bit step) = 2^19 steps.
// A voxel is clamped at PSM_ACCUM_SAT = 2^31 (tau 32768) by whoever crosses it; wrapping past
// 2^32 would need more than 4096 adds landing between one add and its clamp.
const float PSM_ACCUM_SCALE = 65536.0;
// Occupancy tiles (coverage on): the propagation's 8x8-ray workgroup, 32 slices per word.
const int PSM_OCCUPANCY_TILE = 8;
const float PSM_ACCUM_TAU_MAX_LOCAL = 8.0;
const uint PSM_ACCUM_SAT = 0x80000000u;

uint psm_accum_units(float opacity) {
    // -ln(1 - a), with its series where float32 loses digits (error < a^4 / 4).
    float tau = opacity < 1.0e-3 ? opacity * (1.0 + opacity * (0.5 + opacity / 3.0))
                                 : -log(max(1.0 - opacity, 1.0e-30));
    return uint(min(tau, PSM_ACCUM_TAU_MAX_LOCAL) * PSM_ACCUM_SCALE + 0.5);
}

float psm_accum_tau(uint units) {
    return float(units) * (1.0 / PSM_ACCUM_SCALE);
}
