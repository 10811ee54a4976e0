// One LSD radix pass of the back-to-front sort (app/particles/sort.py), pass SORT_PASS over the
// SORT_DIGIT_BITS digit at SORT_PASS * SORT_DIGIT_BITS (a program per pass, so a frame's sort
// writes no uniform; even passes read the keys of pair A and write pair B, odd passes the other
// way, so the four buffers are bound once per sort). Work group g owns tile g, the
// SORT_TILE_KEYS consecutive keys from g * SORT_TILE_KEYS, in SORT_ROUNDS rounds: round k reads
// key g * SORT_TILE_KEYS + k * SORT_GROUP + t in thread t (coalesced), so index order within a
// tile is round, then thread. Thread d also owns digit d's shared counters (SORT_GROUP ==
// SORT_DIGITS).
//   SORT_SCATTER 0: the tile's digit counts (shared atomics: integer counts are exact in any
//                   order) into histogram[digit * tiles + g] (digit-major);
//   SORT_SCATTER 1: after exclusive_scan made those prefix sums (where tile g's keys of each
//                   digit start), moves each key and its index there, stable without global
//                   atomics: a key's place among its round's keys of the same digit is the
//                   number of such keys before it in its rank group of SORT_RANK_GROUP threads
//                   (a serial count over shared memory, so it holds on any GPU, llvmpipe
//                   included: no warp or subgroup is assumed), plus the group's offset among
//                   the round's groups, plus what the tile's earlier rounds placed.
// Equal keys keep their order in every pass, so ties end up ordered by particle index.
#include "gen/particles/bounds_sort.glsl"

#ifndef SORT_SCATTER
#define SORT_SCATTER 0
#endif
#ifndef SORT_PASS
#define SORT_PASS 0
#endif
#if SORT_PASS % 2 == 0
#define KEYS_IN_AT SORT_KEYS_A
#define INDEX_IN_AT SORT_INDEX_A
#define KEYS_OUT_AT SORT_KEYS_B
#define INDEX_OUT_AT SORT_INDEX_B
#else
#define KEYS_IN_AT SORT_KEYS_B
#define INDEX_IN_AT SORT_INDEX_B
#define KEYS_OUT_AT SORT_KEYS_A
#define INDEX_OUT_AT SORT_INDEX_A
#endif
#define RANK_GROUPS (SORT_GROUP / SORT_RANK_GROUP)
#define NO_DIGIT uint(SORT_DIGITS)  // a thread past the count: equal to no key's digit
const uint u_shift = uint(SORT_PASS * SORT_DIGIT_BITS);

layout(local_size_x = SORT_GROUP) in;
layout(std430, binding = KEYS_IN_AT) readonly buffer KeysIn { uint keys_in[]; };
layout(std430, binding = SORT_HISTOGRAM) buffer Histogram { uint histogram[]; };
#if SORT_SCATTER
layout(std430, binding = INDEX_IN_AT) readonly buffer IndexIn { uint index_in[]; };
layout(std430, binding = KEYS_OUT_AT) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, binding = INDEX_OUT_AT) writeonly buffer IndexOut { uint index_out[]; };
#endif

uniform int u_count;
uniform int u_tiles;

#if SORT_SCATTER
shared uint s_base[SORT_DIGITS];            // where the tile's keys of each digit start
shared uint s_run[SORT_DIGITS];             // keys of each digit the tile's earlier rounds placed
shared uint s_digit[SORT_GROUP];            // this round's digits, by thread
shared uint s_cnt[RANK_GROUPS][SORT_DIGITS];  // this round's counts per rank group, then offsets

void main() {
    uint t = gl_LocalInvocationID.x;
    uint tile = gl_WorkGroupID.x;
    s_base[t] = histogram[t * uint(u_tiles) + tile];
    s_run[t] = 0u;
    uint g = t / uint(SORT_RANK_GROUP);
    uint start = g * uint(SORT_RANK_GROUP);
    for (uint k = 0u; k < uint(SORT_ROUNDS); ++k) {
        uint i = tile * uint(SORT_TILE_KEYS) + k * uint(SORT_GROUP) + t;
        bool live = i < uint(u_count);
        uint key = live ? keys_in[i] : 0u;
        uint digit = live ? (key >> u_shift) & uint(SORT_DIGITS - 1) : NO_DIGIT;
        s_digit[t] = digit;
        for (uint h = 0u; h < uint(RANK_GROUPS); ++h) s_cnt[h][t] = 0u;
        barrier();
        // At step j every thread of the rank group reads the same word (a broadcast).
        uint rank = 0u;
        for (uint j = start; j < t; ++j) rank += s_digit[j] == digit ? 1u : 0u;
        if (live) atomicAdd(s_cnt[g][digit], 1u);
        barrier();
        uint running = s_run[t];  // thread t: digit t's offsets across the rank groups
        for (uint h = 0u; h < uint(RANK_GROUPS); ++h) {
            uint n = s_cnt[h][t];
            s_cnt[h][t] = running;
            running += n;
        }
        s_run[t] = running;
        barrier();
        if (live) {
            uint at = s_base[digit] + s_cnt[g][digit] + rank;
            keys_out[at] = key;
            index_out[at] = index_in[i];
        }
        barrier();  // the next round overwrites s_digit and s_cnt
    }
}
#else
shared uint s_count[SORT_DIGITS];

void main() {
    uint t = gl_LocalInvocationID.x;
    uint tile = gl_WorkGroupID.x;
    s_count[t] = 0u;
    barrier();
    for (uint k = 0u; k < uint(SORT_ROUNDS); ++k) {
        uint i = tile * uint(SORT_TILE_KEYS) + k * uint(SORT_GROUP) + t;
        if (i < uint(u_count)) atomicAdd(s_count[(keys_in[i] >> u_shift) & uint(SORT_DIGITS - 1)], 1u);
    }
    barrier();
    histogram[t * uint(u_tiles) + tile] = s_count[t];
}
#endif
