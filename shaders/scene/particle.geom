// Expands a particle into a quad facing the viewer (particles.expand = geometry, the reference).
#include "scene/particle_quad.glsl"

layout(points) in;
layout(triangle_strip, max_vertices = 4) out;

in vec4 g_position_radius[];
in vec4 g_color_alpha[];
in float g_shadow[];

out vec2 f_offset;     // in units of the radius, [-1, 1]^2
out vec3 f_world;
out vec4 f_color_alpha;
out float f_shadow;

void main() {
    for (int i = 0; i < 4; ++i) {
        vec2 o = particle_corner(i);
        vec3 w = particle_corner_world(g_position_radius[0], o);
        f_offset = o;
        f_world = w;
        f_color_alpha = g_color_alpha[0];
        f_shadow = g_shadow[0];
        gl_Position = u_view_proj * vec4(w, 1.0);
        EmitVertex();
    }
    EndPrimitive();
}
