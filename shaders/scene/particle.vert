// Particles for the colour pass, in the two ways of particles.expand (app/passes/particles.py).
// geometry (the reference): one point per particle, from the sorted element buffer; the
// per-particle part of the shading (scene/particle_shade.glsl) is done here, once, and
// scene/particle.geom expands the point into a quad facing the viewer.
// PARTICLES_VERTEX_PULL (vertex): no geometry shader, which NVIDIA serializes where it amplifies.
// Six vertices per particle, no vertex attributes: vertex v is corner v % 6 of the quad of the
// particle at sorted slot v / 6, read from the sort's indices and the records as storage buffers.
// With PSM_FETCH_PER_VERTEX, six per cell of the quad tessellated into PARTICLE_FETCH_GRID^2
// cells (the geometry shader's strips, a triangle at a time), each fetching the particle shadow.
// Vertices are submitted in slot order, so the triangles keep the back-to-front blending order.
#include "scene/particle_shade.glsl"

#if PARTICLES_VERTEX_PULL
#include "gen/particles/bounds_sort.glsl"
#include "particles/records.glsl"
#include "scene/particle_quad.glsl"

layout(std430, binding = PARTICLES_DRAW_ORDER) readonly buffer DrawOrder { uint draw_order[]; };

// The strip's corners 0 1 2 3 as its two triangles, each with the vertices in the order GL takes
// them from the strip, (0 1 2) and (2 1 3): the same triangles, winding and interpolation.
const int QUAD_CORNERS[6] = int[6](0, 1, 2, 2, 1, 3);

out vec2 f_offset;     // in units of the radius, [-1, 1]^2
out vec3 f_world;
out vec4 f_color_alpha;
out float f_shadow;    // opaque visibility x (per-particle) particle transmittance

#if defined(PSM_FETCH_PER_VERTEX) && PSM_FETCH_PER_VERTEX
const int CELLS = PARTICLE_FETCH_GRID * PARTICLE_FETCH_GRID;
#else
const int CELLS = 1;
#endif

void main() {
    ParticleRecord p = particles[draw_order[gl_VertexID / (6 * CELLS)]];
#if defined(PSM_FETCH_PER_VERTEX) && PSM_FETCH_PER_VERTEX
    int cell = (gl_VertexID / 6) % CELLS;
    ivec2 point = ivec2(cell % PARTICLE_FETCH_GRID, cell / PARTICLE_FETCH_GRID) + PARTICLE_CELL_CORNERS[gl_VertexID % 6];
    vec2 o = particle_grid_point(point, PARTICLE_FETCH_GRID);
#else
    vec2 o = particle_corner(QUAD_CORNERS[gl_VertexID % 6]);
#endif
    vec3 w = particle_corner_world(p.position_radius, o);
    f_offset = o;
    f_world = w;
    f_color_alpha = p.color_alpha;
    // Per vertex: the per-particle shading runs 6 times per cell on this path (the same value at
    // each vertex), once per particle on the geometry path.
    f_shadow = particle_vertex_shadow(particle_centre_shadow(p.position_radius.xyz), w);
    gl_Position = u_view_proj * vec4(w, 1.0);
}
#else
layout(location = 0) in vec4 in_position_radius;
layout(location = 1) in vec4 in_color_alpha;

out vec4 g_position_radius;
out vec4 g_color_alpha;
out float g_shadow;  // opaque visibility x (per-particle) particle transmittance

void main() {
    g_position_radius = in_position_radius;
    g_color_alpha = in_color_alpha;
    g_shadow = particle_centre_shadow(in_position_radius.xyz);
}
#endif
