// STEP 2 of the talk (and the external translucency map): one point per particle.
layout(location = 0) in vec4 in_position_radius;
layout(location = 1) in vec4 in_color_alpha;

uniform mat4 u_world_to_volume;  // app/shadows/psm/volume.py: world -> uvw in [0, 1]^3
uniform vec3 u_inv_extent;       // 1 / volume extent (world units) along right, up, forward

out vec3 g_uvw;
out vec2 g_radius_uv;
out float g_alpha;

void main() {
    g_uvw = (u_world_to_volume * vec4(in_position_radius.xyz, 1.0)).xyz;
    g_radius_uv = in_position_radius.w * u_inv_extent.xy;
    g_alpha = in_color_alpha.a;
}
