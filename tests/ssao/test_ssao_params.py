"""app/ssao/params.py: what a run computes, from the settings, and the size limit."""
from __future__ import annotations

import pytest

from app.errors import PsmlabError
from app.ssao.params import TUNED_GROUP_SHAPE, TUNED_SAMPLE_ORDER, SsaoParams, check_size, parse_group_shape


def test_from_settings_reads_every_ssao_key():
    s = {"ssao.interleave": 2, "ssao.path": "compute", "ssao.radius_px": 48, "ssao.samples": 24,
         "ssao.intensity": 1.25, "ssao.blur": 1, "ssao.jitter_tile": 2, "ssao.layer_fetch": "buffer",
         "ssao.fused_interleave": 0, "ssao.normal_fetch": "full", "ssao.group_shape": "32x2",
         "ssao.sample_order": "rows"}
    p = SsaoParams.from_settings(s)
    assert p == SsaoParams(interleave=2, path="compute", radius_px=48.0, samples=24, intensity=1.25, blur=True,
                           jitter_tile=2, layer_fetch="buffer", fused_interleave=False, normal_fetch="full",
                           group_shape="32x2", sample_order="rows")
    assert p.ao_group == (32, 2) and p.order == "rows" and p.kernel().order == "rows" and not p.layer_normals
    assert isinstance(p.radius_px, float) and p.blur is True
    assert p.layer_buffer and not p.fused and not p.reference


@pytest.mark.parametrize("interleave,path,fetch,fused,layer_buffer,is_fused", [
    (1, "compute", "buffer", True, False, False),  # full-res: no layers to fetch or fuse
    (4, "raster", "buffer", True, False, False),   # raster: textures, separate interleave
    (4, "compute", "texture", True, False, True),
    (2, "compute", "buffer", False, True, False),
])
def test_layer_buffer_and_fused_only_for_interleaved_compute(interleave, path, fetch, fused, layer_buffer, is_fused):
    p = SsaoParams(interleave=interleave, path=path, layer_fetch=fetch, fused_interleave=fused)
    assert (p.layer_buffer, p.fused) == (layer_buffer, is_fused)


def test_auto_picks_the_tuned_shape_and_order_per_interleave_factor():
    for n in (1, 2, 4):
        p = SsaoParams(interleave=n)
        assert p.ao_group == TUNED_GROUP_SHAPE[n] and p.order == TUNED_SAMPLE_ORDER[n] == p.kernel().order
        assert p.layer_normals == (n > 1) and not p.packed_normals  # normal_fetch=layers is the default
        oct_ = SsaoParams(interleave=n, normal_fetch="layers_oct")
        assert oct_.layer_normals == oct_.packed_normals == (n > 1)
    assert SsaoParams(interleave=1, reference=True, sample_order="angle").kernel().order == "spiral"


def test_every_group_shape_choice_parses_to_a_valid_work_group():
    from app.settings import SCHEMA_BY_KEY

    shapes = [c for c in SCHEMA_BY_KEY["ssao.group_shape"].choices if c != "auto"]
    assert shapes
    for text in shapes:
        w, h = parse_group_shape(text)
        assert f"{w}x{h}" == text and 32 <= w * h <= 1024 and (w * h) % 32 == 0  # whole warps


def test_size_limit_is_a_user_error():
    check_size((7680, 4320))
    with pytest.raises(PsmlabError, match="7681x4320"):
        check_size((7681, 4320))
    with pytest.raises(PsmlabError, match="render.size"):
        check_size((1000, 5000))
