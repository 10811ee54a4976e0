// STEP 3 "ssao.interleave": the per-layer AO back to full resolution. Defines: SSAO_GRID (N),
// SSAO_COMPUTE. Fragment: one texture-array fetch per pixel. Compute: one work group per tile
// of ssao/layer_tile.glsl, every layer texel read once.
#include "gen/ssao/constants.glsl"
// SsaoRun: u_size
#include "gen/ssao/run_block.glsl"
layout(binding = SSAO_U_AO_LAYERS) uniform sampler2DArray u_ao_layers;

#if SSAO_COMPUTE
#include "ssao/layer_tile.glsl"
layout(r16f, binding = SSAO_I_OUT) writeonly uniform image2D u_out;
void main() {
    ivec2 layer_size = textureSize(u_ao_layers, 0).xy;
    for (int s = 0; s < TILE_STEPS; ++s) {
        ivec3 l = tile_layer_texel(s);
        ivec2 g = tile_layer_origin() + l.xy;
        if (all(lessThan(g, layer_size)))
            tile_texels[tile_index(l)] = texelFetch(u_ao_layers, ivec3(g, l.z), 0).r;
    }
    barrier();
    for (int s = 0; s < TILE_STEPS; ++s) {
        ivec2 t = tile_full_px(s);
        ivec2 p = tile_full_origin() + t;
        if (all(lessThan(p, u_size)))
            imageStore(u_out, p, vec4(tile_texels[tile_index(t)]));
    }
}
#else
float interleaved_ao(ivec2 p) {
    int layer = (p.x % SSAO_GRID) + SSAO_GRID * (p.y % SSAO_GRID);
    return texelFetch(u_ao_layers, ivec3(p / SSAO_GRID, layer), 0).r;
}

#define SSAO_PIXEL_VALUE interleaved_ao
#include "ssao/image_entry.glsl"
#endif
