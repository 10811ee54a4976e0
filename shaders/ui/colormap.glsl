// Colour scales of the debug views. The legend of each view is drawn by the same function
// (debug_view.frag with u_legend = 1), so the legend can never disagree with the image.
const int COLORMAP_GREY = 0;
const int COLORMAP_HEAT = 1;  // black -> red -> yellow -> white: small differences in dark values stay visible

vec3 colormap(float t, int map) {
    t = clamp(t, 0.0, 1.0);
    if (map == COLORMAP_HEAT) {
        return clamp(vec3(3.0 * t, 3.0 * t - 1.0, 3.0 * t - 2.0), 0.0, 1.0);
    }
    return vec3(t);
}
