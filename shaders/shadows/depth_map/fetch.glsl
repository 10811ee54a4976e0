// Reading a depth-function map (app/shadows/depth_map.py): channel c lives in target c / 4,
// component c % 4. Bilinear: every channel is a sum over particles, so filtering it is
// filtering the particles' contributions.
#include "gen/shadows/depth_map/constants.glsl"

uniform sampler2D u_map[MAP_MAX_TARGETS];

// All channels of texel uv, in order (``targets`` of them are read).
void map_fetch(vec2 uv, int targets, out float c[MAP_MAX_TARGETS * 4]) {
    for (int t = 0; t < MAP_MAX_TARGETS; ++t) {
        vec4 v = t < targets ? texture(u_map[t], uv) : vec4(0.0);
        c[4 * t] = v.x; c[4 * t + 1] = v.y; c[4 * t + 2] = v.z; c[4 * t + 3] = v.w;
    }
}

// Light-space coordinates of a world point, and whether the map covers it across the light.
bool map_covers(vec3 p) {
    return all(greaterThanEqual(p.xy, vec2(0.0))) && all(lessThanEqual(p.xy, vec2(1.0)));
}
