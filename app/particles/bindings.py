"""Numbers the particle package's Python and GLSL share (bounds, volume fit, sort), written once
here and reaching the shaders as gen/particles/bounds_sort.glsl (app/gpu/interface.py).

Storage-buffer binding points are one table for every shader of the package, so a buffer stays
at its point from the pass that writes it to the one that reads it (the particle records at 0,
as the PSM's voxelization has them: app/shadows/psm/constants.py PSM_PARTICLES_BUFFER).
The vertex-pulled particle draw (particles.expand = vertex, app/passes/particles.py) reads the
records there too, and the sort's indices at PARTICLES_DRAW_ORDER, a point of its own past every
storage point of the package and of the tiled blend (app/passes/particles_tiled.py, 9 to 11): it
depends on no other pass leaving a buffer bound, and its binding disturbs none. Nothing else is
read from a storage buffer during the draw (the particle shading reads textures and uniform blocks).
"""
from __future__ import annotations

from app.errors import GpuError
from app.gpu.interface import GlslConstants

BOUNDS_GROUP = 256    # bounds.comp: threads per work group (one shared-memory tree)
BOUNDS_GROUPS = 1024  # at most this many groups; each thread walks the records with a grid stride
SORT_KEY_BITS = 16    # a view depth quantized over the frame's depth range (app/particles/sort.py)
SORT_DIGIT_BITS = 8   # radix of one LSD pass: 16-bit keys in 2 passes, a tile's counts in shared memory
SORT_DIGITS = 1 << SORT_DIGIT_BITS
SORT_PASSES = SORT_KEY_BITS // SORT_DIGIT_BITS
# The histogram and scatter passes (sort_digits.comp): a work group of SORT_GROUP threads owns a
# tile of SORT_TILE_KEYS consecutive keys, SORT_ROUNDS rounds of one coalesced key per thread;
# thread d also owns digit d's shared counters. The scatter ranks a key among the SORT_RANK_GROUP
# threads of its round's slice (logical groups in shared memory, not hardware warps). First
# guesses, to tune on the H100 with `psmlab bench --suite particles`.
SORT_GROUP = 256
SORT_ROUNDS = 8
SORT_TILE_KEYS = SORT_GROUP * SORT_ROUNDS
SORT_RANK_GROUP = 32
assert SORT_GROUP == SORT_DIGITS and SORT_GROUP % SORT_RANK_GROUP == 0
SORT_SCAN_GROUP = 256  # threads of sort_tiles.comp's and sort_scan.comp's work groups
SORT_SCAN_TILE = 1024  # histogram entries per sort_tiles.comp work group (4 per thread)
assert SORT_SCAN_TILE % SORT_SCAN_GROUP == 0
KEY_GROUP = 256       # sort_keys.comp: threads per work group

# Words of the bounds buffer (ordered-uint floats, app/particles/bounds.py): the minima of
# (centre . right - r, centre . up - r, centre . forward, centre . view_axis), their maxima,
# then the largest |coordinate| + r of a particle (the fit's float32 rounding slack).
BOUNDS_MIN = 0
BOUNDS_MAX = 4
BOUNDS_ABS = 8
BOUNDS_WORDS = 12

CONSTANTS = GlslConstants("particles/bounds_sort.glsl", {
    "BOUNDS_GROUP": BOUNDS_GROUP,
    "BOUNDS_MIN": BOUNDS_MIN,
    "BOUNDS_MAX": BOUNDS_MAX,
    "BOUNDS_ABS": BOUNDS_ABS,
    "SORT_KEY_BITS": SORT_KEY_BITS,
    "SORT_DIGIT_BITS": SORT_DIGIT_BITS,
    "SORT_DIGITS": SORT_DIGITS,
    "SORT_GROUP": SORT_GROUP,
    "SORT_ROUNDS": SORT_ROUNDS,
    "SORT_TILE_KEYS": SORT_TILE_KEYS,
    "SORT_RANK_GROUP": SORT_RANK_GROUP,
    "SORT_SCAN_GROUP": SORT_SCAN_GROUP,
    "SORT_SCAN_TILE": SORT_SCAN_TILE,
    "KEY_GROUP": KEY_GROUP,
    # storage-buffer binding points
    "PARTICLES_RECORDS": 0,  # vec4(position, radius), vec4(color, alpha) per particle (app/frame.py)
    "PARTICLES_BOUNDS": 1,   # the bounds words above
    "PARTICLES_VOLUME": 2,   # the PsmVolume block's bytes the fit writes (app/particles/fit.py)
    # keys and indices ping-pong between two pairs, each bound once per sort (app/particles/sort.py):
    # pair A holds what sort_keys.comp writes, even passes read it, the last pass lands there
    "SORT_KEYS_A": 3,
    "SORT_INDEX_A": 4,
    "SORT_KEYS_B": 5,        # pair B: odd passes read it
    "SORT_INDEX_B": 6,
    "SORT_HISTOGRAM": 7,     # digit-major counts per tile of keys, then their exclusive prefix sums
    "SORT_TILE_SUMS": 8,     # the histogram's sums per SORT_SCAN_TILE entries, then their prefix sums
    # the vertex-pulled draw's uint32 particle indices back to front (GpuSort.index), bound by the draw
    "PARTICLES_DRAW_ORDER": 12,
}, doc="app/particles/bindings.py")

MIB = 1 << 20
RECORD_BYTES = 32  # vec4(position, radius), vec4(color, alpha)


def max_storage_block_bytes(ctx) -> int:
    """GL_MAX_SHADER_STORAGE_BLOCK_SIZE: the most bytes one storage-buffer binding shows a
    shader (llvmpipe: 128 MiB); 0 where the driver does not say."""
    return int(ctx.info.get("GL_MAX_SHADER_STORAGE_BLOCK_SIZE", 0))


def check_storage_block(ctx, nbytes: int, count: int, what: str) -> None:
    """Refuse a storage buffer over the GPU's largest shader storage block (llvmpipe: 128 MiB, so
    4M particle records), naming the count: a shader would silently read past what it sees."""
    limit = max_storage_block_bytes(ctx)
    if limit and nbytes > limit:
        raise GpuError(f"particles.count={count}: {what} would be {nbytes / MIB:.0f} MiB ({nbytes} bytes), over this "
                       f"GPU's largest storage block ({limit / MIB:.0f} MiB) of GL_MAX_SHADER_STORAGE_BLOCK_SIZE; "
                       f"lower particles.count")


def reserve_buffers(ctx, sizes) -> tuple[tuple, str | None]:
    """Buffers of ``sizes`` bytes: ``(buffers, None)``, or ``((), why)`` with every buffer it
    made released when the GPU refused one. glBufferData reports GL_OUT_OF_MEMORY through
    glGetError, not by raising, and moderngl raises a bare Error where the driver refuses."""
    made = []
    ctx.error  # read, so an error left by earlier GL work is not blamed on these buffers
    try:
        for nbytes in sizes:
            made.append(ctx.buffer(reserve=nbytes))
        refused = ctx.error
    except Exception as exc:  # moderngl's Error carries no GL code: keep its words
        refused = str(exc)
    if refused == "GL_NO_ERROR":
        return tuple(made), None
    for buf in made:
        buf.release()
    return (), refused
