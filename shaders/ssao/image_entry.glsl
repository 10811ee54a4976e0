// The two entry points of a full-resolution SSAO step (the blur; the fragment interleave): a
// compute shader writing r16f image u_out, or a fragment shader writing out_ao, each
// SSAO_PIXEL_VALUE(p) for every pixel p of u_size. The including file defines
// SSAO_PIXEL_VALUE; SSAO_COMPUTE picks the entry point.
#include "gen/ssao/constants.glsl"
#include "gen/ssao/run_block.glsl"
#if SSAO_COMPUTE
layout(local_size_x = SSAO_GROUP, local_size_y = SSAO_GROUP) in;
layout(r16f, binding = SSAO_I_OUT) writeonly uniform image2D u_out;
void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size))) return;
    imageStore(u_out, p, vec4(SSAO_PIXEL_VALUE(p)));
}
#else
layout(location = 0) out float out_ao;
void main() {
    out_ao = SSAO_PIXEL_VALUE(ivec2(gl_FragCoord.xy));
}
#endif
