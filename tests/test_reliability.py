"""Issue 7: bad files and bad --set values are refused with a message that names the file,
line (where TOML gives one), key, value and what is allowed, exit code 2 and no traceback;
files psmlab writes are written atomically and an unwritable place leaves the old file whole.

The command-line cases run the real CLI in a subprocess; each bad input must fail before a GL
context exists, so each run costs only a Python start.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.errors import PsmlabError, SceneError, SettingsError
from app.fileio import atomic_write_bytes, atomic_write_text
from app.scene import load_scene
from app.settings import Settings, load_preset, save_preset

ROOT = Path(__file__).resolve().parent.parent


def psmlab(*args, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "app", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def assert_refused(result, *words):
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    # one line, argparse's refusals too (no usage block before it)
    assert result.stderr.strip().startswith("psmlab: error: ") and len(result.stderr.strip().splitlines()) == 1, result.stderr
    for w in words:
        assert w in result.stderr, (w, result.stderr)


# --- bad scene and preset files, in process (fast) -------------------------------------------

SCENE_CASES = [
    # (file text, words the message must hold)
    ("[camera\ndistance = 3\n", ["TOML syntax error", "line 1"]),
    ("[camera]\nzoom = 2\n", ["[camera]", "unknown key 'zoom'", "allowed:", "distance"]),
    ("[camera]\ndistance = \"far\"\n", ["'distance'", "'far'", "finite number"]),
    ("[camera]\nfov = nan\n", ["'fov'", "nan", "finite number in [1, 170]"]),
    ("[light]\ndirection = [0.0, -inf, 0.0]\n", ["'direction'", "-inf", "finite numbers"]),
    ("[[emitters]]\ncount = -5\n", ["[[emitters]] #1", "'count'", "-5", "integer"]),
    ("[[emitters]]\ncount = 1_000_000_000_000\n", ["'count'", "1000000000000", "integer in [0"]),
    ("[[emitters]]\ncount = 2.5\n", ["'count'", "2.5", "integer"]),
    ("[settings]\npsm.resolution = 100\n", ["[settings]", "'psm.resolution'", "100", "32 | 64 | 128"]),
    ("[settings]\nssao.radius_px = inf\n", ["'ssao.radius_px'", "inf", "float in [0, 512]"]),
    ("[settings]\nbogus.key = 1\n", ["unknown setting 'bogus.key'"]),
    ("emitters = 3\n", ["'emitters'", "array of tables"]),
]


@pytest.mark.parametrize("text, words", SCENE_CASES)
def test_bad_scene_files_are_refused_with_file_key_value_and_allowed(tmp_path, text, words):
    path = tmp_path / "bad_scene.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert str(path) in message
    for w in words:
        assert w in message, (w, message)


PRESET_CASES = [
    ("[psm\n", ["TOML syntax error", "line 1"]),
    ("[psm]\nresolutoin = 128\n", ["unknown setting 'psm.resolutoin'", "psm.resolution"]),
    ("[ssao]\nsamples = \"many\"\n", ["'ssao.samples'", "'many'", "int in [4, 32]"]),
    ("[ssao]\nradius_px = nan\n", ["'ssao.radius_px'", "nan", "float in [0, 512]"]),
    ("[particles]\ncount = 1_000_000_000_000\n", ["'particles.count'", "1000000000000", "int in [0, 16000000]"]),
    ("[particles]\ncount = -1\n", ["'particles.count'", "-1"]),
    ("[render]\nsize = [0, 10]\n", ["'render.size'", "WxH"]),
    ("[light]\ndirection = [0, 0, 0]\n", ["'light.direction'", "not all zero"]),
    ("\xff\xfe\x00garbage", ["cannot read preset"]),
]


@pytest.mark.parametrize("text, words", PRESET_CASES)
def test_bad_presets_are_refused_and_leave_the_settings_as_they_were(tmp_path, text, words):
    path = tmp_path / "bad_preset.toml"
    path.write_bytes(text.encode("latin-1"))
    base = Settings({"psm.resolution": 64})
    before = base.copy()
    with pytest.raises(SettingsError) as info:
        load_preset(path, base)
    message = str(info.value)
    assert str(path) in message
    for w in words:
        assert w in message, (w, message)
    assert base == before


@pytest.mark.parametrize("make", ["missing", "directory", "name_too_long"])
def test_missing_file_or_directory_is_refused(tmp_path, make):
    path = tmp_path / ("a" * 300 + ".toml" if make == "name_too_long" else "scene.toml")
    if make == "directory":
        path.mkdir()
    # a name over NAME_MAX: stat() raised OSError (Errno 36) out of path.exists()
    word = {"missing": "no such", "directory": "is a directory", "name_too_long": "File name too long"}[make]
    with pytest.raises(SceneError, match=word):
        load_scene(path)
    with pytest.raises(SettingsError, match=word):
        load_preset(path)


# --- the command line: exit code 2, the message, no traceback, no GL context -------------

@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    files = {
        "syntax.toml": "[camera]\ndistance = 3\nfov = = 2\n",
        "nan_scene.toml": "[camera]\nfov = nan\n",
        "huge_count.toml": "[[emitters]]\ncount = 1_000_000_000_000\n",
        "unknown_preset.toml": "[ssao]\nradious_px = 3\n",
        "inf_preset.toml": "[render]\nexposure = inf\n",
    }
    for name, text in files.items():
        (d / name).write_text(text)
    (d / "folder.toml").mkdir()
    return d


CLI_CASES = [
    (["--scene", "{d}/syntax.toml"], ["syntax.toml", "TOML syntax error", "line 3"]),
    (["--scene", "{d}/nan_scene.toml"], ["nan_scene.toml", "'fov' = nan", "[1, 170]"]),
    (["--scene", "{d}/huge_count.toml"], ["huge_count.toml", "'count' = 1000000000000"]),
    (["--scene", "{d}/missing.toml"], ["missing.toml", "no such scene file"]),
    (["--scene", "{d}/folder.toml"], ["folder.toml", "is a directory"]),
    (["--preset", "{d}/unknown_preset.toml"], ["unknown_preset.toml", "unknown setting 'ssao.radious_px'", "ssao.radius_px"]),
    (["--preset", "{d}/inf_preset.toml"], ["inf_preset.toml", "'render.exposure' = inf", "[0.01, 16]"]),
    (["--set", "ssao.radious_px=3"], ["--set", "unknown setting 'ssao.radious_px'"]),
    (["--set", "ssao.samples=lots"], ["--set", "'ssao.samples' = 'lots'", "int in [4, 32]"]),
    (["--set", "ssao.radius_px=1e9"], ["'ssao.radius_px' = '1e9'", "float in [0, 512]"]),
    (["--set", "particles.count=1000000000000"], ["'particles.count'", "int in [0, 16000000]"]),
    (["--set", "psm.resolution"], ["expected KEY=VALUE"]),
    (["--scene", "{d}/" + "a" * 300 + ".toml"], ["aaaa.toml: cannot read scene file: File name too long"]),
    (["--preset", "{d}/" + "a" * 300 + ".toml"], ["aaaa.toml: cannot read preset: File name too long"]),
]


@pytest.mark.parametrize("args, words", CLI_CASES, ids=[" ".join(a)[:60] for a, _ in CLI_CASES])
def test_cli_refuses_bad_input_with_exit_code_2_and_no_traceback(bad_files, tmp_path, args, words):
    out = tmp_path / "never.png"
    result = psmlab("capture", "--out", out, *(a.format(d=bad_files) for a in args))
    assert_refused(result, *words)
    assert not out.exists()
    assert result.stdout == ""


def test_cli_settings_lists_the_schema():
    result = psmlab("settings")
    assert result.returncode == 0, result.stderr
    assert "`ssao.radius_px`" in result.stdout and "`psm.resolution`" in result.stdout


def test_cli_unknown_option_and_command_exit_2_without_traceback():
    assert_refused(psmlab("capture", "--out", "x.png", "--no-such-option"),
                   "capture: unrecognized arguments: --no-such-option", "`psmlab capture --help`")
    assert_refused(psmlab("settings", "--bogus"), "settings: unrecognized arguments: --bogus")
    assert_refused(psmlab("capture", "--size"), "capture: argument --size: expected one argument")
    assert_refused(psmlab("no-such-command"), "invalid choice")


# --- atomic writes ------------------------------------------------------------------------

def _leftovers(folder: Path, name: str):
    return [p.name for p in folder.iterdir() if p.name != name]


def test_atomic_write_replaces_the_file_whole(tmp_path):
    path = tmp_path / "preset.toml"
    atomic_write_text(path, "old = 1\n")
    atomic_write_text(path, "new = 2\n")
    assert path.read_text() == "new = 2\n"
    assert _leftovers(tmp_path, path.name) == []


@pytest.mark.parametrize("place", ["parent_is_a_file", "proc", "target_is_a_directory"])
def test_write_to_an_unwritable_place_raises_and_keeps_the_old_file(tmp_path, place):
    old = tmp_path / "keep.toml"
    old.write_text("old = 1\n")
    if place == "parent_is_a_file":
        target = old / "preset.toml"  # root or not, a regular file is no folder
    elif place == "proc":
        target = Path("/proc/psmlab_cannot_write_here.toml")
    else:
        target = tmp_path / "folder"
        target.mkdir()
    with pytest.raises(PsmlabError, match="cannot write") as info:
        atomic_write_bytes(target, b"new = 2\n")
    assert str(target) in str(info.value)
    assert old.read_text() == "old = 1\n"
    assert sorted(_leftovers(tmp_path, old.name)) == (["folder"] if place == "target_is_a_directory" else [])
    if place == "target_is_a_directory":
        assert list(target.iterdir()) == []


@pytest.mark.parametrize("below", ["x.png", "sub/x.png", "sub/deeper/x.png"])
def test_a_file_where_a_folder_should_be_is_named_as_the_reason(tmp_path, below):
    """`--out ok.png/x.png` said "File exists" (mkdir's errno), and ok.png/sub/x.png "Not a
    directory" without saying which: the reason is that ok.png is a regular file."""
    blocker = tmp_path / "ok.png"
    blocker.write_bytes(b"an image")
    target = blocker / below
    with pytest.raises(PsmlabError) as info:
        atomic_write_bytes(target, b"new")
    assert str(info.value) == f"cannot write {target}: {blocker} is not a directory"
    assert blocker.read_bytes() == b"an image" and _leftovers(tmp_path, blocker.name) == []


def test_save_preset_to_an_unwritable_place_is_a_psmlab_error(tmp_path):
    blocker = tmp_path / "presets"
    blocker.write_text("a file where the folder should be")
    with pytest.raises(PsmlabError, match="cannot write"):
        save_preset(Settings(), blocker / "mine.toml")
    assert blocker.read_text() == "a file where the folder should be"


@pytest.mark.parametrize("fail", ["replace", "fsync", "interrupt"])
def test_a_failure_mid_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, fail):
    path = tmp_path / "preset.toml"
    save_preset(Settings({"psm.resolution": 64}), path)
    before = path.read_bytes()

    def disk_full(*a, **k):
        raise OSError(28, "No space left on device")

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    target = {"replace": "replace", "fsync": "fsync", "interrupt": "fsync"}[fail]
    monkeypatch.setattr(os, target, interrupted if fail == "interrupt" else disk_full)
    expected = KeyboardInterrupt if fail == "interrupt" else PsmlabError
    with pytest.raises(expected):
        save_preset(Settings({"psm.resolution": 128}), path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert load_preset(path)["psm.resolution"] == 64
    assert _leftovers(tmp_path, path.name) == []


# --- transmittance and export-particles: bad points files, an --out of another format ------

def _npy(array) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


POINTS_CASES = [
    # (file bytes, words the message must hold)
    (lambda: b"", ["the file is empty", "(M, 3)"]),  # np.load raised EOFError
    (lambda: _npy(np.full((2, 3), 1e300)), ["beyond float32's range", "3.403e+38"]),
    (lambda: _npy(np.array([[0.0, -3.5e38, 0.0]])), ["beyond float32's range"]),
    (lambda: _npy(np.zeros((100, 3)))[:200], ["cannot read a .npy array"]),
    (lambda: _npy(np.array([[0.0, float("nan"), 0.0]])), ["NaN or Inf"]),
]


@pytest.mark.parametrize("make, words", POINTS_CASES, ids=["empty", "1e300", "-3.5e38", "truncated", "nan"])
def test_bad_points_files_are_refused_by_name_without_a_warning(tmp_path, make, words):
    import warnings

    from app.commands.transmittance import load_points

    path = tmp_path / "points.npy"
    path.write_bytes(make())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cast to inf on the way to the GPU warned and went on
        with pytest.raises(PsmlabError) as info:
            load_points(path)
    assert str(info.value).startswith(f"--points {path}: ")
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_points_at_float32s_largest_value_are_accepted(tmp_path):
    from app.commands.transmittance import load_points

    path = tmp_path / "edge.npy"
    path.write_bytes(_npy(np.array([[np.finfo(np.float32).max, -np.finfo(np.float32).max, 0.0]], np.float32)))
    assert load_points(path).shape == (1, 3)


OUT_SUFFIX_CASES = [
    (["transmittance", "--points", "{d}/points.npy", "--out", "{d}/T.png"], "T.png", ".npy"),
    (["transmittance", "--points", "{d}/empty.npy", "--out", "{d}/T.npy"], "T.npy", "empty.npy: the file is empty"),
    (["export-particles", "--out", "{d}/e.png"], "e.png", ".npz"),
    (["export-particles", "--out", "{d}/e.npy"], "e.npy", ".npz"),
    (["compare", "--out", "{d}/c.jpg"], "c.jpg", ".png"),
]


@pytest.mark.parametrize("args, out, word", OUT_SUFFIX_CASES, ids=[" ".join(a[:1] + a[-1:]) for a, _, _ in OUT_SUFFIX_CASES])
def test_cli_refuses_an_out_of_another_format_or_an_empty_points_file(tmp_path, args, out, word):
    """T.png held .npy bytes and e.png an .npz archive; refused before any GL context."""
    np.save(tmp_path / "points.npy", np.zeros((4, 3)))
    (tmp_path / "empty.npy").write_bytes(b"")
    result = psmlab(*(a.format(d=tmp_path) for a in args))
    assert_refused(result, word)
    if word.startswith("."):
        assert f"--out {tmp_path / out}: expected a {word} file name" in result.stderr
    assert not (tmp_path / out).exists()


# --- standard output that cannot be written: a full disk, a reader that left -----------------

def _psmlab_to(stdout, *args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "app", *map(str, args)], cwd=ROOT, env=env, stdout=stdout,
                          stderr=subprocess.PIPE, text=True, timeout=60)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("args", [["settings"], ["--version"]], ids=["settings (13 KB)", "--version (one line)"])
def test_a_full_standard_output_is_one_line_and_exit_2(args):
    """print() raised OSError (a traceback); a short output failed only at the interpreter's
    final flush ("Exception ignored", exit 120)."""
    with open("/dev/full", "w") as full:
        result = _psmlab_to(full, *args)
    assert result.returncode == 2, result.stderr
    assert result.stderr == "psmlab: error: cannot write to standard output: No space left on device\n"


def test_a_reader_that_left_ends_the_command_quietly():
    """`psmlab settings | head -1` once head has gone: BrokenPipeError was a traceback, exit 1.
    Now as a tool that SIGPIPE ends: nothing on stderr, 141 (128 + SIGPIPE)."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first write
    try:
        result = _psmlab_to(write_end, "settings")
    finally:
        os.close(write_end)
    assert result.returncode == 141 and result.stderr == "", result.stderr


def test_standard_output_that_works_is_untouched(tmp_path):
    with open(tmp_path / "schema.md", "w") as f:
        result = _psmlab_to(f, "settings")
    assert result.returncode == 0 and result.stderr == ""
    assert (tmp_path / "schema.md").read_text() == psmlab("settings").stdout
