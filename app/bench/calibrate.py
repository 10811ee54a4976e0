"""`psmlab calibrate`: measure this GPU's device profile (app/profile.py), the values `auto` takes.

For each path key in PATH_KEYS' order, the scene is rendered with every candidate value in turn,
on top of the choices made so far (and the key's ``context``: the settings under which it matters,
e.g. psm.clear under psm.voxelize=raster), and the fastest whole frame wins, unless its median is
not below the reference value's p10 (within the reference's own spread), where the reference
stays. Whole frames, because that is what a user gets: on a hardware GPU one GL_TIME_ELAPSED query
around each frame with psmlab's pass timers off (the GPU's time, CPU excluded); on a software
rasterizer (llvmpipe, whose timer queries do not time its threads' work) the wall clock of each
frame with ctx.finish().

The candidates of a key give the same output as the tests hold it (app/profile.py says each
one's "equal"), so a profile changes no image beyond that. The particle path
(``particles.resolution`` and ``particles.blend``, taken together) is a trade: a candidate is
eligible only where its final image is within PARTICLE_ERROR_BAR of the full-res raster draw
where particles cover (app/passes/particles_error.py), measured on this GPU, this scene.

``profile_from_bench`` makes a profile from a `psmlab bench` results document instead (the
decisions of app/bench/defaults.py, plus the PSM voxelization and the particle path from the
same rows): how psmlab's shipped H200 profile was made.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

from app.bench.configs import DENSE_PARTICLES, FRAME_SIZE, TALK_SIZES
from app.bench.defaults import current_defaults, decisions, stats_of
from app.bench.frame_suite import load_rows
from app.bench.lookup import scope_ms, talk_psm, talk_ssao
from app.passes.particles_error import is_reference, particle_errors
from app.profile import (AUTO, PARTICLE_ERROR_BAR, PATH_KEY_BY_NAME, PATH_KEYS, Choice, DeviceProfile, PathKey,
                         is_software, resolve, value_text)
from app.renderer import Renderer
from app.settings import SCHEMA_BY_KEY
from app.ssao.params import TUNED_GROUP_SHAPE, TUNED_SAMPLE_ORDER

PARTICLE_PATHS = (("full", "raster"), ("full", "tiled"), ("half", "raster"), ("half", "tiled"),
                  ("quarter", "raster"), ("quarter", "tiled"))


@dataclass
class Timing:
    median_ms: float
    p10_ms: float


class FrameClock:
    """Whole-frame time of a renderer: GPU query (hardware) or wall clock with finish (software)."""

    def __init__(self, ctx, frames: int, warmup: int):
        self.ctx, self.frames, self.warmup = ctx, frames, warmup
        self.software = is_software(str(ctx.info.get("GL_RENDERER", "")))
        self.method = ("wall clock of each frame with glFinish (software rasterizer)" if self.software
                       else "one GL_TIME_ELAPSED query around each frame, pass timers off")
        self._query = None if self.software else ctx.query(time=True)

    def time(self, renderer) -> Timing:
        for _ in range(self.warmup):
            renderer.render()
        self.ctx.finish()
        xs = []
        for _ in range(self.frames):
            if self.software:
                t0 = time.perf_counter()
                renderer.render()
                self.ctx.finish()
                xs.append((time.perf_counter() - t0) * 1e3)
            else:
                with self._query:
                    renderer.render()
                xs.append(self._query.elapsed / 1e6)  # waits for this frame
        xs.sort()
        return Timing(statistics.median(xs), xs[int(len(xs) * 0.1)])


def _pick(timed: dict, reference) -> object:
    """The fastest value by median, unless it is not below the reference's p10."""
    best = min(timed, key=lambda v: timed[v].median_ms)
    ref = timed.get(reference)
    if ref is not None and timed[best].median_ms >= ref.p10_ms:
        return reference
    return best


def plan(keys=None) -> list[PathKey]:
    """The keys calibrate measures, in order (the particle path last, as one decision)."""
    keys = set(keys) if keys else None
    return [pk for pk in PATH_KEYS if keys is None or pk.key in keys]


def steps_of(keys: list[PathKey]) -> int:
    n = 0
    for pk in keys:
        if pk.key == "particles.resolution":
            continue  # measured with particles.blend
        if pk.key == "particles.blend":
            n += len(PARTICLE_PATHS) + 2  # the candidates, the reference and the bare frame for the errors
        elif pk.per is not None:
            n += len(pk.candidates) * 3
        else:
            n += len(pk.candidates)
    return n


def calibrate(ctx, scene, base, *, frames: int = 20, warmup: int = 5, keys=None, progress=None,
              commit: str = "", command: str = "") -> DeviceProfile:
    """Measure the profile of ``ctx``'s GPU on ``scene`` with ``base`` settings (its ``auto``
    keys are the ones decided; a key the caller pinned is left as it is and not measured)."""

    clock = FrameClock(ctx, frames, warmup)
    info = ctx.info
    prof = DeviceProfile(str(info.get("GL_RENDERER", "")), None, str(info.get("GL_VENDOR", "")),
                         str(info.get("GL_VERSION", "")), time.strftime("%Y-%m-%dT%H:%M:%S%z"), commit, command,
                         clock.method, tuple(base["render.size"]))
    todo = [pk for pk in plan(keys) if base[pk.key] == AUTO]
    # every auto starts at its reference; each decision is kept for the keys after it
    current, _ = resolve(base, None)
    renderer = Renderer(ctx, scene, current, timers=False)
    tick = progress.advance if progress is not None else (lambda label: None)

    def frame_ms(settings) -> Timing:
        renderer.settings = settings
        return clock.time(renderer)

    try:
        for pk in todo:
            if pk.key == "particles.resolution":
                continue
            if pk.key == "particles.blend":
                choice = _particle_choice(ctx, scene, current, frame_ms, tick)
                for key in ("particles.resolution", "particles.blend"):
                    if base[key] == AUTO:
                        prof.choices[key] = choice[key]
                        current.set(key, choice[key].value)
                continue
            pers = (None,) if pk.per is None else _per_values(pk)
            picked, ms = {}, {}
            for per in pers:
                at = current.copy()
                at.update({**pk.context, **({pk.per: per} if per is not None else {})})
                timed = {}
                for value in pk.candidates:
                    at.set(pk.key, value)
                    timed[value] = frame_ms(at.copy())
                    tick(f"{pk.key}={value_text(value)}" + (f" ({pk.per}={per})" if per is not None else ""))
                ref = pk.reference_for(at)
                picked[per] = _pick(timed, ref)
                ms[per] = {value_text(v): round(t.median_ms, 4) for v, t in timed.items()}
            where = ", ".join(f"{k}={value_text(v)}" for k, v in pk.context.items())
            rule = f"whole frame at {base['render.size'][0]}x{base['render.size'][1]}" + (f", {where}" if where else "")
            if pk.per is None:
                prof.choices[pk.key] = Choice(picked[None], rule, ms[None])
                current.set(pk.key, picked[None])
            else:
                prof.choices[pk.key] = Choice(picked, rule + f", per {pk.per}", {str(k): v for k, v in ms.items()})
                current.set(pk.key, picked.get(current[pk.per], pk.reference_for(current)))
    finally:
        renderer.release()
    return prof


def _per_values(pk: PathKey) -> tuple:
    return tuple(SCHEMA_BY_KEY[pk.per].choices)


def _particle_choice(ctx, scene, current, frame_ms, tick) -> dict:
    """The fastest (particles.resolution, particles.blend) within PARTICLE_ERROR_BAR of the
    full-res raster draw on this scene, as two Choices."""
    paths = [(res, current["particles.edge_refine"] and res != "full", blend) for res, blend in PARTICLE_PATHS]
    errors = {(r["resolution"], r["blend"]): r for r in particle_errors(ctx, scene, current, paths)}
    tick("particle path: errors against the full-res raster draw")
    tick("particle path: the frame without particles")
    timed, notes = {}, []
    for res, blend in PARTICLE_PATHS:
        at = current.copy()
        at.update({"particles.resolution": res, "particles.blend": blend})
        t = frame_ms(at)
        tick(f"particles.resolution={res} particles.blend={blend}")
        e = errors[(res, blend)]["all"]
        ok = not (e["mean"] > PARTICLE_ERROR_BAR["mean"] or e["p99"] > PARTICLE_ERROR_BAR["p99"])  # NaN: no pixel covered
        notes.append(f"{res}/{blend} {t.median_ms:.3f} ms, mean {e['mean']:.2f}/255 p99 {e['p99']:.2f}/255"
                     + ("" if ok else " (over the bar)"))
        if ok:
            timed[(res, blend)] = t
    best = _pick(timed, ("full", "raster")) if timed else ("full", "raster")
    rule = (f"whole frame at {current['render.size'][0]}x{current['render.size'][1]}, fastest within mean "
            f"{PARTICLE_ERROR_BAR['mean']}/255 and p99 {PARTICLE_ERROR_BAR['p99']}/255 of the full-res raster draw")
    note = "; ".join(notes)
    ms = {f"{r}/{b}": round(t.median_ms, 4) for (r, b), t in timed.items()}
    return {"particles.resolution": Choice(best[0], rule, ms, note), "particles.blend": Choice(best[1], rule, ms, note)}


def profile_table(prof: DeviceProfile) -> list[str]:
    """The profile as a Markdown table: key, chosen value, the times that decided it."""
    out = [f"Device profile of {prof.renderer} ({prof.method or 'from a bench run'}; {prof.date})", "",
           "| setting | auto takes | decided by | ms per value |", "| --- | --- | --- | --- |"]
    for pk in PATH_KEYS:
        c = prof.choices.get(pk.key)
        if c is None:
            out.append(f"| `{pk.key}` | {value_text(pk.reference if pk.per is None else 'reference')} (not measured: reference) | — | — |")
            continue
        value = (", ".join(f"{pk.per.split('.')[1]} {k}: {value_text(v)}" for k, v in c.value.items())
                 if isinstance(c.value, dict) else value_text(c.value))
        ms = "; ".join(f"{k}: " + (", ".join(f"{a} {b:.3f}" for a, b in v.items()) if isinstance(v, dict) else f"{v:.3f}")
                       for k, v in c.ms.items()) if c.ms else "—"
        out.append(f"| `{pk.key}` | {value} | {c.decided_by} | {ms} |")
    return out


def profile_from_bench(doc: dict, command: str = "", commit: str = "") -> DeviceProfile:
    """A profile from a `psmlab bench` results document (the decisions of app/bench/defaults.py,
    the PSM voxelization and clear from the psm suite, the particle path from the frame suite
    within PARTICLE_ERROR_BAR). Keys the document did not measure are left out (reference)."""
    dev = doc.get("device", {})
    prof = DeviceProfile(str(dev.get("renderer", "")), None, str(dev.get("vendor", "")), str(dev.get("version", "")),
                         str(doc.get("date", "")), commit or str(doc.get("commit", "")),
                         f"{command or 'psmlab calibrate --from-bench RESULTS.json'} (the bench run: {doc.get('command', '')})",
                         "psmlab bench: the scopes of each decision, pass timers (app/bench/defaults.py)")
    per = {"TUNED_GROUP_SHAPE": "ssao.group_shape", "TUNED_SAMPLE_ORDER": "ssao.sample_order"}
    per_values: dict[str, dict] = {}
    for key, rule, d in decisions(doc, current_defaults()):
        if d["pick"] is None:
            continue
        ms = {value_text(d["default"]): d["default_ms"], value_text(d["pick"]): d["pick_ms"]}
        ms = {k: v for k, v in ms.items() if v is not None}
        name = key.split("[")[0]
        if name in per:
            n = int(key.split("[")[1].rstrip("]"))
            entry = per_values.setdefault(per[name], {"value": {}, "ms": {}, "rule": rule.split(" at ")[-1]})
            entry["value"][n] = d["pick"]
            entry["ms"][str(n)] = ms
        elif key in ("ssao.path", "ssao.normal_fetch", "ssao.fused_interleave", "render.gbuffer_path",
                     "render.composite_path", "render.output_path", "render.screen_group_shape", "psm.map_accumulate",
                     "particles.upsample_path"):
            prof.choices[key] = Choice(d["pick"], rule, ms)
    for key, e in per_values.items():
        prof.choices[key] = Choice(e["value"], f"AO step per ssao.interleave at {e['rule']}", e["ms"])
    size = TALK_SIZES[0]
    lf = {v: stats_of(talk_ssao(doc, size, 4, "compute", layer_fetch=v), "ssao.total") for v in ("texture", "buffer")}
    if all(lf.values()):
        best = min(lf, key=lambda v: lf[v]["median_ms"])
        if lf[best]["median_ms"] >= lf["texture"]["p10_ms"]:
            best = "texture"
        prof.choices["ssao.layer_fetch"] = Choice(best, f"4x4 compute at {size[0]}x{size[1]}, SSAO total",
                                                  {k: v["median_ms"] for k, v in lf.items()})
    vox = {v: stats_of(talk_psm(doc, "dense", True, v), "psm.total") for v in ("raster", "compute", "binned")}
    vox = {k: v for k, v in vox.items() if v}
    if vox:
        prof.choices["psm.voxelize"] = Choice(min(vox, key=lambda v: vox[v]["median_ms"]),
                                              "PSM 256³ rgba8, 8K particles r=0.6, coverage on, psm.total",
                                              {k: v["median_ms"] for k, v in vox.items()})
    clear = {c: stats_of(talk_psm(doc, "dense", True, "raster", psm__clear=c), "psm.clear") for c in ("compute", "raster")}
    if all(clear.values()):
        prof.choices["psm.clear"] = Choice(min(clear, key=lambda v: clear[v]["median_ms"]),
                                           "PSM 256³ rgba8 raster voxelization, coverage on, psm.clear",
                                           {k: v["median_ms"] for k, v in clear.items()})
    particle = _bench_particle_choice(doc)
    if particle is not None:
        prof.choices.update(particle)
    return prof


def _bench_particle_choice(doc: dict) -> dict | None:
    """The fastest frame-suite path (8K particles r=0.6 at 1920x1080, the default screen passes)
    within PARTICLE_ERROR_BAR, as the two particle choices."""
    rows = [c for c in load_rows(doc, "frame", DENSE_PARTICLES, FRAME_SIZE)
            if c["settings"].get("render.composite_path", "fragment") == "fragment"
            and c["settings"].get("particles.expand", "geometry") == "geometry"
            and c["settings"].get("psm.fetch", "pixel") == "pixel"]
    ok = {}
    for c in rows:
        acc = c.get("accuracy") or {}
        mean, p99 = acc.get("value"), acc.get("p99")
        if is_reference(c["settings"]):
            mean, p99 = 0.0, 0.0  # the reference itself
        if mean is None or p99 is None or mean > PARTICLE_ERROR_BAR["mean"] or p99 > PARTICLE_ERROR_BAR["p99"]:
            continue
        ms = scope_ms(c, "gpu.total")
        if ms is not None:
            ok[(c["settings"]["particles.resolution"], c["settings"]["particles.blend"])] = ms
    if not ok:
        return None
    best = min(ok, key=ok.get)
    rule = (f"whole frame, 8K particles r=0.6 at {FRAME_SIZE[0]}x{FRAME_SIZE[1]}, fastest within mean "
            f"{PARTICLE_ERROR_BAR['mean']}/255 and p99 {PARTICLE_ERROR_BAR['p99']}/255 of the full-res raster draw")
    ms = {f"{r}/{b}": round(v, 4) for (r, b), v in ok.items()}
    return {"particles.resolution": Choice(best[0], rule, ms), "particles.blend": Choice(best[1], rule, ms)}
