// Bandwidth probe (psmlab bench): a plain copy of one storage buffer into another, 16 bytes
// per load and store, the simplest access pattern the memory system has. PSM propagation's
// achieved bandwidth is compared with this copy's, measured in the same run.
layout(local_size_x = COPY_LOCAL_SIZE) in;  // defined by app/bench/probes.py

layout(std430, binding = 0) readonly buffer Source { uvec4 src[]; };
layout(std430, binding = 1) writeonly buffer Destination { uvec4 dst[]; };

uniform uint u_count;  // uvec4 elements to copy

void main() {
    // Grid-stride loop: the dispatch is capped at 65535 groups, buffers may be larger.
    uint stride = gl_NumWorkGroups.x * gl_WorkGroupSize.x;
    for (uint i = gl_GlobalInvocationID.x; i < u_count; i += stride) {
        dst[i] = src[i];
    }
}
