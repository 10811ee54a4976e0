// STEP 1 "ssao.deinterleave": full-res linear depth -> N*N-layer array of iDivUp(W,N) x
// iDivUp(H,N). Layer k = a + N*b holds full-res pixels (N*i + a, N*j + b); its texels past the
// image's right or top edge get 0, which the AO reads as sky. Defines: SSAO_GRID (N),
// SSAO_COMPUTE, SSAO_LAYER_BUFFER (compute only; 1: the layers go to the storage buffer of
// ssao/layer_buffer.glsl instead of the array). Fragment: SSAO_MRT layers per draw (the talk: 4x4 = 2 draws of 8 MRTs, 2x2 =
// 1 draw of 4). Compute: one work group per tile of ssao/layer_tile.glsl, every full-res texel
// read once.
#include "gen/ssao/constants.glsl"
// SsaoRun: u_size
#include "gen/ssao/run_block.glsl"
layout(binding = SSAO_U_DEPTH) uniform sampler2D u_depth;

float full_depth(ivec2 p) { return all(lessThan(p, u_size)) ? texelFetch(u_depth, p, 0).r : 0.0; }

#if SSAO_COMPUTE
#include "ssao/layer_tile.glsl"
#if SSAO_LAYER_BUFFER
#define SSAO_LAYER_ACCESS writeonly
#include "ssao/layer_buffer.glsl"
void store_layer_texel(ivec3 g, float z) { ssao_depth_layers[ssao_layer_index(g)] = z; }
#else
layout(r32f, binding = SSAO_I_OUT) writeonly uniform image2DArray u_layers;
void store_layer_texel(ivec3 g, float z) { imageStore(u_layers, g, vec4(z)); }
#endif
void main() {
    for (int s = 0; s < TILE_STEPS; ++s) {
        ivec2 t = tile_full_px(s);
        tile_texels[tile_index(t)] = full_depth(tile_full_origin() + t);
    }
    barrier();
    ivec2 layer_size = (u_size + (TILE_N - 1)) / TILE_N;  // iDivUp(size, N)
    for (int s = 0; s < TILE_STEPS; ++s) {
        ivec3 l = tile_layer_texel(s);
        ivec2 g = tile_layer_origin() + l.xy;
        if (all(lessThan(g, layer_size)))
            store_layer_texel(ivec3(g, l.z), tile_texels[tile_index(l)]);
    }
}
#else
uniform int u_first_layer;  // 0, or 8 for the second draw of 4x4
layout(location = 0) out float out_layer[SSAO_MRT];
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    for (int i = 0; i < SSAO_MRT; ++i) {
        int k = u_first_layer + i;
        out_layer[i] = full_depth(p * SSAO_GRID + ivec2(k % SSAO_GRID, k / SSAO_GRID));
    }
}
#endif
