// particles.upsample on the compute path (particles.upsample_path=compute): one invocation per
// full-res pixel, scene/particles_upsample.glsl's (C, T) applied to the HDR image in place as
// the fragment path's blend does (rgb = C + T rgb, alpha kept). Each pixel is read and written
// by its own invocation only.
#include "gen/scene/screen.glsl"
#include "scene/particles_upsample.glsl"
layout(local_size_x = SCREEN_GROUP_X, local_size_y = SCREEN_GROUP_Y) in;
layout(rgba16f, binding = SCREEN_IMAGE_OUT) uniform image2D u_hdr;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, imageSize(u_hdr)))) return;
    vec4 ct;
    if (!upsample_pixel(p, ct)) return;
    vec4 hdr = imageLoad(u_hdr, p);
    imageStore(u_hdr, p, vec4(ct.rgb + ct.a * hdr.rgb, hdr.a));
}
