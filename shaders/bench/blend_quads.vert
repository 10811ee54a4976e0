// Blend-rate probe (psmlab bench), pattern "quads": BLEND_QUAD_PX-pixel squares tiling the
// target on pixel edges, BLEND_LAYERS times over, two triangles each from gl_VertexID (no vertex
// buffer): every pixel is blended once per layer, as by the full-screen pattern, but through
// primitives the size of a small particle's quad, so setup and rasterization take their share.
#include "gen/bench/blend.glsl"

uniform ivec2 u_size;

const ivec2 CORNERS[6] = ivec2[6](ivec2(0, 0), ivec2(1, 0), ivec2(1, 1), ivec2(0, 0), ivec2(1, 1), ivec2(0, 1));

void main() {
    ivec2 cells = (u_size + BLEND_QUAD_PX - 1) / BLEND_QUAD_PX;
    int quad = (gl_VertexID / 6) % (cells.x * cells.y);
    ivec2 cell = ivec2(quad % cells.x, quad / cells.x);
    vec2 px = vec2((cell + CORNERS[gl_VertexID % 6]) * BLEND_QUAD_PX);
    gl_Position = vec4(px / vec2(u_size) * 2.0 - 1.0, 0.0, 1.0);
}
