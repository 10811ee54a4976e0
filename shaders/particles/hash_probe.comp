#version 430
// tests/particles: the raw hashes and unit floats of closed_form.glsl, read back to compare
// with app/particles/closed_form.py bit for bit.
#include "particles/closed_form.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) writeonly buffer Out { uvec2 hashes[]; };
uniform uint u_seed;
uniform uint u_stream;
uniform uint u_count;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_count)
        return;
    uint h = pcf_hash(u_seed, i, u_stream);
    hashes[i] = uvec2(h, floatBitsToUint(pcf_unit(h)));
}
