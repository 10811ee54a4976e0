// Expands a particle into a quad facing the viewer (particles.expand = geometry, the reference).
// With PSM_FETCH_PER_VERTEX the quad is tessellated into PARTICLE_FETCH_GRID^2 cells, one strip
// per row of cells, and every vertex fetches the particle shadow (scene/particle_shade.glsl).
#include "scene/particle_quad.glsl"

#if defined(PSM_FETCH_PER_VERTEX) && PSM_FETCH_PER_VERTEX
// Only here: the particle shadow's GLSL (the technique's sampling) in the geometry stage, which
// otherwise compiles without it.
#include "scene/particle_shade.glsl"
#define GRID PARTICLE_FETCH_GRID
#define VERTEX_SHADOW(w) particle_vertex_shadow(g_shadow[0], w)
#else
#define GRID 1
#define VERTEX_SHADOW(w) g_shadow[0]
#endif
#if GRID == 1
#define MAX_VERTICES 4
#else
#define MAX_VERTICES (2 * (GRID + 1) * GRID)  // a strip of 2 (GRID + 1) vertices per row of cells
#endif

layout(points) in;
layout(triangle_strip, max_vertices = MAX_VERTICES) out;

in vec4 g_position_radius[];
in vec4 g_color_alpha[];
in float g_shadow[];

out vec2 f_offset;     // in units of the radius, [-1, 1]^2
out vec3 f_world;
out vec4 f_color_alpha;
out float f_shadow;

void emit(vec2 o) {
    vec3 w = particle_corner_world(g_position_radius[0], o);
    f_offset = o;
    f_world = w;
    f_color_alpha = g_color_alpha[0];
    f_shadow = VERTEX_SHADOW(w);
    gl_Position = u_view_proj * vec4(w, 1.0);
    EmitVertex();
}

void main() {
#if GRID == 1
    for (int i = 0; i < 4; ++i) emit(particle_corner(i));
    EndPrimitive();
#else
    for (int j = 0; j < GRID; ++j) {  // row j: a = (i, j), b = (i, j + 1) for i = 0..GRID
        for (int i = 0; i <= GRID; ++i) {
            emit(particle_grid_point(ivec2(i, j), GRID));
            emit(particle_grid_point(ivec2(i, j + 1), GRID));
        }
        EndPrimitive();
    }
#endif
}
