// The AO estimator shared by every SSAO path: full-res baseline, interleaved layers, raster
// and compute, and the reference (app/ssao/reference.py). Defines: SSAO_INTERLEAVED (0: depth
// from the full-res texture; 1: from one layer of the deinterleaved depth), SSAO_LAYER_BUFFER
// (interleaved compute only; 0: the layers by texelFetch of the R32F array, 1: by loads from
// the storage buffer of ssao/layer_buffer.glsl, the same values), SSAO_LAYER_NORMALS
// (interleaved only; 1: the centre's normal from its own layer of the deinterleaved normals,
// so the layer loop reads nothing full-res; 0: from the full-res normal buffer, a stride-N
// fetch; the same values either way), SSAO_NORMALS_PACKED (with SSAO_LAYER_NORMALS; 1: the
// normal layers are 32-bit octahedral words, ssao/normal_pack.glsl).
//
// Formula: a normal-oriented hemisphere test (the per-sample term of HBAO+ / gl_ssao):
//   v = P_sample - P_centre (view space)
//   term = clamp(dot(n, v) / |v| - SSAO_NDOTV_BIAS, 0, 1) * clamp(1 - |v|^2 / R^2, 0, 1)
//   AO = clamp(1 - intensity * 2 * mean(term), 0, 1)
// Chosen over a horizon march because the talk's kernels are sparse point sets (8 to 32
// scattered samples over up to 512x512 px): each sample is tested on its own, so the estimator
// needs no per-direction stepping and any sample set (jittered, snapped, 256-sample reference)
// feeds it unchanged. Open flat ground gives dot(n, v) = 0, hence AO = 1; the bias hides
// depth-reconstruction noise. R is the kernel's radius in world units at the centre depth.
//
// Sky (depth 0) and the far plane: a centre there gets AO = 1; a sample there is an open
// direction (term 0, counted). Samples outside the image are unknown: skipped, not counted.

const float SSAO_NDOTV_BIAS = 0.1;
#ifndef SSAO_LAYER_NORMALS
#define SSAO_LAYER_NORMALS 0
#endif
#ifndef SSAO_NORMALS_PACKED
#define SSAO_NORMALS_PACKED 0
#endif

#include "gen/ssao/constants.glsl"
#include "gen/ssao/run_block.glsl"
#if SSAO_INTERLEAVED && SSAO_LAYER_NORMALS && SSAO_NORMALS_PACKED
#include "ssao/normal_pack.glsl"
layout(binding = SSAO_U_NORMAL_LAYERS) uniform usampler2DArray u_normal_layers;
vec3 ssao_world_normal(ivec3 grid, ivec2 full_px) { return ssao_unpack_normal(texelFetch(u_normal_layers, grid, 0).r); }
#elif SSAO_INTERLEAVED && SSAO_LAYER_NORMALS
layout(binding = SSAO_U_NORMAL_LAYERS) uniform sampler2DArray u_normal_layers;
vec3 ssao_world_normal(ivec3 grid, ivec2 full_px) { return texelFetch(u_normal_layers, grid, 0).xyz; }
#else
layout(binding = SSAO_U_NORMAL) uniform sampler2D u_normal;  // world-space normal, full res
vec3 ssao_world_normal(ivec3 grid, ivec2 full_px) { return texelFetch(u_normal, full_px, 0).xyz; }
#endif

// The offset table of app/ssao/kernel.py (offsets in grid texels; kernel_entries in
// app/ssao/interface.py), sample-major: sample i of cell c is entry i * u_kernel_cells + c;
// each offset also as float (exact), which saves two conversions per sample. A storage buffer rather than a texture: where a warp shares one cell
// (an interleaved layer) a sample's offset is one broadcast load, not a texture fetch ahead of
// the depth fetch; where cells vary per pixel (the baseline) a sample's cells are adjacent.
struct SsaoSample { ivec2 offset; vec2 offset_f; };
layout(std430, binding = SSAO_B_KERNEL) readonly buffer SsaoKernel { SsaoSample ssao_kernel[]; };

#if SSAO_INTERLEAVED && SSAO_LAYER_BUFFER
#define SSAO_LAYER_ACCESS readonly
#include "ssao/layer_buffer.glsl"
float ssao_grid_depth(ivec3 g) { return ssao_depth_layers[ssao_layer_index(g)]; }
#elif SSAO_INTERLEAVED
layout(binding = SSAO_U_DEPTH_LAYERS) uniform sampler2DArray u_depth_layers;
float ssao_grid_depth(ivec3 g) { return texelFetch(u_depth_layers, g, 0).r; }
#else
layout(binding = SSAO_U_DEPTH) uniform sampler2D u_depth;
float ssao_grid_depth(ivec3 g) { return texelFetch(u_depth, g.xy, 0).r; }
#endif

bool ssao_is_surface(float z) { return z > 0.0 && z < u_far; }  // false for NaN too

// What every sample of one centre pixel needs (ssao_ambient fills it in).
struct SsaoCentre {
    ivec3 grid;     // the centre texel in the grid depth is read from, and its layer
    uvec2 extent;   // grid texels g with 0 <= g < extent are inside the image
    int cell;       // the offset-table row
    float zc;
    vec2 base;      // ndc(centre) * inv_proj
    vec2 o_scale;   // 2 N inv_proj / size: view xy per grid texel of offset, at depth 1
    vec3 n;         // view-space normal
    float inv_r2;
};

// The term of sample i; count gains 1 when the sample is inside the image. Branch-free, so
// that the depth fetches of a group of samples can be in flight together (ssao_ambient).
float ssao_term(SsaoCentre c, int i, inout int count) {
    SsaoSample s = ssao_kernel[i * u_kernel_cells + c.cell];
    ivec2 g = c.grid.xy + s.offset;
    bool inside = all(lessThan(uvec2(g), c.extent));  // unsigned: tests both ends
    count += int(inside);
    float z = inside ? ssao_grid_depth(ivec3(g, c.grid.z)) : 0.0;  // outside: not a surface
    // The view position of full-res pixel f at depth z is (ndc(f) * inv_proj * z, -z). For
    // f = centre + N * o that is ((base + o * o_scale) * z, -z), so the vector from the centre
    // is v = (base * dz + o * o_scale * z, -dz), dz = z - zc: no per-sample division, and
    // exactly 0 for a sample on the centre texel (o = 0, dz = 0), whatever the compiler fuses.
    float dz = z - c.zc;
    vec3 v = vec3(c.base * dz + s.offset_f * c.o_scale * z, -dz);
    float vv = dot(v, v);
    float cosine = dot(c.n, v) * inversesqrt(max(vv, 1e-20));
    float term = clamp(cosine - SSAO_NDOTV_BIAS, 0.0, 1.0) * clamp(1.0 - vv * c.inv_r2, 0.0, 1.0);
    return ssao_is_surface(z) ? term : 0.0;
}

// grid: the centre texel in the grid depth is read from, and its layer (0 when N = 1);
// origin: the layer's full-res offset (a, b) (0 when N = 1), so the centre's full-res pixel is
// N * grid.xy + origin; cell: the offset-table row (the jitter of this pixel).
float ssao_ambient(ivec3 grid, ivec2 origin, int cell) {
    ivec2 full_px = grid.xy * u_grid + origin;
    if (any(greaterThanEqual(full_px, u_size)) || u_radius_px <= 0.0) return 1.0;
    float zc = ssao_grid_depth(grid);
    if (!ssao_is_surface(zc)) return 1.0;
    vec3 nw = ssao_world_normal(grid, full_px);
    if (!(dot(nw, nw) > 1e-12)) return 1.0;
    SsaoCentre c;
    c.grid = grid;
    c.extent = uvec2((u_size - 1 - origin) / u_grid + 1);  // N * g + origin < size
    c.cell = cell;
    c.zc = zc;
    c.base = ((vec2(full_px) + 0.5) / vec2(u_size) * 2.0 - 1.0) * u_inv_proj;
    c.o_scale = float(2 * u_grid) * u_inv_proj / vec2(u_size);
    c.n = normalize(mat3(u_view) * nw);
    float r_world = u_radius_px * 2.0 * zc * u_inv_proj.y / float(u_size.y);
    c.inv_r2 = 1.0 / max(r_world * r_world, 1e-30);
    float sum = 0.0;
    int count = 0;
    int i = 0;
    for (; i + 4 <= u_samples; i += 4) {  // four samples' fetches in flight, summed in order
        float t0 = ssao_term(c, i, count), t1 = ssao_term(c, i + 1, count);
        float t2 = ssao_term(c, i + 2, count), t3 = ssao_term(c, i + 3, count);
        sum += t0;
        sum += t1;
        sum += t2;
        sum += t3;
    }
    for (; i < u_samples; ++i) sum += ssao_term(c, i, count);
    if (count == 0) return 1.0;
    return clamp(1.0 - u_intensity * 2.0 * sum / float(count), 0.0, 1.0);
}
