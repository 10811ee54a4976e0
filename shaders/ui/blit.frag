// Shows an RGBA8 image (the final frame or a debug view) in the viewport the window chose.
in vec2 v_uv;
uniform sampler2D u_image;
layout(location = 0) out vec4 out_color;
void main() {
    out_color = vec4(texture(u_image, v_uv).rgb, 1.0);
}
