// psm.mode=moments, accumulation (app/shadows/moments/technique.py): one particle's optical
// depth and its first four power moments of depth z in [-1, 1].
void map_contribution(float depth, float tau, inout float v[MAP_TARGETS * 4]) {
    float z = 2.0 * depth - 1.0;
    float z2 = z * z;
    v[0] = tau;
    v[1] = tau * z;
    v[2] = tau * z2;
    v[3] = tau * z2 * z;
    v[4] = tau * z2 * z2;
}
