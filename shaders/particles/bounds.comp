// The frame's particle extremes in one pass over the records (app/particles/bounds.py): in the
// light basis, min/max of centre . right -+ r and centre . up -+ r (a light-facing disc spans
// its radius across the light) and of centre . forward (no thickness along it: see
// app/shadows/psm/volume.py); min/max of the view depth centre . view_axis (the sort's key
// range); and the largest |coordinate| + r (the fit's rounding slack). Each work group reduces
// in shared memory, then one thread merges with uint atomics on ordered floats: the result
// does not depend on the order groups run in.
#include "gen/particles/bounds_sort.glsl"
#include "particles/ordered_float.glsl"
#include "particles/records.glsl"

layout(local_size_x = BOUNDS_GROUP) in;
layout(std430, binding = PARTICLES_BOUNDS) coherent buffer Bounds { uint bounds[]; };

uniform int u_count;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec3 u_forward;
uniform vec3 u_view_axis;  // view[:3, 2]: view-space z of a point is its dot with this (farther = smaller)

shared vec4 s_lo[BOUNDS_GROUP];
shared vec4 s_hi[BOUNDS_GROUP];
shared float s_abs[BOUNDS_GROUP];

void main() {
    const float INF = uintBitsToFloat(0x7f800000u);
    vec4 lo = vec4(INF), hi = vec4(-INF);
    float abs_max = 0.0;
    uint stride = gl_NumWorkGroups.x * uint(BOUNDS_GROUP);
    for (uint i = gl_GlobalInvocationID.x; i < uint(u_count); i += stride) {
        vec4 p = particles[i].position_radius;
        float r = abs(p.w);
        vec4 d = vec4(dot(p.xyz, u_right), dot(p.xyz, u_up), dot(p.xyz, u_forward), dot(p.xyz, u_view_axis));
        vec4 across = vec4(r, r, 0.0, 0.0);
        lo = min(lo, d - across);
        hi = max(hi, d + across);
        vec3 a = abs(p.xyz);
        abs_max = max(abs_max, max(a.x, max(a.y, a.z)) + r);
    }
    uint t = gl_LocalInvocationID.x;
    s_lo[t] = lo;
    s_hi[t] = hi;
    s_abs[t] = abs_max;
    for (uint half_size = uint(BOUNDS_GROUP) / 2u; half_size > 0u; half_size >>= 1u) {
        barrier();
        if (t < half_size) {
            s_lo[t] = min(s_lo[t], s_lo[t + half_size]);
            s_hi[t] = max(s_hi[t], s_hi[t + half_size]);
            s_abs[t] = max(s_abs[t], s_abs[t + half_size]);
        }
    }
    if (t == 0u) {
        for (int k = 0; k < 4; ++k) {
            atomicMin(bounds[BOUNDS_MIN + k], ordered_uint(s_lo[0][k]));
            atomicMax(bounds[BOUNDS_MAX + k], ordered_uint(s_hi[0][k]));
        }
        atomicMax(bounds[BOUNDS_ABS], ordered_uint(s_abs[0]));
    }
}
