"""tables.md's "Particle paths" table (issue 16): every particle path of the particles suite
(particles.resolution, particles.edge_refine, particles.blend) beside the full-res raster draw of
the same load and size, with its steps, the tiled blend's bins and the error of app/bench/accuracy.py."""
from __future__ import annotations

from app.bench.configs import PATH_STEPS
from app.bench.lookup import cell, fmt, pct, row, section


def _finite(x) -> str:
    return fmt(x if x == x else None, ".2f")  # NaN: no pixel to average (a full-res path has no low-res tiles)


def particle_paths_table(doc: dict) -> list[str]:
    """Issue 16: each particle path beside the full-res raster draw of the same load and size."""
    def load(c):
        return c["settings"]["particles.count"], c["settings"]["particles.radius"], str(c["settings"]["render.size"])

    measured = [c for c in doc["configs"] if c["suite"] == "particles"]
    paths = {load(c) for c in measured if c["accuracy"]["metric"] == "particles_mean_abs_255"}
    rows = [c for c in measured if load(c) in paths]
    if not rows:
        return []
    out = section("Particle paths against the full-res raster draw", "path", "particles ms>",
                   *(s.removeprefix("particles.") + " ms>" for s in PATH_STEPS), "tiled bins MiB>", "mean /255>",
                   "p99>", "> 2/255>", "edge mean>")
    for c in rows:
        a = c["accuracy"] if c["accuracy"]["metric"] == "particles_mean_abs_255" else {"value": 0.0}
        bins = (c.get("particles_memory_bytes") or {}).get("particles.tiled_bytes")
        out.append(row(c["label"], cell(c, "particles.total"), *(cell(c, s) for s in PATH_STEPS),
                        fmt(None if bins is None else bins / (1 << 20), ".2f"), fmt(a.get("value"), ".2f"),
                        fmt(a.get("p99"), ".1f"), pct(a.get("off_2_255")), _finite(a.get("edge_mean"))))
    return out + ["", "Errors: final image, max over RGB, over the pixels particles cover (app/passes/particles_error.py); "
                  "the full-res raster rows of geometry-shader quads are the reference (0), the vertex-quads rows "
                  "(particles.expand = vertex) are measured against them."]
