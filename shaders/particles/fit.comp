// The PSM volume from the frame's bounds (app/particles/fit.py), by the rules of
// app/shadows/psm/volume.py's fit_particles: the box of the extremes widened by the rounding
// slack, never thinner than max(MIN_EXTENT, RELATIVE_MIN_EXTENT * |centre|), a unit cube at the
// origin for no particle. Writes the PsmVolume block's std140 floats.
#include "gen/particles/bounds_sort.glsl"
#include "gen/particles/fit.glsl"
#include "particles/ordered_float.glsl"

layout(local_size_x = 1) in;
layout(std430, binding = PARTICLES_BOUNDS) readonly buffer Bounds { uint bounds[]; };
layout(std430, binding = PARTICLES_VOLUME) writeonly buffer Volume { float volume[]; };

uniform vec3 u_right;
uniform vec3 u_up;
uniform vec3 u_forward;
uniform bool u_empty;  // no particle this frame (the reduction did not run)

void put3(int at, vec3 v) {
    for (int i = 0; i < 3; ++i) volume[at + i] = v[i];
    volume[at + 3] = 0.0;
}

void main() {
    vec3 lo = vec3(FIT_EMPTY_HALF_EXTENT) * -1.0, hi = vec3(FIT_EMPTY_HALF_EXTENT);
    if (!u_empty) {
        for (int k = 0; k < 3; ++k) {
            lo[k] = ordered_float(bounds[BOUNDS_MIN + k]);
            hi[k] = ordered_float(bounds[BOUNDS_MAX + k]);
        }
        float slack = FIT_SLACK * ordered_float(bounds[BOUNDS_ABS]);
        lo -= slack;
        hi += slack;
    }
    vec3 centre = (lo + hi) * 0.5;
    vec3 a = abs(centre);
    float floor_extent = max(FIT_MIN_EXTENT, FIT_RELATIVE_MIN_EXTENT * max(a.x, max(a.y, a.z)));
    vec3 extent = max(hi - lo, vec3(floor_extent));
    vec3 inv_extent = 1.0 / extent;
    // uvw_i = (p . axis_i - centre_i) / extent_i + 0.5: w = 0 on the side nearest the light.
    mat4 m = mat4(1.0);
    for (int j = 0; j < 3; ++j)
        m[j] = vec4(u_right[j] * inv_extent.x, u_up[j] * inv_extent.y, u_forward[j] * inv_extent.z, 0.0);
    m[3] = vec4(0.5 - centre * inv_extent, 1.0);
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) volume[VOLUME_WORLD_TO_VOLUME + 4 * c + r] = m[c][r];
    put3(VOLUME_INV_EXTENT, inv_extent);
    put3(VOLUME_VOLUME_LO, centre - extent * 0.5);
    put3(VOLUME_VOLUME_EXTENT, extent);
}
