// Debug view: the particle shadow at each opaque receiver, particle_transmittance() of the
// G-buffer's world position through the composite's own sampling code (the frame's technique's
// GLSL, included as shadows/technique.glsl and bound by frame["particle_shadow"]), on the views'
// colour scale.
#include "ui/colormap.glsl"
#include "shadows/technique.glsl"
in vec2 v_uv;
uniform sampler2D u_source;  // gbuffer.position: world xyz, w = 1 on receivers, 0 on sky
uniform vec2 u_range;
uniform int u_colormap;
layout(location = 0) out vec4 out_color;

const vec3 NO_RECEIVER = vec3(0.12, 0.16, 0.3);  // sky: no receiver, kept apart from T = 0 (black)

void main() {
    vec4 position = texture(u_source, v_uv);
    if (position.w == 0.0) {
        out_color = vec4(NO_RECEIVER, 1.0);
        return;
    }
    out_color = vec4(scaled_colormap(particle_transmittance(position.xyz), u_range, u_colormap), 1.0);
}
