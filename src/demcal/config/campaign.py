"""The calibration-campaign file (``demcal calibrate CAMPAIGN.toml``; docs/calibrate.md).

One TOML file describes the whole study: the base AoR-test config (a repose file and/or
preset, plus ``--set``-style overrides), the target angle (given, from photos, or from a
moisture fit), the DEM factors with their ranges and the repose-config key each sets,
the stages to run and their settings. Relative paths are relative to the campaign file.
Every user mistake is a one-line :class:`~demcal.errors.InputError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from demcal.config.base import StrictModel, read_toml, validate
from demcal.config.repose import ReposeConfig, apply_sets, build_config, parse_set
from demcal.errors import InputError

STAGES = ("screening", "response_surface", "verification")


class BaseRepose(StrictModel):
    """The repose config every run starts from; the factors are set on top of it."""

    config: str | None = None          # a repose TOML file (relative to the campaign file)
    preset: str | None = None          # "quick" or "paper"
    set: list[str] = Field(default_factory=list)   # ["particles.count=300", ...]
    keep_trajectories: bool = False    # write trajectory.npz / vtk/ of every run (large)


class PhotoTarget(StrictModel):
    """Replicate photos of the real heap, measured with :mod:`demcal.aor`."""

    paths: list[str] = Field(min_length=1)
    base_diameter_mm: float | None = Field(default=None, gt=0)
    mm_per_px: float | None = Field(default=None, gt=0)
    per_flank: bool = False

    @model_validator(mode="after")
    def _scale(self) -> "PhotoTarget":
        if (self.base_diameter_mm is None) == (self.mm_per_px is None):
            raise ValueError("give exactly one scale: base_diameter_mm or mm_per_px")
        return self


class MoistureTarget(StrictModel):
    """AoR–moisture data; the target is the fitted AoR at ``moisture``."""

    data: str                           # CSV (docs/moisture.md)
    moisture: float
    model: Literal["linear", "exponential", "exponential_offset"] | None = None  # None: lowest AIC
    basis: Literal["wet", "dry"] = "wet"


class Target(StrictModel):
    """Exactly one of ``angle_deg``, ``[target.photos]``, ``[target.moisture]``."""

    angle_deg: float | None = Field(default=None, gt=0, lt=90)
    photos: PhotoTarget | None = None
    moisture: MoistureTarget | None = None

    @model_validator(mode="after")
    def _one(self) -> "Target":
        given = [k for k in ("angle_deg", "photos", "moisture") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of angle_deg, [target.photos], [target.moisture]")
        return self


class FactorEntry(StrictModel):
    """A DEM parameter varied by the designs (actual SI units)."""

    name: str
    key: str                            # repose-config key, e.g. "particle_particle.static_friction"
    low: float
    high: float
    unit: str = "-"
    center: float | None = None

    @model_validator(mode="after")
    def _box(self) -> "FactorEntry":
        if not self.low < self.high:
            raise ValueError(f"factor {self.name}: low ({self.low:g}) must be below high ({self.high:g})")
        return self


class ScreeningStage(StrictModel):
    runs: int | None = Field(default=None, ge=4)   # Plackett-Burman runs (multiple of 4); None: smallest
    center_points: int = Field(default=0, ge=0)
    seed: int = 1                                 # design seed: run order and packing seeds


class ResponseSurfaceStage(StrictModel):
    factors: list[str] | None = None     # fixed list; None: the screening's significant factors
    max_factors: int = Field(default=3, ge=3, le=7)
    min_factors: int = Field(default=3, ge=3, le=7)  # fill up with the next-ranked factors
    center_points: int | None = Field(default=None, ge=1)   # None: Minitab's default (3 for 3 factors)
    seed: int = 2
    reduce: bool = False


class VerificationStage(StrictModel):
    solutions: int = Field(default=3, ge=1, le=20)   # top optimizer solutions verified
    replicates: int = Field(default=1, ge=1, le=10)  # DEM runs per solution (own seeds)
    seed: int = 3


class CampaignConfig(StrictModel):
    """A whole calibration campaign (see docs/calibrate.md for every key)."""

    name: str = "campaign"
    workers: int | None = Field(default=None, ge=1)   # None: one per core
    alpha: float = Field(default=0.05, gt=0, lt=1)
    response: Literal["angle_deg", "height_diameter_deg"] = "angle_deg"
    # a run whose disc keeps fewer than this fraction of the spheres formed no heap (the rest
    # rolled off): its response is missing, not the angle of a few stacked spheres
    min_heap_fraction: float = Field(default=0.2, ge=0, lt=1)
    stages: list[Literal["screening", "response_surface", "verification"]] = Field(
        default_factory=lambda: list(STAGES))
    base: BaseRepose = Field(default_factory=BaseRepose)
    target: Target
    factors: list[FactorEntry] = Field(min_length=1)
    screening: ScreeningStage = Field(default_factory=ScreeningStage)
    response_surface: ResponseSurfaceStage = Field(default_factory=ResponseSurfaceStage)
    verification: VerificationStage = Field(default_factory=VerificationStage)

    @model_validator(mode="after")
    def _consistent(self) -> "CampaignConfig":
        names = [f.name for f in self.factors]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"factor names repeated: {', '.join(dup)}")
        keys = [f.key for f in self.factors]
        dupk = sorted({k for k in keys if keys.count(k) > 1})
        if dupk:
            raise ValueError(f"factor keys repeated: {', '.join(dupk)}")
        if len(set(self.stages)) != len(self.stages):
            raise ValueError("stages repeated")
        rs = self.response_surface
        if rs.min_factors > rs.max_factors:
            raise ValueError("response_surface.min_factors exceeds max_factors")
        if rs.factors is not None:
            unknown = [n for n in rs.factors if n not in names]
            if unknown:
                raise ValueError(f"response_surface.factors: unknown factor {unknown[0]!r}")
            if not 3 <= len(rs.factors) <= 7:
                raise ValueError("response_surface.factors: Box-Behnken needs 3 to 7 factors")
        if "screening" not in self.stages and rs.factors is None and "response_surface" in self.stages:
            raise ValueError("without the screening stage, give response_surface.factors")
        if "verification" in self.stages and "response_surface" not in self.stages:
            raise ValueError("the verification stage needs the response_surface stage")
        return self


def load_campaign(path: str | Path) -> tuple[CampaignConfig, Path]:
    """Read and check a campaign file; returns the config and the file's folder.

    Beyond the schema, the base repose config is built once with every factor at its
    centre, so a bad override, an unknown factor key or a value the repose model refuses
    is reported now, not after hours of runs.
    """
    p = Path(path)
    cfg = validate(CampaignConfig, read_toml(p), str(p))
    here = p.resolve().parent
    base_repose(cfg, here)   # checks the base config and the factor keys
    return cfg, here


def resolve_path(here: Path, name: str) -> Path:
    q = Path(name)
    return q if q.is_absolute() else here / q


def base_data(cfg: CampaignConfig, here: Path) -> tuple[dict, str | None]:
    """The base repose tables (file ← sets) and the preset name."""
    data: dict = {}
    if cfg.base.config is not None:
        data = read_toml(resolve_path(here, cfg.base.config))
        for table in ("funnel", "disc"):
            stl = data.get(table, {}).get("stl") if isinstance(data.get(table), dict) else None
            if stl and not Path(stl).is_absolute():
                data[table]["stl"] = str(resolve_path(resolve_path(here, cfg.base.config).parent, stl))
    for item in cfg.base.set:
        parse_set(item)   # a malformed item is a one-line error
    data = apply_sets(data, cfg.base.set)
    preset = cfg.base.preset if cfg.base.preset is not None else data.get("preset")
    return data, preset


def repose_for(cfg: CampaignConfig, here: Path, values: dict[str, float], seed: int) -> ReposeConfig:
    """The full resolved repose config of one run: base ← factor values (by key) ← seed."""
    data, preset = base_data(cfg, here)
    by_name = {f.name: f for f in cfg.factors}
    sets = []
    for name, v in values.items():
        sets.append(f"{by_name[name].key}={float(v)!r}")
    sets.append(f"particles.seed={int(seed)}")
    data = apply_sets(data, sets)
    if not cfg.base.keep_trajectories:
        data.setdefault("run", {})
        data["run"]["output_every"] = None
    # build_config validates; a None output_every is allowed by the model
    run_table = data.get("run", {})
    out_every_none = run_table.get("output_every", 0) is None
    if out_every_none:
        run_table = {k: v for k, v in run_table.items() if k != "output_every"}
        data = {**data, "run": run_table}
    rc = build_config(data, preset=preset, source="campaign base repose config")
    if out_every_none:
        rc = rc.model_copy(update={"run": rc.run.model_copy(update={"output_every": None})})
    return rc


def base_repose(cfg: CampaignConfig, here: Path) -> ReposeConfig:
    """The base config with every factor at its centre (also checks the factor keys)."""
    data, _ = base_data(cfg, here)
    probe = ReposeConfig().model_dump()
    for f in cfg.factors:
        node = probe
        parts = f.key.split(".")
        for part in parts[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise InputError(f"factor {f.name}: key {f.key!r} is not a repose-config key")
            node = node[part]
        if not isinstance(node, dict) or parts[-1] not in node:
            raise InputError(f"factor {f.name}: key {f.key!r} is not a repose-config key")
    mids = {f.name: (f.center if f.center is not None else 0.5 * (f.low + f.high)) for f in cfg.factors}
    rc = repose_for(cfg, here, mids, seed=0)
    for f in cfg.factors:   # both ends of each range must be valid repose values too
        for v in (f.low, f.high):
            try:
                repose_for(cfg, here, {**mids, f.name: v}, seed=0)
            except InputError as exc:
                raise InputError(f"factor {f.name} = {v:g}: {exc}") from None
    return rc
