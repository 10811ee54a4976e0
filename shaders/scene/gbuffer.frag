// Opaque G-buffer, render.gbuffer_path=fragment: the rasterizer's interpolants, per fragment.
#include "scene/gbuffer_texel.glsl"
in vec3 v_world;
in vec3 v_normal;
in vec3 v_albedo;
in float v_view_depth;

layout(location = 0) out float out_linear_depth;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_albedo;
layout(location = 3) out vec4 out_position;

void main() {
    GbufferTexel g = gbuffer_texel(v_world, v_normal, v_albedo, v_view_depth);
    out_linear_depth = g.linear_depth;
    out_normal = g.normal;
    out_albedo = g.albedo;
    out_position = g.position;
}
