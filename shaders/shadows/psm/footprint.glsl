// A particle's footprint in the PSM grid, for every compute voxelization (voxelize.comp,
// bin.comp, binned.comp), so all of them touch the same texels with the same values: the
// texels the geometry-shader path rasterizes (texel centres inside the disc of the
// light-facing quad, falloff at the centre's squared distance) in slice floor(z * D).
// Needs gen/shadows/psm/params.glsl (the grid) before it; the volume is the GPU fit's PsmVolume.
#include "gen/shadows/psm/volume.glsl"
#include "common/particle.glsl"
#include "shadows/psm/splat.glsl"

struct ParticleRecord {
    vec4 position_radius;
    vec4 color_alpha;
};

struct PsmFootprint {
    vec2 centre_texels;      // the disc's centre, in texels
    vec2 inv_radius_texels;  // 1 / its radius in texels, per axis
    float alpha;
    int slice;
    ivec2 lo, hi;            // texels whose centre lies in [c - r, c + r], clamped to the grid
};

// False for a particle that changes nothing (alpha 0, radius 0, or entirely off the grid).
bool psm_footprint(ParticleRecord p, out PsmFootprint f) {
    f.alpha = p.color_alpha.a;
    if (!(f.alpha > 0.0)) return false;  // its factor is exactly 1 (tau 0)
    vec3 uvw = (u_world_to_volume * vec4(p.position_radius.xyz, 1.0)).xyz;
    vec2 radius_uv = p.position_radius.w * u_inv_extent.xy;
    if (!(radius_uv.x > 0.0 && radius_uv.y > 0.0)) return false;
    float n = float(u_resolution);
    f.slice = clamp(int(floor(uvw.z * float(u_depth_slices))), 0, u_depth_slices - 1);
    f.lo = max(ivec2(ceil((uvw.xy - radius_uv) * n - 0.5)), ivec2(0));
    f.hi = min(ivec2(floor((uvw.xy + radius_uv) * n - 0.5)), ivec2(u_resolution - 1));
    f.centre_texels = uvw.xy * n;
    f.inv_radius_texels = 1.0 / (radius_uv * n);
    return all(lessThanEqual(f.lo, f.hi));
}

// Fixed-point optical depth the particle adds to texel (x, y) of its slice (0 outside the disc).
uint psm_texel_units(vec2 centre_texels, vec2 inv_radius_texels, float alpha, ivec2 texel) {
    vec2 offset = (vec2(texel) + 0.5 - centre_texels) * inv_radius_texels;
    float q = dot(offset, offset);
    if (q >= 1.0) return 0u;
    return psm_accum_units(alpha * particle_falloff(q));
}
