"""Accuracy of a timed frame against the exact references of the PSM and SSAO issues:
|T_psm - T_exact| at the documented point set (app/reference/transmittance.py; the technique
sampled by app/shadows/sampling.py),
|AO - AO_ref| over the surface pixels (app/ssao/reference.py), and for the particles suite how
far the GPU volume fit lies outside the CPU float64 fit (app/shadows/psm/volume.py), in texels,
or, for an off-screen or tiled particles row, its error against the full-res raster draw of the same frame
(app/passes/particles_error.py). Where a reference module is
missing the result says so; no number is ever made up."""
from __future__ import annotations

import numpy as np

from app.particles.sort import reference_order
from app.passes.particles_error import REFERENCE, compare_images, frame_depth, is_reference
from app.passes.particles_offscreen import RESOLUTION_FACTORS
from app.shadows.psm.volume import fit_particles
from app.shadows.sampling import sample_points

try:
    from app.reference import transmittance
except ImportError as exc:
    transmittance, _NO_TRANSMITTANCE = None, f"no PSM error: app/reference/transmittance.py is missing ({exc})"
else:
    _NO_TRANSMITTANCE = None
try:
    from app.ssao import reference as ao_reference
except ImportError as exc:
    ao_reference, _NO_AO_REFERENCE = None, f"no SSAO error: app/ssao/reference.py is missing ({exc})"
else:
    _NO_AO_REFERENCE = None


class PsmAccuracy:
    """|T_psm - T_exact| (RMSE over the reference point set) of a frame; the reference is
    computed once per particle set and light."""

    metric = "transmittance_rmse"

    def __init__(self, quick: bool):
        self.quick = quick
        self._cache = {}
        self.module, self.missing = transmittance, _NO_TRANSMITTANCE

    def __call__(self, renderer, frame) -> dict:
        if self.module is None:
            return {"metric": self.metric, "value": None, "note": self.missing}
        if frame.settings["psm.mode"] == "off":
            return {"metric": self.metric, "value": None, "note": "psm.mode=off: nothing to compare"}
        ref = self.module
        particles = frame.particles
        key = (id(renderer.scene), particles.position.tobytes(), particles.radius.tobytes(),
               particles.alpha.tobytes(), frame.light_dir.tobytes())
        if key not in self._cache:
            sizes = {"n_cloud": 256, "grid": 12} if self.quick else {"n_cloud": 2048, "grid": 40}
            ps = ref.reference_points(renderer.scene, particles, frame.light_dir, **sizes)
            exact = ref.reference_transmittance(particles.position, particles.radius, particles.alpha,
                                                frame.light_dir, ps.points)
            self._cache = {key: (ps, exact)}  # one scene at a time: keep memory flat
        ps, exact = self._cache[key]
        approx = sample_points(renderer, ps.points)
        detail = {name: ref.error_metrics(approx[sel], exact[sel])
                  for name, sel in (("cloud", ps.subset == "cloud"), ("receivers", ps.subset == "receivers"))}
        total = ref.error_metrics(approx, exact)
        return {"metric": self.metric, "value": total["rmse"], "p99": total["p99"], "max": total["max"],
                "points": total["n"], "subsets": detail, "note": ""}


class ParticleFitAccuracy:
    """How far the GPU fit's box (frame['psm.volume'], read back after the timed frames) lies
    outside the CPU fit's on any face, in texels (1 / psm.resolution across the light, 1 / psm.depth
    along it); negative where it lies inside, which would cut a particle off. Beside it, the share
    of the draw order equal to the numpy reference's (float32 rounding moves a key by a quantum
    now and then)."""

    metric = "fit_excess_texels"

    def __call__(self, renderer, frame) -> dict:
        s = frame.settings
        if s["psm.mode"] != "psm" or frame.particles.count == 0:
            return {"metric": self.metric, "value": None, "note": "no PSM volume this frame"}
        gpu = frame["psm.volume"]
        cpu = fit_particles(frame.particles, frame.light_dir, frame.light_basis)
        texel = cpu.extent / np.array([s["psm.resolution"], s["psm.resolution"], s["psm.depth"]])
        below = (cpu.lo - gpu.lo) / texel
        above = ((gpu.lo + gpu.extent) - (cpu.lo + cpu.extent)) / texel
        n = frame.particles.count
        order = np.frombuffer(renderer.pass_named("particles").sorter.index.read(4 * n), np.uint32)
        same = float(np.mean(order == reference_order(frame.particles.position_axes(), frame.camera.view)))
        return {"metric": self.metric, "value": float(max(below.max(), above.max())),
                "min": float(min(below.min(), above.min())), "order_match": same, "note": ""}


class SsaoAccuracy:
    """Mean |AO - AO_ref| over the surface pixels of a frame; the reference (full-res,
    unjittered, many samples) is computed once per size, radius and intensity."""

    metric = "ao_mean_abs"

    def __init__(self):
        self._cache = {}
        self.module, self.missing = ao_reference, _NO_AO_REFERENCE

    def __call__(self, renderer, frame) -> dict:
        if self.module is None:
            return {"metric": self.metric, "value": None, "note": self.missing}
        ref = self.module
        s = frame.settings
        if not s["ssao.enabled"]:
            return {"metric": self.metric, "value": None, "note": "ssao.enabled=false: nothing to compare"}
        ao = ref.read_ao(frame)  # before the reference overwrites the pass's output
        mask = ref.surface_mask(frame)
        key = (id(renderer.scene), tuple(frame.size), float(s["ssao.radius_px"]), float(s["ssao.intensity"]))
        if key not in self._cache:
            exact = ref.reference_ao(renderer.pass_named("ssao"), frame, float(s["ssao.radius_px"]),
                                     intensity=float(s["ssao.intensity"]))
            self._cache = {k: v for k, v in self._cache.items() if k[1] == key[1]}  # one size at a time
            self._cache[key] = exact
        mean_abs, p99 = ref.ao_errors(ao, self._cache[key], mask)
        return {"metric": self.metric, "value": mean_abs, "p99": p99, "pixels": int(mask.sum()), "note": ""}


class ParticleResolutionAccuracy:
    """A particles-suite row: for particles.resolution = half / quarter, particles.blend = tiled
    or particles.expand = vertex, the mean |difference| (1/255) of its final image against the
    full-res raster draw of geometry-shader quads of the same frame over the pixels particles
    cover, with p99, the share off by > 2/255 and the depth-edge pixels' mean; the renderer
    re-renders that frame so (REFERENCE) and without particles after the timed frames. For the full-res raster rows, the fit's accuracy
    (ParticleFitAccuracy)."""

    metric = "particles_mean_abs_255"

    def __init__(self):
        self.fit = ParticleFitAccuracy()

    def __call__(self, renderer, frame) -> dict:
        s = frame.settings
        if is_reference(s) or frame.particles.count == 0:
            return self.fit(renderer, frame)
        img = renderer.read_color()[..., :3].astype(np.float64)
        depth, far = frame_depth(frame)
        images = []
        saved = {k: renderer.settings[k] for k in (*REFERENCE, "particles.count")}
        try:
            for change in (REFERENCE, {"particles.count": 0}):
                renderer.settings.update({**saved, **change})
                renderer.render(frame.time)
                images.append(renderer.read_color()[..., :3].astype(np.float64))
        finally:
            renderer.settings.update(saved)
        e = compare_images(img, images[0], images[1], depth, far, RESOLUTION_FACTORS[s["particles.resolution"]])
        return {"metric": self.metric, "value": e["all"]["mean"], "p99": e["all"]["p99"], "off_2_255": e["all"]["off"],
                "edge_mean": e["edges"]["mean"], "pixels": e["covered"], "note": ""}
