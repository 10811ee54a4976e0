// particle_transmittance() at arbitrary world points, through exactly the code the receivers
// and particles use (shadows/psm/sample.glsl): app/reference/transmittance.py psm_sample_points.
#include "shadows/technique.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Points { vec4 points[]; };
layout(std430, binding = 1) writeonly buffer Transmittance { float transmittance[]; };

uniform int u_count;

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    transmittance[i] = particle_transmittance(points[i].xyz);
}
