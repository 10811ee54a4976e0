// STEP 1 "ssao.deinterleave": full-res linear depth -> N*N-layer array of iDivUp(W,N) x
// iDivUp(H,N). Layer k = a + N*b holds full-res pixels (N*i + a, N*j + b); its texels past the
// image's right or top edge get 0, which the AO reads as sky. Fragment: SSAO_MRT layers per
// draw (the talk: 4x4 = 2 draws of 8 MRTs, 2x2 = 1 draw of 4). Compute: one thread per layer
// texel writes all N*N layers.
uniform sampler2D u_depth;
uniform ivec2 u_size;
uniform int u_grid;

float full_depth(ivec2 layer_px, int k) {
    ivec2 p = layer_px * u_grid + ivec2(k % u_grid, k / u_grid);
    return all(lessThan(p, u_size)) ? texelFetch(u_depth, p, 0).r : 0.0;
}

#if SSAO_COMPUTE
layout(local_size_x = 8, local_size_y = 8) in;
layout(r32f, binding = 0) writeonly uniform image2DArray u_layers;
uniform ivec2 u_grid_size;
void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_grid_size))) return;
    for (int k = 0; k < u_grid * u_grid; ++k)
        imageStore(u_layers, ivec3(p, k), vec4(full_depth(p, k)));
}
#else
uniform int u_first_layer;  // 0, or 8 for the second draw of 4x4
layout(location = 0) out float out_layer[SSAO_MRT];
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    for (int i = 0; i < SSAO_MRT; ++i)
        out_layer[i] = full_depth(p, u_first_layer + i);
}
#endif
