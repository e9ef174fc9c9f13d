"""The config sections every physical test shares (the instrument layer's schema).

A test's config (:class:`InstrumentConfig`) holds the bulk material and the steel of the
instrument, the particle-particle and particle-steel pairs, the contact model, the
measurement of the side view, the spheres (:class:`SphereFeed`) and the run
(:class:`RunSettings`); each test adds its geometry and its own keys by subclassing. One
material file therefore describes every test. SI units (m, kg, s, Pa, J/m²) except names
ending in ``_mm`` or ``_deg``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from demcal.config.base import StrictModel, read_toml
from demcal.config.materials import (ContactSpec, InteractionProperties, MaterialSpec,
                                     plausible_value)
from demcal.errors import InputError

#: Most views the heap's silhouette is averaged over: one per degree of a half turn is
#: already smooth (a view and the opposite one see mirror images), and the rendering's
#: cost grows with the count (1e6 views of 1000 spheres ran for hours).
MAX_AZIMUTHS = 180


class MeasurementConfig(StrictModel):
    """Side-view rendering of the heap for the AoR estimator (DESIGN §5)."""

    pixel_mm: float = Field(default=0.5, gt=0)
    azimuths_deg: list[float] = Field(default_factory=lambda: [0.0, 45.0, 90.0, 135.0],
                                      min_length=1, max_length=MAX_AZIMUTHS)
    per_flank: bool = False  # fit each flank separately (left and right angles then differ)


class SphereFeed(StrictModel):
    """Sphere radii ~ normal(radius_mean, radius_sd) truncated at ± truncation_sd · sd (m),
    fed by a particle factory: ``feed_rate`` spheres per second, a batch every
    ``feed_interval`` s, at free places in the upper ``feed_zone`` fraction of the
    instrument's feed volume (EDEM's usual dynamic factory). ``seed`` drives the radii and
    the placement, so one seed gives one run. A test adds its count rule."""

    radius_mean: float = Field(gt=0)
    radius_sd: float = 0.0
    truncation_sd: float = Field(default=3.0, gt=0)
    seed: int = Field(default=0, ge=0)   # numpy's generators take non-negative seeds
    feed_rate: float = Field(default=5000.0, gt=0)     # particles per second
    feed_interval: float = Field(default=0.01, gt=0)   # s between batches
    feed_zone: float = Field(default=0.5, gt=0, le=1)  # upper fraction of the feed volume

    @field_validator("radius_mean")
    @classmethod
    def _plausible_radius(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value("radius", v, info)

    @model_validator(mode="after")
    def _positive_radii(self) -> "SphereFeed":
        if self.radius_sd < 0:
            raise ValueError(f"radius_sd must not be negative (got {self.radius_sd:g} m)")
        if self.radius_min <= 0:
            raise ValueError(f"radius_mean - truncation_sd*radius_sd = {self.radius_min:g} m: "
                             "radii would not stay positive")
        return self

    @property
    def radius_min(self) -> float:
        return self.radius_mean - self.truncation_sd * self.radius_sd

    @property
    def radius_max(self) -> float:
        return self.radius_mean + self.truncation_sd * self.radius_sd


class RunSettings(StrictModel):
    """Time stepping and the settled rule (s, J per particle).

    dt = ``dt_rayleigh_fraction`` × the Rayleigh step of the smallest sphere. The bed has
    settled once the mean kinetic energy per sphere has stayed below
    ``settled_kinetic_energy`` for ``settled_hold_time``, checked every ``check_every``;
    ``t_end`` bounds the run's simulated time. ``skin_fraction`` is the neighbour-list skin
    in units of the smallest radius (docs/engine.md, "Speed"); ``output_every`` writes the
    trajectory; ``rolling_model`` is ``"A"`` (EDEM standard) or ``"C"`` (EPSD). A test
    sets its own defaults and adds its own phases.

    ``sleep = true`` lets spheres at rest sleep (:mod:`demcal.dem.sleep`): a sphere whose
    speed and spin speed R|ω| have stayed below ``sleep_speed`` (m/s) for
    ``sleep_hold_time`` (s) is no longer integrated until an awake sphere touching it
    moves faster than ``wake_speed`` (m/s), a contact of it ends or a moving wall comes
    near. Why these defaults: :class:`~demcal.dem.sleep.SleepRule`."""

    dt_rayleigh_fraction: float = Field(default=0.1, gt=0, le=1)
    skin_fraction: float = Field(default=0.25, gt=0, le=2)
    t_end: float = Field(default=3.0, gt=0)
    settled_kinetic_energy: float = Field(default=1e-10, gt=0)
    settled_hold_time: float = Field(default=0.1, ge=0)
    check_every: float = Field(default=0.01, gt=0)
    output_every: float | None = Field(default=None, gt=0)
    rolling_model: Literal["A", "C"] = "A"
    #: sleeping spheres (demcal.dem.sleep; docs/engine.md, "Sleeping spheres"): off in
    #: every preset; heap for heap the same over 6 seeds at two materials (quick and paper
    #: scale), not yet tested at the study's 43° answer
    sleep: bool = False
    sleep_speed: float = Field(default=1e-3, gt=0)
    sleep_hold_time: float = Field(default=0.02, gt=0)
    wake_speed: float = Field(default=2e-3, gt=0)

    @model_validator(mode="after")
    def _wake_above_sleep(self):
        if self.wake_speed < self.sleep_speed:
            raise ValueError(f"run.wake_speed ({self.wake_speed} m/s) must not be below "
                             f"run.sleep_speed ({self.sleep_speed} m/s): a quiet neighbour "
                             f"would wake a sleeper")
        return self

    # fill_time_max: a test's phase limit (the cylinder's fill), checked as a run length
    @field_validator("t_end", "fill_time_max", check_fields=False)
    @classmethod
    def _plausible_t_end(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value("t_end", v, info)


class BaseDisc(StrictModel):
    """The steel base the bed rests on: a disc, upper face at z = 0, centred on the
    instrument's axis (m)."""

    diameter: float = Field(gt=0)

    @field_validator("diameter")
    @classmethod
    def _plausible(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value("length", v, info)


def default_material() -> MaterialSpec:
    """A mid-range soil-like substrate (DESIGN §4 ranges)."""
    return MaterialSpec(name="substrate", density=1500.0, shear_modulus=1e6, poisson=0.3)


def default_steel() -> MaterialSpec:
    """The study's steel: ν 0.3, G 7.9e10 Pa, ρ 7865 kg/m³ (DESIGN §4)."""
    return MaterialSpec(name="steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)


def default_particle_particle() -> InteractionProperties:
    return InteractionProperties(restitution=0.5, static_friction=0.6, rolling_friction=0.1,
                                 surface_energy=0.05)


def default_particle_steel() -> InteractionProperties:
    return InteractionProperties(restitution=0.5, static_friction=0.5, rolling_friction=0.1,
                                 surface_energy=0.0)


class InstrumentConfig(StrictModel):
    """What every test's config holds: materials, pairs, contact model, measurement.

    A test subclasses it with its geometry, ``particles`` (a :class:`SphereFeed`) and
    ``run`` (a :class:`RunSettings`: :meth:`contact_model` reads its ``rolling_model``), and
    checks its geometry in a validator of its own, which runs after this one's checks of
    the contact pairs and the names."""

    preset: str | None = None
    material: MaterialSpec = Field(default_factory=default_material)
    steel: MaterialSpec = Field(default_factory=default_steel)
    particle_particle: InteractionProperties = Field(default_factory=default_particle_particle)
    particle_steel: InteractionProperties = Field(default_factory=default_particle_steel)
    measurement: MeasurementConfig = Field(default_factory=MeasurementConfig)
    contact: ContactSpec = Field(default_factory=ContactSpec)

    @model_validator(mode="after")
    def _contact_pairs(self) -> "InstrumentConfig":
        from demcal.dem.slots import required_keys
        from demcal.dem.submodels.registry import REGISTRY

        try:
            chosen = self.contact_model()
        except InputError as exc:
            raise ValueError(str(exc)) from None
        for table in ("particle_particle", "particle_steel"):
            for model, key in required_keys(REGISTRY, chosen):
                if getattr(getattr(self, table), key) is None:
                    raise ValueError(f"{table}.{key} is missing (the {model.slot} model "
                                     f"{model.name!r} needs it)")
        if self.material.name == self.steel.name:
            raise ValueError(f"material and steel need different names (both '{self.steel.name}')")
        return self

    def contact_model(self):
        """The engine's :class:`~demcal.dem.slots.ContactModel` (``[contact]`` and
        ``run.rolling_model``)."""
        return self.contact.to_engine(rolling_model=self.run.rolling_model)

    def engine_materials(self):
        """``(materials, interactions)`` for the engine: the particles' material and steel,
        and the particle-particle and particle-steel pairs."""
        mat, steel = self.material, self.steel
        materials = [mat.to_engine(), steel.to_engine()]
        interactions = [self.particle_particle.to_engine((mat.name, mat.name)),
                        self.particle_steel.to_engine((mat.name, steel.name))]
        return materials, interactions


#: Tables of a test's config whose numbers are physical parameters of the material (the
#: keys a campaign factor may set in every test).
MATERIAL_PARAMETER_TABLES = {
    "material": ("density", "shear_modulus", "poisson"),
    "particle_particle": ("restitution", "static_friction", "rolling_friction", "surface_energy"),
    "particle_steel": ("restitution", "static_friction", "rolling_friction", "surface_energy"),
}


def parameter_keys(tables: dict[str, tuple[str, ...]]) -> frozenset[str]:
    """``table.key`` of every name in ``tables``."""
    return frozenset(f"{t}.{k}" for t, keys in tables.items() for k in keys)


class InstrumentSettings(StrictModel):
    """A campaign's table for a test built on the instrument layer (``[cylinder]``,
    ``[scenes.drum]``): the config every run starts from (a TOML file of the test, relative
    to the campaign file, and/or a preset, plus ``set`` overrides); the factors are set on
    top of it. Trajectories are dropped unless ``keep_trajectories``."""

    config: str | None = None
    preset: str | None = None
    set: list[str] = Field(default_factory=list)
    keep_trajectories: bool = False


def run_config_for(settings: InstrumentSettings, here: Path, values: dict[str, float], seed: int,
                   sets=(), *, build: Callable, source: str):
    """The full config of one campaign run of a test: its file ← the settings' sets ← a
    target's ``sets`` ← the factor values ← the run's seed, built by the test's
    ``build(data, preset=, sets=, source=)``."""
    data: dict = {}
    if settings.config is not None:
        data = read_toml(here / settings.config if not Path(settings.config).is_absolute()
                         else settings.config)
    over = list(settings.set) + list(sets) + [f"{k}={float(v)!r}" for k, v in values.items()]
    over.append(f"particles.seed={int(seed)}")
    cfg = build(data, preset=settings.preset, sets=over, source=source)
    if not settings.keep_trajectories and cfg.run.output_every is not None:
        cfg = cfg.model_copy(update={"run": cfg.run.model_copy(update={"output_every": None})})
    return cfg
