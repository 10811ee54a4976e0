"""Back-to-front order on the GPU (issue 12, item 3): a stable LSD radix sort of each particle's
view depth, whose result is the uint32 element buffer of the particle draw (app/passes/particles.py).

Keys (shaders/particles/sort_keys.comp): the view depth centre . view[:3, 2] (farther =
smaller), quantized to SORT_KEY_BITS = 16 over the frame's depth range that the bounds
reduction found (app/particles/bounds.py), as the numpy ``reference_order`` does: 1/65536 of
the depth range is far below what blending order can show. Ascending keys are back to front.

Then SORT_PASSES = 2 passes of a SORT_DIGIT_BITS = 8 digit, each five dispatches (three up to
16K particles; shaders/particles/sort_digits.comp, sort_tiles.comp, sort_scan.comp): per tile of
SORT_TILE_KEYS = 2048 consecutive keys, one work group of SORT_GROUP = 256 threads, a digit
histogram (shared-memory counts, written digit-major); its exclusive prefix sum in three levels
(sums per tile of SORT_SCAN_TILE entries, one work group's scan of those, each tile's scan from
its offset), or, up to ONE_GROUP_SCAN entries (16K particles), by that one work group alone;
and the scatter. A tile is read in SORT_ROUNDS rounds of one key per thread, in
index order, and a key's place among its round's keys of the same digit is counted in shared
memory (sort_digits.comp says how), so every pass is stable without global atomics and equal
keys stay in index order: the order is a pure function of the keys (no float sums; the only
atomics are shared-memory integer counts, exact in any order), and two frames of the same
particles give byte-identical index buffers. Keys and indices ping-pong between two pairs of
buffers, bound once per sort (a pass's digit and which pair it reads are defines of its program);
after an even number of passes the result is back in the first pair. A frame's sort: the keys and
2 passes of 5 dispatches (3 up to 16K particles), 11 dispatches (7) and their barriers.

Why this shape (reasoned, not yet measured on a GPU): against 4 passes of 4-bit digits, each
thread walking its own run of 32 keys with a dynamically indexed counts[16] (local memory on
NVIDIA) and stride-32 loads, the passes halve, every key load is coalesced, 1M keys give 489
work groups of 256 threads instead of 31K lone threads, and the histogram is 125K entries
instead of 500K. `psmlab bench --suite particles` times it.

GPU memory: 16 bytes per particle (two key and two index buffers) + SORT_DIGITS words of
histogram per tile of SORT_TILE_KEYS particles (half a byte per particle) and its tile sums; a
count whose buffers exceed the GPU's largest storage block, or the allocation, is refused with a
message naming the count.
"""
from __future__ import annotations

import numpy as np

from app.errors import GpuError
from app.gpu.limits import MAX_GROUPS, grid
from app.gpu.uniforms import write_uniform
from app.particles.bindings import (CONSTANTS, KEY_GROUP, MIB, SORT_DIGIT_BITS, SORT_DIGITS, SORT_SCAN_GROUP,
                                    SORT_KEY_BITS, SORT_PASSES, SORT_SCAN_TILE, SORT_TILE_KEYS,
                                    check_storage_block, reserve_buffers)
from app.settings import MAX_PARTICLES


def key_tiles(count: int) -> int:
    """Work groups of a histogram or scatter pass over ``count`` keys (one per tile of keys)."""
    return -(-count // SORT_TILE_KEYS)


def key_groups(count: int) -> int:
    """Work groups of sort_keys.comp over ``count`` keys (a grid-stride loop walks the rest)."""
    return min(-(-count // KEY_GROUP), MAX_GROUPS)


def _entries(count: int) -> tuple[int, int]:
    """(histogram entries, scan tiles of them) for ``count`` keys."""
    entries = SORT_DIGITS * key_tiles(count)
    return entries, scan_tiles(entries)


def sort_bytes(count: int) -> int:
    """GPU memory of the sort's buffers for ``count`` particles."""
    entries, tiles = _entries(count)
    return 16 * count + 4 * (entries + tiles)


# What a sort must move through memory at least, per particle (the bench's floor of it): the
# keys pass reads the record's 32-byte sector (its position and radius, the first 16 bytes) and
# writes a key and an index; each of the SORT_PASSES digit passes reads the keys for its
# histogram and reads and writes the keys and indices in its scatter. The histograms and their
# scan (half a byte a particle) are left out.
SORT_TRAFFIC_PER_PARTICLE = 32 + 8 + SORT_PASSES * (4 + 8 + 8)


def sort_traffic_bytes(count: int) -> int:
    """Bytes the sort of ``count`` particles moves at least (SORT_TRAFFIC_PER_PARTICLE)."""
    return SORT_TRAFFIC_PER_PARTICLE * int(count)


class GpuSort:
    """Buffers of one capacity and the dispatches of the sort; ``index`` is the result."""

    def __init__(self, ctx, shaders):
        self.ctx = ctx
        self.shaders = shaders
        self.capacity = -1
        self.keys = self.indices = ()
        self.histogram = self.tile_sums = None
        self._handles = None

    @property
    def index(self):
        """The uint32 indices back to front (valid after ``sort``)."""
        return self.indices[0]

    @property
    def sorted_keys(self):
        """The keys in the sorted order (for tests)."""
        return self.keys[0]

    def _allocate(self, count: int) -> None:
        ctx = self.ctx
        check_storage_block(ctx, 4 * count, count, "each of the back-to-front sort's key buffers")
        self.release()
        capacity = max(count, 1024)
        entries, tiles = _entries(capacity)
        buffers, refused = reserve_buffers(ctx, (4 * capacity,) * 4 + (4 * entries, 4 * tiles))
        if refused:
            raise GpuError(f"particles.count={count}: allocating the back-to-front sort's "
                           f"{sort_bytes(capacity) / MIB:.0f} MiB of GPU memory failed ({refused}); lower particles.count")
        self.keys, self.indices, (self.histogram, self.tile_sums) = buffers[0:2], buffers[2:4], buffers[4:]
        self.capacity = capacity

    def memory_bytes(self) -> int:
        return 0 if self.capacity < 0 else sort_bytes(self.capacity)

    def _programs(self) -> dict:
        """The sort's program handles, looked up once (a handle follows hot reloads): the keys,
        per pass its histogram and scatter (the pass's digit and buffer pair are defines), the scan."""
        if self._handles is None:
            compute = self.shaders.compute
            self._handles = {
                "keys": compute("particles/sort_keys.comp"),
                "passes": [tuple(compute("particles/sort_digits.comp", defines={"SORT_SCATTER": scatter, "SORT_PASS": p})
                                 for scatter in (0, 1)) for p in range(SORT_PASSES)],
                "scan": scan_programs(self.shaders)}
        return self._handles

    def sort(self, records, count: int, bounds, view_axis) -> None:
        """Sort ``count`` particle records of the buffer ``records`` back to front along
        ``view_axis`` (float32 view[:3, 2]), over the view-depth range of ``bounds``. Every
        buffer is bound once and no uniform changes unless the count or the view does: a frame's
        sort is its 11 dispatches (7 up to 16K particles) and their barriers (issue 12, item 4)."""
        count = int(count)
        if count > self.capacity or self.capacity > max(4 * count, 4096):  # grow, or shrink a 4x surplus
            self._allocate(count)
        if count == 0:
            return
        ctx, c, handles = self.ctx, CONSTANTS, self._programs()
        barrier = ctx.SHADER_STORAGE_BARRIER_BIT
        records.bind_to_storage_buffer(c["PARTICLES_RECORDS"])
        bounds.bind()
        entries = _entries(count)[0]
        for buf, at in ((self.keys[0], "SORT_KEYS_A"), (self.indices[0], "SORT_INDEX_A"), (self.keys[1], "SORT_KEYS_B"),
                        (self.indices[1], "SORT_INDEX_B"), *scan_bindings(self.histogram, self.tile_sums, entries)):
            buf.bind_to_storage_buffer(c[at])
        keys = handles["keys"].program
        write_uniform(keys, "u_count", count)
        write_uniform(keys, "u_view_axis", view_axis)
        keys.run(key_groups(count), 1, 1)
        ctx.memory_barrier(barrier)
        tiles = key_tiles(count)  # <= MAX_GROUPS: checked below for the schema's largest count
        for p, (histogram, scatter) in enumerate(handles["passes"]):
            for program in (histogram.program, scatter.program):
                write_uniform(program, "u_count", count)
                write_uniform(program, "u_tiles", tiles)
            histogram.program.run(tiles, 1, 1)
            ctx.memory_barrier(barrier)
            exclusive_scan(ctx, self.shaders, self.histogram, self.tile_sums, entries, handles["scan"], bound=True)
            scatter.program.run(tiles, 1, 1)
            # After the last pass the draw reads the indices as elements (one barrier for both;
            # the vertex-pulled draw reads them as a storage block, which `barrier` covers).
            last = p == SORT_PASSES - 1
            ctx.memory_barrier(barrier | (ctx.ELEMENT_ARRAY_BARRIER_BIT if last else 0))

    def release(self) -> None:
        for buf in (*self.keys, *self.indices, self.histogram, self.tile_sums):
            if buf is not None:
                buf.release()
        self.keys = self.indices = ()
        self.histogram = self.tile_sums = None
        self.capacity = -1


# Up to this many entries (chunks of at most 8 words a thread) sort_scan.comp's one work group
# scans the values themselves, bound where it reads the tile sums: one dispatch and barrier in
# place of three, the sort's scan at up to 16K particles (8 key tiles of 256 digits) and the
# tiled blend's bins at small sizes. Past it the chunks grow with the count, and the strided
# chunk reads of one group would stall where three levels keep every load coalesced.
ONE_GROUP_SCAN = 8 * SORT_SCAN_GROUP


def one_group_scan(entries: int) -> bool:
    """Does exclusive_scan scan ``entries`` values in one dispatch (sort_scan.comp alone)?"""
    return entries <= ONE_GROUP_SCAN


def scan_bindings(values, tile_sums, entries: int) -> tuple:
    """(buffer, binding name) pairs of the scan's two slots, as exclusive_scan(bound=True)
    expects them: the values at SORT_HISTOGRAM (where the three levels read them and the radix
    passes write them), and at SORT_TILE_SUMS the tile sums, or the values themselves when one
    work group scans them (sort_scan.comp reads only that slot)."""
    return ((values, "SORT_HISTOGRAM"), (values if one_group_scan(entries) else tile_sums, "SORT_TILE_SUMS"))


def scan_tiles(entries: int) -> int:
    """Words of the tile sums ``exclusive_scan`` needs for ``entries`` values."""
    return -(-entries // SORT_SCAN_TILE)


def scan_groups(entries: int) -> tuple[int, int]:
    """The (x, y) grid of exclusive_scan's two tile levels over ``entries`` values: one work
    group per tile, on two dimensions once the tiles pass one row (sort_tiles.comp)."""
    return grid(scan_tiles(entries))


def scan_programs(shaders) -> tuple:
    """exclusive_scan's three program handles (up, scan, down): a caller that scans every frame
    looks them up once (a handle follows hot reloads)."""
    return (shaders.compute("particles/sort_tiles.comp", defines={"SORT_TILE_DOWN": 0}),
            shaders.compute("particles/sort_scan.comp"),
            shaders.compute("particles/sort_tiles.comp", defines={"SORT_TILE_DOWN": 1}))


def exclusive_scan(ctx, shaders, values, tile_sums, entries: int, programs: tuple | None = None,
                   bound: bool = False) -> None:
    """The exclusive prefix sum, in place, of the first ``entries`` uint32 of the buffer
    ``values`` (the radix passes' histogram; also the tiled blend's bins,
    app/passes/particles_tiled.py): tile sums, their scan by one work group, each tile's own
    scan from its offset; up to ONE_GROUP_SCAN entries, that one work group's scan of the values
    alone. ``tile_sums`` holds at least scan_tiles(entries) words. Integer sums: exact, and
    independent of scheduling. ``programs``: scan_programs(shaders), looked up here if not
    given; ``bound``: the buffers are where scan_bindings(values, tile_sums, entries) puts them
    already (the sort binds its buffers once for its passes)."""
    c = CONSTANTS
    barrier = ctx.SHADER_STORAGE_BARRIER_BIT
    up, scan, down = programs or scan_programs(shaders)
    up, scan, down = up.program, scan.program, down.program
    if not bound:
        for buf, at in scan_bindings(values, tile_sums, entries):
            buf.bind_to_storage_buffer(c[at])
    if one_group_scan(entries):
        write_uniform(scan, "u_entries", entries)
        scan.run(1, 1, 1)
        ctx.memory_barrier(barrier)
        return
    for program in (up, down):
        write_uniform(program, "u_entries", entries)
    write_uniform(scan, "u_entries", scan_tiles(entries))
    gx, gy = scan_groups(entries)  # sort_tiles.comp numbers its tile y * gx + x, skips those past the end
    up.run(gx, gy, 1)
    ctx.memory_barrier(barrier)
    scan.run(1, 1, 1)  # sort_scan.comp scans the tile sums where they are bound
    ctx.memory_barrier(barrier)
    down.run(gx, gy, 1)
    ctx.memory_barrier(barrier)


assert SORT_PASSES % 2 == 0 and SORT_PASSES * SORT_DIGIT_BITS == SORT_KEY_BITS  # the result lands in keys[0]
# One row of work groups holds the histogram and scatter passes of the schema's largest count
# (16M: 7813 key tiles); exclusive_scan's levels take a 2D grid (the tiled blend's bins at
# 16384x16384 px are 500K scan tiles), and sort_scan.comp's one work group walks chunks of any length.
assert key_tiles(MAX_PARTICLES) <= MAX_GROUPS


def reference_keys(axes: np.ndarray, view: np.ndarray) -> np.ndarray:
    """The numpy reference of sort_keys.comp: uint16 keys of view depth quantized over its range;
    ``axes`` is (3, N), the particles' positions per axis (Particles.position_axes())."""
    # View-space z (row-vector layout): z = p . view[:3, 2]; farther is more negative.
    axis = view[:3, 2].astype(np.float32)
    x, y, z = axes
    if len(x) == 0:
        return np.zeros(0, np.uint16)
    depth = np.multiply(x, axis[0])  # x a0 + y a1 + z a2, in this order, in place
    term = np.multiply(y, axis[1])
    depth += term
    depth += np.multiply(z, axis[2], out=term)
    lo, hi = float(depth.min()), float(depth.max())
    scale = float((1 << SORT_KEY_BITS) - 1) / (hi - lo) if hi > lo else 0.0
    depth -= lo
    depth *= scale
    return depth.astype(np.uint16)


def reference_order(axes: np.ndarray, view: np.ndarray) -> np.ndarray:
    """uint32 indices of particles from farthest to nearest (the CPU sort the GPU one replaced):
    a stable sort of reference_keys, so ties are in index order."""
    return np.argsort(reference_keys(axes, view), kind="stable").astype(np.uint32)
