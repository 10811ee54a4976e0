"""Calibrating the texture-cache model (app/ssao/cache_model.py) against measured AO-step times
(issue 14 item 4): fit the model's free parameters (cache size, ways, line or sector size) so
that its modeled misses explain the times of the bench's SSAO sweep (size x radius x samples x
interleave), and say how well (R²).

For each candidate cache the model runs over every measured configuration's kernel (the same
centre region as everywhere, MODEL_REGION_PX; the configuration's jitter tile and sample order)
and gives misses per pixel; scaled to the image, with the depth fetches (pixels x samples), a
linear time model is fitted by least squares with non-negative coefficients:

    AO step ms = ms_fixed + ns_per_fetch * fetches + ns_per_miss * misses

The candidate with the highest R² is the fit; beside it the R² without the miss term says how
much the cache model adds. A fit predicts when R² >= PREDICTS_R2 (app/ssao/cache_fit.py); where
it does not, the bench's report says so and shows no modeled hit rates.
"""
from __future__ import annotations

import itertools
import json
from dataclasses import dataclass

import numpy as np

from app.bench.configs import SSAO_COMPARED, TALK_SIZES
from app.profile import at_reference
from app.ssao.cache_fit import PREDICTS_R2, CacheFit
from app.ssao.cache_model import (MODEL_REGION_PX, CacheConfig, centre_region, interleaved_trace, modeled_hit_rates,
                                  stats_of_trace)
from app.ssao.params import SsaoParams

MIN_OBSERVATIONS = 6  # three coefficients and a cache: fewer rows cannot say anything


@dataclass(frozen=True)
class Observation:
    """One measured AO step: its configuration and median time."""

    size: tuple[int, int]
    interleave: int
    radius_px: float
    samples: int
    jitter_tile: int
    order: str
    ao_ms: float

    @property
    def fetches(self) -> float:
        return float(self.size[0] * self.size[1] * self.samples)


def candidate_caches(capacities_kib=(16, 32, 64, 128), ways=(4, 16), lines=((4, 2), (8, 4))) -> list[CacheConfig]:
    """The candidates the fit chooses among: 32- or 128-byte lines (a sector, or a whole line),
    4 or 16 ways, 16 to 128 KiB (an L1 texture cache per SM of the talk's GPU up to an H100's)."""
    out = []
    for kib, w, line in itertools.product(capacities_kib, ways, lines):
        sets = kib * 1024 // (w * line[0] * line[1] * 4)
        gy = 1 << (max(sets.bit_length() - 1, 0) // 2)  # sets as a 2D grid, x at least y
        out.append(CacheConfig(line_texels=line, set_grid=(sets // gy, gy), ways=w))
    return out


def observations(configs: list[dict]) -> list[Observation]:
    """The bench's compute AO steps of the main sweep (texture fetches, separate interleave, the
    tuned shape and order): one Observation each."""
    out = []
    for c in configs:
        s = c.get("settings", {})
        stats = c.get("scopes", {}).get("ssao.ao") or {}
        if (c.get("suite") != "ssao" or s.get("ssao.path") != "compute" or stats.get("median_ms") is None
                or s.get("ssao.layer_fetch") != "texture" or s.get("ssao.fused_interleave")
                or s.get("ssao.normal_fetch", "layers") != "layers" or not at_reference({"ssao.group_shape": "auto", **s}, "ssao.group_shape")):
            continue
        params = SsaoParams(interleave=int(s["ssao.interleave"]), path="compute", radius_px=float(s["ssao.radius_px"]),
                            samples=int(s["ssao.samples"]), jitter_tile=int(s["ssao.jitter_tile"]),
                            sample_order=s.get("ssao.sample_order", "auto"))
        out.append(Observation(tuple(s["render.size"]), params.interleave, params.radius_px, params.samples,
                               params.kernel().tile, params.order, float(stats["median_ms"])))
    return out


def modeled_misses(obs: list[Observation], caches: list[CacheConfig], region_px: int = MODEL_REGION_PX) -> np.ndarray:
    """(caches, observations): modeled misses of each AO step over its whole image (the model
    runs once per distinct kernel and size: the sweep measures some twice)."""
    out = np.zeros((len(caches), len(obs)))
    done: dict[tuple, int] = {}
    for j, o in enumerate(obs):
        key = (o.size, o.interleave, o.radius_px, o.samples, o.jitter_tile, o.order)
        if key in done:
            out[:, j] = out[:, done[key]]
            continue
        done[key] = j
        region = centre_region(o.size, region_px)
        (x, y, layer, step, sm), tex_size = interleaved_trace(o.size, o.interleave, o.radius_px, o.samples, region,
                                                              jitter_tile=o.jitter_tile, order=o.order)
        scale = o.size[0] * o.size[1] / (region[2] * region[3])
        for i, cfg in enumerate(caches):
            st = stats_of_trace(x, y, layer, step, sm, tex_size, cfg)
            out[i, j] = (st.queries - st.hits) * scale
    return out


def nonnegative_fit(columns: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares t ~ columns @ coef with coef >= 0 (an exhaustive active set: few columns);
    returns (coef, R²)."""
    k = columns.shape[1]
    best = (np.zeros(k), -np.inf)
    ss_tot = float(((t - t.mean()) ** 2).sum())
    for used in itertools.product((True, False), repeat=k):
        idx = [i for i in range(k) if used[i]]
        if not idx:
            continue
        scale = np.abs(columns[:, idx]).max(axis=0)  # conditioning: fetches are ~1e8, 1 is 1
        scale[scale == 0] = 1.0
        sol = np.linalg.lstsq(columns[:, idx] / scale, t, rcond=None)[0] / scale
        if np.any(sol < 0):
            continue
        coef = np.zeros(k)
        coef[idx] = sol
        ss_res = float(((t - columns @ coef) ** 2).sum())
        r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else 0.0)
        if r2 > best[1]:
            best = (coef, r2)
    return best


def fit_cache_model(obs: list[Observation], gpu: str, caches: list[CacheConfig] | None = None,
                    region_px: int = MODEL_REGION_PX) -> CacheFit:
    """The candidate cache whose modeled misses best explain the measured times."""
    if len(obs) < MIN_OBSERVATIONS:
        raise ValueError(f"{len(obs)} AO-step times: the fit needs at least {MIN_OBSERVATIONS}")
    caches = caches or candidate_caches()
    misses = modeled_misses(obs, caches, region_px)
    t = np.array([o.ao_ms for o in obs])
    fetches = np.array([o.fetches for o in obs])
    ones = np.ones(len(obs))
    _, r2_plain = nonnegative_fit(np.stack([ones, fetches], axis=1), t)
    fits = [nonnegative_fit(np.stack([ones, fetches, m], axis=1), t) for m in misses]
    best = int(np.argmax([r2 for _, r2 in fits]))
    (c0, c_fetch, c_miss), r2 = fits[best]
    cfg = caches[best]
    return CacheFit(gpu=gpu, r2=float(r2), r2_without_cache=float(r2_plain), observations=len(obs),
                    line_texels=cfg.line_texels, set_grid=cfg.set_grid, ways=cfg.ways, ms_fixed=float(c0),
                    ns_per_fetch=float(c_fetch * 1e6), ns_per_miss=float(c_miss * 1e6), region_px=region_px)


def calibrate(configs: list[dict], gpu: str) -> dict:
    """The results document's ``cache_fit``: the fit (as CacheFit's fields, with ``predicts``),
    or a note saying why there is none."""
    obs = observations(configs)
    if len(obs) < MIN_OBSERVATIONS:
        return {"note": f"cache model not fitted: {len(obs)} compute AO-step times measured, the fit needs at least "
                        f"{MIN_OBSERVATIONS} (the full SSAO sweep, without --quick, measures enough)"}
    fit = fit_cache_model(obs, gpu)
    return {**json.loads(fit.to_json()), "predicts": fit.predicts, "label": fit.label()}


def modeled_cache(sizes, fit: dict) -> list[dict]:
    """Modeled texture-cache hit rates of the SSAO depth fetches (app/ssao/cache_model.py:
    a model, not a measurement; OpenGL exposes no cache counters) at the compared kernel, with
    the cache this run's times were fitted to; none where the fit does not predict."""
    if not fit.get("predicts"):
        why = fit.get("note") or f"R² {fit['r2']:.3f} < the {PREDICTS_R2:g} a prediction needs"
        return [{"note": f"no modeled texture-cache hit rates: the cache model does not predict this GPU's AO-step "
                         f"times ({why})"}]
    cfg = CacheFit.from_dict(fit).config()
    radius, samples = SSAO_COMPARED["ssao.radius_px"], SSAO_COMPARED["ssao.samples"]
    return [{"size": list(size), "radius_px": radius, "samples": samples, "fitted": fit["label"],
             "hit_rates": [{"interleave": n, "hit_rate": float(h)} for n, h in
                           modeled_hit_rates(size, radius_px=radius, samples=samples, cfg=cfg).items()]}
            for size in sizes]


def fit_document(configs: list[dict], gpu: str, quick: bool) -> tuple[dict, list[dict]]:
    """A results document's ``cache_fit`` and ``cache_model`` from its configurations: what a
    bench run with the SSAO suite ends with, and what ``--merge`` computes where the run did not
    fit (``--no-fit``, or interrupted), on whatever machine merges."""
    fit = calibrate(configs, gpu)
    return fit, modeled_cache(TALK_SIZES if not quick else ((128, 80),), fit)
