"""A fit of the texture-cache model (app/ssao/cache_model.py) to one GPU's measured AO-step
times: the record app/bench/calibration.py writes and the UI and ``capture`` read.

The model's hit rates are shown only beside a fit that predicts (R² of the fitted time model
at least ``PREDICTS_R2`` over the bench's sweep), and then labelled with the GPU it was fitted
on. ``FIT_PATH`` is where a kept fit lives: the bench writes ``cache_fit.json`` into its
output folder, and it is copied here by hand after a run on the GPU machine (docs/benchmarks.md).
Without a kept fit, the shipped one (``SHIPPED_FIT_PATH``: fitted to an NVIDIA H200's times on
2026-12-25, its ``source`` says by what) is used, and its label says it was shipped. A fit that
does not predict: no hit rates are shown.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from app.errors import PsmlabError
from app.ssao.cache_model import CacheConfig

FIT_PATH = Path(__file__).with_name("cache_fit.json")
SHIPPED_FIT_PATH = Path(__file__).resolve().parents[2] / "assets" / "cache_fit" / "h200-2026-12-25.json"
# R² of the time model from which its cache parameters count as predicting (the model then
# explains at least 90% of the variance of the AO-step times over the sweep).
PREDICTS_R2 = 0.9


@dataclass(frozen=True)
class CacheFit:
    gpu: str                      # the renderer string of the GPU the times were measured on
    r2: float                     # of the best candidate's time model
    r2_without_cache: float       # of the same linear model with the miss term left out
    observations: int
    line_texels: tuple[int, int]  # the fitted cache: line (sector) of line_texels texels of 4 bytes,
    set_grid: tuple[int, int]     # sets_x x sets_y sets,
    ways: int                     # ways per set
    ms_fixed: float               # AO ms = ms_fixed + ns_per_fetch * fetches + ns_per_miss * misses
    ns_per_fetch: float
    ns_per_miss: float
    region_px: int                # the modeled region's edge the fit was made with
    source: str = ""              # where a shipped fit comes from (the run, its date); "" for a bench's own

    @property
    def predicts(self) -> bool:
        return self.r2 >= PREDICTS_R2

    def config(self) -> CacheConfig:
        return CacheConfig(line_texels=tuple(self.line_texels), set_grid=tuple(self.set_grid), ways=self.ways)

    def label(self) -> str:
        c = self.config()
        shipped = f"; shipped: {self.source}" if self.source else ""
        return (f"fitted on {self.gpu}: {c.capacity_bytes // 1024} KiB {c.ways}-way, {c.line_bytes}-byte lines, "
                f"R² {self.r2:.3f}{shipped}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1) + "\n"

    @classmethod
    def from_dict(cls, d: dict, where: str = "cache fit") -> "CacheFit":
        """A fit from its fields (others, as a results document adds, are ignored)."""
        try:
            fields = {k: d[k] for k in cls.__dataclass_fields__ if k != "source"}
            fields["source"] = str(d.get("source", ""))
            fields["line_texels"], fields["set_grid"] = tuple(fields["line_texels"]), tuple(fields["set_grid"])
            fit = cls(**fields)
            fit.config()  # checks the cache's shape
        except (ValueError, TypeError, KeyError, PsmlabError) as exc:
            raise PsmlabError(f"{where}: not a cache-model fit ({exc})") from None
        return fit

    @classmethod
    def from_json(cls, text: str, where: str = "cache fit") -> "CacheFit":
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise PsmlabError(f"{where}: not a cache-model fit ({exc})") from None
        return cls.from_dict(d if isinstance(d, dict) else {}, where)


def load_fit(path=FIT_PATH, shipped=SHIPPED_FIT_PATH) -> CacheFit | None:
    """The kept fit (``path``), else the shipped one, if it predicts; None otherwise."""
    path = Path(path)
    if not path.is_file():
        if shipped is None or not Path(shipped).is_file():
            return None
        path = Path(shipped)
    fit = CacheFit.from_json(path.read_text(), str(path))
    return fit if fit.predicts else None
