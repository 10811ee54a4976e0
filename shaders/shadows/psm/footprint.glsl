// A particle's footprint in the PSM grid, for every compute voxelization (voxelize.comp,
// bin.comp, binned.comp), so all of them touch the same texels with the same values: from 2
// texels of radius up, the texels the geometry-shader path rasterizes (texel centres inside the
// disc of the light-facing quad, falloff at the centre's squared distance) in slice
// floor(z * D); below, a deposit that keeps the particle's integral (psm_footprint).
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

// The particle's own disc, as the raster splats draw it: texel centres inside it, its alpha.
// False for a particle that changes nothing there (alpha 0, radius 0, no texel centre inside
// the disc's box, or entirely off the grid). The 2D maps' compute sum (depth_map/binned.comp)
// stages this, so it stays the raster splat's.
bool psm_disc_footprint(ParticleRecord p, out PsmFootprint f, float min_radius_texels) {
    f.alpha = p.color_alpha.a;
    if (!(f.alpha > 0.0)) return false;  // its factor is exactly 1 (tau 0)
    vec3 uvw = (u_world_to_volume * vec4(p.position_radius.xyz, 1.0)).xyz;
    vec2 radius_uv = p.position_radius.w * u_inv_extent.xy;
    if (!(radius_uv.x > 0.0 && radius_uv.y > 0.0)) return false;
    float n = float(u_resolution);
    vec2 radius_texels = max(radius_uv * n, vec2(min_radius_texels));
    f.slice = clamp(int(floor(uvw.z * float(u_depth_slices))), 0, u_depth_slices - 1);
    f.centre_texels = uvw.xy * n;
    f.lo = max(ivec2(ceil(f.centre_texels - radius_texels - 0.5)), ivec2(0));
    f.hi = min(ivec2(floor(f.centre_texels + radius_texels - 0.5)), ivec2(u_resolution - 1));
    f.inv_radius_texels = 1.0 / radius_texels;
    return all(lessThanEqual(f.lo, f.hi));
}

// The falloff at texel t's centre, 0 outside the box [lo, hi]; a row of 4 of them.
float psm_lattice_term(ivec2 t, ivec2 hi, PsmFootprint f) {
    vec2 offset = (vec2(t) + 0.5 - f.centre_texels) * f.inv_radius_texels;
    return all(lessThanEqual(t, hi)) ? particle_falloff(dot(offset, offset)) : 0.0;
}

float psm_lattice_row(ivec2 lo, ivec2 hi, PsmFootprint f, int j) {
    return psm_lattice_term(lo + ivec2(0, j), hi, f) + psm_lattice_term(lo + ivec2(1, j), hi, f)
         + psm_lattice_term(lo + ivec2(2, j), hi, f) + psm_lattice_term(lo + ivec2(3, j), hi, f);
}

// What the PSM's compute voxelizations (voxelize.comp, bin.comp, binned.comp) deposit, issue 36:
// the texels the disc covers, except that a particle narrower than PSM_DEPOSIT_MIN_RADIUS texels
// deposits through a disc of that radius (every position has a texel centre within it: no
// particle vanishes), and one narrower than PSM_DEPOSIT_NORMALIZE_RADIUS has its alpha scaled so
// that its texels' opacities sum to its exact integral, alpha pi r_x r_y / 3 texels (the mean
// opacity over the texels it touches, as an area-weighted deposit keeps it). Cost: the scale is
// a sum over 4x4 texels per particle narrower than 2 texels, and a sub-texel particle makes up
// to 4 atomic adds where it made none. The talk's raster path keeps the plain disc (the reference).
bool psm_footprint(ParticleRecord p, out PsmFootprint f) {
    if (!psm_disc_footprint(p, f, PSM_DEPOSIT_MIN_RADIUS)) return false;
    vec2 radius_texels = p.position_radius.w * u_inv_extent.xy * float(u_resolution);
    if (max(radius_texels.x, radius_texels.y) >= PSM_DEPOSIT_NORMALIZE_RADIUS) return true;
    // The lattice sum over the whole box, the grid's edge ignored: a particle partly off the grid
    // loses what falls outside, as any deposit would.
    vec2 deposit_texels = 1.0 / f.inv_radius_texels;
    ivec2 lo = ivec2(ceil(f.centre_texels - deposit_texels - 0.5));
    ivec2 hi = ivec2(floor(f.centre_texels + deposit_texels - 0.5));
    // Unrolled, not a loop: llvmpipe ends a shader's loops after 65535 iterations in all (its
    // loop limiter), and binned.comp calls this once per staged particle inside its batch loop.
    // A disc narrower than 2 texels has at most 4 texel centres a side in its box.
#if PSM_DEPOSIT_BOX != 4
#error "the unrolled lattice sum below covers 4x4 texels (app/shadows/psm/constants.py)"
#endif
    float lattice = psm_lattice_row(lo, hi, f, 0) + psm_lattice_row(lo, hi, f, 1)
                  + psm_lattice_row(lo, hi, f, 2) + psm_lattice_row(lo, hi, f, 3);
    const float PI = 3.14159265358979;
    float exact = PI * radius_texels.x * radius_texels.y / 3.0;  // the integral of (1 - q)^2 over the disc
    f.alpha = min(f.alpha * exact / max(lattice, 1.0e-6), 1.0);
    return true;
}

// Fixed-point optical depth the particle adds to texel (x, y) of its slice (0 outside the disc).
uint psm_texel_units(vec2 centre_texels, vec2 inv_radius_texels, float alpha, ivec2 texel) {
    vec2 offset = (vec2(texel) + 0.5 - centre_texels) * inv_radius_texels;
    float q = dot(offset, offset);
    if (q >= 1.0) return 0u;
    return psm_accum_units(alpha * particle_falloff(q));
}
