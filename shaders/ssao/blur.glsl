// "ssao.blur": one direction (BLUR_DIR) of a separable depth-aware Gaussian on the full-res AO.
// A tap's weight falls with its depth difference relative to the centre depth, so AO does not
// bleed across silhouettes; sky and far-plane taps are left out. SSAO_COMPUTE selects the
// entry point.
const int BLUR_RADIUS_PX = 4;
const float BLUR_SIGMA_PX = 2.0;
const float BLUR_DEPTH_TOLERANCE = 0.04;  // relative depth difference that costs 1/e of weight

#include "gen/ssao/constants.glsl"
// SsaoRun: u_size, u_far
#include "gen/ssao/run_block.glsl"
layout(binding = SSAO_U_AO_IN) uniform sampler2D u_ao_in;
layout(binding = SSAO_U_DEPTH) uniform sampler2D u_depth;
// The direction is injected (SSAO_BLUR_DIR_X/Y: (1, 0), then (0, 1)), one program each: as a
// uniform alternating on one program it was two writes every frame (issue 35 turned the blur on).
const ivec2 BLUR_DIR = ivec2(SSAO_BLUR_DIR_X, SSAO_BLUR_DIR_Y);

float blurred_ao(ivec2 p) {
    float a = texelFetch(u_ao_in, p, 0).r;
    float zc = texelFetch(u_depth, p, 0).r;
    if (!(zc > 0.0 && zc < u_far)) return a;
    float sum = a;
    float wsum = 1.0;
    for (int i = -BLUR_RADIUS_PX; i <= BLUR_RADIUS_PX; ++i) {
        ivec2 q = p + BLUR_DIR * i;
        if (i == 0 || any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, u_size))) continue;
        float z = texelFetch(u_depth, q, 0).r;
        if (!(z > 0.0 && z < u_far)) continue;
        float dz = (z - zc) / (BLUR_DEPTH_TOLERANCE * zc);
        float w = exp(-float(i * i) / (2.0 * BLUR_SIGMA_PX * BLUR_SIGMA_PX) - dz * dz);
        sum += w * texelFetch(u_ao_in, q, 0).r;
        wsum += w;
    }
    return sum / wsum;
}

#define SSAO_PIXEL_VALUE blurred_ao
#include "ssao/image_entry.glsl"
