"""Particle record buffers made by hand, for tests/particles/ (the layout of app/frame.py:
vec4(position, radius), vec4(color, alpha) per particle)."""
from __future__ import annotations

import numpy as np


def records(position, radius, alpha=0.5) -> np.ndarray:
    position = np.asarray(position, np.float32).reshape(-1, 3)
    out = np.zeros((len(position), 8), np.float32)
    out[:, :3] = position
    out[:, 3] = radius
    out[:, 4:7] = 1.0
    out[:, 7] = alpha
    return out


def record_buffer(ctx, data: np.ndarray):
    return ctx.buffer(data.tobytes() or b"\0" * 32)
