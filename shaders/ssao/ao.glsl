// The AO estimator shared by every SSAO path: full-res baseline, interleaved layers, raster
// and compute, and the reference (app/reference/ao.py). Defines: SSAO_INTERLEAVED (0: depth
// from the full-res texture; 1: from one layer of the deinterleaved array).
//
// Formula: a normal-oriented hemisphere test (the per-sample term of HBAO+ / gl_ssao):
//   v = P_sample - P_centre (view space)
//   term = clamp(dot(n, v) / |v| - NDOTV_BIAS, 0, 1) * clamp(1 - |v|^2 / R^2, 0, 1)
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

uniform ivec2 u_size;          // full-res W, H
uniform int u_grid;            // N: 1 full-res, 2 or 4 interleaved
uniform isampler2D u_offsets;  // RG32I, samples x cells: offsets in grid texels (app/ssao_kernel.py)
uniform int u_samples;
uniform float u_radius_px;
uniform vec2 u_inv_proj;       // (1 / P[0][0], 1 / P[1][1])
uniform mat4 u_view;
uniform float u_far;
uniform float u_intensity;
uniform sampler2D u_normal;    // world-space normal, full res

#if SSAO_INTERLEAVED
uniform sampler2DArray u_depth_layers;
uniform int u_layer;           // k = a + N*b holds full-res pixels (N*i + a, N*j + b)
float ssao_grid_depth(ivec2 g) { return texelFetch(u_depth_layers, ivec3(g, u_layer), 0).r; }
#else
uniform sampler2D u_depth;
float ssao_grid_depth(ivec2 g) { return texelFetch(u_depth, g, 0).r; }
#endif

bool ssao_is_surface(float z) { return z > 0.0 && z < u_far; }  // false for NaN too

vec3 ssao_view_position(ivec2 full_px, float z) {
    vec2 ndc = (vec2(full_px) + 0.5) / vec2(u_size) * 2.0 - 1.0;
    return vec3(ndc * u_inv_proj * z, -z);
}

// full_px: the centre in full-res pixels; grid_px: the same pixel in the grid depth is read
// from (== full_px when N = 1); cell: the offset-table row (the jitter of this pixel).
float ssao_ambient(ivec2 full_px, ivec2 grid_px, int cell) {
    if (any(greaterThanEqual(full_px, u_size)) || u_radius_px <= 0.0) return 1.0;
    float zc = ssao_grid_depth(grid_px);
    if (!ssao_is_surface(zc)) return 1.0;
    vec3 nw = texelFetch(u_normal, full_px, 0).xyz;
    if (!(dot(nw, nw) > 1e-12)) return 1.0;
    vec3 n = normalize(mat3(u_view) * nw);
    vec3 c = ssao_view_position(full_px, zc);
    float r_world = u_radius_px * 2.0 * zc * u_inv_proj.y / float(u_size.y);
    float inv_r2 = 1.0 / max(r_world * r_world, 1e-30);
    float sum = 0.0;
    int count = 0;
    for (int i = 0; i < u_samples; ++i) {
        ivec2 o = texelFetch(u_offsets, ivec2(i, cell), 0).xy;
        ivec2 f = full_px + o * u_grid;
        if (any(lessThan(f, ivec2(0))) || any(greaterThanEqual(f, u_size))) continue;
        ++count;
        float z = ssao_grid_depth(grid_px + o);
        if (!ssao_is_surface(z)) continue;
        vec3 v = ssao_view_position(f, z) - c;
        float vv = dot(v, v);
        float cosine = dot(n, v) * inversesqrt(max(vv, 1e-20));
        sum += clamp(cosine - SSAO_NDOTV_BIAS, 0.0, 1.0) * clamp(1.0 - vv * inv_r2, 0.0, 1.0);
    }
    if (count == 0) return 1.0;
    return clamp(1.0 - u_intensity * 2.0 * sum / float(count), 0.0, 1.0);
}
