"""particles.upsample_path (app/passes/particles_offscreen.py): the compute upsample gives the
fragment path's HDR image, which blends the same (C, T) from one shader body: within one float16
step (the blend unit and the compute store may round hdr * T + C apart), at odd sizes (partial
work groups), 1x1, half and quarter resolution, with and without the edge re-draw, in every
work-group shape."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import small_settings
from app.bench.screen import float16_ulp_distance
from app.passes.screen import GROUP_SHAPES


def _hdr(make_renderer, scene, size, path, group="8x8", **overrides):
    s = small_settings(scene, **{"render.size": size, "particles.upsample_path": path, "render.screen_group_shape": group,
                                 **overrides})
    r = make_renderer(scene, s)
    frame = r.render()
    w, h = size
    hdr = np.frombuffer(frame["hdr"].read(), np.uint16).reshape(h, w, 4).copy()
    assert r.ctx.error == "GL_NO_ERROR"
    r.release()
    return hdr


CASES = [((37, 23), "half", False), ((37, 23), "quarter", True), ((1, 1), "half", True), ((192, 108), "half", True),
         ((192, 108), "quarter", False)]


@pytest.mark.parametrize("size, resolution, refine", CASES, ids=lambda v: str(v))
def test_compute_upsample_equals_fragment(ctx, make_renderer, default_scene, size, resolution, refine):
    kw = {"particles.resolution": resolution, "particles.edge_refine": refine}
    ref = _hdr(make_renderer, default_scene, size, "fragment", **kw)
    bare = _hdr(make_renderer, default_scene, size, "fragment", **{**kw, "particles.count": 0})
    for group in (GROUP_SHAPES if size == (192, 108) else GROUP_SHAPES[:1]):
        hdr = _hdr(make_renderer, default_scene, size, "compute", group, **kw)
        where = f"{resolution} refine={refine} group={group} at {size}"
        assert float16_ulp_distance(hdr, ref) <= 1, where
        assert np.array_equal(hdr[..., 3], ref[..., 3]), where  # alpha kept, as the blend keeps it
    if size[0] > 1:
        assert not np.array_equal(ref, bare)  # the particles show: the comparison is not of two empty images
