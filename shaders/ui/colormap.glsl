// Colour scales of the debug views. The legend of each view is drawn by the same function
// (debug_view.frag with u_legend = 1), so the legend can never disagree with the image.
// COLORMAP_GREY; COLORMAP_HEAT: black -> red -> yellow -> white, small differences in dark values
// stay visible; COLORMAP_DIVERGING: blue (low) -> white (mid-scale) -> red (high), signed
// differences around 0. The numbers come from app/ui/debug_views.py.
#include "gen/ui/debug_views.glsl"

vec3 colormap(float t, int map) {
    t = clamp(t, 0.0, 1.0);
    if (map == COLORMAP_HEAT) {
        return clamp(vec3(3.0 * t, 3.0 * t - 1.0, 3.0 * t - 2.0), 0.0, 1.0);
    }
    if (map == COLORMAP_DIVERGING) {
        float s = 2.0 * t - 1.0;
        return s < 0.0 ? mix(vec3(1.0), vec3(0.1, 0.3, 0.95), -s) : mix(vec3(1.0), vec3(0.9, 0.1, 0.05), s);
    }
    return vec3(t);
}

// A value on a view's scale: ``range`` = (value at the bottom, value at the top).
vec3 scaled_colormap(float v, vec2 range, int map) {
    return colormap((v - range.x) / max(range.y - range.x, 1e-20), map);
}
