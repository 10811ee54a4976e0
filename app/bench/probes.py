"""The probes of the hardware's limits, timed with the same GL timer queries as the passes:
the bandwidth probe (shaders/bench/copy.comp, a plain storage-buffer copy, beside PSM
propagation), the texture-rate probe (shaders/bench/fetch.comp, point fetches of an R32F
texture, coherent and scattered, beside the SSAO AO step) and the blend-rate probe
(shaders/bench/blend.frag, one colour blended "over" into an RGBA16F target, full-screen
triangles or small quads, beside the particles' raster draw) and the atomics probe
(shaders/bench/atomics.comp, integer atomic adds into an r32ui image array in the compute
voxelization's pattern and scattered, beside PSM voxelization)."""
from __future__ import annotations

import numpy as np

from app.bench.stats import percentiles
from app.gpu.interface import GlslConstants
from app.gpu.limits import grid
from app.gpu.programs import ShaderLibrary
from app.gpu.state import ALPHA_BLEND, NEUTRAL, PipelineState
from app.gpu.timers import GpuTimers

LOCAL_SIZE = 256  # copy.comp's work-group size (its COPY_LOCAL_SIZE define)
FETCH = GlslConstants("bench/fetch.glsl", {
    "FETCH_GROUP": 16,         # fetch.comp's work group is FETCH_GROUP x FETCH_GROUP threads
    "FETCH_COUNT": 16,         # fetches per thread (the AO step's default ssao.samples)
    "FETCH_TEXTURE_UNIT": 0,
    "FETCH_SUM_BUFFER": 0,
}, doc="app/bench/probes.py")

BLEND = GlslConstants("bench/blend.glsl", {
    "BLEND_LAYERS": 16,   # times every pixel is blended per draw
    "BLEND_QUAD_PX": 8,   # the "quads" pattern's squares, in pixels a side
}, doc="app/bench/probes.py")
BLEND_PATTERNS = ("fullscreen", "quads")

ATOMIC = GlslConstants("bench/atomics.glsl", {
    "ATOMIC_ROW": 32,        # threads along a texel row, as voxelize.comp's PSM_SPLAT_ROW
    "ATOMIC_ROWS": 2,        # rows at once, as its PSM_SPLAT_ROWS
    "ATOMIC_BOX": 48,        # texels a box side: 2,304 adds, a large particle's disc box at 256^2
    "ATOMIC_PER_THREAD": 36,  # the scattered pattern's adds per thread: ATOMIC_BOX^2 / threads
    "ATOMIC_IMAGE_UNIT": 0,
}, doc="app/bench/probes.py")
assert ATOMIC["ATOMIC_BOX"] ** 2 == ATOMIC["ATOMIC_PER_THREAD"] * ATOMIC["ATOMIC_ROW"] * ATOMIC["ATOMIC_ROWS"]
ATOMIC_PATTERNS = ("boxes", "scattered")
BLEND_COLOR = (0.8, 0.5, 0.2, 0.25)  # the probe's colour and alpha
BLEND_STATE = PipelineState(blend=ALPHA_BLEND)  # the particles' blend, no depth test


def _scope_name(nbytes: int) -> str:
    return f"bench.copy_{nbytes >> 20}MiB" if nbytes >= 1 << 20 else f"bench.copy_{nbytes}B"


def _time_dispatch(ctx, timers, name: str, dispatch, reps: int, warmup: int) -> dict:
    """``warmup`` dispatches forgotten, then ``reps`` timed in scope ``name``; their statistics."""
    for i in range(warmup + reps):
        if i == warmup:
            ctx.finish()
            timers.drain()
            timers.forget()
        timers.begin_frame()
        with timers.scope(name):
            dispatch()
        timers.end_frame()
    ctx.finish()
    timers.drain()
    stats = percentiles(timers.stats[name].samples)
    if timers.count_samples:
        stats["samples_passed"] = timers.stats[name].counts[-1]
    timers.forget()
    return stats


def _time_copy(ctx, timers, program, vec4s: int, reps: int, warmup: int) -> dict:
    """One size: the statistics and GB/s."""
    name = _scope_name(vec4s * 16)
    groups = min(-(-vec4s // LOCAL_SIZE), 65535)
    program["u_count"].value = vec4s
    stats = _time_dispatch(ctx, timers, name, lambda: program.run(groups), reps, warmup)
    moved = 2 * vec4s * 16
    med = stats["median_ms"]
    return {"id": name, "scope": name, "bytes_copied": vec4s * 16, "bytes_moved": moved, **stats,
            "gb_per_s": moved / (med * 1e-3) / 1e9 if med else None}


def bandwidth_probe(ctx, sizes_bytes, reps: int, warmup: int) -> list[dict]:
    """GB/s of a plain storage-buffer copy (bytes read + bytes written per second)."""
    shaders = ShaderLibrary(ctx)
    timers = GpuTimers(ctx)
    out = []
    try:
        program = shaders.compute("bench/copy.comp", defines={"COPY_LOCAL_SIZE": LOCAL_SIZE}).program
        for size in sizes_bytes:
            vec4s = int(size) // 16
            src = ctx.buffer(reserve=vec4s * 16)
            dst = ctx.buffer(reserve=vec4s * 16)
            try:
                src.bind_to_storage_buffer(0)
                dst.bind_to_storage_buffer(1)
                out.append(_time_copy(ctx, timers, program, vec4s, reps, warmup))
            finally:
                src.release()
                dst.release()
    finally:
        timers.release()
        shaders.release()
    return out


def fetch_hash(x: np.ndarray) -> np.ndarray:
    """fetch.comp's fetch_hash on uint32 (wrapping) arithmetic."""
    x = np.asarray(x, np.uint32).copy()
    x ^= x >> np.uint32(16)
    x *= np.uint32(0x7FEB352D)
    x ^= x >> np.uint32(15)
    x *= np.uint32(0x846CA68B)
    x ^= x >> np.uint32(16)
    return x


def fetch_texels(size, scattered: bool) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of every fetch of fetch.comp, shape (H, W, FETCH_COUNT): what a test checks the
    probe's sums against."""
    w, h = size
    count = FETCH["FETCH_COUNT"]
    y, x, k = np.meshgrid(np.arange(h), np.arange(w), np.arange(count), indexing="ij")
    if scattered:
        hashed = fetch_hash(((y * w + x) * count + k).astype(np.uint32))
        return (hashed % np.uint32(w)).astype(np.int64), ((hashed // np.uint32(w)) % np.uint32(h)).astype(np.int64)
    return (x + k) % w, y


def texture_rate_probe(ctx, sizes, reps: int, warmup: int, texels=None) -> list[dict]:
    """G point fetches per second of an R32F texture of each size, coherent and scattered.
    ``texels`` (H, W) float32 fills the texture (default: zeros); each row also carries the
    per-texel sums the probe wrote, as ``sums`` when ``texels`` is given (for tests)."""
    shaders = ShaderLibrary(ctx)
    timers = GpuTimers(ctx)
    out = []
    group, count = FETCH["FETCH_GROUP"], FETCH["FETCH_COUNT"]
    try:
        program = shaders.compute("bench/fetch.comp").program
        for w, h in sizes:
            data = np.zeros((h, w), np.float32) if texels is None else np.asarray(texels, np.float32)
            tex = ctx.texture((w, h), 1, data.tobytes(), dtype="f4")
            sums = ctx.buffer(reserve=4 * w * h)
            try:
                tex.use(FETCH["FETCH_TEXTURE_UNIT"])
                sums.bind_to_storage_buffer(FETCH["FETCH_SUM_BUFFER"])
                program["u_size"].value = (w, h)
                for scattered in (False, True):
                    program["u_scattered"].value = int(scattered)
                    name = f"bench.fetch_{w}x{h}_{'scattered' if scattered else 'coherent'}"
                    stats = _time_dispatch(ctx, timers, name, lambda: program.run(-(-w // group), -(-h // group)),
                                           reps, warmup)
                    fetches = w * h * count
                    med = stats["median_ms"]
                    row = {"id": name, "scope": name, "size": [w, h], "pattern": "scattered" if scattered else "coherent",
                           "fetches": fetches, **stats, "g_fetches_per_s": fetches / (med * 1e-3) / 1e9 if med else None}
                    if texels is not None:
                        row["sums"] = np.frombuffer(sums.read(), np.float32).reshape(h, w).copy()
                    out.append(row)
            finally:
                tex.release()
                sums.release()
    finally:
        timers.release()
        shaders.release()
    return out


def blend_vertices(size, pattern: str) -> int:
    """Vertices of one probe draw: BLEND_LAYERS full-screen triangles, or BLEND_LAYERS times the
    BLEND_QUAD_PX squares (two triangles each) that tile ``size``."""
    layers, side = BLEND["BLEND_LAYERS"], BLEND["BLEND_QUAD_PX"]
    if pattern == "fullscreen":
        return 3 * layers
    return 6 * layers * (-(-size[0] // side)) * (-(-size[1] // side))


def blend_rate_probe(ctx, sizes, reps: int, warmup: int, readback: bool = False, color=BLEND_COLOR) -> list[dict]:
    """G pixels blended per second into an RGBA16F target of each size, per pattern of
    BLEND_PATTERNS: every pixel BLEND_LAYERS times a draw, so ``pixels`` = W x H x BLEND_LAYERS,
    checked against the samples the draw passed (GL_SAMPLES_PASSED, ``samples_passed``), of
    ``color`` (RGBA, alpha the blend's). The target starts cleared to 0; with ``readback`` each
    row carries its image after the warm-up and timed draws (``image``, (H, W, 4) float32)."""
    shaders = ShaderLibrary(ctx)
    timers = GpuTimers(ctx, count_samples=True)
    programs = {"fullscreen": shaders.program("common/fullscreen.vert", "bench/blend.frag"),
                "quads": shaders.program("bench/blend_quads.vert", "bench/blend.frag")}
    out = []
    try:
        for w, h in sizes:
            target = ctx.texture((w, h), 4, dtype="f2")
            fbo = ctx.framebuffer([target])
            try:
                for pattern in BLEND_PATTERNS:
                    out.append(_time_blend(ctx, timers, programs[pattern].program, fbo, target, pattern,
                                           reps, warmup, readback, color))
            finally:
                # framebuffer 0 first: moderngl binds the last framebuffer it used again when it
                # makes a new one, a released one included (GL_INVALID_OPERATION)
                ctx.detect_framebuffer(0).use()
                fbo.release()
                target.release()
    finally:
        NEUTRAL.apply(ctx)
        timers.release()
        shaders.release()
    return out


def _time_blend(ctx, timers, program, fbo, target, pattern: str, reps: int, warmup: int, readback: bool,
                color) -> dict:
    (w, h), layers = target.size, BLEND["BLEND_LAYERS"]
    vao = ctx.vertex_array(program, [])
    try:
        program["u_color"].value = tuple(color)
        if program.get("u_size", None) is not None:
            program["u_size"].value = (w, h)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        BLEND_STATE.apply(ctx)
        name = f"bench.blend_{w}x{h}_{pattern}"
        vertices = blend_vertices((w, h), pattern)
        stats = _time_dispatch(ctx, timers, name, lambda: vao.render(ctx.TRIANGLES, vertices=vertices), reps, warmup)
    finally:
        vao.release()
    pixels, med = w * h * layers, stats["median_ms"]
    row = {"id": name, "scope": name, "size": [w, h], "pattern": pattern, "layers": layers, "pixels": pixels, **stats,
           "g_pixels_per_s": pixels / (med * 1e-3) / 1e9 if med else None}
    if readback:
        row["image"] = np.frombuffer(target.read(), np.float16).reshape(h, w, 4).astype(np.float32)
    return row


def atomic_adds_per_group() -> int:
    return ATOMIC["ATOMIC_BOX"] ** 2


def atomic_addresses(size, groups: int, scattered: bool) -> np.ndarray:
    """(x, y, layer) of every add of one atomics.comp dispatch, shape (adds, 3): what a test
    checks the probe's image against."""
    w, h, layers = size
    box = ATOMIC["ATOMIC_BOX"]
    g = np.arange(groups, dtype=np.uint32)
    if not scattered:
        origin = np.stack([fetch_hash(3 * g) % np.uint32(w - box + 1), fetch_hash(3 * g + 1) % np.uint32(h - box + 1),
                           fetch_hash(3 * g + 2) % np.uint32(layers)], axis=1).astype(np.int64)
        y, x = np.meshgrid(np.arange(box), np.arange(box), indexing="ij")
        offsets = np.stack([x.ravel(), y.ravel(), np.zeros(box * box, np.int64)], axis=1)
        return (origin[:, None, :] + offsets[None]).reshape(-1, 3)
    hashed = fetch_hash(np.arange(groups * atomic_adds_per_group(), dtype=np.uint32)).astype(np.int64)
    return np.stack([hashed % w, (hashed // w) % h, (hashed // (w * h)) % layers], axis=1)


def atomic_rate_probe(ctx, sizes, groups: int, reps: int, warmup: int, readback: bool = False) -> list[dict]:
    """G integer atomic adds per second into an r32ui image array of each (W, H, layers) size,
    per pattern of ATOMIC_PATTERNS: ``groups`` work groups of atomic_adds_per_group() adds each
    per dispatch. The image starts at 0; with ``readback`` each row carries it after the warm-up
    and timed dispatches (``image``, (layers, H, W) uint32)."""
    shaders = ShaderLibrary(ctx)
    timers = GpuTimers(ctx)
    out = []
    try:
        program = shaders.compute("bench/atomics.comp").program
        for w, h, layers in sizes:
            target = ctx.texture_array((w, h, layers), 1, dtype="u4")
            try:
                for pattern in ATOMIC_PATTERNS:
                    target.write(bytes(4 * w * h * layers))
                    target.bind_to_image(ATOMIC["ATOMIC_IMAGE_UNIT"], read=True, write=True)
                    program["u_size"].value = (w, h, layers)
                    program["u_groups"].value = groups
                    program["u_scattered"].value = int(pattern == "scattered")
                    name = f"bench.atomics_{w}x{h}x{layers}_{pattern}"
                    stats = _time_dispatch(ctx, timers, name, lambda: program.run(*grid(groups), 1), reps, warmup)
                    adds, med = groups * atomic_adds_per_group(), stats["median_ms"]
                    row = {"id": name, "scope": name, "size": [w, h, layers], "pattern": pattern, "adds": adds, **stats,
                           "g_atomics_per_s": adds / (med * 1e-3) / 1e9 if med else None}
                    if readback:
                        ctx.memory_barrier(ctx.TEXTURE_UPDATE_BARRIER_BIT)
                        row["image"] = np.frombuffer(target.read(), np.uint32).reshape(layers, h, w).copy()
                    out.append(row)
            finally:
                target.release()
    finally:
        timers.release()
        shaders.release()
    return out
