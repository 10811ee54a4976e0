// Off-screen particles, step particles.upsample: the low-res (colour C, transmittance T) that
// full-res pixel px gets, for hdr = hdr * T + C; one body for both paths of
// particles.upsample_path (particles_upsample.frag, where the blend state does the multiply-add,
// and particles_upsample.comp, which does it on the image). Depth-aware: of the four bilinear
// taps only those whose tile's nearest opaque depth agrees with this pixel's (within
// PARTICLES_EDGE_RELATIVE) are weighted; where none agrees the tap of the nearest depth is taken.
// With PARTICLES_EDGE_REFINE the edge pixels are left out (false): the particles are re-drawn
// there at full resolution (scene/particle.frag, PARTICLES_EDGE_ONLY).
#include "scene/particles_offscreen.glsl"

uniform sampler2D u_lowres_particles;
uniform sampler2D u_lowres_minmax;
uniform sampler2D u_linear_depth;
uniform int u_factor;
uniform float u_far;

bool upsample_pixel(ivec2 px, out vec4 ct) {
    ct = vec4(0.0, 0.0, 0.0, 1.0);
#if PARTICLES_EDGE_REFINE
    if (particles_edge_pixel(u_lowres_minmax, px, u_factor)) return false;
#endif
    ivec2 size = textureSize(u_lowres_particles, 0);
    float z = texelFetch(u_linear_depth, px, 0).r;
    z = z > 0.0 ? z : u_far;
    ivec2 base;
    vec2 frac;
    particles_footprint(px, u_factor, base, frac);
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    vec4 nearest = vec4(0.0, 0.0, 0.0, 1.0);
    float nearest_gap = 3.0e38;
    for (int k = 0; k < 4; ++k) {
        ivec2 t = particles_tap(base, k, size);
        vec2 f = vec2((k & 1) != 0 ? frac.x : 1.0 - frac.x, (k >> 1) != 0 ? frac.y : 1.0 - frac.y);
        vec4 v = texelFetch(u_lowres_particles, t, 0);
        float gap = abs(texelFetch(u_lowres_minmax, t, 0).x - z);
        if (gap <= PARTICLES_EDGE_RELATIVE * z) {
            sum += f.x * f.y * v;
            weight += f.x * f.y;
        }
        if (gap < nearest_gap) {
            nearest_gap = gap;
            nearest = v;
        }
    }
    ct = weight > 0.0 ? sum / weight : nearest;
    return true;
}
