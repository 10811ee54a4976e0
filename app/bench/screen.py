"""The screen suite's measurements beside its times (issue 16 item 4): whether each compute
path of the full-screen passes gives the fragment path's image ("at equal output"), and, per
screen size and pass, the fastest path among those that do: what render.gbuffer_path,
render.composite_path, render.output_path and render.screen_group_shape default to once the
H100 has run ``psmlab bench --suite screen``.

``ScreenPathAccuracy`` re-renders the timed frame with every pass on the fragment path and
compares: the HDR image (the composite's output, with the particles drawn over it) as the
largest distance in float16 steps (ULPs) and whether it is bit for bit the same, and the final
RGBA8 image as the largest difference in 8-bit steps.

"Equal output" allows one step of each (``EQUAL_COLOR_255``, ``EQUAL_HDR_ULP``): the two paths
run one GLSL body, but a driver compiles it once per stage and may fuse a*b+c into an FMA in one
and not the other (GLSL lets it, short of ``precise``), which moves a float32 result by an ULP
and, rarely, its float16 rounding by one step. On llvmpipe both paths are bit-identical
(tests/bench/test_bench_run.py asserts it); a path off by more than that is a different image
and never a default.

The G-buffer's two paths do not run one body: the fragment path interpolates the position the
rasterizer's way, the compute path intersects the pixel's ray with the same triangle
(app/passes/geometry.py), so a texel's position differs by rounding (about 1e-5 of its depth on
llvmpipe), and the composite's lighting, which reads the position (the opaque shadow map's
lookup among others), can move a pixel's HDR value by several float16 steps. A row with the
G-buffer on compute is at equal output when its final 8-bit image is within EQUAL_COLOR_255 of
the fragment path's; its HDR distance is shown, not bounded.
"""
from __future__ import annotations

import numpy as np

from app.bench.configs import SCREEN_PATH_GROUPS, SCREEN_PATH_KEYS
from app.bench.lookup import fmt_ms, scope_ms

EQUAL_COLOR_255 = 1   # 8-bit steps of the final image
EQUAL_HDR_ULP = 1     # float16 steps of the HDR image

# The pass each path setting selects, and its GPU timer scope (the pass's name).
PASS_OF = {"render.gbuffer_path": "geometry", "render.composite_path": "composite", "render.output_path": "output"}
GBUFFER_KEY = "render.gbuffer_path"


def group_of(key: str) -> tuple:
    """The keys of SCREEN_PATH_GROUPS swept together with ``key``."""
    return next(g for g in SCREEN_PATH_GROUPS if key in g)


def rows_for(key: str, rows: list[dict]) -> list[dict]:
    """The rows that time ``key``'s paths: every key outside its group on the fragment path."""
    return [c for c in rows if all(c["settings"].get(k, "fragment") == "fragment"
                                   for k in SCREEN_PATH_KEYS if k not in group_of(key))]


def float16_ulp_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance in float16 steps between two arrays of float16 bit patterns (uint16):
    the patterns mapped to a line on which adjacent floats are adjacent integers (+0 and -0 both
    0); inf if either holds a NaN."""
    def ordered(bits):
        mag = (bits & 0x7FFF).astype(np.int32)
        if np.any(mag > 0x7C00):  # exponent all ones with a mantissa: NaN
            return None
        return np.where(bits & 0x8000, -mag, mag)
    oa, ob = ordered(a), ordered(b)
    if oa is None or ob is None:
        return float("inf")
    return float(np.abs(oa - ob).max()) if oa.size else 0.0


def _images(renderer, frame) -> tuple[np.ndarray, np.ndarray]:
    """(HDR float16 bits as uint16, colour uint8) of a frame, read back."""
    hdr = np.frombuffer(frame["hdr"].read(), np.uint16).copy()
    return hdr, renderer.read_color()


class ScreenPathAccuracy:
    """Max |colour - fragment path's colour| (8-bit steps) of a row's timed frame, the largest
    float16 distance of its HDR image from the fragment path's, and whether that is 0; None for
    the fragment rows (the reference itself)."""

    metric = "screen_max_abs_255"

    def __call__(self, renderer, frame) -> dict:
        s = frame.settings
        if all(s[k] == "fragment" for k in SCREEN_PATH_KEYS):  # every pass on fragment
            return {"metric": self.metric, "value": None, "note": "fragment paths: the reference of the screen suite"}
        hdr, color = _images(renderer, frame)
        saved = {k: renderer.settings[k] for k in SCREEN_PATH_KEYS}
        try:
            renderer.settings.update(dict.fromkeys(SCREEN_PATH_KEYS, "fragment"))
            ref_hdr, ref_color = _images(renderer, renderer.render(frame.time))
        finally:
            renderer.settings.update(saved)
        diff = np.abs(color.astype(np.int16) - ref_color.astype(np.int16))
        ulp = float16_ulp_distance(hdr, ref_hdr)
        return {"metric": self.metric, "value": float(diff.max()), "pixels_differing": int(np.any(diff, axis=-1).sum()),
                "hdr_identical": bool(np.array_equal(hdr, ref_hdr)), "hdr_max_ulp": ulp if np.isfinite(ulp) else None,
                "note": "" if np.isfinite(ulp) else "NaN in an HDR image"}


def path_label(cfg: dict, key: str | None = None) -> str:
    """``fragment`` or, e.g., ``compute 16x8`` of a screen row for ``key``'s group; without
    ``key``, the whole row's (``composite+output compute 8x8``, ``gbuffer compute 8x8``). A row
    written before a key existed has it on fragment."""
    s = cfg["settings"]
    keys = group_of(key) if key else SCREEN_PATH_KEYS
    on = [k for k in keys if s.get(k, "fragment") == "compute"]
    if not on:
        return "fragment"
    shape = s["render.screen_group_shape"]
    if key:
        return f"compute {shape}"
    return "+".join(k.split(".")[1].removesuffix("_path") for k in on) + f" compute {shape}"


def hdr_ulp(acc: dict) -> float | None:
    """A row's HDR distance in float16 steps; a row written before hdr_max_ulp existed has 0
    where it was bit-identical and is unknown otherwise."""
    return acc.get("hdr_max_ulp", 0.0 if acc.get("hdr_identical") is True else None)


def equal_output(cfg: dict) -> bool:
    """A fragment row, or a compute row within EQUAL_COLOR_255 and EQUAL_HDR_ULP of it (with the
    G-buffer on compute, EQUAL_COLOR_255 only: the module's doc says why)."""
    acc = cfg.get("accuracy") or {}
    if path_label(cfg) == "fragment":
        return True
    value, ulp = acc.get("value"), hdr_ulp(acc)
    if value is None or value > EQUAL_COLOR_255:
        return False
    return cfg["settings"].get(GBUFFER_KEY) == "compute" or (ulp is not None and ulp <= EQUAL_HDR_ULP)


def fastest_lines(rows: list[dict]) -> list[str]:
    """Per size and pass: the fastest measured path whose output equals the fragment path's
    (``equal_output``)."""
    out = []
    for size in dict.fromkeys(tuple(c["settings"]["render.size"]) for c in rows):
        here = [c for c in rows if tuple(c["settings"]["render.size"]) == size]
        for key, scope in PASS_OF.items():
            timed = [(scope_ms(c, scope), c) for c in rows_for(key, here)
                     if equal_output(c) and scope_ms(c, scope) is not None]
            if not timed:
                out.append(f"- {size[0]}x{size[1]} {scope}: not measured")
                continue
            ms, best = min(timed, key=lambda t: t[0])
            frag = next((m for m, c in timed if path_label(c, key) == "fragment"), None)
            out.append(f"- {size[0]}x{size[1]} {scope} ({key}): fastest at equal output **{path_label(best, key)}** "
                       f"{fmt_ms(ms)} ms (fragment {fmt_ms(frag)} ms)")
    return out
