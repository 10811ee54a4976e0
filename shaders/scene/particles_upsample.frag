// particles.upsample on the fragment path: scene/particles_upsample.glsl per pixel, blended
// onto the HDR image as hdr * T + C by UPSAMPLE_STATE (app/passes/particles_offscreen.py).
#include "scene/particles_upsample.glsl"

layout(location = 0) out vec4 out_ct;

void main() {
    vec4 ct;
    if (!upsample_pixel(ivec2(gl_FragCoord.xy), ct)) discard;
    out_ct = ct;
}
