// The optical depth -ln(1 - a) of one particle of opacity a, for both voxelizations (the
// raster one's optical_depth format, shadows/psm/encoding.glsl, and the compute one's
// accumulator, shadows/psm/splat.glsl); each caps it where its storage needs.
float psm_optical_depth(float opacity) {
    // -ln(1 - a) loses digits for small a in float32: use its series there (error < a^4 / 4).
    if (opacity < 1.0e-3) return opacity * (1.0 + opacity * (0.5 + opacity / 3.0));
    return -log(max(1.0 - opacity, 1.0e-30));
}
