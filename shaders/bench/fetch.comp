// Texture-rate probe (psmlab bench): point fetches (texelFetch) of an R32F texture, FETCH_COUNT
// per thread, one thread per texel; coherent (texel x + k of the same row) or scattered (a hashed
// texel anywhere in the texture). The AO step's fetch rate is set beside this one, measured in
// the same run. Each thread writes the sum of what it fetched, so no fetch can be dropped, and
// tests/bench can check the addresses against numpy.
#include "gen/bench/fetch.glsl"
layout(local_size_x = FETCH_GROUP, local_size_y = FETCH_GROUP) in;

layout(binding = FETCH_TEXTURE_UNIT) uniform sampler2D u_texture;
layout(std430, binding = FETCH_SUM_BUFFER) writeonly buffer Sums { float sums[]; };

uniform ivec2 u_size;
uniform int u_scattered;

uint fetch_hash(uint x) {  // a 32-bit integer mix (lowbias32); app/bench/probes.py mirrors it
    x ^= x >> 16; x *= 0x7feb352du;
    x ^= x >> 15; x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_size))) return;
    uint index = uint(p.y * u_size.x + p.x);
    float sum = 0.0;
    for (int k = 0; k < FETCH_COUNT; ++k) {
        ivec2 q;
        if (u_scattered != 0) {
            uint h = fetch_hash(index * uint(FETCH_COUNT) + uint(k));
            q = ivec2(int(h % uint(u_size.x)), int((h / uint(u_size.x)) % uint(u_size.y)));
        } else {
            q = ivec2((p.x + k) % u_size.x, p.y);
        }
        sum += texelFetch(u_texture, q, 0).r;
    }
    sums[index] = sum;
}
