"""app/ssao/params.py: what a run computes, from the settings, and the size limit."""
from __future__ import annotations

import pytest

from app.errors import PsmlabError
from app.ssao.params import SsaoParams, check_size


def test_from_settings_reads_every_ssao_key():
    s = {"ssao.interleave": 2, "ssao.path": "compute", "ssao.radius_px": 48, "ssao.samples": 24,
         "ssao.intensity": 1.25, "ssao.blur": 1, "ssao.jitter_tile": 2, "ssao.layer_fetch": "buffer",
         "ssao.fused_interleave": 0}
    p = SsaoParams.from_settings(s)
    assert p == SsaoParams(interleave=2, path="compute", radius_px=48.0, samples=24, intensity=1.25, blur=True,
                           jitter_tile=2, layer_fetch="buffer", fused_interleave=False)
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


def test_size_limit_is_a_user_error():
    check_size((7680, 4320))
    with pytest.raises(PsmlabError, match="7681x4320"):
        check_size((7681, 4320))
    with pytest.raises(PsmlabError, match="render.size"):
        check_size((1000, 5000))
