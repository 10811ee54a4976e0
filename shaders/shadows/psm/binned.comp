// psm.voxelize=binned, STEPS 2 and 3 fused (app/shadows/psm/binned.py): one work group per
// PSM_BIN_TILE^2-ray tile, one thread per light ray. Walking the slice chunks front to back,
// the group stages the footprints of the chunk's particles (its tile's bin, then the chunk's
// shared list of particles too large to bin one tile at a time, bin.comp) in shared memory;
// each thread adds their fixed-point optical depth (shadows/psm/splat.glsl, the compute path's
// units and saturation) to its own column of the chunk, with no atomics at all (integer sums:
// the order of a bin's entries does not matter), then walks the column, writing each PSM
// texel once. There is no full-size accumulator and no clear: a chunk without particles
// writes the ray's running value without reading anything, so an empty tile writes "no
// shadow" (the coverage optimization falls out of the bins).
#include "gen/shadows/psm/constants.glsl"
#include "gen/shadows/psm/params.glsl"
#include "gen/shadows/psm/bins.glsl"
#include "shadows/psm/bin_list.glsl"
#include "shadows/psm/encoding.glsl"

layout(local_size_x = PSM_BIN_TILE, local_size_y = PSM_BIN_TILE, local_size_z = 1) in;

layout(PSM_IMAGE_FORMAT, binding = PSM_IMAGE_PSM) uniform restrict writeonly image2DArray u_psm_image;
layout(std430, binding = PSM_PARTICLES_BUFFER) readonly buffer Particles { ParticleRecord particles[]; };
#if PSM_KEEP_LOCAL
layout(PSM_IMAGE_FORMAT, binding = PSM_IMAGE_LOCAL) uniform writeonly image2DArray u_local;
#endif
#if PSM_COVERAGE
// The mask bin.comp marked this frame -> the R8 debug copy; the other of the pair, which the
// next frame's binning marks, zeroed here (as shadows/psm/propagate.comp does for the compute path).
layout(r8, binding = PSM_IMAGE_COVERAGE_OUT) uniform writeonly image2D u_coverage_out;
layout(r32ui, binding = PSM_IMAGE_MASK) uniform readonly uimage2D u_mask;
layout(r32ui, binding = PSM_IMAGE_MASK_NEXT) uniform writeonly uimage2D u_mask_next;
#endif

const int RAYS = PSM_BIN_TILE * PSM_BIN_TILE;
shared uint s_units[PSM_BIN_CHUNK * RAYS];  // [slice in chunk][ray]: each thread owns a column
shared vec4 s_disc[PSM_BIN_STAGE];          // centre (texels), 1 / radius (texels)
shared float s_alpha[PSM_BIN_STAGE];
shared int s_slice[PSM_BIN_STAGE];          // slice within the chunk

void stage(uint slot, uint index, int first_slice) {
    PsmFootprint f;
    // bin.comp binned it with the same test, so this is true and the slice is in the chunk;
    // should the two programs disagree (bin_staged_disc), the particle adds nothing, or lands on
    // the chunk's edge slice, and s_units is never indexed out of range.
    bin_staged_disc(psm_footprint(particles[index], f), f, s_disc[slot], s_alpha[slot]);
    s_slice[slot] = clamp(f.slice - first_slice, 0, PSM_BIN_CHUNK - 1);
}

void write_layer(ivec2 ray, int layer, vec4 v, vec4 local) {
    imageStore(u_psm_image, ivec3(ray, layer), v);
#if PSM_KEEP_LOCAL
    imageStore(u_local, ivec3(ray, layer), local);
#endif
}

void main() {
    ivec2 ray = ivec2(gl_GlobalInvocationID.xy);
    bool inside = all(lessThan(ray, ivec2(u_resolution)));
    uint me = gl_LocalInvocationIndex;
    int tile = int(gl_WorkGroupID.y) * u_bin_tiles + int(gl_WorkGroupID.x);
#if PSM_COVERAGE
    ivec2 cover = ray / u_tile_texels;
    if (inside && all(equal(ray - cover * u_tile_texels, ivec2(0)))) {
        imageStore(u_coverage_out, cover, vec4(imageLoad(u_mask, cover).r != 0u ? 1.0 : 0.0));
        imageStore(u_mask_next, cover, uvec4(0u));
    }
#endif
    float tau = 0.0;
    for (int chunk = 0; chunk < u_bin_chunks; ++chunk) {
        int first_slice = chunk * PSM_BIN_CHUNK;
        int slices = min(PSM_BIN_CHUNK, u_depth_slices - first_slice);
        BinList list = bin_list(tile, chunk);
        uint count = list.count;  // the same for the whole group: uniform branches below
        if (count == 0u) {
            // No particle in this chunk of the tile: the ray's value carries through it.
            if (inside)
                for (int layer = first_slice / 4; layer < (first_slice + slices) / 4; ++layer)
                    write_layer(ray, layer, vec4(psm_encode_tau(tau)), vec4(PSM_EMPTY));
            continue;
        }
        for (int s = 0; s < slices; ++s) s_units[s * RAYS + int(me)] = 0u;
        for (uint base = 0u; base < count; base += uint(PSM_BIN_STAGE)) {
            barrier();  // the previous batch is used up
            if (base + me < count) stage(me, bin_entry(list, base + me), first_slice);
            barrier();
            // Rays past the grid skip the sums, but not the loop: every invocation reaches
            // every barrier() (a `continue` here would leave the loop's barriers in
            // thread-dependent control flow, undefined in GLSL).
            uint batch = inside ? min(uint(PSM_BIN_STAGE), count - base) : 0u;
            for (uint k = 0u; k < batch; ++k) {
                vec4 disc = s_disc[k];
                uint units = psm_texel_units(disc.xy, disc.zw, s_alpha[k], ray);
                if (units == 0u) continue;
                uint at = uint(s_slice[k] * RAYS) + me;
                // Saturates where the compute path's atomics clamp (shadows/psm/splat.glsl).
                s_units[at] = min(s_units[at] + units, PSM_ACCUM_SAT);
            }
        }
        for (int layer = 0; inside && layer < slices / 4; ++layer) {
            vec4 v, local;
            for (int c = 0; c < 4; ++c) {
                float t = psm_accum_tau(s_units[(4 * layer + c) * RAYS + int(me)]);
                tau = min(tau + t, PSM_TAU_MAX_RAY);
                v[c] = psm_encode_tau(tau);
                local[c] = psm_encode_tau(t);
            }
            write_layer(ray, first_slice / 4 + layer, v, local);
        }
    }
}
