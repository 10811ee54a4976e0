"""app/bench/calibration.py: the cache model's fit on synthetic times made from a known cache
(the fit must find that cache and its coefficients, R² ~ 1), noise (R² drops, no prediction),
the non-negative least squares against closed forms, and what the report says of a fit."""
from __future__ import annotations

import json

import numpy as np
import pytest
from bench_hand_made import hand_made_run

from app.bench.calibration import (MIN_OBSERVATIONS, Observation, calibrate, candidate_caches, fit_cache_model,
                                   modeled_misses, nonnegative_fit, observations)
from app.bench.report import tables_markdown, write_results
from app.ssao.cache_fit import PREDICTS_R2, CacheFit, load_fit
from app.ssao.cache_model import CacheConfig

REGION = 24  # px: small enough for a test, large enough that the caches differ
SIZE = (192, 120)


def _synthetic(rng=None, noise_ms=0.0):
    obs = [Observation(SIZE, n, r, s, 2 if n == 2 else 4, "spiral", 0.0)
           for n in (1, 2, 4) for r in (8.0, 40.0) for s in (8, 16)]
    caches = candidate_caches(capacities_kib=(2, 8), ways=(2, 8), lines=((4, 2), (8, 4)))
    truth = 5
    misses = modeled_misses(obs, [caches[truth]], REGION)[0]
    ms = 0.02 + 1e-6 * np.array([o.fetches for o in obs]) + 2e-5 * misses  # 1 ns per fetch, 20 ns per miss
    if rng is not None:
        ms = ms + rng.normal(0.0, noise_ms, len(ms))
    return [Observation(o.size, o.interleave, o.radius_px, o.samples, o.jitter_tile, o.order, float(t))
            for o, t in zip(obs, ms)], caches, truth


def test_candidates_have_the_capacity_they_say():
    for kib in (16, 64):
        for cfg in candidate_caches(capacities_kib=(kib,)):
            assert cfg.capacity_bytes == kib * 1024 and cfg.set_grid[0] >= cfg.set_grid[1]


def test_nonnegative_fit_matches_closed_forms():
    x = np.arange(10.0)
    cols = np.stack([np.ones(10), x, x ** 2], axis=1)
    coef, r2 = nonnegative_fit(cols, 2.0 + 3.0 * x)
    assert coef == pytest.approx([2.0, 3.0, 0.0], abs=1e-9) and r2 == pytest.approx(1.0)
    # a falling line: the slope may not go negative, the best is the mean (R² 0)
    coef, r2 = nonnegative_fit(cols[:, :2], 10.0 - x)
    assert coef == pytest.approx([5.5, 0.0]) and r2 == pytest.approx(0.0, abs=1e-12)


def test_the_fit_finds_the_cache_the_times_were_made_with():
    obs, caches, truth = _synthetic()
    fit = fit_cache_model(obs, "synthetic", caches, REGION)
    assert fit.config() == caches[truth]
    assert fit.r2 > 0.9999 and fit.predicts and fit.r2_without_cache < fit.r2
    assert fit.ms_fixed == pytest.approx(0.02, rel=1e-6)
    assert fit.ns_per_fetch == pytest.approx(1.0, rel=1e-6) and fit.ns_per_miss == pytest.approx(20.0, rel=1e-6)
    assert "synthetic" in fit.label() and fit.region_px == REGION
    assert CacheFit.from_json(fit.to_json()) == fit


def test_noise_lowers_r2_until_the_fit_no_longer_predicts():
    clean = fit_cache_model(_synthetic()[0], "synthetic", _synthetic()[1], REGION).r2
    spread = np.std([o.ao_ms for o in _synthetic()[0]])
    r2 = [fit_cache_model(_synthetic(np.random.default_rng(7), k * spread)[0], "synthetic", _synthetic()[1], REGION).r2
          for k in (0.1, 3.0)]
    assert clean > r2[0] > r2[1] and r2[1] < PREDICTS_R2


def test_too_few_times_are_said_not_fitted():
    obs = _synthetic()[0][:MIN_OBSERVATIONS - 1]
    with pytest.raises(ValueError, match="at least"):
        fit_cache_model(obs, "synthetic")
    assert "not fitted" in calibrate([], "x")["note"]


def test_observations_are_the_main_compute_sweep_with_the_effective_tile():
    doc = hand_made_run()
    obs = observations(doc["configs"])
    assert len(obs) >= 54
    assert {o.interleave for o in obs} == {1, 2, 4} and all(o.jitter_tile == 2 for o in obs if o.interleave == 2)
    assert {(7680, 4320), (1920, 1200), (2560, 1600)} <= {o.size for o in obs}
    assert {o.order for o in obs} == {"spiral", "rows", "angle"}


def test_report_shows_hit_rates_only_beside_a_predicting_fit(tmp_path):
    doc = hand_made_run()
    md = tables_markdown(doc)
    assert "| 1920x1200 | 38% | 10.0% | — | 67% | 70.0% |" in md and "fitted on hand-made" in md
    written = write_results(doc, tmp_path, plots=False)
    assert CacheFit.from_json((tmp_path / "cache_fit.json").read_text()).gpu == "hand-made"
    assert load_fit(written["cache_fit"]) is not None
    doc["cache_fit"] = {**doc["cache_fit"], "r2": 0.4, "predicts": False}
    md = tables_markdown(doc)
    assert "does not predict" in md and "| 1920x1200 | 38% |" not in md
    (tmp_path / "bad.json").write_text(json.dumps({**doc["cache_fit"]}))
    assert load_fit(tmp_path / "bad.json") is None  # kept, but it does not predict: nothing shown
    assert load_fit(tmp_path / "absent.json", shipped=None) is None
    # No kept fit: the shipped one (an H200's, 2026-12-25), which predicts and names its source.
    shipped = load_fit(tmp_path / "absent.json")
    assert shipped is not None and shipped.gpu.startswith("NVIDIA H200") and shipped.r2 >= PREDICTS_R2
    assert "2026-12-25" in shipped.label() and "shipped" in shipped.label()
    assert load_fit(written["cache_fit"]).source == ""  # a kept fit comes first, unlabelled as shipped


def test_report_states_the_ratios_beyond_the_l2():
    md = tables_markdown(hand_made_run())
    # hand-made: AO = 3.0 (full-res) or 1.0 (interleaved) ms x pixels / 1920x1200 x 0.1 (compute), steps 0.01
    full, four = 3.0 * 7680 * 4320 / (1920 * 1200) * 0.1, 7680 * 4320 / (1920 * 1200) * 0.1 + 0.02
    assert "## SSAO beyond the L2: 7680x4320, compute" in md
    assert f"| full-res / 4x4 | {full / four:.2f} | {full / four:.2f} | >= 3 |" in md
    assert "| 2x2 / 4x4 | 1.00 | 1.00 | > 1: 4x4 faster than 2x2 |" in md
    assert "| 7680x4320 | 4x4 |" in md  # the normals table
    assert "ssao.group_shape" in md and "ssao.sample_order" in md  # the tuning table


@pytest.mark.parametrize("stop_in", ["sweep", "fit"])
def test_a_time_limit_keeps_the_run_and_drops_only_the_fit(ctx, monkeypatch, stop_in):
    """SIGTERM (KeyboardInterrupt in the bench) during the SSAO sweep: no fit is started (it
    takes minutes); during the fit: the document is still written, with a note."""
    import argparse
    import io

    from app import DEFAULT_SCENE
    from app.bench import run

    def stop(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "texture_rate_probe", lambda *a, **kw: [])
    if stop_in == "sweep":
        monkeypatch.setattr(run, "run_gpu_suite", stop)
        monkeypatch.setattr(run, "fit_document", lambda *a: pytest.fail("fitted after an interrupt"))
    else:
        monkeypatch.setattr(run, "run_gpu_suite", lambda *a, **kw: None)
        monkeypatch.setattr(run, "fit_document", stop)
    args = argparse.Namespace(scene=str(DEFAULT_SCENE), preset=None, assignments=[], time=None, size=None, quick=True)
    doc = run.run_bench(ctx, args, ("ssao",), quick=True, frames=1, warmup=0, stream=io.StringIO())
    assert "interrupted" in doc["cache_fit"]["note"] and doc["cache_model"] == []
    assert "interrupted" in tables_markdown(doc)


def test_no_fit_leaves_the_fit_to_merge(ctx, monkeypatch):
    """--no-fit: the SSAO sweep is measured, no fit is started, and the note says who fits it."""
    import argparse
    import io

    from app import DEFAULT_SCENE
    from app.bench import run

    monkeypatch.setattr(run, "texture_rate_probe", lambda *a, **kw: [])
    monkeypatch.setattr(run, "run_gpu_suite", lambda *a, **kw: None)
    monkeypatch.setattr(run, "fit_document", lambda *a: pytest.fail("fitted despite --no-fit"))
    args = argparse.Namespace(scene=str(DEFAULT_SCENE), preset=None, assignments=[], time=None, size=None, quick=True,
                              no_fit=True)
    doc = run.run_bench(ctx, args, ("ssao",), quick=True, frames=1, warmup=0, stream=io.StringIO())
    assert doc["interrupted"] is None and doc["cache_model"] == []
    assert "--no-fit" in doc["cache_fit"]["note"] and "--merge" in doc["cache_fit"]["note"]
