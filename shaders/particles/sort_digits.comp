// One LSD radix pass of the back-to-front sort (app/particles/sort.py), over the SORT_DIGIT_BITS
// digit at u_shift. Thread r owns run r, the SORT_RUN consecutive keys from r * SORT_RUN, and
// walks it in index order, so the pass is stable without any atomics:
//   SORT_SCATTER 0: counts its run's digits into histogram[digit * runs + r] (digit-major);
//   SORT_SCATTER 1: after sort_scan.comp made those exclusive prefix sums (where run r's keys
//                   of each digit start), moves each key and its index there.
// Equal keys keep their order in every pass, so ties end up ordered by particle index.
#include "gen/particles/bounds_sort.glsl"

#ifndef SORT_SCATTER
#define SORT_SCATTER 0
#endif

layout(local_size_x = SORT_GROUP) in;
layout(std430, binding = SORT_KEYS_IN) readonly buffer KeysIn { uint keys_in[]; };
layout(std430, binding = SORT_HISTOGRAM) buffer Histogram { uint histogram[]; };
#if SORT_SCATTER
layout(std430, binding = SORT_INDEX_IN) readonly buffer IndexIn { uint index_in[]; };
layout(std430, binding = SORT_KEYS_OUT) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, binding = SORT_INDEX_OUT) writeonly buffer IndexOut { uint index_out[]; };
#endif

uniform int u_count;
uniform int u_runs;
uniform int u_shift;

void main() {
    uint run = gl_GlobalInvocationID.x;
    if (run >= uint(u_runs)) return;
    uint first = run * uint(SORT_RUN);
    uint last = min(first + uint(SORT_RUN), uint(u_count));
    uint counts[SORT_DIGITS];
    for (int d = 0; d < SORT_DIGITS; ++d)
        counts[d] = SORT_SCATTER != 0 ? histogram[uint(d) * uint(u_runs) + run] : 0u;
    for (uint i = first; i < last; ++i) {
        uint key = keys_in[i];
        uint digit = (key >> uint(u_shift)) & uint(SORT_DIGITS - 1);
#if SORT_SCATTER
        uint at = counts[digit]++;
        keys_out[at] = key;
        index_out[at] = index_in[i];
#else
        counts[digit] += 1u;
#endif
    }
#if !SORT_SCATTER
    for (int d = 0; d < SORT_DIGITS; ++d)
        histogram[uint(d) * uint(u_runs) + run] = counts[d];
#endif
}
