// Exclusive prefix sum, in place, by one work group, of the radix pass's tile sums
// (sort_tiles.comp; app/particles/sort.py), or of the values themselves, bound here, when they
// are few (ONE_GROUP_SCAN in app/particles/sort.py: the scan is then this one dispatch). Thread t sums its contiguous
// chunk, the group scans the chunk sums in shared memory, then each thread rewrites its chunk
// with running totals, so one group covers any number of tile sums (the sort's 16M particles:
// 7813 key tiles x 256 digits = 2,000,128 histogram entries, 1954 tile sums, chunks of 8).
// Integer sums: the result is exact and does not depend on scheduling.
#include "gen/particles/bounds_sort.glsl"

layout(local_size_x = SORT_SCAN_GROUP) in;
layout(std430, binding = SORT_TILE_SUMS) buffer TileSums { uint histogram[]; };

uniform int u_entries;

shared uint s_sum[SORT_SCAN_GROUP];

void main() {
    uint t = gl_LocalInvocationID.x;
    uint chunk = (uint(u_entries) + uint(SORT_SCAN_GROUP) - 1u) / uint(SORT_SCAN_GROUP);
    uint first = t * chunk;
    uint last = min(first + chunk, uint(u_entries));
    uint sum = 0u;
    for (uint i = first; i < last; ++i) sum += histogram[i];
    s_sum[t] = sum;
    barrier();
    // Hillis-Steele inclusive scan of the chunk sums.
    for (uint offset = 1u; offset < uint(SORT_SCAN_GROUP); offset <<= 1u) {
        uint add = t >= offset ? s_sum[t - offset] : 0u;
        barrier();
        s_sum[t] += add;
        barrier();
    }
    uint running = s_sum[t] - sum;
    for (uint i = first; i < last; ++i) {
        uint count = histogram[i];
        histogram[i] = running;
        running += count;
    }
}
