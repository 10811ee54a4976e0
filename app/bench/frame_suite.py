"""The whole frame (issues 12 and 16): the frame suite's table and the targets that judge whole
frames and particle paths, from one run's medians.

Targets (H100): the frame without the particle draw at 1M small particles <= 1.5 ms (issue 12);
the particles at the talk's 8K large ones at 1920x1200 <= 1.5 ms and at 1M small ones at
1920x1080 <= 2 ms, on the fastest path whose mean error where particles cover is <= 2/255
(issue 16); the whole default frame at 1920x1080 <= 3 ms at 8K and at 1M (issue 16), on the
fastest such path. A path's particle cost is its "particles.path" total (the steps that draw
the particles into the image: PATH_STEPS); the full-res raster draw is the reference (error 0).

The table sets each pass's pipelined time (its timer scope within the running frame, where
queued work that overlaps it is counted in it) beside its time alone (the GPU idle before each
scope: app/gpu/timers.py), so that a pass that only looks expensive pipelined is seen as such.
"""
from __future__ import annotations

from app.bench.configs import DENSE_PARTICLES, FRAME_SIZE, PATH_STEPS
from app.bench.lookup import cell, count_text, fmt, fmt_ms, limit_row, row, scope_ms, section, table_head
from app.passes.particles_error import is_reference

FRAME_WITHOUT_DRAW_LIMIT_MS = 1.5  # issue 12, 1M particles of radius 0.05
FRAME_LIMIT_MS = 3.0  # issue 16, at 8K and at 1M
PATH_ERROR_LIMIT_255 = 2.0  # issue 16: mean error where particles cover
SMALL = {"particles.count": 1_000_000, "particles.radius": 0.05}
# issue 16: (load, screen size, most ms of the particles' path)
PATH_LIMITS = ((DENSE_PARTICLES, (1920, 1200), 1.5), (SMALL, (1920, 1080), 2.0))


def _load_text(load: dict) -> str:
    return f"{count_text(load['particles.count'])} particles r={load['particles.radius']:g}"


def _is_reference(c) -> bool:
    return is_reference(c["settings"])


def path_error(c) -> float | None:
    """Mean error (1/255) where particles cover, against the full-res raster draw: 0 for that
    draw itself, None where not measured."""
    if _is_reference(c):
        return 0.0
    acc = c.get("accuracy") or {}
    return acc.get("value") if acc.get("metric") == "particles_mean_abs_255" else None


def load_rows(doc, suite, load, size):
    """The measured rows of ``suite`` at a particle load (count and radius) and screen size."""
    return [c for c in doc["configs"] if c["suite"] == suite and c.get("scopes")
            and c["settings"]["particles.count"] == load["particles.count"]
            and c["settings"]["particles.radius"] == load["particles.radius"]
            and tuple(c["settings"]["render.size"]) == tuple(size)]


def fastest_within_error(rows, scope):
    """The row of least ``scope`` median among those at mean error <= PATH_ERROR_LIMIT_255."""
    ok = [c for c in rows if (e := path_error(c)) is not None and e <= PATH_ERROR_LIMIT_255
          and scope_ms(c, scope) is not None]
    return min(ok, key=lambda c: scope_ms(c, scope), default=None)


def frame_targets(doc: dict) -> list[dict]:
    out = []
    for load, size, most in PATH_LIMITS:
        rows = load_rows(doc, "particles", load, size)
        best, ref = fastest_within_error(rows, "particles.path"), next((c for c in rows if _is_reference(c)), None)
        out.append(limit_row(f"Particles, {_load_text(load)} at {size[0]}x{size[1]}: fastest path at mean error "
                          f"<= {PATH_ERROR_LIMIT_255:g}/255 (its drawing steps)", best, "particles.path", most,
                          f"full-res raster draw here: {fmt_ms(scope_ms(ref, 'particles.path'))} ms"))
    small = load_rows(doc, "frame", SMALL, FRAME_SIZE)
    ref = next((c for c in small if _is_reference(c)), None)
    out.append(limit_row(f"Whole frame without the particle draw, {_load_text(SMALL)} at {FRAME_SIZE[0]}x{FRAME_SIZE[1]} "
                      "(PSM 256³, SSAO 4x4 compute)", ref, "frame.without_draw", FRAME_WITHOUT_DRAW_LIMIT_MS,
                      "H200 on 93578e1 (2026-12-16): 28 ms for the whole 1M frame at 1080p"))
    for load in (DENSE_PARTICLES, SMALL):
        rows = load_rows(doc, "frame", load, FRAME_SIZE)
        best, ref = fastest_within_error(rows, "gpu.total"), next((c for c in rows if _is_reference(c)), None)
        out.append(limit_row(f"Whole frame, {_load_text(load)} at {FRAME_SIZE[0]}x{FRAME_SIZE[1]}: fastest path at mean "
                          f"error <= {PATH_ERROR_LIMIT_255:g}/255", best, "gpu.total", FRAME_LIMIT_MS,
                          f"full-res raster draw here: {fmt_ms(scope_ms(ref, 'gpu.total'))} ms"))
    for scene, count, most, before in DEMO_LIMITS:
        c = next((c for c in doc["configs"] if c["suite"] == "frame" and c["scene"] == scene and c.get("scopes")
                  and c["settings"].get("particles.count") == count
                  and tuple(c["settings"]["render.size"]) == FRAME_SIZE), None)
        what = f"{scene} scene" + (f", {count_text(count)} particles r=0.05" if count else "")
        out.append(limit_row(f"The frame a user gets ({what}, every path auto) at {FRAME_SIZE[0]}x{FRAME_SIZE[1]}, "
                             "outer (the frame's own GPU time)", c, "frame.gpu", most, before))
    return out


# issue 30: (scene, particles.count, most ms of the whole frame's own GPU time, what it was)
DEMO_LIMITS = (("demo", None, 2.5, "12.8 ms with the defaults of a91cc85 (H200, 2026-12-25, outer query)"),
               ("demo", 1_000_000, 8.0, "28.5 ms with the defaults of a91cc85 (H200, 2026-12-25, outer query)"))


UNTIMED_FLAG = 0.03  # a frame whose scopes miss more than this share of its GPU time is flagged


def untimed_share(c) -> float | None:
    """(outer frame - sum of scopes) / outer frame, medians; None where the outer is not measured."""
    outer, scopes = scope_ms(c, "frame.gpu"), scope_ms(c, "gpu.total")
    if not outer or scopes is None:
        return None
    return (outer - scopes) / outer


def _alone(c, scope) -> str:
    stats = (c.get("scopes_serialized") or {}).get(scope) or {}
    return fmt_ms(stats.get("median_ms"))


def frame_table(doc: dict) -> list[str]:
    rows = [c for c in doc["configs"] if c["suite"] == "frame"]
    if not rows:
        return []
    out = section("Whole frame by particle path (frame suite)", "configuration", "frame ms (outer)>", "sum of scopes ms>",
                  "untimed>", "without the draw ms>", "particles' path ms>", "bounds + fit + sort ms>",
                  "mean error /255>", "sum of passes alone ms>")
    flagged = []
    for c in rows:
        alone = sum(s["median_ms"] for s in (c.get("scopes_serialized") or {}).values() if s.get("median_ms") is not None)
        gap = untimed_share(c)
        if gap is not None and gap > UNTIMED_FLAG:
            flagged.append(c["label"])
        out.append(row(c["label"], cell(c, "frame.gpu"), cell(c, "gpu.total"),
                       "—" if gap is None else f"{gap:.1%}" + (" **(over 3%)**" if gap > UNTIMED_FLAG else ""),
                       cell(c, "frame.without_draw"), cell(c, "particles.path"),
                       cell(c, "particles.steps"), fmt(path_error(c), ".2f"),
                       fmt_ms(alone) if c.get("scopes_serialized") else "—"))
    out += ["", "Frame ms (outer): the frame's own GPU time, from its first command to its last (two GL_TIMESTAMP "
            "queries a frame, app/gpu/timers.py), beside the sum of its pass scopes; untimed: the share of the "
            "frame no scope holds (work outside every scope, or the GPU idle waiting for the CPU)"
            + (f"; over {UNTIMED_FLAG:.0%} in: {', '.join(flagged)}." if flagged else ".")]
    out += ["", "Per pass, pipelined (median of its timer scope in the running frame) and alone (the GPU idle "
            "before each scope): of each load's full-res raster row.", ""]
    for c in (r for r in rows if _is_reference(r) and r.get("scopes")):
        out += [f"**{c['label']}**", "", *table_head("scope", "pipelined ms>", "alone ms>")]
        out += [row(name, fmt_ms(stats.get("median_ms")), _alone(c, name)) for name, stats in c["scopes"].items()]
        out.append("")
    return out + [f"Drawing steps: {', '.join(PATH_STEPS)}; the rest of the frame is 'without the draw'."]
