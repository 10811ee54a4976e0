"""What the talk's voxelization loses in RGBA8, said where it happens (issue 36, item 4).

The raster path (psm.voxelize=raster, psm.format=rgba8) writes each particle's factor
1 - alpha * falloff into an 8-bit channel before the blend multiplies it in, so wherever
alpha * falloff < ROUND_LIMIT (half an 8-bit step, 1/510) the factor rounds to 1 and the particle
casts nothing there. That is the talk's format and stays as it is; this module names the loss,
per emitter, from the emitters' alphas (known on the CPU; no particle is evaluated), for the
window's panel and ``capture --json`` (frame.stats['psm.precision_loss']).

With falloff (1 - q)^2 and q = (d / r)^2 (area ~ q), the part of a particle below the limit is
1 - q < k = sqrt(ROUND_LIMIT / alpha), and the opacity it holds, k^3 of the particle's integral
alpha pi r^2 / 3 (all of it once alpha < ROUND_LIMIT).
"""
from __future__ import annotations

ROUND_LIMIT = 0.5 / 255.0  # an 8-bit UNORM store rounds 1 - x to 1 below this x
REPORT_FRACTION = 0.01     # loss worth saying: 1% of an emitter's opacity
AVOID = ("psm.voxelize=compute or binned (fixed-point sums, rounded to 8 bits once, after propagation) "
         "or psm.format=optical_depth")


def lost_fraction(alpha: float) -> float:
    """The fraction of a particle's opacity integral that rounds to nothing in the raster RGBA8 PSM."""
    if not alpha > 0.0:
        return 0.0
    return min(1.0, (ROUND_LIMIT / alpha) ** 1.5)


def precision_loss(settings, emitters) -> str | None:
    """The message for the settings and emitters (app.scene.Emitter: .alpha, .count), or None
    where nothing worth saying is lost (another path or format, or every emitter opaque enough)."""
    if (settings["psm.mode"], settings["psm.voxelize"], settings["psm.format"]) != ("psm", "raster", "rgba8"):
        return None
    worst = max(((lost_fraction(e.alpha), e.alpha) for e in emitters if e.count and e.alpha > 0), default=None)
    if worst is None or worst[0] < REPORT_FRACTION:
        return None
    frac, alpha = worst
    what = ("every particle rounds to nothing (T = 1)" if frac >= 1.0 else
            f"the rim of every particle rounds to nothing: {frac:.0%} of its opacity")
    return (f"PSM precision loss: with psm.voxelize=raster and psm.format=rgba8 (the talk's), a particle's factor "
            f"1 - alpha*falloff is rounded to 8 bits before blending, so where alpha*falloff < 1/510 it casts no "
            f"shadow; at particles.alpha {alpha:g} {what}. Avoided by {AVOID}.")
