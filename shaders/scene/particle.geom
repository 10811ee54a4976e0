// Expands a particle into a quad facing the viewer.
layout(points) in;
layout(triangle_strip, max_vertices = 4) out;

in vec4 g_position_radius[];
in vec4 g_color_alpha[];
in float g_shadow[];

uniform mat4 u_view_proj;
uniform vec3 u_cam_right;
uniform vec3 u_cam_up;

out vec2 f_offset;     // in units of the radius, [-1, 1]^2
out vec3 f_world;
out vec4 f_color_alpha;
out float f_shadow;

void main() {
    float r = g_position_radius[0].w;
    vec3 c = g_position_radius[0].xyz;
    for (int i = 0; i < 4; ++i) {
        vec2 o = vec2(i & 1, i >> 1) * 2.0 - 1.0;
        vec3 w = c + r * (o.x * u_cam_right + o.y * u_cam_up);
        f_offset = o;
        f_world = w;
        f_color_alpha = g_color_alpha[0];
        f_shadow = g_shadow[0];
        gl_Position = u_view_proj * vec4(w, 1.0);
        EmitVertex();
    }
    EndPrimitive();
}
