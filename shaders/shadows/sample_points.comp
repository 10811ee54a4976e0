// particle_transmittance() at arbitrary world points, through exactly the code the receivers
// and particles use (the frame's technique, as shadows/technique.glsl): app/shadows/sampling.py.
#include "gen/shadows/sampling.glsl"
#include "shadows/technique.glsl"

layout(local_size_x = SAMPLE_POINTS_GROUP) in;
layout(std430, binding = SAMPLE_POINTS_BUFFER) readonly buffer Points { vec4 points[]; };
layout(std430, binding = SAMPLE_RESULT_BUFFER) writeonly buffer Transmittance { float transmittance[]; };

uniform int u_count;

void main() {
    // A 2-D grid of groups (app/gpu/limits.py grid): one dimension holds at most 65535 groups,
    // 4,194,240 points; the last row's groups past u_count return.
    uint i = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * SAMPLE_POINTS_GROUP;
    if (i >= uint(u_count)) return;
    transmittance[i] = particle_transmittance(points[i].xyz);
}
