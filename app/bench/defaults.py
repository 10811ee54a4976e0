"""The defaults a run decides (issue 14 item 5, issue 16 item 4): for each setting whose default
is to be "the path measured fastest at equal output on the GPU machine", the value this run
measured fastest beside the default the code has now, so a run says by itself whether a default
holds or must change, and a later run on other hardware says it again.

Each decision compares only variants whose outputs the tests hold equal (bit for bit on llvmpipe,
or within rounding where noted), at one size, by one scope:
- SSAO (4x4, the compared kernel, at ``SSAO_SIZE``, total of its steps): ``ssao.path`` raster vs
  compute; ``ssao.normal_fetch`` layers vs full (``layers_oct`` is a trade of 2e-4 rad, not equal
  output, so it is shown in its own table and never picked here); ``ssao.fused_interleave``.
- SSAO's work-group shape and sample order per interleave factor (the AO step at
  ``TUNING_SIZES[0]``): app/ssao/params.py ``TUNED_GROUP_SHAPE`` / ``TUNED_SAMPLE_ORDER``. Every
  shape gives the same image; a sample order sums the same samples in another order (rounding).
- The full-screen passes at ``FRAME_SIZE``: each pass's fastest path at equal output
  (app/bench/screen.py), and the group shape of the compute rows fastest over both passes.
- ``psm.map_accumulate`` (the 2D depth-function maps, raster splat or binned compute sums): FOM
  K = 4 at 256² on the dense scene (float32: equal within rounding), the technique's steps
  (psm.total: the binned path's psm.bin included).
- The particle path of the default frame (the talk's 8K large particles at ``FRAME_SIZE``,
  whole-frame GPU time): the fastest path at mean error <= 2/255 where particles cover (issue 16's
  bar), against the full-res raster draw.
"""
from __future__ import annotations

from app.bench.configs import (DENSE_PARTICLES, FRAME_SIZE, GROUP_SHAPES, MAP_DECISION, OFFSCREEN_SIZES, PSM_FIXED,
                               SAMPLE_ORDERS, TALK_SIZES, TUNING_SIZES)
from app.bench.frame_suite import fastest_within_error, load_rows
from app.bench.lookup import fmt_ms, row, section, talk_ssao
from app.bench.screen import PASS_OF, equal_output, path_label, rows_for
from app.profile import AUTO, PATH_KEY_BY_NAME
from app.settings import SCHEMA_BY_KEY
from app.ssao.params import TUNED_GROUP_SHAPE, TUNED_SAMPLE_ORDER

SSAO_SIZE = TALK_SIZES[0]  # 1920x1200, the talk's size nearest the frame's 1920x1080
PARTICLE_KEYS = ("particles.resolution", "particles.edge_refine", "particles.blend", "particles.expand", "psm.fetch",
                 "psm.fetch_grid")


def stats_of(cfg: dict | None, *scopes: str) -> dict | None:
    """{median_ms, p10_ms} of a configuration's scope (or total), summed over ``scopes``; None
    where one is not measured."""
    if cfg is None:
        return None
    parts = [cfg["scopes"].get(s) or cfg["totals"].get(s) for s in scopes]
    if not all(p and p.get("median_ms") is not None for p in parts):
        return None
    return {"median_ms": sum(p["median_ms"] for p in parts), "p10_ms": sum(p.get("p10_ms", p["median_ms"]) for p in parts)}


def _pick(candidates: dict, default) -> dict:
    """A decision from {value: stats or None}: the fastest measured value by median, unless its
    median is not below the default's p10 (within the default's own spread), where the
    default stays."""
    timed = {v: st for v, st in candidates.items() if st is not None}
    best = min(timed, key=lambda v: timed[v]["median_ms"]) if timed else None
    mine = timed.get(default)
    if best is not None and mine is not None and timed[best]["median_ms"] >= mine["p10_ms"]:
        best = default
    ms = lambda v: timed[v]["median_ms"] if v in timed else None
    return {"pick": best, "pick_ms": ms(best), "default": default, "default_ms": ms(default)}


def _ssao_decisions(doc: dict, defaults: dict) -> list[tuple[str, str, dict]]:
    size = f"{SSAO_SIZE[0]}x{SSAO_SIZE[1]}"
    total = lambda **kw: stats_of(talk_ssao(doc, SSAO_SIZE, 4, **kw), "ssao.total")
    out = [("ssao.path", f"4x4 at {size}, SSAO total",
            _pick({p: total(path=p) for p in ("raster", "compute")}, defaults["ssao.path"])),
           ("ssao.normal_fetch", f"4x4 compute at {size}, SSAO total (layers_oct: not equal output)",
            _pick({v: total(path="compute", normal_fetch=v) for v in ("layers", "full")}, defaults["ssao.normal_fetch"])),
           ("ssao.fused_interleave", f"4x4 compute at {size}, SSAO total",
            _pick({v: total(path="compute", fused=v) for v in (False, True)}, defaults["ssao.fused_interleave"]))]
    w, h = TUNING_SIZES[0]
    for n in (1, 2, 4):
        ao = lambda **kw: stats_of(talk_ssao(doc, TUNING_SIZES[0], n, "compute", **kw), "ssao.ao")
        mode = "full-res" if n == 1 else f"{n}x{n}"
        out.append((f"TUNED_GROUP_SHAPE[{n}]", f"{mode} compute at {w}x{h}, AO step",
                    _pick({g: ao(group_shape=g) for g in GROUP_SHAPES}, "x".join(map(str, defaults["group_shape"][n])))))
        out.append((f"TUNED_SAMPLE_ORDER[{n}]", f"{mode} compute at {w}x{h}, AO step (same samples, summed in order)",
                    _pick({o: ao(sample_order=o) for o in SAMPLE_ORDERS}, defaults["sample_order"][n])))
    return out


def _screen_rows(doc: dict) -> list[dict]:
    return [c for c in doc["configs"] if c["suite"] == "screen" and c.get("scopes") and equal_output(c)
            and tuple(c["settings"]["render.size"]) == FRAME_SIZE]


def _screen_decisions(doc: dict, defaults: dict) -> list[tuple[str, str, dict]]:
    rows, size = _screen_rows(doc), f"{FRAME_SIZE[0]}x{FRAME_SIZE[1]}"
    out = []
    for key, scope in PASS_OF.items():
        best = {}
        for c in rows_for(key, rows):  # per path, its fastest row (compute: over the group shapes)
            path, st = c["settings"][key], stats_of(c, scope)
            if st is not None and (path not in best or st["median_ms"] < best[path]["median_ms"]):
                best[path] = st
        out.append((key, f"{scope} at {size}, at equal output", _pick({p: best.get(p) for p in ("fragment", "compute")},
                                                                      defaults[key])))
    # the shape of composite + output (the G-buffer's compute path, where chosen, shares it)
    shapes = {c["settings"]["render.screen_group_shape"]: stats_of(c, "composite", "output")
              for c in rows_for("render.composite_path", rows) if path_label(c, "render.composite_path") != "fragment"}
    out.append(("render.screen_group_shape", f"compute composite + output at {size}, at equal output",
                _pick(shapes, defaults["render.screen_group_shape"])))
    return out


def path_text(values: dict, defaults: dict) -> str:
    """A particle path as its settings, ``edge_refine`` left out at full resolution (it applies
    to half and quarter only) and ``fetch_grid`` but with psm.fetch=vertex; a key a row lacks is
    the default's."""
    get = lambda k: values.get(k, defaults[k])
    unused = {"particles.edge_refine": get("particles.resolution") == "full", "psm.fetch_grid": get("psm.fetch") != "vertex"}
    keys = [k for k in PARTICLE_KEYS if not unused.get(k, False)]
    return " ".join(f"{k.split('.')[1]}={get(k)}" for k in keys)


def _particle_decision(doc: dict, defaults: dict) -> tuple[str, str, dict]:
    # the particle paths over the default screen passes (FRAME_SCREEN_COMPUTE's row is the screen suite's question)
    rows = [c for c in load_rows(doc, "frame", DENSE_PARTICLES, FRAME_SIZE)
            if all(c["settings"].get(k, defaults[k]) == defaults[k] for k in PASS_OF)]
    best, default = fastest_within_error(rows, "gpu.total"), path_text(defaults, defaults)
    default_row = next((c for c in rows if path_text(c["settings"], defaults) == default), None)
    candidates = {path_text(c["settings"], defaults): stats_of(c, "gpu.total") for c in (best, default_row) if c is not None}
    return ("particle path", f"whole frame, 8K particles r=0.6 at {FRAME_SIZE[0]}x{FRAME_SIZE[1]}, "
                             "mean error <= 2/255", _pick(candidates, default))


def _map_decision(doc: dict, defaults: dict) -> tuple[str, str, dict]:
    rows = [c for c in load_rows(doc, "psm", DENSE_PARTICLES, PSM_FIXED["render.size"]) if c["scene"] == "dense"
            and all(c["settings"].get(k) == v for k, v in MAP_DECISION.items())]
    paths = {c["settings"].get("psm.map_accumulate", "raster"): stats_of(c, "psm.total") for c in rows}
    return ("psm.map_accumulate", "FOM K=4 at 256², dense scene, psm.total (float32: equal within rounding)",
            _pick({p: paths.get(p) for p in ("raster", "binned")}, defaults["psm.map_accumulate"]))


def _upsample_decision(doc: dict, defaults: dict) -> tuple[str, str, dict]:
    """particles.upsample_path from the half-res refined raster rows of the talk's load: the
    upsample step on each path (the same image within a float16 step)."""
    size = OFFSCREEN_SIZES[-1]
    rows = [c for c in load_rows(doc, "particles", DENSE_PARTICLES, size) if c["settings"]["particles.resolution"] == "half"
            and c["settings"]["particles.edge_refine"] and c["settings"]["particles.blend"] == "raster"
            and c["settings"].get("particles.expand", "geometry") == "geometry" and c["settings"].get("psm.fetch", "pixel") == "pixel"]
    paths = {c["settings"].get("particles.upsample_path", "fragment"): stats_of(c, "particles.upsample") for c in rows}
    return ("particles.upsample_path", f"particles.upsample, half-res refined, 8K particles r=0.6 at {size[0]}x{size[1]}",
            _pick({p: paths.get(p) for p in ("fragment", "compute")}, defaults["particles.upsample_path"]))


def current_defaults() -> dict:
    """What each decision is judged against: the schema's default, or for a path key (default
    auto, app/profile.py) its reference path, the value the bench pins it to where it is not swept;
    SSAO's per-factor references (TUNED_GROUP_SHAPE / TUNED_SAMPLE_ORDER)."""
    keys = ("ssao.path", "ssao.normal_fetch", "ssao.fused_interleave", *PASS_OF, "render.screen_group_shape",
            "psm.map_accumulate", "particles.upsample_path", *PARTICLE_KEYS)
    ref = lambda k: PATH_KEY_BY_NAME[k].reference if SCHEMA_BY_KEY[k].default == AUTO else SCHEMA_BY_KEY[k].default
    return {**{k: ref(k) for k in keys}, "group_shape": TUNED_GROUP_SHAPE, "sample_order": TUNED_SAMPLE_ORDER}


def decisions(doc: dict, defaults: dict | None = None) -> list[tuple[str, str, dict]]:
    """(setting, what decides it, {pick, pick_ms, default, default_ms}) for every decided default."""
    defaults = current_defaults() if defaults is None else defaults
    return [*_ssao_decisions(doc, defaults), *_screen_decisions(doc, defaults), _map_decision(doc, defaults),
            _upsample_decision(doc, defaults), _particle_decision(doc, defaults)]


def verdict(d: dict) -> str:
    if d["pick"] is None:
        return "not measured"
    if d["pick"] == d["default"]:
        return "holds"
    return f"**change to {d['pick']}**" if d["default_ms"] is not None else f"{d['pick']} (the default's row not measured)"


def defaults_table(doc: dict, defaults: dict | None = None) -> list[str]:
    rows = decisions(doc, defaults)
    if all(d["pick"] is None for *_, d in rows):
        return []
    out = section("Defaults this run decides (app/bench/defaults.py)", "setting", "decided by", "default now",
                  "default ms>", "fastest", "fastest ms>", "verdict")
    for key, rule, d in rows:
        out.append(row(key, rule, d["default"], fmt_ms(d["default_ms"]), "—" if d["pick"] is None else d["pick"],
                       fmt_ms(d["pick_ms"]), verdict(d)))
    return out + ["", "SSAO and the full-screen passes compare only variants whose outputs the tests hold equal; "
                      "the particle path takes issue 16's bar (mean error <= 2/255 where particles cover). "
                      "A fastest value whose median is not below the default's p10 leaves the default "
                      "(\"holds\"). A default changes only from a run on the GPU machine, named with it in "
                      "docs/benchmarks.md."]
