"""Triangles of the opaque receivers (ground plane and boxes), built once per scene in numpy.

Vertex layout: position (3f), normal (3f), albedo (3f); 36 bytes.
"""
from __future__ import annotations

import numpy as np

VERTEX_FLOATS = 9  # position, normal, albedo (the draws' "3f 3f 3f"; gbuffer.comp reads them as floats)

_FACES = [  # (normal, u axis, v axis) per box face; u x v = normal, so triangles wind CCW
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
]


def _quad(center, n, u, v, hu, hv, albedo):
    c, n, u, v = (np.asarray(x, np.float64) for x in (center, n, u, v))
    corners = [c - hu * u - hv * v, c + hu * u - hv * v, c + hu * u + hv * v, c - hu * u + hv * v]
    tri = [corners[i] for i in (0, 1, 2, 0, 2, 3)]
    return [np.concatenate([p, n, albedo]) for p in tri]


def receiver_vertices(scene) -> np.ndarray:
    """(V, 9) float32 triangle list of the ground plane and every box."""
    verts = []
    h = scene.ground_size / 2
    verts += _quad((0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1), h, h, np.asarray(scene.ground_albedo))
    for b in scene.boxes:
        c, s = np.asarray(b.center), np.asarray(b.size) / 2
        for n, u, v in _FACES:
            n, u, v = (np.asarray(x, np.float64) for x in (n, u, v))
            face_center = c + n * s
            verts += _quad(face_center, n, u, v, float(np.abs(u) @ s), float(np.abs(v) @ s), np.asarray(b.albedo))
    return np.asarray(verts, np.float32)
