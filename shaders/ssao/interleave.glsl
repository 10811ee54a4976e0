// STEP 3 "ssao.interleave": the per-layer AO back to full resolution, one texture-array fetch
// per pixel. SSAO_COMPUTE selects the entry point.
uniform sampler2DArray u_ao_layers;
uniform ivec2 u_size;
uniform int u_grid;

float interleaved_ao(ivec2 p) {
    int layer = (p.x % u_grid) + u_grid * (p.y % u_grid);
    return texelFetch(u_ao_layers, ivec3(p / u_grid, layer), 0).r;
}

#define SSAO_PIXEL_VALUE interleaved_ao
#include "ssao/image_entry.glsl"
