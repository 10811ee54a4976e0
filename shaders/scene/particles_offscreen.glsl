// Off-screen particles (Cantlay, GPU Gems 3 ch. 23): what the downsample, the upsample and the
// full-resolution edge re-draw agree on. A low-res tile t covers the full-res pixels
// [t * factor, t * factor + factor); u_lowres_minmax holds the (min, max) view depth of the
// opaque surfaces in it (sky = the far plane), written by scene/particles_downsample.frag.
#include "gen/scene/particles_offscreen.glsl"

// A tile is a depth edge where its opaque depths spread by more than PARTICLES_EDGE_RELATIVE of
// the nearest: the nearest-depth test of the low-res draw hides there particles that the
// farther full-res pixels of the tile would show.
bool particles_tile_is_edge(vec2 minmax) {
    return minmax.y - minmax.x > PARTICLES_EDGE_RELATIVE * minmax.x;
}

// The bilinear footprint of full-res pixel px in the low-res grid: the lower-left tile and the
// weights' fraction (low-res texel centres sit at (t + 0.5) * factor in full-res pixels).
void particles_footprint(ivec2 px, int factor, out ivec2 base, out vec2 frac) {
    vec2 u = (vec2(px) + 0.5) / float(factor) - 0.5;
    vec2 f = floor(u);
    base = ivec2(f);
    frac = u - f;
}

ivec2 particles_tap(ivec2 base, int k, ivec2 lowres_size) {
    return clamp(base + ivec2(k & 1, k >> 1), ivec2(0), lowres_size - 1);
}

// A full-res pixel is an edge pixel when any tile its upsample would read is a depth edge.
bool particles_edge_pixel(sampler2D lowres_minmax, ivec2 px, int factor) {
    ivec2 size = textureSize(lowres_minmax, 0);
    ivec2 base;
    vec2 frac;
    particles_footprint(px, factor, base, frac);
    for (int k = 0; k < 4; ++k) {
        if (particles_tile_is_edge(texelFetch(lowres_minmax, particles_tap(base, k, size), 0).xy)) return true;
    }
    return false;
}
