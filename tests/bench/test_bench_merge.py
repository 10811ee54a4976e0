"""psmlab bench --merge: runs of different suites on one GPU become one document whose targets are
judged over all of them (checked against check_targets of the whole hand-made sweep), and every
input that cannot merge is refused by name, exit 2, nothing written."""
from __future__ import annotations

import functools
import json
import os
import subprocess
import sys

import pytest
from bench_hand_made import hand_made_run
from hypothesis import HealthCheck, given, settings, strategies as st

from app import ROOT
from app.bench import merge
from app.bench.merge import merge_results
from app.errors import PsmlabError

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


# --- fields of the wrong type: refused by field, never a TypeError / KeyError of the merge -------

WRONG_TYPES = [
    ("suites", 5, 'field "suites" is 5'),
    ("suites", "psm", 'field "suites" is "psm"'),  # a string iterated as its letters
    ("configs", [1, 2], 'field "configs" is [1, 2]'),
    ("configs", "abc", 'field "configs" is "abc"'),
    ("configs", [{"foo": 1}], 'field "configs"[0].id is missing'),
    ("date", 5, 'field "date" is 5'),
    ("device", "llvmpipe", 'field "device" is "llvmpipe"'),
    ("device", {"renderer": 5}, 'field "device" is {"renderer": 5}'),
    ("notes", 5, 'field "notes" is 5'),
    ("notes", [5], 'field "notes" is [5]'),
    ("frames", "5", 'field "frames" is "5"'),
    ("wall_s", "abc", 'field "wall_s" is "abc"'),
    ("cache_fit", 5, 'field "cache_fit" is 5'),
    ("cpu", [{"foo": 1}], 'field "cpu"[0].id is missing'),
    ("bandwidth", [{"id": "b", "scope": "b", "bytes_copied": "many"}], 'field "bandwidth"[0].bytes_copied is "many"'),
    ("texture_rate", [{"foo": 1}], 'field "texture_rate"[0].id is missing'),
    ("atomic_rate", 7, 'field "atomic_rate" is 7'),
]


@pytest.mark.parametrize("key, value, message", WRONG_TYPES, ids=[f"{k}={v!r}" for k, v, _ in WRONG_TYPES])
def test_merge_refuses_a_field_of_the_wrong_type_by_name(tmp_path, key, value, message):
    _, paths = _split(tmp_path)
    doc = json.loads(paths[1].read_text())
    doc[key] = value
    paths[1].write_text(json.dumps(doc))
    with pytest.raises(PsmlabError) as info:
        merge_results(paths)
    assert str(info.value).startswith(f"--merge {paths[1]}: {message}, expected "), str(info.value)


def test_merge_through_the_cli_refuses_a_wrong_type_with_exit_2(tmp_path):
    _, paths = _split(tmp_path)
    doc = json.loads(paths[0].read_text())
    doc["configs"] = [1, 2]
    paths[0].write_text(json.dumps(doc))
    proc = _cli("--merge", *map(str, paths), "--out", str(tmp_path / "out"), "--no-plots")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == f'psmlab: error: --merge {paths[0]}: field "configs" is [1, 2], expected a list of objects (rows)'
    assert not (tmp_path / "out").exists()


_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
                     max_leaves=6)
_FIELDS = ["date", "device", "suites", "frames", "warmup", "notes", "command", "interrupted", "wall_s", "quick",
           "cache_fit", "cache_model", "configs", "bandwidth", "texture_rate", "cpu", "blend_rate", "atomic_rate"]
_ROW_KEYS = ["id", "suite", "scene", "label", "settings", "swept", "scopes", "totals", "scope", "size", "pattern",
             "bytes_copied", "gb_per_s", "median_ms", "particles", "frame", "parts"]


@functools.lru_cache(maxsize=1)
def _split_texts() -> tuple:
    """_split's three documents as JSON, made once (hand_made_run takes a second)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        return tuple(p.read_text() for p in _split(Path(tmp))[1])


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, 2), field=st.sampled_from(_FIELDS), row_key=st.none() | st.sampled_from(_ROW_KEYS),
       value=_json)
def test_merge_of_any_json_value_in_any_field_merges_or_is_refused(tmp_path_factory, monkeypatch, which, field,
                                                                   row_key, value):
    """A value put in a field, or in one key of a field's first row: the merge and its tables
    come out whole, or the refusal is a PsmlabError naming the file; never another exception.
    (The cache-model fit a spoilt cache_fit asks for is minutes of CPU: its result is made up.)"""
    from app.bench.report import write_results

    monkeypatch.setattr(merge, "fit_document", lambda configs, gpu, quick: ({"note": "not fitted"}, []))
    tmp = tmp_path_factory.mktemp("merge")
    paths = [tmp / name for name in SUITE_OF]
    docs = [json.loads(text) for text in _split_texts()]
    doc = docs[which]
    if row_key is not None and isinstance(doc.get(field), list) and doc[field] and isinstance(doc[field][0], dict):
        doc[field][0][row_key] = value
    else:
        doc[field] = value
    for path, d in zip(paths, docs):
        path.write_text(json.dumps(d))
    try:
        merged = merge_results(paths)
    except PsmlabError as exc:
        assert str(exc).startswith(f"--merge {paths[which]}: ") or str(exc).startswith("--merge: "), str(exc)
        return
    write_results(merged, tmp / "out", plots=False)
