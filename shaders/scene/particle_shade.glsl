// What a particle looks like, shared by the raster draw (scene/particle.vert, particle.frag)
// and the compute tiled blend (scene/particles_tiled_blend.comp), so the two paths cannot drift.
// PSM_FETCH_PER_PARTICLE: the particle shadow is fetched once, at the centre; PSM_FETCH_PER_VERTEX:
// at the vertices of the quad tessellated into PARTICLE_FETCH_GRID^2 cells (particle_vertex_shadow)
// and interpolated across its triangles (the talk fetches per vertex of tessellated particles, in
// the domain shader, to save work); otherwise per pixel.
#include "common/particle.glsl"
#include "scene/opaque_shadow.glsl"
#include "shadows/technique.glsl"

// Per particle: opaque visibility x (with PSM_FETCH_PER_PARTICLE) particle transmittance at
// the centre. Particles have no surface normal: the opaque shadow is taken light-facing.
float particle_centre_shadow(vec3 centre) {
    float shadow = opaque_visibility(centre, -u_light_dir, u_light_dir);
#if PSM_FETCH_PER_PARTICLE
    shadow *= particle_transmittance(centre);
#endif
    return shadow;
}

// Per vertex (PSM_FETCH_PER_VERTEX): the centre's shadow x the particle transmittance at the
// vertex's world point; the rasterizer interpolates it across the tessellated quad.
float particle_vertex_shadow(float centre_shadow, vec3 world) {
#if defined(PSM_FETCH_PER_VERTEX) && PSM_FETCH_PER_VERTEX
    return centre_shadow * particle_transmittance(world);
#else
    return centre_shadow;
#endif
}

// Per pixel: the lit colour and the opacity of the particle at ``offset`` (units of the radius,
// q = |offset|^2 < 1: the caller discards the rest) and world point ``world``.
vec4 particle_shade(float q, vec3 world, vec4 color_alpha, float centre_shadow, int lit) {
    float a = color_alpha.a * particle_falloff(q);
    float shadow = centre_shadow;
#if !PSM_FETCH_PER_PARTICLE && !(defined(PSM_FETCH_PER_VERTEX) && PSM_FETCH_PER_VERTEX)
    shadow *= particle_transmittance(world);
#endif
    vec3 light = lit != 0 ? u_light_color * u_light_intensity * shadow * 0.35 + u_ambient * 0.6 : vec3(1.0);
    return vec4(color_alpha.rgb * light, a);
}
