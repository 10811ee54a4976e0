// Soft disc, alpha-blended back to front, lit by the sun through the particle shadow.
// The same shader draws into the HDR image (particles.resolution=full), into the off-screen
// low-res target (the pass's blend state makes that (colour, transmittance)), and, with
// PARTICLES_EDGE_ONLY, the full-res re-draw of the edge pixels only (particles.edge_refine).
// Its inputs are the same from both quads of particles.expand: scene/particle.geom's, or the
// vertex-pulled scene/particle.vert's.
#include "scene/particle_shade.glsl"

in vec2 f_offset;
in vec3 f_world;
in vec4 f_color_alpha;
in float f_shadow;

uniform int u_lit;
#if PARTICLES_EDGE_ONLY
#include "scene/particles_offscreen.glsl"
uniform sampler2D u_lowres_minmax;
uniform int u_factor;
#endif

layout(location = 0) out vec4 out_color;

void main() {
    float q = dot(f_offset, f_offset);
    if (q >= 1.0) discard;
#if PARTICLES_EDGE_ONLY
    if (!particles_edge_pixel(u_lowres_minmax, ivec2(gl_FragCoord.xy), u_factor)) discard;
#endif
    out_color = particle_shade(q, f_world, f_color_alpha, f_shadow, u_lit);
}
