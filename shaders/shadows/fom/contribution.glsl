// psm.mode=fom, accumulation (app/shadows/fom/technique.py): one particle's Fourier terms of
// tau * delta(z - depth): channel 0 tau, 2k - 1 tau cos(2 pi k z), 2k tau sin(2 pi k z).
#include "gen/shadows/fom/constants.glsl"

void map_contribution(float depth, float tau, inout float v[MAP_TARGETS * 4]) {
    float z = FOM_DEPTH_MARGIN + depth * (1.0 - 2.0 * FOM_DEPTH_MARGIN);
    v[0] = tau;
    for (int k = 1; k <= FOM_TERMS; ++k) {
        float a = FOM_TWO_PI * float(k) * z;
        v[2 * k - 1] = tau * cos(a);
        v[2 * k] = tau * sin(a);
    }
}
