"""The bandwidth probe (shaders/bench/copy.comp): a plain storage-buffer copy timed with the
same GL timer queries as the passes, so PSM propagation's achieved bandwidth is compared with
a figure of the same run."""
from __future__ import annotations

from app.bench.stats import percentiles
from app.gpu.programs import ShaderLibrary
from app.gpu.timers import GpuTimers

LOCAL_SIZE = 256  # copy.comp's work-group size (its COPY_LOCAL_SIZE define)


def _scope_name(nbytes: int) -> str:
    return f"bench.copy_{nbytes >> 20}MiB" if nbytes >= 1 << 20 else f"bench.copy_{nbytes}B"


def _time_copy(ctx, timers, program, vec4s: int, reps: int, warmup: int) -> dict:
    """One size: ``warmup`` dispatches forgotten, then ``reps`` timed; the statistics and GB/s."""
    name = _scope_name(vec4s * 16)
    groups = min(-(-vec4s // LOCAL_SIZE), 65535)
    program["u_count"].value = vec4s
    for i in range(warmup + reps):
        if i == warmup:
            ctx.finish()
            timers.drain()
            timers.forget()
        timers.begin_frame()
        with timers.scope(name):
            program.run(groups)
        timers.end_frame()
    ctx.finish()
    timers.drain()
    stats = percentiles(timers.stats[name].samples)
    timers.forget()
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
