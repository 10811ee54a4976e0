// STEP 2 of the talk (and the external translucency map): one point per particle.
// app/shadows/raster_splat.py draws it.
#include "gen/shadows/psm/volume.glsl"

layout(location = 0) in vec4 in_position_radius;
layout(location = 1) in vec4 in_color_alpha;

out vec3 g_uvw;
out vec2 g_radius_uv;
out float g_alpha;

void main() {
    g_uvw = (u_world_to_volume * vec4(in_position_radius.xyz, 1.0)).xyz;
    g_radius_uv = in_position_radius.w * u_inv_extent.xy;
    g_alpha = in_color_alpha.a;
}
