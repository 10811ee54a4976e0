// Debug views: one resource of the frame as an image with a colour scale.
// Variants: ARRAY (define) picks sampler2DArray over sampler2D; the layout, channel, value
// decoding and colour scale are uniforms, so every view shares this one shader.
// Value 3 shows a signed difference to a second 2D texture (the view's own baseline).
#include "ui/colormap.glsl"
in vec2 v_uv;
#if ARRAY
uniform sampler2DArray u_source;
#else
uniform sampler2D u_source;
uniform sampler2D u_baseline;  // value 3: shown is source - baseline, same channel
#endif
uniform int u_layout;    // 0 whole texture (layer u_slice of an array), 1 PSM slice, 2 all layers tiled
uniform int u_slice;     // layer (layout 0) or PSM slice (layout 1)
uniform ivec2 u_grid;    // tiles (columns, rows) for layout 2, layer 0 top-left
uniform int u_channel;   // component shown by scalar views
uniform int u_value;     // 0 scalar as stored, 1 optical depth tau shown as transmittance exp(-tau), 2 vector as colour,
                         // 3 difference to u_baseline
uniform vec2 u_range;    // stored value at the bottom and the top of the colour scale
uniform int u_colormap;
uniform int u_legend;    // 1: draw the colour scale itself, low to high along x
layout(location = 0) out vec4 out_color;

vec4 fetch(vec2 uv) {
#if ARRAY
    if (u_layout == 2) {
        vec2 cell = uv * vec2(u_grid);
        ivec2 tile = min(ivec2(floor(cell)), u_grid - 1);
        int row_from_top = u_grid.y - 1 - tile.y;
        float layer = float(row_from_top * u_grid.x + tile.x);
        return texture(u_source, vec3(fract(cell), layer));
    }
    // PSM packing (shaders/shadows/psm/sample.glsl): slice s is layer s / 4, channel s % 4.
    float layer = u_layout == 1 ? float(u_slice >> 2) : float(u_slice);
    return texture(u_source, vec3(uv, layer));
#else
    return texture(u_source, uv);
#endif
}

void main() {
    if (u_legend != 0) {
        out_color = vec4(colormap(v_uv.x, u_colormap), 1.0);
        return;
    }
    vec4 texel = fetch(v_uv);
    if (u_value == 2) {
        out_color = vec4(texel.xyz * 0.5 + 0.5, 1.0);
        return;
    }
    int channel = u_layout == 1 ? (u_slice & 3) : u_channel;
    float v = texel[channel];
    if (u_value == 1) v = exp(-max(v, 0.0));
#if !ARRAY
    if (u_value == 3) v -= texture(u_baseline, v_uv)[channel];
#endif
    out_color = vec4(scaled_colormap(v, u_range, u_colormap), 1.0);
}
