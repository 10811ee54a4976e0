// Particles for the colour pass: one point per particle, expanded by scene/particle.geom.
// PSM_FETCH_PER_PARTICLE: the particle shadow is fetched once here, at the centre (the talk
// fetches per vertex of tessellated particles to save work); otherwise per pixel.
#include "scene/opaque_shadow.glsl"
#include "shadows/technique.glsl"

layout(location = 0) in vec4 in_position_radius;
layout(location = 1) in vec4 in_color_alpha;


out vec4 g_position_radius;
out vec4 g_color_alpha;
out float g_shadow;  // opaque visibility x (per-particle) particle transmittance

void main() {
    g_position_radius = in_position_radius;
    g_color_alpha = in_color_alpha;
    vec3 p = in_position_radius.xyz;
    // Particles have no surface normal: take the opaque shadow at the centre, light-facing.
    g_shadow = opaque_visibility(p, -u_light_dir, u_light_dir);
#if PSM_FETCH_PER_PARTICLE
    g_shadow *= particle_transmittance(p);
#endif
}
