// Exposure, tone mapping and sRGB encoding of the HDR scene into the final RGBA8 image.
#include "common/color.glsl"
in vec2 v_uv;
uniform sampler2D u_hdr;
uniform float u_exposure;
layout(location = 0) out vec4 out_color;
void main() {
    vec3 c = texture(u_hdr, v_uv).rgb * u_exposure;
    out_color = vec4(linear_to_srgb(tonemap(c)), 1.0);
}
