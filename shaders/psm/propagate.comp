// STEP 3: one thread per light ray, in place. Slice s (layer s / 4, channel s % 4) holds the
// local value of the particles voxelized into it; afterwards it holds the product (or sum)
// over slices 0..s, i.e. the transmittance up to the FAR side of slice s (the convention of
// psm/sample.glsl). The running value stays in float32; only the stored voxels are 8-bit.
#include "psm/encoding.glsl"

layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;
layout(PSM_IMAGE_FORMAT, binding = 0) uniform image2DArray u_psm_image;
#if PSM_COVERAGE
// 8x8 debug copy of the mask (1 = some particle in the tile), written by one thread per tile.
layout(r8, binding = 1) uniform writeonly image2D u_coverage_out;
#endif

uniform int u_layers;      // D / 4
uniform int u_mask_layer;  // reserved coverage layer
uniform int u_tile_texels; // PSM texels per coverage tile side (resolution / 8)

void main() {
    ivec2 ray = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(ray, imageSize(u_psm_image).xy))) return;
#if PSM_COVERAGE
    ivec2 tile = ray / u_tile_texels;
    bool covered = psm_tile_covered(imageLoad(u_psm_image, ivec3(tile, u_mask_layer)).r);
    if (all(equal(ray - tile * u_tile_texels, ivec2(0))))
        imageStore(u_coverage_out, tile, vec4(covered ? 1.0 : 0.0));
    // Empty ray: still all PSM_EMPTY from the clear, which reads as transmittance 1.
    if (!covered) return;
#endif
    float along_ray = PSM_EMPTY;
    for (int layer = 0; layer < u_layers; ++layer) {
        ivec3 at = ivec3(ray, layer);
        vec4 v = imageLoad(u_psm_image, at);
        for (int c = 0; c < 4; ++c) {
            along_ray = psm_accumulate(along_ray, v[c]);
            v[c] = along_ray;
        }
        imageStore(u_psm_image, at, v);
    }
}
