// Opaque receivers (ground plane and boxes): world-space triangles.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_albedo;

uniform mat4 u_view_proj;
uniform mat4 u_view;

out vec3 v_world;
out vec3 v_normal;
out vec3 v_albedo;
out float v_view_depth;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_albedo = in_albedo;
    v_view_depth = -(u_view * vec4(in_position, 1.0)).z;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
