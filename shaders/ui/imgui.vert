// Dear ImGui vertices: screen-space position in pixels, atlas UV, 8-bit RGBA colour.
uniform mat4 u_projection;  // ImGui display rectangle -> clip space
in vec2 in_position;
in vec2 in_uv;
in vec4 in_color;  // normalized from 4 x uint8
out vec2 v_uv;
out vec4 v_color;
void main() {
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = u_projection * vec4(in_position, 0.0, 1.0);
}
