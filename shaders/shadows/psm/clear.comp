// STEP 1 as a compute shader (psm.clear=compute): every slice layer, and only the mask's
// corner (psm.coverage_tiles^2 texels) of the coverage layer. On the H100 a raster clear of the RGBA8 array took longer than the
// whole voxelization (engineering notes), so the clear is a parameter to measure.
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "shadows/psm/encoding.glsl"

layout(local_size_x = PSM_RAY_GROUP, local_size_y = PSM_RAY_GROUP, local_size_z = 1) in;
layout(PSM_IMAGE_FORMAT, binding = PSM_IMAGE_PSM) uniform writeonly image2DArray u_psm_image;

void main() {
    ivec3 p = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(p, imageSize(u_psm_image)))) return;
#if PSM_COVERAGE
    if (p.z == u_mask_layer && any(greaterThanEqual(p.xy, ivec2(u_mask_tiles)))) return;
#endif
    imageStore(u_psm_image, p, vec4(PSM_EMPTY));
}
