"""The angle-of-repose test config (DESIGN §4): TOML tables, presets, ``--set`` overrides.

A config is built in layers, later ones winning key by key:

1. the model defaults below (the study's instrument: funnel outlet 150 mm above a
   150 mm steel disc, spheres of radius 1 mm ± 0.1 mm);
2. a preset (``quick`` or ``paper``), named by ``--preset`` or by a top-level
   ``preset = "..."`` key in the file;
3. the tables of the TOML file;
4. ``--set key=value`` overrides with dotted keys (``particle_particle.static_friction=0.2``).

All lengths are in metres, masses in kg, times in s, energies in J (SI), except the names
that say ``_mm`` or ``_deg``. Every user mistake is a one-line :class:`InputError`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from demcal.config.base import StrictModel, read_toml
from demcal.config.instrument import (MAX_AZIMUTHS, BaseDisc, InstrumentConfig,  # noqa: F401  (re-exported)
                                      MeasurementConfig, RunSettings, SphereFeed)
from demcal.config.layering import (apply_sets, deep_merge, layer_config,  # noqa: F401
                                    parse_set, preset_data as _preset_data)
from demcal.config.materials import InteractionProperties, MaterialSpec, plausible_value
from demcal.errors import InputError
from demcal.resources import check_particles, check_run_length


#: The shared schema (:mod:`demcal.config.materials`) under this module's older names.
MaterialConfig = MaterialSpec
InteractionConfig = InteractionProperties


class FunnelConfig(StrictModel):
    """Steel cone-frustum funnel, axis vertical through the disc centre (m).

    ``outlet_height`` is the height of the outlet above the disc's upper face. ``stl``
    replaces the frustum by a triangle mesh (in the scene's frame after ``stl_scale``); the
    initial packing still fills the frustum given by the diameters and height, so give
    them to match the mesh.
    """

    top_diameter: float = Field(gt=0)
    outlet_diameter: float = Field(gt=0)
    height: float = Field(gt=0)
    outlet_height: float = Field(gt=0)
    stl: str | None = None
    stl_scale: float = Field(default=1.0, gt=0)

    @field_validator("top_diameter", "outlet_diameter", "height", "outlet_height")
    @classmethod
    def _plausible(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value("length", v, info)

    @model_validator(mode="after")
    def _shape(self) -> "FunnelConfig":
        if self.outlet_diameter > self.top_diameter:
            raise ValueError(
                f"outlet_diameter {self.outlet_diameter:g} m is wider than top_diameter "
                f"{self.top_diameter:g} m"
            )
        return self


class DiscConfig(BaseDisc):
    """Steel base disc, upper face at z = 0, centred on the funnel axis (m); ``stl``
    replaces it by a triangle mesh (after ``stl_scale``)."""

    stl: str | None = None
    stl_scale: float = Field(default=1.0, gt=0)


class ParticlesConfig(SphereFeed):
    """Sphere radii ~ normal(radius_mean, radius_sd) truncated at ± truncation_sd · sd.

    Give ``count`` or ``total_mass`` (kg), not both. ``seed`` drives the radii and the
    placement, so one seed gives one run.

    ``fill = "factory"`` (default) inserts ``feed_rate`` particles per second, a batch every
    ``feed_interval`` s, at free places in the upper ``feed_zone`` fraction of the funnel
    (EDEM's usual dynamic factory). ``fill = "packed"`` starts with all of them in a loose
    packing in the funnel; cohesive fills (surface energy ≳ 0.1 J/m²) then arch over the
    outlet and jam, as a real cohesive powder would.

    ``stop_feed`` says when the factory stops: ``"count"`` (default) once all ``count``
    spheres (or ``total_mass``) are in; ``"rim"`` also stops it as soon as the heap's foot
    reaches the disc's rim, i.e. spheres at rest on the disc's outer ring (one mean
    diameter wide) line ``rim_fraction`` of its circumference. The spheres already in the
    funnel still pour out, so the heap covers the disc without the rim cutting it high up
    (what the study photographed). The count is then the most that may be fed.
    """

    count: int | None = None
    total_mass: float | None = None
    fill: Literal["factory", "packed"] = "factory"
    stop_feed: Literal["count", "rim"] = "count"
    rim_fraction: float = Field(default=0.5, gt=0, le=1)

    @model_validator(mode="after")
    def _count_rule(self) -> "ParticlesConfig":
        if (self.count is None) == (self.total_mass is None):
            raise ValueError("give exactly one of count and total_mass")
        if self.count is not None and self.count <= 0:
            raise ValueError(f"count must be at least 1 (got {self.count}): zero particles")
        if self.total_mass is not None and self.total_mass <= 0:
            raise ValueError(f"total_mass must be positive (got {self.total_mass:g} kg): zero particles")
        return self


class RunConfig(RunSettings):
    """Time stepping and stopping.

    dt = ``dt_rayleigh_fraction`` × Rayleigh step of the smallest radius. The run stops at
    ``t_end`` or once the mean kinetic energy per particle has stayed below
    ``settled_kinetic_energy`` (J per particle) for ``settled_hold_time`` s, checked every
    ``check_every`` s, whichever comes first. With ``stop_when_settled = False`` it runs to
    ``t_end`` whatever the heap does (the study stops every run at 3 s; the settling
    check is still made and recorded as ``settled_time_s``). ``skin_fraction`` is the
    neighbour-list skin in units of the smallest radius: the list is rebuilt whenever a
    sphere has moved half of it, so a larger skin means fewer rebuilds while spheres fall
    fast, at the cost of more candidate pairs in the heap (docs/engine.md, "Speed").

    ``settle_probes`` (s): hold times at which the run records what a settle stop with that
    hold would have measured, while it goes on (to ``t_end`` with ``stop_when_settled =
    false``, or to its own longer hold). A stop only breaks the loop, so the probe's heap is
    the one a run stopped there gets, bit for bit; one run thus compares the stop rules
    (``settle_probes`` in result.json; docs/repose.md, "When to stop"). The probes are
    taken for both ``settle_scope`` choices, whichever stops the run.

    ``settle_scope``: whose kinetic energy the settle rule watches: ``"all"`` the spheres in
    the run, ``"base"`` those whose centre lies above the disc's top face (z = 0), so that
    the few spheres that rolled off the heap and fall past the rim to the drop-out depth
    (or hang under the disc's edge) no longer hold the stop back.
    """

    # the study's test: 3 s simulated, a trajectory frame every 50 ms
    t_end: float = Field(default=3.0, gt=0)
    settled_hold_time: float = Field(default=0.1, ge=0)
    stop_when_settled: bool = True
    output_every: float | None = Field(default=0.05, gt=0)
    settle_probes: list[float] = Field(default_factory=list, max_length=16)
    settle_scope: Literal["all", "base"] = "all"

    @field_validator("settle_probes")
    @classmethod
    def _probe_holds(cls, v: list[float]) -> list[float]:
        if any(not (h >= 0 and math.isfinite(h)) for h in v):
            raise ValueError(f"settle_probes are hold times in s, each >= 0 (got {v})")
        return sorted(set(float(h) for h in v))


class ReposeConfig(InstrumentConfig):
    """The whole AoR test: materials, pairs, instrument, particles, run, measurement."""

    funnel: FunnelConfig = Field(
        default_factory=lambda: FunnelConfig(
            top_diameter=0.13, outlet_diameter=0.04, height=0.10, outlet_height=0.15
        )
    )
    disc: DiscConfig = Field(default_factory=lambda: DiscConfig(diameter=0.15))
    particles: ParticlesConfig = Field(
        default_factory=lambda: ParticlesConfig(radius_mean=1e-3, radius_sd=1e-4, count=60000)
    )
    run: RunConfig = Field(default_factory=RunConfig)

    @model_validator(mode="after")
    def _instrument(self) -> "ReposeConfig":
        d4 = 4 * 2 * self.particles.radius_mean
        if self.funnel.outlet_diameter < d4:
            raise ValueError(
                f"funnel.outlet_diameter {self.funnel.outlet_diameter * 1e3:g} mm is narrower than "
                f"4 particle diameters ({d4 * 1e3:g} mm)"
            )
        if self.disc.diameter < 4 * 2 * self.particles.radius_mean:
            raise ValueError(f"disc.diameter {self.disc.diameter * 1e3:g} mm is under 4 particle diameters")
        if self.funnel.outlet_height <= 2 * self.particles.radius_max:
            raise ValueError("funnel.outlet_height must exceed one particle diameter")
        # steps and frames: a frame every step (output_every < dt) is thousands of files
        dt = self.run.dt_rayleigh_fraction * rayleigh_step_estimate(self)
        check_run_length(self.run.t_end, dt, self.run.output_every, "run", force=None)
        return self


# Presets: partial tables laid over the model defaults (which are the study's instrument).
PRESETS: dict[str, dict] = {
    # The study's scale: 1 mm spheres fed at 30 000 /s through a 40 mm outlet 150 mm above the
    # 150 mm disc until spheres at rest line 15 % of the rim (at most 60 000), stopped once
    # settled (at most the study's 3 s): the settle stop's heap is the 3 s heap to 0.001°
    # (issue 34; docs/repose.md, "When to stop"). Fed until half the rim was lined (16 Dec), the
    # heap grew past its Gaussian shape into a dome convex down to its foot, which the Gaussian
    # method refuses; the trajectory's frames show a Gaussian heap while ~22 000 spheres lay on
    # the disc, which the 15 % rule stops at. docs/repose.md, "The paper preset".
    # Quiet for 0.02 s (not 0.1): the 0.02 s stop measured the 0.1 s stop's heap to 0.009°
    # on 13 pours at three materials (issue 34; docs/repose.md, "When to stop"). Sleeping
    # spheres stay off: the same heaps over 6 seeds at two materials, not yet tested at the
    # 43° answer, whose pours scatter widely (docs/engine.md, "Sleeping spheres").
    "paper": {"particles": {"feed_rate": 30000.0, "stop_feed": "rim", "rim_fraction": 0.15},
              "run": {"output_every": 0.25, "settled_hold_time": 0.02}},
    # Between the two (issue 22's scale ladder, docs/fidelity.md): the paper preset's shape at
    # 40 % of its size: a 60 mm disc, a 24 mm outlet 60 mm above it, spheres fed at 8000 /s
    # until spheres at rest line 15 % of the rim (at most 3000), stopped once settled.
    "mid": {
        "funnel": {"top_diameter": 0.06, "outlet_diameter": 0.024, "height": 0.04, "outlet_height": 0.06},
        "disc": {"diameter": 0.06},
        "particles": {"count": 3000, "feed_rate": 8000.0, "stop_feed": "rim", "rim_fraction": 0.15},
        "run": {"t_end": 1.5, "output_every": 0.25, "settled_hold_time": 0.05},
    },
    # Small and fast, same physics: a 40 mm disc, 1000 spheres fed at 4000 /s through a 20 mm
    # outlet 40 mm above the disc (a 14 mm outlet jams from γ = 0.1 J/m² on); G at the bottom
    # of the range gives the largest Rayleigh step.
    "quick": {
        "funnel": {"top_diameter": 0.044, "outlet_diameter": 0.02, "height": 0.03, "outlet_height": 0.04},
        "disc": {"diameter": 0.04},
        "particles": {"count": 1000, "feed_rate": 4000.0},
        "run": {"t_end": 3.0, "output_every": 0.1, "settled_hold_time": 0.05},
    },
}


_deep_merge = deep_merge   # the older private name (the coarse-graining benchmark uses it)


def preset_data(name: str) -> dict:
    """The partial config of a named preset."""
    return _preset_data(PRESETS, name)


def build_config(
    data: dict | None = None,
    *,
    preset: str | None = None,
    sets: list[str] | tuple[str, ...] = (),
    source: str = "config",
    force: bool = False,
) -> ReposeConfig:
    """Layer preset ← ``data`` (a file's tables) ← ``sets`` and validate.

    ``preset`` (from the CLI) wins over the file's own ``preset`` key. A config whose
    particles would not fit in memory is refused unless ``force`` (:mod:`demcal.resources`).
    """
    cfg = layer_config(ReposeConfig, PRESETS, data, preset=preset, sets=sets, source=source,
                       force=force, preset_hint="quick, mid or paper")
    check_particles(particle_count(cfg), f"{source}: particles", force=force)
    check_instrument_memory(cfg, source, force=force)
    return cfg


#: Bytes per cell of the engine's dense neighbour grid (CSR start, counts and the fill
#: copy: three int64 per cell, rounded up for the binning's temporaries).
GRID_BYTES_PER_CELL = 32
#: Bytes per candidate site of the initial packing (centres (n, 3) float64, distances and
#: masks while the sites are filtered).
PACKING_BYTES_PER_SITE = 64
#: Most pixels across a sphere's diameter in the rendered silhouette: the profile is
#: exact per column, so ~10 pixels a diameter already resolve a heap's flank.
MAX_PIXELS_PER_DIAMETER = 1000
#: Bytes per profile column per view of the silhouette (heights, masks, temporaries).
RENDER_BYTES_PER_COLUMN = 64


def instrument_memory(cfg: ReposeConfig) -> dict[str, float]:
    """Estimated peak memory (bytes) of the parts of a run that grow with the instrument,
    not with the particle count: the neighbour grid over the domain box, the candidate
    sites of the packing in the funnel, and the rendered silhouettes (one row per view)."""
    p, f = cfg.particles, cfg.funnel
    d_max = 2 * p.radius_max
    cell = d_max * (1 + cfg.run.skin_fraction)
    half = max(cfg.disc.diameter, f.top_diameter) / 2 + 0.01
    height = f.outlet_height + f.height + 0.05 + 0.02
    cells = math.ceil(2 * half / cell) ** 2 * math.ceil(height / cell)
    box_volume = f.top_diameter ** 2 * f.height   # the packing scans the funnel's bounding box
    sites = 4 * box_volume / (1.0 * d_max) ** 3 if p.fill == "packed" else 0.0
    columns = 2 * half * 1e3 / cfg.measurement.pixel_mm + 3
    return {"neighbour grid": cells * GRID_BYTES_PER_CELL,
            "packing sites": sites * PACKING_BYTES_PER_SITE,
            "silhouettes": len(cfg.measurement.azimuths_deg) * columns * RENDER_BYTES_PER_COLUMN}


def check_instrument_memory(cfg: ReposeConfig, source: str, *, force: bool = False) -> None:
    """Refuse a config whose instrument (funnel, disc, pixel) needs more memory than the
    limit of :mod:`demcal.resources`, before anything is allocated."""
    from demcal.resources import check_memory

    d_px = 2 * cfg.particles.radius_max * 1e3 / cfg.measurement.pixel_mm
    if not force and d_px > MAX_PIXELS_PER_DIAMETER:
        raise InputError(
            f"{source}: measurement.pixel_mm = {cfg.measurement.pixel_mm:g} mm puts {d_px:.3g} "
            f"pixels across a sphere, more than the limit {MAX_PIXELS_PER_DIAMETER} (the "
            "silhouette's cost grows with it and a heap needs no finer grid); use a larger "
            "pixel_mm (or --force)")
    parts = instrument_memory(cfg)
    name, worst = max(parts.items(), key=lambda kv: kv[1])
    check_memory(sum(parts.values()),
                 f"{source}: the instrument ({name}: funnel top {cfg.funnel.top_diameter:g} m, "
                 f"disc {cfg.disc.diameter:g} m, spheres of {2 * cfg.particles.radius_max:g} m, "
                 f"pixel {cfg.measurement.pixel_mm:g} mm)", force=force,
                 hint="use a smaller instrument, larger spheres or pixels (or --force)")


def particle_count(cfg: ReposeConfig) -> int:
    """Spheres of the test: ``particles.count``, or ``total_mass`` over the mass of a sphere
    of the mean radius (an estimate; the packing draws the radii)."""
    p = cfg.particles
    if p.count is not None:
        return int(p.count)
    return int(math.ceil(p.total_mass / (cfg.material.density * 4 / 3 * math.pi * p.radius_mean**3)))


def load_repose_config(
    path: str | Path | None,
    *,
    preset: str | None = None,
    sets: list[str] | tuple[str, ...] = (),
    force: bool = False,
) -> ReposeConfig:
    """Read a repose TOML file (or none: defaults) with a preset and overrides.

    Relative STL paths (``funnel.stl``, ``disc.stl``) are taken relative to the file's folder.
    """
    data = read_toml(path) if path is not None else {}
    cfg = build_config(data, preset=preset, sets=sets, source=str(path) if path else "config",
                       force=force)
    if path is not None:
        here = Path(path).resolve().parent
        for table in ("funnel", "disc"):
            part = getattr(cfg, table)
            if part.stl and not Path(part.stl).is_absolute():
                cfg = cfg.model_copy(update={table: part.model_copy(update={"stl": str(here / part.stl)})})
    return cfg


def rayleigh_step_estimate(cfg: ReposeConfig) -> float:
    """Rayleigh step of the smallest particle, T_R = πR√(ρ/G)/(0.1631ν + 0.8766) (s)."""
    return cfg.material.to_engine().rayleigh_time_step(cfg.particles.radius_min)
