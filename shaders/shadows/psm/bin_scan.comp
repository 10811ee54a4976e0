// psm.voxelize=binned, step 2 of the binning: one work group turns the bins' counts into
// their first entries (an exclusive prefix sum, with the total at [bins]), gives the scatter
// its cursors (the same numbers), and zeroes the counts for the next frame (no clear step).
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/bins.glsl"

layout(local_size_x = PSM_BIN_SCAN_GROUP, local_size_y = 1, local_size_z = 1) in;

layout(std430, binding = PSM_BIN_COUNTS_BUFFER) restrict buffer Counts { uint bin_counts[]; };
layout(std430, binding = PSM_BIN_OFFSETS_BUFFER) restrict writeonly buffer Offsets { uint bin_offsets[]; };
layout(std430, binding = PSM_BIN_CURSOR_BUFFER) restrict writeonly buffer Cursor { uint bin_cursor[]; };

shared uint s_sum[PSM_BIN_SCAN_GROUP];

void main() {
    uint bins = uint(u_bin_tiles * u_bin_tiles * u_bin_chunks + u_bin_chunks);
    uint i = gl_LocalInvocationIndex;
    uint carry = 0u;
    for (uint base = 0u; base < bins; base += uint(PSM_BIN_SCAN_GROUP)) {
        uint bin = base + i;
        uint count = bin < bins ? bin_counts[bin] : 0u;
        s_sum[i] = count;
        barrier();
        // Hillis-Steele inclusive scan of the block.
        for (uint step = 1u; step < uint(PSM_BIN_SCAN_GROUP); step <<= 1) {
            uint add = i >= step ? s_sum[i - step] : 0u;
            barrier();
            s_sum[i] += add;
            barrier();
        }
        if (bin < bins) {
            uint first = carry + s_sum[i] - count;
            bin_offsets[bin] = first;
            bin_cursor[bin] = first;
            bin_counts[bin] = 0u;
        }
        carry += s_sum[PSM_BIN_SCAN_GROUP - 1];
        barrier();  // every thread has read the block's total before the next block overwrites it
    }
    if (i == 0u) bin_offsets[bins] = carry;
}
