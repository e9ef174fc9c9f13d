"""The rotating-drum test config (``demcal drum``; docs/drum.md, "2. Simulation").

Built in layers like the other tests' (:mod:`demcal.config.layering`): the model defaults
below ← a preset (``quick`` or ``paper``) ← the TOML file's tables ← ``--set key=value``.
The materials, pairs, contact model and run tables are the instrument layer's
(:mod:`demcal.config.instrument`: one material file describes every test); the drum, the
fill and the measuring window are this test's own. SI units (m, kg, s, Pa, J/m²) except
names ending in ``_mm``, ``_deg`` or ``_rpm``. Every user mistake is a one-line
:class:`~demcal.errors.InputError`.

The drum: a horizontal steel cylinder (axis along y) closed by two steel end walls that
turn with it (GranuDrum's glass side walls are fixed to the drum: Lumay et al. 2012,
*Powder Technol.* 224, 19-27, §2.3). The engine has no periodic boundaries, so a slice of
the drum is a short drum with real, frictional end walls; their friction raises the angle
of a thin slice, which is why the slice is several sphere diameters deep and why a
calibration compares runs of one geometry only (docs/drum.md).
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field, ValidationInfo, field_validator, model_validator

from demcal.config.base import StrictModel, read_toml
from demcal.config.instrument import (MATERIAL_PARAMETER_TABLES, InstrumentConfig,
                                      InstrumentSettings, RunSettings, SphereFeed, parameter_keys,
                                      run_config_for)
from demcal.config.layering import layer_config, preset_data as _preset_data
from demcal.config.materials import plausible_value
from demcal.errors import InputError
from demcal.resources import check_particles, check_run_length

#: Solid fraction assumed for the bed when the sphere count comes from the fill fraction
#: (a poured, flowing bed of near-monosized spheres: 0.55-0.62; Yang et al. 2003 give
#: ~0.58 in the rolling regime).
BED_SOLID_FRACTION = 0.58


class DrumGeometry(StrictModel):
    """The drum (m, rpm): inner ``diameter``, ``depth`` between the end walls (the slice
    along the axis), the ``fill_fraction`` of its volume the bed takes, and its speed.

    The frames of the measurement are views along the axis rendered at ``view_px_per_mm``
    (:func:`demcal.aor.drum_render.render_drum_view`), measured over the central chord
    ``|x| ≤ chord_fraction R`` (angle) and the band ``|x| ≤ index_fraction R`` (index)."""

    diameter: float = Field(gt=0)
    depth: float = Field(gt=0)
    fill_fraction: float = Field(default=0.5, gt=0.05, lt=0.9)
    speed_rpm: float = Field(gt=0, le=200)
    view_px_per_mm: float = Field(default=5.0, gt=0, le=50)
    chord_fraction: float = Field(default=0.5, gt=0, le=1)
    index_fraction: float = Field(default=0.8, gt=0, le=1)

    @field_validator("diameter", "depth")
    @classmethod
    def _plausible(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value("length", v, info)

    @property
    def omega(self) -> float:
        """Angular speed, rad/s (2π rpm / 60)."""
        return 2.0 * math.pi * self.speed_rpm / 60.0

    @property
    def froude(self) -> float:
        """Froude number Fr = ω² R / g (rolling regime ≲ 1e-2; Mellmann 2001)."""
        return self.omega ** 2 * (self.diameter / 2) / 9.81


class DrumParticles(SphereFeed):
    """Sphere radii ~ normal(radius_mean, radius_sd) truncated at ± truncation_sd · sd (m).

    ``count``: the spheres of the fill; ``None`` takes it from the drum's fill fraction,
    N = fill_fraction · π R² depth · :data:`BED_SOLID_FRACTION` / (4/3 π radius_mean³).
    They start on a jittered close-packed lattice in the lowest part of the drum (``seed``
    drives radii and jitter) and settle during the spin-up; the lattice is spaced by the
    largest sphere, so the defaults keep the spread narrow (5 %, truncated at 2 sd: a
    half-full drum needs a start lattice of solid fraction ≥ 0.29). (The factory keys of :class:`SphereFeed`
    are not used: the drum is filled at once.)"""

    count: int | None = Field(default=None, ge=1)


class DrumRun(RunSettings):
    """Time stepping and the two phases (s).

    The drum turns from t = 0 (the lattice fill collapses into a bed during the first part
    of the ``spin_up_time``); the ``window_time`` after it is measured, a frame every
    ``frame_interval``. ``t_end`` is ``spin_up_time + window_time`` (set here; a value given
    for it is replaced). The settled keys are not used (a drum never settles)."""

    spin_up_time: float = Field(default=1.0, gt=0)
    window_time: float = Field(default=1.5, gt=0)
    frame_interval: float = Field(default=0.05, gt=0)

    @model_validator(mode="before")
    @classmethod
    def _t_end(cls, data):
        if isinstance(data, dict):
            d = dict(data)
            spin = d.get("spin_up_time", cls.model_fields["spin_up_time"].default)
            win = d.get("window_time", cls.model_fields["window_time"].default)
            if isinstance(spin, (int, float)) and isinstance(win, (int, float)):
                d["t_end"] = float(spin) + float(win)
            return d
        return data


class DrumConfig(InstrumentConfig):
    """The whole rotating-drum test (defaults: the instrument layer's material and pairs)."""

    drum: DrumGeometry = Field(
        default_factory=lambda: DrumGeometry(diameter=0.084, depth=0.02, speed_rpm=15.0))
    particles: DrumParticles = Field(
        default_factory=lambda: DrumParticles(radius_mean=1e-3, radius_sd=5e-5, truncation_sd=2.0))
    run: DrumRun = Field(default_factory=DrumRun)

    @model_validator(mode="after")
    def _instrument(self) -> "DrumConfig":
        d, p, rc = self.drum, self.particles, self.run
        if d.diameter < 10 * 2 * p.radius_max:
            raise ValueError(f"drum.diameter {d.diameter * 1e3:g} mm is under 10 particle "
                             f"diameters ({20 * p.radius_max * 1e3:g} mm)")
        if d.depth < 2 * 2 * p.radius_max:
            raise ValueError(f"drum.depth {d.depth * 1e3:g} mm is under 2 particle diameters")
        if rc.frame_interval > rc.window_time / 2:
            raise ValueError(f"run.frame_interval {rc.frame_interval:g} s gives fewer than 2 "
                             f"frames in run.window_time {rc.window_time:g} s")
        if d.diameter * d.view_px_per_mm * 1e3 > 4000:
            raise ValueError(f"drum.view_px_per_mm {d.view_px_per_mm:g}: a view "
                             f"{d.diameter * d.view_px_per_mm * 1e3:.0f} px wide (at most 4000)")
        dt = self.run.dt_rayleigh_fraction * self.material.to_engine().rayleigh_time_step(
            p.radius_min)
        check_run_length(rc.t_end, dt, rc.output_every, "run", force=None)
        return self

    @property
    def n_spheres(self) -> int:
        """The fill's sphere count (``particles.count``, else from the fill fraction)."""
        if self.particles.count is not None:
            return int(self.particles.count)
        d = self.drum
        bed = d.fill_fraction * math.pi * (d.diameter / 2) ** 2 * d.depth * BED_SOLID_FRACTION
        return max(1, int(round(bed / (4.0 / 3.0 * math.pi * self.particles.radius_mean ** 3))))


#: Presets: partial tables over the defaults (docs/drum.md, "2. Simulation").
PRESETS: dict[str, dict] = {
    # GranuDrum-like: an 84 mm drum, half full, at 15 rpm (the instrument runs 2-60 rpm),
    # a slice 10 sphere diameters deep (7 673 spheres of 1 mm). 2 s of spin-up (half
    # a turn), 4 s measured (a turn), a frame every 0.1 s (41 frames).
    # Rolling type C: the preset's material is cohesive (Bo 3.8), and under type A its bed
    # stood as a lump the bore slid under (Ω_bed/Ω 0.009, 25 Dec; docs/drum.md).
    "paper": {"drum": {"diameter": 0.084, "depth": 0.02, "speed_rpm": 15.0},
              "run": {"spin_up_time": 2.0, "window_time": 4.0, "frame_interval": 0.1,
                      "rolling_model": "C"}},
    # Small and fast: a 50 mm drum, half full, 30 rpm (Fr = 0.025), a slice 5 sphere
    # diameters deep (about 1 400 spheres of 1 mm); 1 s of spin-up (half a turn), 1.5 s
    # measured, a frame every 0.05 s (31 frames); cohesionless as the other quick presets.
    "quick": {
        "particle_particle": {"surface_energy": 0.0},
        "drum": {"diameter": 0.05, "depth": 0.01, "speed_rpm": 30.0},
        "run": {"spin_up_time": 1.0, "window_time": 1.5, "frame_interval": 0.05},
    },
}


def preset_data(name: str) -> dict:
    """The partial config of a named preset."""
    return _preset_data(PRESETS, name)


def build_config(data: dict | None = None, *, preset: str | None = None,
                 sets: list[str] | tuple[str, ...] = (), source: str = "config",
                 force: bool = False) -> DrumConfig:
    """Layer defaults ← preset ← ``data`` ← ``sets`` and validate (one-line errors)."""
    cfg = layer_config(DrumConfig, PRESETS, data, preset=preset, sets=sets, source=source,
                       force=force, preset_hint="quick or paper")
    n = cfg.n_spheres
    check_particles(n, f"{source}: particles", force=force)
    d = cfg.drum
    solid = n * 4 / 3 * math.pi * cfg.particles.radius_mean ** 3
    if not force and solid > 0.6 * 0.9 * math.pi * (d.diameter / 2) ** 2 * d.depth:
        raise InputError(f"{source}: {n} spheres ({solid * 1e6:.3g} cm³ of solid) fill more "
                         "than 90 % of the drum as a bed; use fewer or a larger drum (or --force)")
    return cfg


def load_drum_config(path: str | Path | None, *, preset: str | None = None,
                     sets: list[str] | tuple[str, ...] = (), force: bool = False) -> DrumConfig:
    """Read a drum TOML file (or none: defaults) with a preset and overrides."""
    data = read_toml(path) if path is not None else {}
    return build_config(data, preset=preset, sets=sets,
                        source=str(path) if path else "config", force=force)


class DrumSettings(InstrumentSettings):
    """A campaign's ``[scenes.drum]`` table (``scene = "drum"``): the drum config every
    run starts from; the factors are set on top of it."""


#: Tables of the drum config whose numbers are physical parameters (factor keys).
PARAMETER_TABLES = MATERIAL_PARAMETER_TABLES


def drum_parameter_keys() -> frozenset[str]:
    """``table.key`` of every drum-config value a campaign factor may set."""
    return parameter_keys(PARAMETER_TABLES)


def drum_for(settings: DrumSettings, here: Path, values: dict[str, float], seed: int,
             sets: list[str] | tuple[str, ...] = ()) -> DrumConfig:
    """The full config of one campaign run (:func:`demcal.config.instrument.run_config_for`)."""
    return run_config_for(settings, here, values, seed, sets, build=build_config, source="drum")
