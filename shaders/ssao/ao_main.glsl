// Step "ssao.ao": the full-res jittered baseline (SSAO_INTERLEAVED 0; also the reference, with
// a one-cell table) or one layer of interleaved rendering (1), with the layer's jitter as a
// constant. SSAO_COMPUTE selects the entry point: fragment (0) or compute (1).
#include "ssao/ao.glsl"

uniform int u_tile;  // baseline: the jitter tile T; a pixel's cell is (x % T) + T * (y % T)
uniform int u_cell;  // interleaved: this layer's cell, the same for every pixel of the draw

float ao_at(ivec2 p) {
#if SSAO_INTERLEAVED
    ivec2 origin = ivec2(u_layer % u_grid, u_layer / u_grid);
    return ssao_ambient(p * u_grid + origin, p, u_cell);
#else
    return ssao_ambient(p, p, (p.x % u_tile) + u_tile * (p.y % u_tile));
#endif
}

#if SSAO_COMPUTE
layout(local_size_x = 8, local_size_y = 8) in;
uniform ivec2 u_grid_size;  // the layer size, or the full size
#if SSAO_INTERLEAVED
layout(r16f, binding = 0) writeonly uniform image2DArray u_out;
#else
layout(r16f, binding = 0) writeonly uniform image2D u_out;
#endif
void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_grid_size))) return;
#if SSAO_INTERLEAVED
    imageStore(u_out, ivec3(p, u_layer), vec4(ao_at(p)));
#else
    imageStore(u_out, p, vec4(ao_at(p)));
#endif
}
#else
layout(location = 0) out float out_ao;
void main() {
    out_ao = ao_at(ivec2(gl_FragCoord.xy));
}
#endif
