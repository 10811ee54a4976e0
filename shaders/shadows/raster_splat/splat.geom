// Expands a particle into a light-facing quad (an axis-aligned square in the volume's uv,
// because the volume's xy plane is perpendicular to the light) and routes it to its slice:
// layer = slice / 4, channel = slice % 4.
//
// PSM_COVERAGE (the talk's two viewports): output #0 goes to viewport 0 (tiles x tiles pixels) of a
// reserved layer after the slices, a conservative coverage mask; output #1 goes to viewport 1
// (the whole PSM) of the particle's layer, as without coverage. A reserved LAYER is what makes
// this free of extra fill in GL: a separate small attachment would clip the whole framebuffer
// to its small size (GL renders to the intersection of the attachments) and would be written by
// every PSM fragment too (MRT writes every draw buffer), while the talk's "slice 0 reserved"
// idea without a second viewport rasterizes every particle at full size a second time.
//
// SPLAT_FLAT (psm.mode=external): the Crytek-style translucency map, one quad per particle into
// a 2D target. The parameters (SplatParams) are app/shadows/raster_splat.py's.
#include "gen/shadows/raster_splat/params.glsl"

layout(points) in;
#if PSM_COVERAGE && !SPLAT_FLAT
layout(triangle_strip, max_vertices = 8) out;
#else
layout(triangle_strip, max_vertices = 4) out;
#endif

in vec3 g_uvw[];
in vec2 g_radius_uv[];
in float g_alpha[];

flat out int f_channel;  // 0..3; -1 marks the coverage-mask primitive
flat out float f_alpha;
flat out float f_depth;  // the centre's depth along the light, [0, 1] (read by the depth-function maps)
out vec2 f_offset;       // in units of the radius, [-1, 1]^2 at the disc's bounding square

void emit_quad(vec2 centre, vec2 half_size, vec2 offset_scale) {
    for (int i = 0; i < 4; ++i) {
        vec2 corner = vec2(i & 1, i >> 1) * 2.0 - 1.0;
        f_offset = corner * offset_scale;
        gl_Position = vec4((centre + corner * half_size) * 2.0 - 1.0, 0.0, 1.0);
        EmitVertex();
    }
    EndPrimitive();
}

void main() {
    float alpha = g_alpha[0];
    // A transparent particle changes nothing (its factor is exactly 1, or tau 0).
    if (!(alpha > 0.0)) return;
    vec2 centre = g_uvw[0].xy;
    vec2 half_size = g_radius_uv[0];
    f_depth = g_uvw[0].z;
#if SPLAT_FLAT
    f_channel = 0;
    f_alpha = alpha;
    emit_quad(centre, half_size, vec2(1.0));
#else
    int slice = clamp(int(floor(g_uvw[0].z * float(u_depth_slices))), 0, u_depth_slices - 1);
#if PSM_COVERAGE
    // Conservative: a mask texel the quad touches has its centre within half a texel of the
    // quad, so growing the quad by half a texel (plus a margin) rasterizes every such texel.
    f_channel = -1;
    f_alpha = alpha;
    gl_Layer = u_mask_layer;
    gl_ViewportIndex = 0;
    emit_quad(centre, half_size + vec2(0.51 * u_mask_texel_uv), vec2(1.0));
#endif
    f_channel = slice & 3;
    f_alpha = alpha;
    gl_Layer = slice >> 2;
#if PSM_COVERAGE
    gl_ViewportIndex = 1;
#endif
    emit_quad(centre, half_size, vec2(1.0));
#endif
}
