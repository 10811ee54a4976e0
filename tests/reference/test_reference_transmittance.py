"""The exact float64 transmittance (app/reference/transmittance.py), by hand."""
from __future__ import annotations

import numpy as np
import pytest


def test_reference_transmittance_by_hand(monkeypatch):
    import app.reference.transmittance as ref

    light = np.array([0.0, -1.0, 0.0])
    pos, r, a = np.array([[0.0, 2.0, 0.0], [0.0, 1.0, 0.0]]), np.array([1.0, 0.5]), np.array([0.5, 1.0])
    pts = np.array([[0, 3, 0], [0, 1.5, 0], [0.5, 1.5, 0], [1.2, 1.5, 0], [0, 0, 0], [0.25, 0, 0], [0, 1.0, 0]])
    t = ref.reference_transmittance(pos, r, a, light, pts)
    assert t[0] == 1.0  # before every disc
    assert t[1] == pytest.approx(0.5) and t[2] == pytest.approx(1 - 0.5 * 0.75 ** 2) and t[3] == 1.0
    assert t[4] == 0.0  # through the centre of an opaque disc
    assert t[5] == pytest.approx((1 - 0.5 * (1 - 0.0625) ** 2) * (1 - (1 - 0.25) ** 2))
    assert t[6] == pytest.approx(0.5)  # a disc through the point itself is not "before" it
    monkeypatch.setattr(ref, "CHUNK_PAIRS", 3)  # chunked over points: the same answer
    assert np.array_equal(ref.reference_transmittance(pos, r, a, light, pts), t)
