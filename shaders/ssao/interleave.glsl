// STEP 3 "ssao.interleave": the per-layer AO back to full resolution, one texture-array fetch
// per pixel. SSAO_COMPUTE selects the entry point.
uniform sampler2DArray u_ao_layers;
uniform ivec2 u_size;
uniform int u_grid;

float interleaved_ao(ivec2 p) {
    int layer = (p.x % u_grid) + u_grid * (p.y % u_grid);
    return texelFetch(u_ao_layers, ivec3(p / u_grid, layer), 0).r;
}

#if SSAO_COMPUTE
layout(local_size_x = 8, local_size_y = 8) in;
layout(r16f, binding = 0) writeonly uniform image2D u_out;
void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size))) return;
    imageStore(u_out, p, vec4(interleaved_ao(p)));
}
#else
layout(location = 0) out float out_ao;
void main() {
    out_ao = interleaved_ao(ivec2(gl_FragCoord.xy));
}
#endif
