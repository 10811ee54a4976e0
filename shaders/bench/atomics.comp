// Atomics probe (psmlab bench): integer atomic adds of 1 into an r32ui 2D-array image, the unit
// of work of the compute voxelization (shadows/psm/voxelize.comp), whose rate the bench sets
// beside this one, measured in the same run. The result of each add is not read (voxelize.comp's
// fire-and-forget case). ATOMIC_BOX^2 adds per work group of ATOMIC_ROW x ATOMIC_ROWS threads:
//   u_scattered 0 "boxes": the group adds to an ATOMIC_BOX^2 box of one layer at a hashed place,
//     its rows of ATOMIC_ROW threads each on one contiguous run of a texel row, as voxelize.comp
//     walks a particle's disc;
//   u_scattered 1 "scattered": each thread adds to hashed texels anywhere in the image.
// tests/bench checks the image it leaves against numpy's count of the same addresses.
#include "gen/bench/atomics.glsl"
layout(local_size_x = ATOMIC_ROW, local_size_y = ATOMIC_ROWS) in;

layout(r32ui, binding = ATOMIC_IMAGE_UNIT) uniform coherent uimage2DArray u_target;

uniform ivec3 u_size;   // the image: width, height, layers
uniform int u_groups;   // work groups (boxes) of this dispatch
uniform int u_scattered;

uint atomic_hash(uint x) {  // lowbias32, as fetch.comp's; app/bench/probes.py mirrors it
    x ^= x >> 16; x *= 0x7feb352du;
    x ^= x >> 15; x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

void main() {
    uint group = gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x;
    if (group >= uint(u_groups)) return;
    if (u_scattered == 0) {
        ivec3 origin = ivec3(int(atomic_hash(3u * group) % uint(u_size.x - ATOMIC_BOX + 1)),
                             int(atomic_hash(3u * group + 1u) % uint(u_size.y - ATOMIC_BOX + 1)),
                             int(atomic_hash(3u * group + 2u) % uint(u_size.z)));
        for (int y = int(gl_LocalInvocationID.y); y < ATOMIC_BOX; y += ATOMIC_ROWS)
            for (int x = int(gl_LocalInvocationID.x); x < ATOMIC_BOX; x += ATOMIC_ROW)
                imageAtomicAdd(u_target, origin + ivec3(x, y, 0), 1u);
    } else {
        uint first = (group * uint(ATOMIC_ROW * ATOMIC_ROWS) + gl_LocalInvocationIndex) * uint(ATOMIC_PER_THREAD);
        for (int k = 0; k < ATOMIC_PER_THREAD; ++k) {
            uint h = atomic_hash(first + uint(k));
            uint plane = uint(u_size.x * u_size.y);
            ivec3 at = ivec3(int(h % uint(u_size.x)), int((h / uint(u_size.x)) % uint(u_size.y)),
                             int((h / plane) % uint(u_size.z)));
            imageAtomicAdd(u_target, at, 1u);
        }
    }
}
