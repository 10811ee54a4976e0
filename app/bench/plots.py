"""Plots of a bench run's results document (matplotlib, an optional extra:
``pip install 'psmlab[plots]'``); the talk's bars come from app/bench/talk_figures.toml.

  psm_pareto.png, ssao_pareto.png   error vs GPU ms of every configuration, Pareto front marked
  psm_talk_bars.png                 PSM 256³ 8K: clear / voxelize / propagate, talk vs here
  techniques_pareto_ms.png          every particle-shadow technique (psm.mode): error vs GPU ms, per scene
  techniques_pareto_memory.png      the same against GPU memory
``write_technique_plots`` (``psmlab accuracy --suite techniques --plots DIR``) draws, from the
accuracy table alone, techniques_memory.png (cloud error vs memory) and techniques_ray.png
(T along one light ray per scene, each technique against the exact reference).
  ssao_talk_bars.png                SSAO 4x4 vs full-res at the talk's sizes, talk vs here
"""
from __future__ import annotations

import io
from pathlib import Path

from app.bench.configs import TALK, TALK_SIZES
from app.bench.lookup import PSM_STEPS, SSAO_STEPS, TALK_PARTICLES, TALK_PSM_SIZE, scope_ms, talk_psm, talk_ssao
from app.bench.stats import pareto_front
from app.fileio import atomic_write_bytes
from app.shadows.accuracy import ray_profiles, technique_label

_AXES = {"ms": "GPU ms (psm.total, median)", "memory": "GPU memory (MiB)"}

COLORS = ("#8da0cb", "#66c2a5", "#fc8d62")  # one per step


def write_plots(doc: dict, folder) -> tuple[list, str]:
    """(paths written, a note for the user: why some or all plots were skipped, or '')."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return [], "matplotlib is not installed: no plots (install the optional extra: pip install 'psmlab[plots]')"
    folder = Path(folder)
    paths, skipped = [], []
    for suite, group in (("psm", "scene"), ("ssao", "size")):
        fig = _pareto_figure(plt, doc, suite, group)
        if fig is None:
            skipped.append(f"{suite}_pareto.png (no {suite.upper()} configuration has both a time and an error)")
        else:
            paths.append(_save(plt, fig, folder / f"{suite}_pareto.png"))
    for axis in ("ms", "memory"):
        fig = _technique_figure(plt, _technique_bench_points(doc, axis), _AXES[axis], "bench accuracy (RMSE, all points)",
                                f"{doc['device'].get('renderer')} — {doc['date'][:10]}")
        if fig is None:
            skipped.append(f"techniques_pareto_{axis}.png (no technique configuration has both a {axis} and an error)")
        else:
            paths.append(_save(plt, fig, folder / f"techniques_pareto_{axis}.png"))
    for name, make in (("psm_talk_bars.png", _psm_bars), ("ssao_talk_bars.png", _ssao_bars)):
        fig = make(plt, doc)
        if fig is None:
            skipped.append(f"{name} (the talk's configurations were not measured)")
        else:
            paths.append(_save(plt, fig, folder / name))
    return paths, ("skipped plots: " + "; ".join(skipped)) if skipped else ""


def _save(plt, fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _points(doc, suite):
    out = []
    for c in doc["configs"]:
        if c["suite"] != suite or not c.get("totals"):
            continue
        ms = (c["totals"].get(f"{suite}.total") or {}).get("median_ms")
        err = c["accuracy"]["value"]
        if ms is not None and err is not None:
            out.append((c, ms, err))
    return out


def _pareto_figure(plt, doc, suite, group):
    pts = _points(doc, suite)
    if not pts:
        return None
    key = (lambda c: c["scene"]) if group == "scene" else (lambda c: "x".join(map(str, c["settings"]["render.size"])))
    groups = list(dict.fromkeys(key(c) for c, _, _ in pts))
    fig, axes = plt.subplots(1, len(groups), figsize=(6.2 * len(groups), 4.8), squeeze=False)
    for ax, g in zip(axes[0], groups):
        sub = [p for p in pts if key(p[0]) == g]
        series = _series(suite, [c for c, _, _ in sub])
        for name in dict.fromkeys(series):
            xs = [ms for (c, ms, e), s in zip(sub, series) if s == name]
            ys = [e for (c, ms, e), s in zip(sub, series) if s == name]
            ax.scatter(xs, ys, s=18, alpha=0.75, label=name)
        front = pareto_front([(ms, e) for _, ms, e in sub])
        fx = [sub[i][1] for i in front]
        fy = [sub[i][2] for i in front]
        ax.step(fx, fy, where="post", color="black", linewidth=1.0, label="Pareto front")
        ax.scatter(fx, fy, s=70, facecolors="none", edgecolors="black")
        for i in front:
            ax.annotate(_short(sub[i][0]), (sub[i][1], sub[i][2]), fontsize=6, xytext=(3, 3), textcoords="offset points")
        xs_all = [p[1] for p in sub]
        if min(xs_all) > 0 and max(xs_all) / min(xs_all) > 20:
            ax.set_xscale("log")
        ys_pos = [p[2] for p in sub if p[2] > 0]
        if ys_pos and len(ys_pos) == len(sub) and max(ys_pos) / min(ys_pos) > 20:
            ax.set_yscale("log")
        ax.set_xlabel(f"GPU ms ({suite}.total, median)")
        ax.set_ylabel(sub[0][0]["accuracy"]["metric"])
        ax.set_title(f"{suite.upper()} {g}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{doc['device'].get('renderer')} — {doc['date'][:10]}", fontsize=9)
    fig.tight_layout()
    return fig


def _series(suite, configs) -> list[str]:
    out = []
    for c in configs:
        s = c["settings"]
        if suite == "psm":
            out.append(s["psm.mode"] if s["psm.mode"] != "psm" else
                       f"{s['psm.format']}{' coverage' if s['psm.coverage'] else ''}")
        else:
            n = s["ssao.interleave"]
            out.append(f"{'full-res' if n == 1 else f'{n}x{n}'} {s['ssao.path']}")
    return out


def _short(c) -> str:
    s = c["settings"]
    if c["suite"] == "psm":
        return f"{s['psm.resolution']}²x{s['psm.depth']}" if s["psm.mode"] == "psm" else technique_label(s)
    return f"r{s['ssao.radius_px']:g} s{s['ssao.samples']}"


def _stack(ax, x, parts, labels, colors, show_labels):
    bottom = 0.0
    for v, lab, col in zip(parts, labels, colors):
        ax.bar(x, v or 0.0, bottom=bottom, color=col, label=lab if show_labels else None, width=0.7)
        bottom += v or 0.0
    ax.annotate(f"{bottom:.3f}", (x, bottom), ha="center", va="bottom", fontsize=7)


def _parts(value, steps) -> list:
    """A bar's step times: the talk's figures (a tuple) or a measured configuration's medians."""
    return list(value) if isinstance(value, tuple) else [scope_ms(value, scope) for scope, _, _ in steps]


def _draw_bars(ax, bars, steps, legend_bar: int, fontsize: int, title: str) -> None:
    """Stacked bars of step times, one per (name, the talk's tuple or a configuration)."""
    labels = [label for _, label, _ in steps]
    for x, (_, value) in enumerate(bars):
        _stack(ax, x, _parts(value, steps), labels, COLORS, x == legend_bar)
    ax.set_xticks(range(len(bars)), [b[0] for b in bars], fontsize=fontsize)
    ax.set_ylabel("GPU ms (median)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=fontsize)


def _psm_bars(plt, doc):
    here = {cov: talk_psm(doc, "dense", cov) for cov in (False, True)}
    if not any(here.values()):
        return None
    talk = {cov: tuple(getattr(TALK.psm[cov], figure) for _, _, figure in PSM_STEPS) for cov in (False, True)}
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    bars = [(f"talk {TALK.gpu}\nno opt", talk[False]), ("here\ncoverage off", here[False]),
            (f"talk {TALK.gpu}\ncoverage opt", talk[True]), ("here\ncoverage on", here[True])]
    _draw_bars(ax, bars, PSM_STEPS, 0, 8, f"PSM {TALK_PSM_SIZE}, {TALK_PARTICLES} — {doc['device'].get('renderer')}")
    fig.tight_layout()
    return fig


def _ssao_bars(plt, doc):
    if not any(talk_ssao(doc, size, n, path) for size in TALK_SIZES for n in (1, 4) for path in ("raster", "compute")):
        return None
    fig, axes = plt.subplots(1, len(TALK_SIZES), figsize=(11, 4.4), squeeze=False)
    for ax, size in zip(axes[0], TALK_SIZES):
        talk = TALK.ssao[size]
        bars = [("talk\nfull-res", (0.0, talk.full_res_ms, 0.0)),
                ("talk\n4x4", tuple(getattr(talk, figure) for _, _, figure in SSAO_STEPS))]
        for path in ("raster", "compute"):
            bars += [(f"{path}\nfull-res", talk_ssao(doc, size, 1, path)), (f"{path}\n4x4", talk_ssao(doc, size, 4, path))]
        _draw_bars(ax, bars, SSAO_STEPS, 1, 7, f"SSAO {size[0]}x{size[1]}")
    fig.suptitle(f"talk: {TALK.gpu}; here: {doc['device'].get('renderer')}", fontsize=9)
    fig.tight_layout()
    return fig


# --- every particle-shadow technique -----------------------------------------------------

def _technique_bench_points(doc, axis: str) -> list[dict]:
    """Bench configurations of the psm suite as {scene, series (psm.mode), label, x, y}."""
    out = []
    for c in doc["configs"]:
        if c["suite"] != "psm" or c["accuracy"].get("value") is None:
            continue
        if axis == "ms":
            x = (c.get("totals", {}).get("psm.total") or {}).get("median_ms")
        else:
            x = None if c.get("memory_bytes") is None else c["memory_bytes"] / (1 << 20)
        if x is not None:
            s = c["settings"]
            out.append({"scene": c["scene"], "series": s["psm.mode"], "label": technique_label(s), "x": x,
                        "y": c["accuracy"]["value"]})
    return out


def _technique_figure(plt, pts: list[dict], xlabel: str, ylabel: str, title: str):
    """One panel per scene: each technique a colour, the Pareto front (lower x and error) marked."""
    if not pts:
        return None
    scenes = list(dict.fromkeys(p["scene"] for p in pts))
    fig, axes = plt.subplots(1, len(scenes), figsize=(5.2 * len(scenes), 4.6), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        sub = [p for p in pts if p["scene"] == scene]
        for series in dict.fromkeys(p["series"] for p in sub):
            mine = [p for p in sub if p["series"] == series]
            ax.scatter([p["x"] for p in mine], [p["y"] for p in mine], s=20, alpha=0.8, label=series)
        front = pareto_front([(p["x"], p["y"]) for p in sub])
        ax.step([sub[i]["x"] for i in front], [sub[i]["y"] for i in front], where="post", color="black",
                linewidth=1.0, label="Pareto front")
        for i in front:
            ax.annotate(sub[i]["label"], (sub[i]["x"], sub[i]["y"]), fontsize=6, xytext=(3, 3), textcoords="offset points")
        xs = [p["x"] for p in sub]
        if min(xs) > 0 and max(xs) / min(xs) > 20:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(scene)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def write_technique_plots(rows: list[dict], scenes: dict, base_settings: dict, folder) -> tuple[list, str]:
    """From ``psmlab accuracy --suite techniques``: techniques_memory.png (cloud RMSE against
    GPU memory, from ``rows``) and techniques_ray.png (app/shadows/accuracy.py: ray_profiles)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return [], "matplotlib is not installed: no plots (install the optional extra: pip install 'psmlab[plots]')"
    folder = Path(folder)
    pts = [{"scene": r["scene"], "series": r["mode"], "label": r["label"], "x": r["memory_bytes"] / (1 << 20),
            "y": r["cloud_rmse"]} for r in rows if r.get("memory_bytes")]
    paths = []
    fig = _technique_figure(plt, pts, _AXES["memory"], "cloud RMSE |T - T_ref|",
                            "every technique: error inside the cloud against GPU memory (psmlab accuracy --suite techniques)")
    if fig is not None:
        paths.append(_save(plt, fig, folder / "techniques_memory.png"))
    profiles = ray_profiles(scenes, base_settings)
    fig, axes = plt.subplots(1, len(profiles), figsize=(5.2 * len(profiles), 4.2), squeeze=False)
    for ax, (scene, (z, exact, curves)) in zip(axes[0], profiles.items()):
        ax.plot(z, exact, color="black", linewidth=2.0, label="exact (float64)")
        for label, t in curves.items():
            ax.plot(z, t, linewidth=1.0, label=label)
        ax.set_xlabel("depth along the light (0, 1: the particles' near and far sides)")
        ax.set_ylabel("transmittance T")
        ax.set_title(f"{scene}: a light ray through the cloud")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    paths.append(_save(plt, fig, folder / "techniques_ray.png"))
    return paths, ""
