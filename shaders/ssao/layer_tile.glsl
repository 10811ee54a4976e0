// The work-group tile of the compute deinterleave and interleave steps: one (8N)x(8N) full-res
// tile <-> the 8x8 texels it owns in each of the N*N layers (8 = SSAO_GROUP, the edge Python
// dispatches by), transposed through shared memory.
// Without it one side of the copy strides by N: each warp instruction touches one texel per
// memory sector (32 sectors for 32 texels). With it a warp reads or writes a compact block on
// both sides: 16x2 full-res pixels, or 8x4 texels of one layer (NVIDIA's block-linear sectors
// are 16 bytes x 2 rows). Defines: SSAO_GRID (N, 2 or 4).
#include "gen/ssao/constants.glsl"
const int TILE_N = SSAO_GRID;
const int TILE_LAYER = SSAO_GROUP;          // layer texels per tile edge: Python dispatches by it
const int TILE_FULL = TILE_LAYER * TILE_N;  // full-res pixels per tile edge
const int TILE_THREAD_EDGE = 16;
const int TILE_THREADS = TILE_THREAD_EDGE * TILE_THREAD_EDGE;
const int TILE_STEPS = TILE_FULL * TILE_FULL / TILE_THREADS;  // texels per thread: N*N/4
// Shared floats per layer: 64 + 16/N (68 for 4x4, 72 for 2x2) puts a warp's 16x2 full-res
// pixels in 32 distinct banks; the layer side reads 32 consecutive floats either way.
const int TILE_LAYER_STRIDE = TILE_LAYER * TILE_LAYER + 16 / TILE_N;

layout(local_size_x = TILE_THREAD_EDGE, local_size_y = TILE_THREAD_EDGE) in;
shared float tile_texels[TILE_N * TILE_N * TILE_LAYER_STRIDE];

ivec2 tile_full_origin() { return ivec2(gl_WorkGroupID.xy) * TILE_FULL; }
ivec2 tile_layer_origin() { return ivec2(gl_WorkGroupID.xy) * TILE_LAYER; }

// Step s of this thread on the full-res side: a pixel of the tile (16x16 quadrants, in turn).
ivec2 tile_full_px(int s) {
    const int quadrants = TILE_FULL / TILE_THREAD_EDGE;
    return ivec2(gl_LocalInvocationID.xy) + TILE_THREAD_EDGE * ivec2(s % quadrants, s / quadrants);
}

// Step s of this thread on the layer side: (texel x, texel y, layer); 64 consecutive
// invocations cover one layer's 8x8 texels.
ivec3 tile_layer_texel(int s) {
    int o = int(gl_LocalInvocationIndex) + TILE_THREADS * s;
    return ivec3(o % TILE_LAYER, (o / TILE_LAYER) % TILE_LAYER, o / (TILE_LAYER * TILE_LAYER));
}

// Shared index of full-res pixel t of the tile: layer (t.x % N) + N * (t.y % N), texel t / N.
int tile_index(ivec2 t) {
    ivec2 a = t % TILE_N, i = t / TILE_N;
    return (a.x + TILE_N * a.y) * TILE_LAYER_STRIDE + i.y * TILE_LAYER + i.x;
}

int tile_index(ivec3 l) { return l.z * TILE_LAYER_STRIDE + l.y * TILE_LAYER + l.x; }
