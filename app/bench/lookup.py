"""Reading a results document: a measured configuration by its settings (the talk's PSM and
SSAO configurations among them), a scope's median, a target row "at most so many ms", and the
number formats that the targets and the tables share, and the Markdown cells and table heads of
tables.md (app/bench/report.py, particle_paths.py, frame_suite.py)."""
from __future__ import annotations

from app.bench.configs import SSAO_COMPARED, TALK, TALK_PSM, json_value
from app.profile import at_reference

PER_INTERLEAVE = ("ssao.group_shape", "ssao.sample_order")  # "auto" in a query: the reference, as at_reference says


def find_config(doc: dict, suite: str, scene: str | None = None, **swept) -> dict | None:
    """The first measured configuration of ``suite`` (and ``scene``) whose settings match;
    a setting ``a.b`` is spelled ``a__b``."""
    want = {k.replace("__", "."): json_value(v) for k, v in swept.items()}
    for c in doc["configs"]:
        if c["suite"] != suite or (scene is not None and c["scene"] != scene) or not c.get("scopes"):
            continue
        if all(c["settings"].get(k) == v or (k in PER_INTERLEAVE and v == "auto" and at_reference(c["settings"], k))
               for k, v in want.items()):
            return c
    return None


def scope_ms(cfg: dict | None, scope: str) -> float | None:
    """The median ms of a scope (or a suite total) of a configuration; None if not measured."""
    if cfg is None:
        return None
    stats = cfg["scopes"].get(scope) or cfg["totals"].get(scope) or {}
    return stats.get("median_ms")


def talk_psm(doc, scene, coverage, voxelize="compute", **extra) -> dict | None:
    """The talk's PSM configuration (256³ rgba8, its coverage mask) as measured on ``scene``;
    ``extra`` overrides settings (``psm__resolution=512``). Raster voxelization with the
    compute clear unless ``psm__clear`` says otherwise."""
    want = {**{k.replace(".", "__"): v for k, v in TALK_PSM.items()}, "psm__coverage": coverage,
            "psm__voxelize": voxelize, "psm__coverage_tiles": TALK.coverage_tiles, **extra}
    if voxelize == "raster" and "psm__clear" not in extra:
        want["psm__clear"] = "compute"
    return find_config(doc, "psm", scene, **want)


def talk_ssao(doc, size, interleave, path, layer_fetch="texture", fused=False, normal_fetch="layers",
              group_shape="auto", sample_order="auto") -> dict | None:
    """An SSAO configuration at the compared kernel (SSAO_COMPARED); ``layer_fetch`` and
    ``fused`` apply to the compute path's interleaved variants only, ``normal_fetch`` to the
    interleaved ones, ``group_shape`` to compute."""
    variant = path == "compute" and interleave > 1
    return find_config(doc, "ssao", "default", render__size=size, ssao__interleave=interleave, ssao__path=path,
                       ssao__layer_fetch=layer_fetch if variant else "texture",
                       ssao__fused_interleave=fused if variant else False,
                       ssao__normal_fetch=normal_fetch if interleave > 1 else "layers",
                       ssao__group_shape=group_shape if path == "compute" else "auto", ssao__sample_order=sample_order,
                       ssao__radius_px=SSAO_COMPARED["ssao.radius_px"], ssao__samples=SSAO_COMPARED["ssao.samples"])


def ratio(a, b):
    return a / b if a is not None and b else None


def limit_row(name, cfg, scope, most_ms, baseline_text) -> dict:
    """A target "``scope`` of ``cfg`` takes at most ``most_ms``"."""
    ms = scope_ms(cfg, scope)
    return {"target": name, "goal": f"<= {most_ms:g} ms", "measured": ms, "unit": "ms",
            "baseline": baseline_text, "ratio": ratio(most_ms, ms),
            "met": None if ms is None else ms <= most_ms, "config": cfg["label"] if cfg else None}


def count_text(n: int) -> str:
    """A particle count as the targets name it: 8192 -> ``8K``, 1000000 -> ``1M``."""
    return f"{n >> 10}K" if n < 1_000_000 else f"{n // 1_000_000}M"


def fmt(x, spec=".3f") -> str:
    return "—" if x is None else format(x, spec)


def fmt_ms(x) -> str:
    return fmt(x, ".3f")


def pct(x) -> str:
    return "—" if x is None else f"{x:.1%}"


def spread(stats: dict) -> str:
    """``median [p10–p90]`` in ms (a dash for each one a merged row lacks)."""
    return f"{fmt_ms(stats.get('median_ms'))} [{fmt_ms(stats.get('p10_ms'))}–{fmt_ms(stats.get('p90_ms'))}]"


def cell(cfg, scope) -> str:
    """A scope's (or total's) ``median [p10–p90]`` of a configuration, or a dash."""
    if cfg is None:
        return "—"
    stats = cfg["scopes"].get(scope) or cfg["totals"].get(scope)
    if not stats or stats.get("median_ms") is None:
        return "—"
    return spread(stats)


def row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def section(title: str, *columns: str) -> list[str]:
    """A second-level heading and the head of its table."""
    return ["", f"## {title}", "", *table_head(*columns)]


def table_head(*columns: str) -> list[str]:
    """A Markdown table's header and rule; a column named with a trailing ``>`` is right-aligned."""
    names = [c.removesuffix(">") for c in columns]
    rule = ["---:" if c.endswith(">") else "---" for c in columns]
    return ["| " + " | ".join(names) + " |", "| " + " | ".join(rule) + " |"]


def psm_size_text(resolution: int, depth: int) -> str:
    """``256³``, or ``512²x256`` where depth and resolution differ."""
    return f"{resolution}³" if resolution == depth else f"{resolution}²x{depth}"


TALK_PSM_SIZE = psm_size_text(TALK.psm_resolution, TALK.psm_depth)  # "256³"
TALK_PARTICLES = f"{TALK.particles >> 10}K large particles"  # as the talk says it

# (scope, label, the talk's figure for it) of the steps the tables and plots show.
PSM_STEPS = (("psm.clear", "clear", "clear_ms"), ("psm.voxelize", "render (voxelize)", "voxelize_ms"),
             ("psm.propagate", "propagation", "propagate_ms"))
SSAO_STEPS = (("ssao.deinterleave", "deinterleave", "deinterleave_ms"), ("ssao.ao", "SSAO", "ao_ms"),
              ("ssao.interleave", "interleave", "interleave_ms"))
