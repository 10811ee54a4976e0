"""Numbers and parameter blocks the PSM's Python and GLSL share, written once here and reaching
the shaders as generated includes (app/gpu/interface.py):

  gen/shadows/psm/constants.glsl  fixed point of the accumulator, work-group sizes, image and
                                  storage binding points (shaders/shadows/psm/*.comp)
  gen/shadows/psm/encoding_values.glsl  what a voxel of empty space holds, and the optical-depth
                                  caps, per psm.format (shaders/shadows/psm/encoding.glsl)
  gen/shadows/psm/params.glsl     PsmParams, the per-frame grid parameters of clear, voxelize
                                  (compute) and propagate (uniform-block binding 5)
  gen/shadows/psm/sample_params.glsl  PsmSample, what consumers sample with (binding 6)
  gen/shadows/psm/bins.glsl       PsmBins, the bin grid of psm.voxelize=binned (binding 15)
  gen/shadows/psm/volume.glsl     PsmVolume, the light-space volume (binding 9): written on the
                                  GPU by the fit (app/particles/fit.py), read by the
                                  voxelizations and the sampling
"""
from __future__ import annotations

from app.gpu.interface import GlslConstants, UniformBlock

ACCUM_SCALE = 65536.0      # shadows/psm/splat.glsl: fixed-point units per unit of optical depth
ACCUM_TAU_MAX_LOCAL = 8.0  # one particle's largest tau
ACCUM_SAT_BITS = 31
ACCUM_SAT = 1 << ACCUM_SAT_BITS  # where a voxel is clamped
RAY_GROUP = 8      # propagate.comp's (and clear.comp's) work group: RAY_GROUP^2 light rays
OCCUPANCY_TILE = RAY_GROUP  # rays per occupancy tile side: one tile per propagation work group
SPLAT_ROW = 32     # voxelize.comp: threads along a texel row (one warp, contiguous memory)
SPLAT_ROWS = 2     # rows a voxelize.comp work group walks at once
# What voxelize.comp counts under PSM_COUNT_SPLATS, in its counts buffer's order: the accumulator's
# atomic adds (one per texel a particle's disc covers with a nonzero value), the occupancy bits'
# atomic ORs (psm.coverage), the particles with a footprint on the grid.
SPLAT_COUNTS = ("accumulator_adds", "occupancy_ors", "particles")
# psm.voxelize=binned (shaders/shadows/psm/binned.comp): one work group per BIN_TILE^2-ray tile,
# one thread per ray, accumulating BIN_CHUNK slices at a time in shared memory.
BIN_TILE = 8       # rays per tile side: 64 threads, one tile of the bin grid
BIN_CHUNK = 64     # slices a tile accumulates before propagating them (the bins' slice range)
BIN_STAGE = BIN_TILE * BIN_TILE  # particle footprints staged in shared memory at a time (one per thread)
BIN_SCAN_GROUP = 256  # bin_scan.comp: one work group scans every bin,
BIN_SCAN_RUN = 16     # each thread a run of this many consecutive bins (4,096 bins a block)
BIN_SPLIT_MIN = 4  # a particle over more tiles than u_bin_split goes to its chunk's shared list;
                   # the split never drops below this (small particles straddle up to 4 tiles)
# Shared memory of binned.comp: the chunk's units (uint per slice and ray) and the staged
# footprints (vec4 centre/inverse radius, float alpha, int slice).
BIN_SHARED_BYTES = BIN_CHUNK * BIN_TILE * BIN_TILE * 4 + BIN_STAGE * (16 + 4 + 4)
# The compute voxelizations' deposit (shaders/shadows/psm/footprint.glsl, issue 36): a particle
# narrower than DEPOSIT_MIN_RADIUS texels deposits through a disc of that radius (which always
# holds a texel centre), and one narrower than DEPOSIT_NORMALIZE_RADIUS texels is scaled so that
# its texels' opacities sum to its exact integral (alpha pi r_x r_y / 3, in texels). Wider
# particles are point-sampled at texel centres as before: their lattice sum is within 1.5% of
# the integral from 2 texels on (0.5% at 2.5, 0.2% at 4; 7% at 1, and none at all for most
# positions below 0.7: the particles the talk's raster path loses).
DEPOSIT_MIN_RADIUS = 1.0
DEPOSIT_NORMALIZE_RADIUS = 2.0
DEPOSIT_BOX = 4  # texel centres a side of a disc narrower than DEPOSIT_NORMALIZE_RADIUS (footprint.glsl unrolls them)
assert DEPOSIT_BOX == 2 * DEPOSIT_NORMALIZE_RADIUS
GL_GUARANTEED_SHARED_BYTES = 32768  # GL 4.3's minimum GL_MAX_COMPUTE_SHARED_MEMORY_SIZE
assert BIN_SHARED_BYTES <= GL_GUARANTEED_SHARED_BYTES
assert BIN_CHUNK % 4 == 0  # a chunk is whole slice layers

# What a PSM voxel holds where nothing absorbs, per psm.format: transmittance 1 (rgba8, the
# talk's), optical depth 0 (optical_depth). A covered coverage-mask tile moves a whole unit away.
EMPTY = {"rgba8": 1.0, "optical_depth": 0.0}
TAU_MAX_LOCAL = 16.0  # optical_depth: one particle's tau cap (T = 1e-7; -ln 0 is undefined in GLSL)
TAU_MAX = 1.0e4       # optical_depth: a ray's cap, far below half-float's 65504 (no inf survives)
TAU_MAX_RAY = 1.0e4   # the compute voxelization's running ray sum (T = 0 in float32 long before)

ENCODING = GlslConstants("shadows/psm/encoding_values.glsl", {
    "PSM_EMPTY_TRANSMITTANCE": EMPTY["rgba8"],
    "PSM_EMPTY_OPTICAL_DEPTH": EMPTY["optical_depth"],
    "PSM_TAU_MAX_LOCAL": TAU_MAX_LOCAL,
    "PSM_TAU_MAX": TAU_MAX,
    "PSM_TAU_MAX_RAY": TAU_MAX_RAY,
}, doc="app/shadows/psm/constants.py")

CONSTANTS = GlslConstants("shadows/psm/constants.glsl", {
    "PSM_ACCUM_SCALE": ACCUM_SCALE,
    "PSM_ACCUM_TAU_MAX_LOCAL": ACCUM_TAU_MAX_LOCAL,
    "PSM_ACCUM_SAT_BITS": ACCUM_SAT_BITS,
    "PSM_RAY_GROUP": RAY_GROUP,
    "PSM_OCCUPANCY_TILE": OCCUPANCY_TILE,
    "PSM_SPLAT_ROW": SPLAT_ROW,
    "PSM_SPLAT_ROWS": SPLAT_ROWS,
    "PSM_DEPOSIT_MIN_RADIUS": DEPOSIT_MIN_RADIUS,
    "PSM_DEPOSIT_NORMALIZE_RADIUS": DEPOSIT_NORMALIZE_RADIUS,
    "PSM_DEPOSIT_BOX": DEPOSIT_BOX,
    # image units; one table for every PSM compute shader, so a texture stays bound at its unit
    # from the voxelization to the propagation
    "PSM_IMAGE_PSM": 0,             # the PSM array (clear, propagate)
    "PSM_IMAGE_COVERAGE_OUT": 1,    # the R8 coverage mask debug copy (propagate)
    "PSM_IMAGE_ACCUM": 2,           # the r32ui accumulator (voxelize, propagate)
    "PSM_IMAGE_MASK": 3,            # this frame's r32ui coverage mask (voxelize, propagate)
    "PSM_IMAGE_LOCAL": 4,           # the local-values copy, psm.keep_local (propagate)
    "PSM_IMAGE_MASK_NEXT": 5,       # the next frame's mask, zeroed (propagate)
    "PSM_IMAGE_OCCUPANCY": 6,       # this frame's occupancy bits (voxelize, propagate)
    "PSM_IMAGE_OCCUPANCY_NEXT": 7,  # the next frame's, zeroed (propagate)
    "PSM_BIN_TILE": BIN_TILE,
    "PSM_BIN_CHUNK": BIN_CHUNK,
    "PSM_BIN_STAGE": BIN_STAGE,
    "PSM_BIN_SCAN_GROUP": BIN_SCAN_GROUP,
    "PSM_BIN_SCAN_RUN": BIN_SCAN_RUN,
    "PSM_PARTICLES_BUFFER": 0,      # storage buffer: the particle records (voxelize, bin)
    "PSM_BIN_COUNTS_BUFFER": 1,     # particles per bin (bin: count; bin_scan zeroes it)
    "PSM_BIN_OFFSETS_BUFFER": 2,    # exclusive prefix sum of the counts, bins + 1 (bin_scan -> binned)
    "PSM_BIN_CURSOR_BUFFER": 3,     # each bin's next free entry (bin_scan -> bin: scatter)
    "PSM_BIN_ENTRIES_BUFFER": 4,    # particle indices, bin after bin (bin: scatter -> binned)
    "PSM_SPLAT_COUNTS_BUFFER": 5,   # voxelize.comp with PSM_COUNT_SPLATS: what it counts (app/shadows/psm/compute.py)
    "PSM_SPLAT_COUNTS": len(SPLAT_COUNTS),
}, doc="app/shadows/psm/constants.py")

PARAMS = UniformBlock("shadows/psm/params.glsl", "PsmParams", binding=5, fields=(
    ("u_resolution", "int"),        # n
    ("u_depth_slices", "int"),      # D
    ("u_layers", "int"),            # D / 4 slice layers
    ("u_mask_layer", "int"),        # the reserved coverage layer of the raster voxelization (= D / 4)
    ("u_mask_tiles", "int"),        # coverage-mask texels per side (psm.coverage_tiles)
    ("u_tile_texels", "int"),       # PSM texels per coverage tile side (n / psm.coverage_tiles)
))

SAMPLE = UniformBlock("shadows/psm/sample_params.glsl", "PsmSample", binding=6, fields=(
    ("u_psm_depth", "int"),           # slices D
    ("u_psm_optical_depth", "int"),   # 1: values are tau = -ln T (psm.format=optical_depth)
))

BINS = UniformBlock("shadows/psm/bins.glsl", "PsmBins", binding=15, fields=(
    ("u_bin_tiles", "int"),     # bin tiles per side: ceil(n / PSM_BIN_TILE)
    ("u_bin_chunks", "int"),    # slice chunks: ceil(D / PSM_BIN_CHUNK)
    ("u_bin_split", "int"),     # most tiles a particle is binned into one by one (else: its chunk's shared list)
    ("u_bin_capacity", "int"),  # entries the entries buffer holds
    ("u_bin_count", "int"),     # particles this frame
))

# The volume fit's result, as the GPU fit writes it (shaders/particles/fit.comp) for every
# technique. lo and extent are there for the lazy CPU readback.
VOLUME = UniformBlock("shadows/psm/volume.glsl", "PsmVolume", binding=9, fields=(
    ("u_world_to_volume", "mat4"),  # app/shadows/psm/volume.py: world -> uvw in [0, 1]^3
    ("u_inv_extent", "vec3"),       # 1 / volume extent (world units) along right, up, forward
    ("u_volume_lo", "vec3"),        # the volume's light-space minimum corner (right, up, forward)
    ("u_volume_extent", "vec3"),    # its extent (world units) along right, up, forward
))
