// psm.voxelize=binned, step 2 of the binning: one work group turns the bins' counts into
// their first entries (an exclusive prefix sum, with the total at [bins]), gives the scatter
// its cursors (the same numbers), and zeroes the counts for the next frame (no clear step).
// Each thread sums PSM_BIN_SCAN_RUN consecutive bins on its own first, so a block of
// PSM_BIN_SCAN_GROUP x PSM_BIN_SCAN_RUN bins (all of 256^3's 4,100 in one) costs one
// log2(PSM_BIN_SCAN_GROUP)-step scan of the threads' sums.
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
    for (uint block = 0u; block < bins; block += uint(PSM_BIN_SCAN_GROUP * PSM_BIN_SCAN_RUN)) {
        uint first = block + i * uint(PSM_BIN_SCAN_RUN);
        uint counts[PSM_BIN_SCAN_RUN];
        uint run_sum = 0u;
        for (int k = 0; k < PSM_BIN_SCAN_RUN; ++k) {
            uint bin = first + uint(k);
            counts[k] = bin < bins ? bin_counts[bin] : 0u;
            run_sum += counts[k];
        }
        s_sum[i] = run_sum;
        barrier();
        // Hillis-Steele inclusive scan of the threads' sums.
        for (uint step = 1u; step < uint(PSM_BIN_SCAN_GROUP); step <<= 1) {
            uint add = i >= step ? s_sum[i - step] : 0u;
            barrier();
            s_sum[i] += add;
            barrier();
        }
        uint offset = carry + s_sum[i] - run_sum;
        for (int k = 0; k < PSM_BIN_SCAN_RUN; ++k) {
            uint bin = first + uint(k);
            if (bin < bins) {
                bin_offsets[bin] = offset;
                bin_cursor[bin] = offset;
                bin_counts[bin] = 0u;
            }
            offset += counts[k];
        }
        carry += s_sum[PSM_BIN_SCAN_GROUP - 1];
        barrier();  // every thread has read the block's total before the next block overwrites it
    }
    if (i == 0u) bin_offsets[bins] = carry;
}
