"""psmlab bench --merge: runs of different suites on one GPU become one document whose targets are
judged over all of them (checked against check_targets of the whole hand-made sweep), and every
input that cannot merge is refused by name, exit 2, nothing written."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from bench_hand_made import hand_made_run

from app import ROOT
from app.bench import merge
from app.bench.merge import merge_results

SUITE_OF = {"psm": ("psm",), "ssao": ("ssao",), "particles": ("particles", "frame")}


def _split(tmp_path):
    """hand_made_run() as three runs (psm + the bandwidth probe; ssao; particles + frame + cpu)."""
    whole = hand_made_run()
    paths = []
    for name, suites in SUITE_OF.items():
        doc = {**whole, "tool": "psmlab bench", "suites": list(suites) + (["cpu"] if name == "particles" else []),
               "interrupted": None, "wall_s": 1.0,
               "configs": [c for c in whole["configs"] if c["suite"] in suites],
               "bandwidth": whole["bandwidth"] if name == "psm" else [],
               "texture_rate": [], "cpu": whole["cpu"] if name == "particles" else []}
        doc.pop("targets")
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(doc))
        paths.append(path)
    return whole, paths


def test_merged_targets_equal_those_of_the_whole_sweep(tmp_path):
    whole, paths = _split(tmp_path)
    merged = merge_results(paths)
    assert len(merged["configs"]) == len(whole["configs"])
    assert [(t["target"], t["measured"], t["met"]) for t in merged["targets"]] == \
        [(t["target"], t["measured"], t["met"]) for t in whole["targets"]]
    assert {c["merged_from"] for c in merged["configs"] if c["suite"] == "frame"} == {str(paths[2])}
    assert merged["suites"] == ["psm", "ssao", "particles", "frame", "cpu"]


def _cli(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app", "bench", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def test_merge_through_the_cli_writes_the_tables(tmp_path):
    _, paths = _split(tmp_path)
    proc = _cli("--merge", *map(str, paths), "--out", str(tmp_path / "out"), "--no-plots")
    assert proc.returncode == 0, proc.stderr
    tables = (tmp_path / "out" / "tables.md").read_text()
    assert tables.count("- merged: ") == 3 and "## Whole frame by particle path (frame suite)" in tables


@pytest.mark.parametrize("spoil, message", [
    (lambda d: d["device"].update(renderer="another GPU"), "differ in GPU"),
    (lambda d: d.update(frames=7), "differ in timed frames"),
    (lambda d: d.update(suites=["psm"]), "suite psm is in both"),
    (lambda d: d.pop("configs"), "without configs"),
    (lambda d: d.update(tool="something else"), "not a psmlab bench results document"),
])
def test_merge_refuses_what_cannot_merge(tmp_path, spoil, message):
    _, paths = _split(tmp_path)
    doc = json.loads(paths[1].read_text())
    spoil(doc)
    paths[1].write_text(json.dumps(doc))
    proc = _cli("--merge", *map(str, paths), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


def test_merge_names_a_file_that_is_not_json_or_missing(tmp_path):
    _, paths = _split(tmp_path)
    paths[0].write_text("{not json")
    proc = _cli("--merge", *map(str, paths), str(tmp_path / "nope.json"), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and f"--merge {paths[0]}: not JSON" in proc.stderr and "Traceback" not in proc.stderr
    proc = _cli("--merge", str(paths[1]), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "at least two" in proc.stderr
    proc = _cli("--merge", str(paths[1]), str(tmp_path / "nope.json"), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "nope.json: cannot read it" in proc.stderr


@pytest.mark.parametrize("fitted", (True, False))
def test_merge_fits_the_cache_model_where_the_ssao_run_did_not(tmp_path, monkeypatch, fitted):
    """An SSAO run with --no-fit (as docs/gpu-sweep.sh runs it) leaves the fit to --merge: the
    merged SSAO rows go to the same fit_document the bench calls; a run that fitted keeps its fit."""
    _, paths = _split(tmp_path)
    if not fitted:
        doc = json.loads(paths[1].read_text())
        doc["cache_fit"], doc["cache_model"] = {"note": "cache model not fitted: --no-fit"}, []
        paths[1].write_text(json.dumps(doc))
    calls = []

    def fake_fit(configs, gpu, quick):
        calls.append(([c["id"] for c in configs if c["suite"] == "ssao"], gpu, quick))
        return {"r2": 0.5, "note": "fitted here"}, [{"note": "model"}]

    monkeypatch.setattr(merge, "fit_document", fake_fit)
    merged = merge_results(paths)
    ssao_ids = [c["id"] for c in json.loads(paths[1].read_text())["configs"]]
    if fitted:
        assert calls == [] and merged["cache_fit"]["r2"] == 0.95
    else:
        assert calls == [(ssao_ids, merged["device"]["renderer"], merged["quick"])]
        assert merged["cache_fit"] == {"r2": 0.5, "note": "fitted here"} and merged["cache_model"] == [{"note": "model"}]
        assert any("fitted by --merge" in n for n in merged["notes"])
