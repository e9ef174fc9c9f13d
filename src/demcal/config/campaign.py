"""The calibration-campaign file (``demcal calibrate CAMPAIGN.toml``; docs/calibrate.md).

One TOML file describes the whole study: the base AoR-test config (a repose file and/or
preset, plus ``--set``-style overrides), the target angle (given, from photos, or from a
moisture fit), the DEM factors with their ranges and the repose-config key each sets,
the stages to run and their settings. Relative paths are relative to the campaign file.
Every user mistake is a one-line :class:`~demcal.errors.InputError`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from demcal.config.base import StrictModel, read_toml, validate
from demcal.config.fidelity import MultiFidelitySettings
from demcal.config.cylinder import CylinderSettings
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
    moisture: float                     # a fraction, as in the data; demcal.moisture.check_moisture checks it
    model: Literal["linear", "exponential", "exponential_offset"] | None = None  # None: lowest AIC
    basis: Literal["wet", "dry"] = "wet"


#: The response compared with a target's mean profile (mm): its target value is 0.
PROFILE_RESPONSE = "profile_rms_mm"


class Target(StrictModel):
    """What one measured test should give: exactly one of ``value`` (any response, in its
    unit), ``angle_deg`` (an angle response's name for the value), ``[target.photos]``,
    ``[target.moisture]``.

    ``scene`` names the test (a scene of the registry: ``repose``, ``cylinder``, ``command``;
    default the campaign's ``scene``), ``response`` what of its runs is compared (default the
    campaign's, else the scene's first), ``tolerance`` the verdict's tolerance in the
    response's unit (``tolerance_deg`` is its name for angles; default
    ``bayes.tolerance_deg`` for an angle, required for any other response) and ``set``
    scene overrides of the condition it was measured at (its runs are separate runs of the
    scene with those overrides laid over the scene's base settings). With ``response =
    "profile_rms_mm"`` the target is the mean profile of ``[target.photos]`` and its value 0.
    """

    name: str | None = None
    scene: str | None = None
    angle_deg: float | None = Field(default=None, gt=0, lt=90)
    value: float | None = None
    photos: PhotoTarget | None = None
    moisture: MoistureTarget | None = None
    response: str | None = None
    tolerance_deg: float | None = Field(default=None, gt=0)
    tolerance: float | None = Field(default=None, gt=0)
    sd: float | None = Field(default=None, ge=0)   # a numeric target's own sd (its unit) of ...
    n: int | None = Field(default=None, ge=2)      # ... n measurements (both or neither)
    set: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _one(self) -> "Target":
        if (self.sd is None) != (self.n is None):
            raise ValueError("give the target's sd and n together (the sd of n measurements)")
        if self.sd is not None and self.angle_deg is None and self.value is None:
            raise ValueError("sd and n belong to a numeric target (angle_deg or value); photos "
                             "carry their own")
        given = [k for k in ("angle_deg", "value", "photos", "moisture") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of value, angle_deg, [target.photos], [target.moisture]")
        if self.value is not None and not math.isfinite(self.value):
            raise ValueError("value must be a finite number")
        if self.tolerance is not None and self.tolerance_deg is not None:
            raise ValueError("give one of tolerance and tolerance_deg (the name for angles)")
        if self.response == PROFILE_RESPONSE:
            if self.photos is None:
                raise ValueError(f"response {PROFILE_RESPONSE}: the target is the mean profile of "
                                 "replicate photos: give [target.photos]")
            if self.tolerance is None and self.tolerance_deg is None:
                raise ValueError(f"response {PROFILE_RESPONSE}: give its tolerance in mm (tolerance = 1.0)")
        return self

    @property
    def tol(self) -> float | None:
        """The tolerance, whichever name gave it."""
        return self.tolerance if self.tolerance is not None else self.tolerance_deg


class FactorEntry(StrictModel):
    """A parameter varied by the designs (actual SI units)."""

    name: str
    key: str                            # the scene's parameter key, e.g. "particle_particle.static_friction"
    low: float
    high: float
    unit: str = "-"
    center: float | None = None

    @model_validator(mode="after")
    def _box(self) -> "FactorEntry":
        for what, v in (("low", self.low), ("high", self.high), ("center", self.center)):
            if v is not None and not math.isfinite(v):
                raise ValueError(f"factor {self.name}: {what} must be finite")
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
    """Replicated verification (both strategies) and refinement rounds (study strategy)."""

    solutions: int = Field(default=3, ge=1, le=20)   # top optimizer solutions verified
    replicates: int = Field(default=3, ge=1, le=50)  # runs per batch (own seeds); the decision is checked after each
    max_replicates: int | None = Field(default=None, ge=1, le=500)  # most runs per answer (default max(12, replicates))
    refinements: int = Field(default=2, ge=0, le=10)  # study: rounds of local design + refit when not verified
    seed: int = 3

    @model_validator(mode="after")
    def _max(self) -> "VerificationStage":
        if self.max_replicates is not None and self.max_replicates < self.replicates:
            raise ValueError(f"verification.max_replicates ({self.max_replicates}) is below "
                             f"verification.replicates ({self.replicates}), the first batch")
        return self

    @property
    def most(self) -> int:
        """The most replicate runs of one answer (``max_replicates``, default max(12, replicates))."""
        return self.max_replicates if self.max_replicates is not None else max(12, self.replicates)


class BayesSettings(StrictModel):
    """The sequential Bayesian strategy (``strategy = "bayes"``; demcal.calibrate.strategies.bayes)."""

    budget: int = Field(default=30, ge=2, le=10000)  # most runs, verification included
    initial: int | None = Field(default=None, ge=2, le=10000)  # starting design; None: factors + 2
    batch: int | None = Field(default=None, ge=1, le=1024)     # points per round; None: the workers
    tolerance_deg: float = Field(default=0.5, gt=0)  # every target's default tolerance (the verdict)
    seed: int = Field(default=0, ge=0)
    posterior_samples: int = Field(default=500, ge=10, le=100000)  # kept in calibration.json
    noise_replicates: int = Field(default=2, ge=0, le=50)  # extra runs of the first start point (noise)

    @model_validator(mode="after")
    def _initial_within_budget(self) -> "BayesSettings":
        if self.initial is not None and self.initial > self.budget:
            raise ValueError(f"bayes.initial ({self.initial}) exceeds bayes.budget ({self.budget})")
        return self


class CommandSettings(StrictModel):
    """The external-command scene (``scene = "command"``; demcal.scenes.command).

    ``argv`` is run once per run with ``{params}`` (the run's ``params.json``), ``{out}``
    (its folder), ``{seed}`` and ``{python}`` (this Python) substituted; its working folder is
    the campaign file's. It writes ``result.json`` (``{"responses": {"angle_deg": 38.2}}``)
    or particle positions (``particles.npz`` with ``x`` and ``radius``, a ``.vtu`` file, or a
    LAMMPS / LIGGGHTS dump ``dump*``) that demcal measures with its own estimator.
    """

    argv: list[str] = Field(min_length=1)
    parameters: list[str] = Field(min_length=1)    # the keys the command reads: the factor keys
    fixed: dict[str, float | int | str | bool] = Field(default_factory=dict)  # passed unchanged
    responses: list[str] = Field(default_factory=lambda: ["angle_deg", "height_diameter_deg",
                                                          "line_fit_deg"], min_length=1)
    timeout_s: float = Field(default=3600.0, gt=0, le=30 * 86400)
    # measuring particle files (m): the disc's plane and diameter, the side view's pixel
    base_z: float = 0.0
    disc_diameter: float | None = Field(default=None, gt=0)
    pixel_mm: float = Field(default=0.5, gt=0)
    length_scale: float = Field(default=1.0, gt=0)   # file length unit in m (1e-3: mm)


class CampaignConfig(StrictModel):
    """A whole calibration campaign (see docs/calibrate.md for every key).

    ``scenes`` holds one settings table per scene name (``[scenes.cylinder]``), validated
    by that scene's own model (``demcal.calibrate.conditions``); ``[base]`` (repose) and
    ``[command]`` stay the tables of those two scenes.
    """

    name: str = "campaign"
    scene: str = "repose"
    strategy: Literal["study", "bayes", "multifidelity"] = "study"
    workers: int | None = Field(default=None, ge=1, le=4096)   # None: one per core
    alpha: float = Field(default=0.05, gt=0, lt=1)
    response: str | None = None          # one of the scene's responses; None: its default
    # a run whose disc keeps fewer than this fraction of the spheres formed no heap (the rest
    # rolled off): its response is missing, not the angle of a few stacked spheres
    min_heap_fraction: float = Field(default=0.2, ge=0, lt=1)
    # fail fast: stop when every run of the first batch failed, or more than this share of
    # the runs (after 6) failed (the simulator raised, timed out or wrote garbage)
    fail_share: float = Field(default=0.5, gt=0, le=1)
    stages: list[Literal["screening", "response_surface", "verification"]] = Field(
        default_factory=lambda: list(STAGES))
    base: BaseRepose = Field(default_factory=BaseRepose)
    command: CommandSettings | None = None
    scenes: dict[str, dict] = Field(default_factory=dict)   # [scenes.NAME]: a scene's settings
    cylinder: CylinderSettings | None = None    # scene = "cylinder" (demcal.scenes.cylinder_scene)
    target: Target | None = None
    targets: list[Target] | None = None
    factors: list[FactorEntry] = Field(min_length=1)
    screening: ScreeningStage = Field(default_factory=ScreeningStage)
    response_surface: ResponseSurfaceStage = Field(default_factory=ResponseSurfaceStage)
    verification: VerificationStage = Field(default_factory=VerificationStage)
    bayes: BayesSettings = Field(default_factory=BayesSettings)
    multifidelity: MultiFidelitySettings = Field(default_factory=MultiFidelitySettings)

    @property
    def all_targets(self) -> list[Target]:
        """``[target]`` or ``[[targets]]``, as a list."""
        return [self.target] if self.target is not None else list(self.targets or [])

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
        if (self.target is None) == (self.targets is None):
            raise ValueError("give exactly one of [target] and [[targets]]")
        if self.targets is not None and not self.targets:
            raise ValueError("targets: give at least one target")
        if self.strategy == "study":
            if not self.stages:
                raise ValueError("stages: give at least one stage (screening, response_surface, verification)")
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
        if self.strategy == "study":
            if "screening" not in self.stages and rs.factors is None and "response_surface" in self.stages:
                raise ValueError("without the screening stage, give response_surface.factors")
            if "verification" in self.stages and "response_surface" not in self.stages:
                raise ValueError("the verification stage needs the response_surface stage")
        if self.strategy == "multifidelity" and not self.multifidelity.levels:
            raise ValueError('strategy = "multifidelity" needs [[multifidelity.levels]]: two levels, cheap then top')
        uses = {self.scene} | {t.scene for t in self.all_targets if t.scene is not None}
        if "command" in uses and self.command is None and "command" not in self.scenes:
            raise ValueError('scene = "command" needs a [command] table (argv, parameters)')
        if "repose" in self.scenes and "base" in self.model_fields_set:
            raise ValueError("give the repose scene's settings once: [base] or [scenes.repose]")
        if "cylinder" in self.scenes and self.cylinder is not None:
            raise ValueError("give the cylinder scene's settings once: [cylinder] or [scenes.cylinder]")
        if "command" in self.scenes and self.command is not None:
            raise ValueError("give the command scene's settings once: [command] or [scenes.command]")
        return self


def target_labels(cfg: CampaignConfig) -> list[str]:
    """Each target's name: its own, else ``target`` (one target) or ``target_<i>``."""
    ts = cfg.all_targets
    labels = [t.name or ("target" if len(ts) == 1 else f"target_{i + 1}") for i, t in enumerate(ts)]
    if len(set(labels)) != len(labels):
        raise InputError("targets: names repeated")
    return labels


def load_campaign(path: str | Path) -> tuple[CampaignConfig, Path]:
    """Read a campaign file and check it against the schema; returns the config and the
    file's folder.

    The scene-specific checks (the scene exists, every response named is one it gives, every
    factor key is one of its physical parameters, its settings at both ends of every range)
    need the scene's own declaration, which lives a floor up: the campaign calls
    :func:`demcal.calibrate.conditions.check_campaign_scenes` after this (this layer imports no scene).
    """
    p = Path(path)
    cfg = validate(CampaignConfig, read_toml(p), str(p))
    target_labels(cfg)
    for t in cfg.all_targets:
        for item in t.set:
            parse_set(item)
    return cfg, p.resolve().parent


def factor_centre(f: FactorEntry) -> float:
    """A factor's centre: its ``center``, else the middle of its range."""
    return f.center if f.center is not None else 0.5 * (f.low + f.high)


def factor_centres(factors) -> dict[str, float]:
    """Every factor's config key → its centre (:func:`factor_centre`): the box's centre
    point, where a campaign checks and describes its runs."""
    return {f.key: factor_centre(f) for f in factors}


def resolve_path(here: Path, name: str) -> Path:
    q = Path(name)
    return q if q.is_absolute() else here / q


def base_data(base: BaseRepose, here: Path) -> tuple[dict, str | None]:
    """The base repose tables (file ← sets) and the preset name."""
    data: dict = {}
    if base.config is not None:
        data = read_toml(resolve_path(here, base.config))
        for table in ("funnel", "disc"):
            stl = data.get(table, {}).get("stl") if isinstance(data.get(table), dict) else None
            if stl and not Path(stl).is_absolute():
                data[table]["stl"] = str(resolve_path(resolve_path(here, base.config).parent, stl))
    for item in base.set:
        parse_set(item)   # a malformed item is a one-line error
    data = apply_sets(data, base.set)
    preset = base.preset if base.preset is not None else data.get("preset")
    return data, preset


def repose_for(base: BaseRepose, here: Path, values: dict[str, float], seed: int,
               sets: list[str] | tuple[str, ...] = ()) -> ReposeConfig:
    """The full resolved repose config of one run: base ← ``sets`` (a target's condition)
    ← factor values (by repose-config key) ← ``particles.seed``."""
    data, preset = base_data(base, here)
    data = apply_sets(data, list(sets) + [f"{k}={float(v)!r}" for k, v in values.items()]
                      + [f"particles.seed={int(seed)}"])
    if not base.keep_trajectories:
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


# the physical parameters of the repose scene a factor may set (not seeds, counts, presets,
# geometry or run control: those are the experiment, not the material)
REPOSE_PARAMETER_TABLES = {
    "material": ("density", "shear_modulus", "poisson"),
    "steel": ("density", "shear_modulus", "poisson"),
    "particle_particle": ("restitution", "static_friction", "rolling_friction", "surface_energy"),
    "particle_steel": ("restitution", "static_friction", "rolling_friction", "surface_energy"),
    "particles": ("radius_mean", "radius_sd"),
}


def repose_parameter_keys() -> frozenset[str]:
    """``table.key`` of every repose-config value that is a physical parameter."""
    probe = ReposeConfig().model_dump()
    keys = set()
    for table, names in REPOSE_PARAMETER_TABLES.items():
        keys |= {f"{table}.{n}" for n in names if n in probe.get(table, {})}
    return frozenset(keys)


def check_repose_base(base: BaseRepose, here: Path, factors) -> ReposeConfig:
    """The base config with every factor at its centre; both ends of each range must give a
    valid repose config too (a negative friction, for one, is refused)."""
    mids = factor_centres(factors)
    rc = repose_for(base, here, mids, seed=0)
    for f in factors:
        for v in (f.low, f.high):
            try:
                repose_for(base, here, {**mids, f.key: v}, seed=0)
            except InputError as exc:
                raise InputError(f"factor {f.name} = {v:g}: {exc}") from None
    return rc
