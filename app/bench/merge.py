"""``psmlab bench --merge A/results.json B/results.json ... --out DIR``: one results document from
runs of different suites on the same GPU (a sweep split over several calls of a machine with a
time limit per command, as docs/gpu-sweep.sh does), with the targets and tables recomputed over
all of them, so that a target whose figures come from two suites (issue 16's particle paths from
the particles suite, its whole frames from the frame suite) is judged.

Refused, with the file named: a file that is not a bench results document, runs on different GPUs
(renderer strings differ), different frame or warm-up counts, or a suite measured in two of the
runs (which of the two would a target take?). Figures of merged runs are still comparable only
where they come from the same run: each configuration keeps its run in ``merged_from``. Where
the SSAO run did not fit the texture-cache model (``--no-fit``, as the GPU sweep runs it, or a
time limit), the merge fits it from the merged rows, on the machine that merges.
"""
from __future__ import annotations

import json
from pathlib import Path

from app.bench.calibration import fit_document
from app.bench.targets import check_targets
from app.errors import PsmlabError

_LISTS = ("configs", "bandwidth", "texture_rate", "cpu")
_OPTIONAL_LISTS = ("blend_rate", "atomic_rate")  # absent from documents written before their probes
_REQUIRED = ("tool", "date", "device", "suites", "frames", "warmup", *_LISTS)


def load_results(path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise PsmlabError(f"--merge {path}: cannot read it ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PsmlabError(f"--merge {path}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("tool") != "psmlab bench":
        raise PsmlabError(f"--merge {path}: not a psmlab bench results document (no \"tool\": \"psmlab bench\")")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise PsmlabError(f"--merge {path}: a results document without {', '.join(missing)}")
    _check_types(path, doc)
    return doc


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _list_of(kind):
    return lambda v: isinstance(v, list) and all(isinstance(x, kind) for x in v)


# What merge_results and the tables then read of each field, checked so that a document edited
# by hand (or another tool's) is refused by field, not by a TypeError deep in the merge: the
# dates are compared, the suites looked up, the rows copied key by key.
_FIELD_TYPES = {
    "date": (lambda v: isinstance(v, str), "a string (an ISO date)"),
    "device": (lambda v: isinstance(v, dict) and isinstance(v.get("renderer", ""), str),
               'an object whose "renderer" is a string'),
    "suites": (_list_of(str), "a list of suite names"),
    "frames": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number of frames"),
    "warmup": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number of frames"),
    "notes": (_list_of(str), "a list of strings"),
    "command": (lambda v: v is None or isinstance(v, str), "a string"),
    "interrupted": (lambda v: v is None or isinstance(v, str), "a string or null"),
    "wall_s": (lambda v: v is None or _is_number(v), "a number of seconds"),
    "cache_fit": (lambda v: isinstance(v, dict), "an object"),
    "cache_model": (_list_of(dict), "a list of objects"),
    **{key: (_list_of(dict), "a list of objects (rows)") for key in (*_LISTS, *_OPTIONAL_LISTS)},
}
_STR = (lambda v: isinstance(v, str), "a string")
_OBJ = (lambda v: isinstance(v, dict), "an object")
_INT = (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number")
_MS = (lambda v: v is None or _is_number(v), "a number or null")
_SIZE = (lambda v: isinstance(v, list) and len(v) in (2, 3) and all(_INT[0](x) for x in v), "[width, height(, layers)]")
_PROBE = {"id": _STR, "scope": _STR, "size": _SIZE, "pattern": _STR, "median_ms": _MS, "p10_ms": _MS, "p90_ms": _MS}
# The keys of each row that the targets and tables read (a configuration row: app/bench/measure.py new_row).
_ROW_KEYS = {
    "configs": {"id": _STR, "suite": _STR, "scene": _STR, "label": _STR, "settings": _OBJ, "swept": _OBJ,
                "scopes": _OBJ, "totals": _OBJ},
    "bandwidth": {"id": _STR, "scope": _STR, "bytes_copied": _INT, "gb_per_s": _MS, "median_ms": _MS},
    "cpu": {"id": _STR, "scene": _STR, "particles": _INT, "settings": _OBJ, "frame": _OBJ, "parts": _OBJ},
    **{key: _PROBE for key in ("texture_rate", *_OPTIONAL_LISTS)},
}


def _check_types(path, doc: dict) -> None:
    """Refuse a field of the wrong type, naming it and what it must be."""
    for key, (ok, what) in _FIELD_TYPES.items():
        if key in doc and not ok(doc[key]):
            raise PsmlabError(f'--merge {path}: field "{key}" is {_shown(doc[key])}, expected {what}')
    for field, keys in _ROW_KEYS.items():
        for i, row in enumerate(doc.get(field, [])):
            for key, (ok, what) in keys.items():
                if key not in row or not ok(row[key]):
                    got = "missing" if key not in row else _shown(row[key])
                    raise PsmlabError(f'--merge {path}: field "{field}"[{i}].{key} is {got}, expected {what}')


def _shown(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _same(docs, paths, key, what: str):
    values = {json.dumps(d[key], sort_keys=True) for d in docs}
    if len(values) > 1:
        seen = ", ".join(f"{p}: {d[key] if key != 'device' else d[key].get('renderer')}" for p, d in zip(paths, docs))
        raise PsmlabError(f"--merge: the runs differ in {what} ({seen}); only runs of one GPU and one frame count merge")


def merge_results(paths) -> dict:
    """The merged document of the results files ``paths`` (at least two)."""
    paths = [Path(p) for p in paths]
    if len(paths) < 2:
        raise PsmlabError("--merge needs at least two results.json files")
    docs = [load_results(p) for p in paths]
    _same(docs, paths, "device", "GPU")
    _same(docs, paths, "frames", "timed frames")
    _same(docs, paths, "warmup", "warm-up frames")
    owner = {}
    for p, d in zip(paths, docs):
        for suite in d["suites"]:
            if suite in owner:
                raise PsmlabError(f"--merge: suite {suite} is in both {owner[suite]} and {p}; merge runs of different suites")
            owner[suite] = p
    merged = {"tool": "psmlab bench", "device": docs[0]["device"], "frames": docs[0]["frames"],
              "warmup": docs[0]["warmup"], "quick": any(d.get("quick") for d in docs),
              "date": min(d["date"] for d in docs),
              "command": "psmlab bench --merge " + " ".join(str(p) for p in paths),
              "suites": [s for d in docs for s in d["suites"]],
              "interrupted": "; ".join(f"{p}: {d['interrupted']}" for p, d in zip(paths, docs) if d.get("interrupted")) or None,
              "wall_s": round(sum(float(d.get("wall_s") or 0) for d in docs), 2),
              "merged_from": [{"file": str(p), "date": d["date"], "suites": d["suites"], "command": d.get("command")}
                              for p, d in zip(paths, docs)],
              "notes": [f"{p}: {n}" for p, d in zip(paths, docs) for n in d.get("notes", [])]}
    for key in (*_LISTS, *_OPTIONAL_LISTS):
        merged[key] = [{**row, "merged_from": str(p)} for p, d in zip(paths, docs) for row in d.get(key, [])]
    ssao = next((d for d in docs if "ssao" in d["suites"]), None)
    merged["cache_fit"] = ssao.get("cache_fit", {}) if ssao else {}
    merged["cache_model"] = ssao.get("cache_model", []) if ssao else []
    if ssao is not None and "r2" not in merged["cache_fit"]:  # not fitted where it ran (--no-fit, a time limit)
        merged["cache_fit"], merged["cache_model"] = fit_document(merged["configs"], docs[0]["device"].get("renderer", ""),
                                                                  merged["quick"])
        merged["notes"].append("cache model fitted by --merge from the merged SSAO rows (app/bench/calibration.py)")
    merged["targets"] = check_targets(merged)
    return merged
