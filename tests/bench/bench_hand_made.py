"""A results document for every configuration of the full sweeps, with timings chosen by hand
(the targets and tables are checked against them; no GPU runs). A helper module, not a
conftest.py: tests/conftest.py is imported by name elsewhere and must not be shadowed."""
from __future__ import annotations

from argparse import Namespace

import numpy as np

from app import DEFAULT_SCENE
from app.bench.configs import BenchScenes, frame_configs, particle_configs, psm_configs, ssao_configs
from app.bench.measure import add_timings, new_row
from app.bench.stats import percentiles
from app.bench.targets import check_targets


# The frame suite's rows: the passes other than the particle draw (2.0 ms) and each path's
# drawing steps and error (1/255); quarter-res is the fastest but over the 2/255 the targets allow.
FRAME_REST = {"geometry": [0.2] * 5, "psm.voxelize": [0.05] * 5, "psm.propagate": [0.05] * 5, "ssao.ao": [0.1] * 5,
              "composite": [0.3] * 5, "output": [0.1] * 5, "particles.sort": [0.2] * 5, "particles.fit": [0.01] * 5,
              "simulate": [0.04] * 5, "particles.bounds": [0.05] * 5}
PATH_MS = {("full", "raster"): {"particles.draw": [2.0] * 5},
           ("full", "tiled"): {"particles.bin": [0.2] * 5, "particles.blend": [0.8] * 5},
           ("half", "raster"): {"particles.downsample_depth": [0.05] * 5, "particles.draw": [0.6] * 5,
                                "particles.upsample": [0.1] * 5, "particles.edge_refine": [0.1] * 5},
           ("quarter", "raster"): {"particles.downsample_depth": [0.05] * 5, "particles.draw": [0.2] * 5,
                                   "particles.upsample": [0.05] * 5, "particles.edge_refine": [0.1] * 5},
           ("half", "tiled"): {"particles.downsample_depth": [0.05] * 5, "particles.bin": [0.1] * 5,
                               "particles.blend": [0.4] * 5, "particles.upsample": [0.1] * 5,
                               "particles.edge_refine": [0.1] * 5}}
# The full-screen passes on their compute paths (the frame suite's FRAME_SCREEN_COMPUTE rows):
# with them the full-res tiled frame is the fastest of all, which no particle path decision may read.
SCREEN_COMPUTE_MS = {"geometry": [0.02] * 5, "composite": [0.03] * 5, "output": [0.01] * 5}
PATH_ERROR = {("full", "raster"): 0.0, ("full", "tiled"): 0.3, ("half", "raster"): 1.5, ("quarter", "raster"): 3.0,
              ("half", "tiled"): 1.6}


def path_of(values: dict) -> tuple:
    return values["particles.resolution"], values["particles.blend"]


def hand_made_run() -> dict:
    """Rows for every configuration of the full sweeps, with timings chosen by hand."""
    args = Namespace(scene=str(DEFAULT_SCENE), preset=None, assignments=[], time=None, size=None)
    scenes = BenchScenes(args)
    doc = {"configs": [], "date": "2013-03-25T00:00:00", "device": {"renderer": "hand-made", "vendor": "-", "version": "-"},
           "command": "test", "frames": 5, "warmup": 0, "quick": False, "notes": [], "cpu": [],
           "cache_fit": {"gpu": "hand-made", "r2": 0.95, "r2_without_cache": 0.5, "observations": 54,
                         "line_texels": [8, 4], "set_grid": [8, 4], "ways": 4, "ms_fixed": 0.01, "ns_per_fetch": 0.001,
                         "ns_per_miss": 0.01, "region_px": 128, "predicts": True,
                         "label": "fitted on hand-made: 16 KiB 4-way, 128-byte lines, R² 0.950"},
           "cache_model": [{"size": [1920, 1200], "radius_px": 128.0, "samples": 16,
                            "hit_rates": [{"interleave": 1, "hit_rate": 0.1}, {"interleave": 4, "hit_rate": 0.7}]}],
           "bandwidth": [{"id": "bench.copy_256MiB", "scope": "bench.copy_256MiB", "bytes_copied": 256 << 20,
                          "bytes_moved": 512 << 20, "median_ms": 0.2, "p10_ms": 0.2, "p90_ms": 0.2, "n": 5,
                          "gb_per_s": (512 << 20) / 0.2e-3 / 1e9}]}
    for i, cfg in enumerate(psm_configs(False) + ssao_configs(False) + particle_configs(False) + frame_configs(False)):
        s = scenes.settings(cfg)
        row = new_row(cfg, s, scenes.scenes[cfg.scene], i)
        v = s.as_dict()
        if cfg.suite == "psm":
            scale = (v["psm.resolution"] / 256) ** 2
            prop = 0.04 * scale / (4.0 if v["psm.coverage"] and cfg.scene == "sparse" else 1.0)
            voxelize = (0.05 if v["psm.voxelize"] == "raster" else 0.03) * scale
            samples = {"psm.voxelize": [voxelize] * 5, "psm.propagate": [prop] * 5,
                       "particles": [0.3] * 5}
            if v["psm.voxelize"] == "raster":
                samples["psm.clear"] = [0.01] * 5
            if v["psm.voxelize"] == "binned":  # binning, then the fused step (app/shadows/psm/binned.py)
                samples = {"psm.bin": [0.01 * scale] * 5, "psm.voxelize_propagate": [prop] * 5, "particles": [0.3] * 5}
        elif cfg.suite == "frame":  # FRAME_REST plus the path's drawing steps (PATH_MS)
            samples = {**FRAME_REST, **PATH_MS[path_of(v)]}
            if v["render.composite_path"] == "compute":
                samples.update(SCREEN_COMPUTE_MS)
            add_timings(row, samples)
            # the frame's own GPU time (timestamps): its scopes plus 0.1 ms no scope holds
            row["totals"]["frame.gpu"] = percentiles([row["totals"]["gpu.total"]["median_ms"] + 0.1] * 5)
            row["accuracy"] = {"metric": "particles_mean_abs_255", "value": PATH_ERROR[path_of(v)], "note": ""}
            doc["configs"].append(row)
            continue
        elif cfg.suite == "particles":  # bounds + fit + sort = 0.25 ms at 1M, growing with the count
            scale = v["particles.count"] / 1_000_000
            samples = {"particles.bounds": [0.04 * scale] * 5, "particles.fit": [0.01] * 5,
                       "particles.sort": [0.2 * scale] * 5, "particles.draw": [1.0] * 5}
            n = 1
        else:
            n = v["ssao.interleave"]
            w, h = v["render.size"]
            ao = (3.0 if n == 1 else 1.0) * w * h / (1920 * 1200) * (0.1 if v["ssao.path"] == "compute" else 1.0)
            samples = {"ssao.ao": list(np.linspace(ao * 0.9, ao * 1.1, 5))}
            if n > 1:
                samples.update({"ssao.deinterleave": [0.01] * 5, "ssao.interleave": [0.01] * 5})
        add_timings(row, samples)
        row["accuracy"] = {"metric": "rmse", "value": 1.0 / v["psm.resolution"] if cfg.suite == "psm" else 0.01 * n,
                           "note": ""}
        doc["configs"].append(row)
    doc["cpu"] = [{"id": f"cpu-00{i + 1}", "scene": "default", "particles": n, "settings": {"render.size": [640, 360]},
                   "swept": {"particles.count": n}, "frame": percentiles([1.2 * (i + 1)] * 3),
                   "parts": {"cpu.sort": percentiles([0.3] * 3), "cpu.rest": percentiles([0.9] * 3)},
                   "profile": [], "per_particle_python_calls": []} for i, n in enumerate((8192, 1_000_000))]
    doc["targets"] = check_targets(doc)
    return doc
