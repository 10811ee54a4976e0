"""app/bench/talk.py and talk_figures.toml: the shipped figures are the talk's, each cites a slide
and a line of the talk's text, and a malformed file is an error naming the file and the key."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from app import ROOT
from app.bench.talk import TALK_FILE, PsmSteps, TalkFiguresError, load_talk_figures, talk_figures
from app.errors import SettingsError

SEED = ROOT.parent / "shared" / "seed" / "particle-shadows-and-cache-efficient-post-processing.txt"
CITATION = re.compile(r"slide '([^']+)' \(seed line (\d+)\)")  # written again: the test's own reading


def test_the_shipped_figures_are_the_talks():
    talk = talk_figures()
    assert talk.gpu == "GTX 680" and talk.particles == 8192
    assert (talk.psm_resolution, talk.psm_depth, talk.coverage_tiles) == (256, 256, 8)
    assert (talk.extreme_resolution, talk.extreme_depth) == (512, 256)
    assert talk.psm[False] == PsmSteps(0.01, 0.23, 0.33, 0.58)
    assert talk.psm[True] == PsmSteps(0.01, 0.26, 0.23, 0.50)
    assert list(talk.ssao) == [(1920, 1200), (2560, 1600)]
    small, large = talk.ssao[(1920, 1200)], talk.ssao[(2560, 1600)]
    assert (small.full_res_ms, small.deinterleave_ms, small.ao_ms, small.interleave_ms, small.interleaved_ms) == (
        3.47, 0.12, 1.50, 0.12, 1.74)
    assert (large.full_res_ms, large.deinterleave_ms, large.ao_ms, large.interleave_ms, large.interleaved_ms) == (
        9.25, 0.21, 2.69, 0.24, 3.14)
    assert (small.hit_rate_full_res, small.hit_rate_4x4, large.hit_rate_full_res, large.hit_rate_4x4) == (
        0.38, 0.67, 0.32, 0.62)


def test_every_figure_cites_a_slide_and_a_line():
    talk = talk_figures()
    assert len(talk.sources) == 1 + 6 + 2 * 4 + 2 * 7
    for key, source in talk.sources.items():
        assert CITATION.search(source), (key, source)


def _renderings(value) -> set[str]:
    if isinstance(value, str):
        return {value}
    out = {str(value), f"{value:.2f}", f"{value:.0%}"}
    if isinstance(value, int) and value % 1024 == 0:
        out.add(f"{value >> 10}K")
    return out


@pytest.mark.skipif(not SEED.exists(), reason="the talk's text (shared/seed) is not beside this checkout")
def test_each_citation_points_at_its_figure_under_its_slide_title():
    lines = SEED.read_text(encoding="utf-8").splitlines()
    table = tomllib.loads(TALK_FILE.read_text(encoding="utf-8"))

    def figures(node, prefix=""):
        for k, v in node.items():
            if isinstance(v, dict) and "value" in v:
                yield prefix + k, v
            elif isinstance(v, dict):
                yield from figures(v, prefix + k + ".")

    checked = 0
    for key, fig in figures(table):
        for title, line in CITATION.findall(fig["source"]):
            text = lines[int(line) - 1]
            assert any(r in text for r in _renderings(fig["value"])), (key, line, text)
            above = [s.strip() for s in lines[max(int(line) - 16, 0):int(line) - 1]]
            assert title in above, (key, title, line)  # the slide's title stands just above
            checked += 1
    assert checked >= len(talk_figures().sources)


def _broken(tmp_path, old: str, new: str) -> Path:
    text = TALK_FILE.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "talk_figures.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("old, new, key, says", [
    ('propagate_ms = { value = 0.23,', 'propagated_ms = { value = 0.23,', "psm.coverage_opt.propagate_ms", "expected {"),
    ('ao_ms = { value = 2.69,', 'ao_ms = { value = "2.69",', "ssao.2560x1600.ao_ms", "expected a number"),
    ('particles = { value = 8192,', 'particles = { value = 8.5,', "psm.particles", "expected a whole number"),
    ('total_ms = { value = 0.58,', 'total_ms = { value = -0.58,', "psm.no_opt.total_ms", "positive"),
    ("(seed line 278)", "(seed, near the end)", "gpu", "must cite the talk's text"),
    ('[psm.no_opt]', '[psm.not_opt]', "psm.no_opt", "missing table"),
    ('[ssao.2560x1600]', '[ssao.big]', "ssao.big", "WIDTHxHEIGHT"),
    ('hit_rate_4x4 = { value = 0.67, source', 'hit_rate_4x4 = { value = 0.67, cite', "ssao.1920x1200.hit_rate_4x4",
     "expected {"),
])
def test_a_malformed_file_names_the_file_and_the_key(tmp_path, old, new, key, says):
    path = _broken(tmp_path, old, new)
    with pytest.raises(TalkFiguresError) as err:
        load_talk_figures(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert says in message


def test_an_empty_source_is_refused(tmp_path):
    path = _broken(tmp_path, "source = \"slide 'PSM Performance' (seed line 273): PSM RT clear\"", 'source = "  "')
    with pytest.raises(TalkFiguresError, match=re.escape(f"{path}: psm.no_opt.clear_ms: the source must cite")):
        load_talk_figures(path)


def test_a_toml_syntax_error_names_the_file_and_the_line(tmp_path):
    path = _broken(tmp_path, "[psm.no_opt]", "[psm.no_opt")
    with pytest.raises(SettingsError, match=re.escape(str(path)) + r": TOML syntax error: .*line \d+"):
        load_talk_figures(path)
    with pytest.raises(SettingsError, match="no such talk-figures file"):
        load_talk_figures(tmp_path / "absent.toml")


def test_the_package_ships_the_figures():
    """An installed copy finds the file: pyproject's package-data names it for app.bench."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    shipped = pyproject["tool"]["setuptools"]["package-data"]["app.bench"]
    assert any(Path(TALK_FILE.name).match(pattern) for pattern in shipped)
    assert TALK_FILE.parent == ROOT / "app" / "bench"
