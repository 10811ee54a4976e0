"""The blend-rate probe and the raster steps' fill rate (tables.md): how close the particles'
blended draw comes to the rate at which this GPU blends pixels into an RGBA16F target.

A raster step's samples are counted in one frame of its configuration after the timed ones
(app/bench/measure.py ``counted_samples``: GL_SAMPLES_PASSED in the step's own timer scope),
so its rate is samples / median ms. The particle draws (``BLENDED_STEPS``) blend "over" into
the HDR image (RGBA16F), as the probe does, so they are set beside the probe's full-screen rate
of the same size; a draw far below it is bound by something else (vertex work, primitive setup,
small triangles, the fragment shader's shading), which the probe's "quads" pattern and
the particles' own rows tell apart. The other raster steps (the G-buffer, the shadow map, the
fragment composite and output) write without blending into other formats: their rates are
shown, not set against the probe.
"""
from __future__ import annotations

from app.bench.configs import COUNTED_SUITES
from app.bench.lookup import fmt, row, scope_ms, section, spread, table_head

BLENDED_STEPS = ("particles.draw", "particles.edge_refine")


def _probe_rate(doc: dict, size) -> float | None:
    """The full-screen probe's G pixels/s at ``size``, else at the largest size measured."""
    rows = [r for r in doc.get("blend_rate") or [] if r["pattern"] == "fullscreen" and r.get("g_pixels_per_s")]
    same = [r for r in rows if tuple(r["size"]) == tuple(size)]
    pick = same or sorted(rows, key=lambda r: r["size"][0] * r["size"][1])[-1:]
    return pick[0]["g_pixels_per_s"] if pick else None


def _rows(doc: dict) -> list[tuple[dict, str]]:
    """(configuration, step): every blended particle step of the particles and frame suites, and
    the other raster steps of the first frame configuration (they do not depend on the particles)."""
    out = []
    frame_rows = [c for c in doc["configs"] if c["suite"] == "frame" and c.get("samples")]
    for c in doc["configs"]:
        if c["suite"] in COUNTED_SUITES and c.get("samples"):
            out += [(c, s) for s in BLENDED_STEPS if s in c["samples"] and scope_ms(c, s)]  # timed (ms > 0)
    if frame_rows:
        first = frame_rows[0]
        out += [(first, s) for s in first["samples"] if s not in BLENDED_STEPS and scope_ms(first, s)]
    return out


def fill_rate_tables(doc: dict) -> list[str]:
    probes = doc.get("blend_rate") or []
    if not probes:
        return []
    out = section('Blend-rate probe (shaders/bench/blend.frag: one colour blended "over" into RGBA16F)', "size",
                  "pattern", "median ms [p10–p90]>", "G pixels/s>")
    out += [row(f"{r['size'][0]}x{r['size'][1]}", r["pattern"], spread(r), fmt(r["g_pixels_per_s"], ".4g")) for r in probes]
    rows = _rows(doc)
    if not rows:
        return out
    out += ["", "Raster steps by samples passed (one counted frame each; the particle draws set beside the "
                "full-screen probe of their size, the others shown alone):", "",
            *table_head("configuration", "step", "M samples>", "per frame pixel>", "step ms>", "G samples/s>",
                        "% of probe>")]
    for c, step in rows:
        n, ms = c["samples"][step], scope_ms(c, step)
        w, h = c["settings"]["render.size"]
        rate = n / (ms * 1e-3) / 1e9
        probe = _probe_rate(doc, (w, h)) if step in BLENDED_STEPS else None
        out.append(row(c["label"], step, f"{n / 1e6:.4g}", f"{n / (w * h):.3g}", fmt(ms), f"{rate:.4g}",
                       f"{100 * rate / probe:.0f}%" if probe else "—"))
    return out
