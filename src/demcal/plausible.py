"""Physical plausibility: one table of the ranges a real material, contact or test can have.

Every material, interaction and run parameter that demcal reads (scene files, repose
configs, DOE factor boxes, moisture data) is checked against :data:`TABLE`. A value past
its range is not a typo that the engine could survive: steel with G = 1e-300 Pa lets every
sphere fall through the walls and the run still reports "settled"; a surface energy of
1e300 J/m² blows the run up at the first contact. Such a value is refused with a one-line
:class:`~demcal.errors.InputError` that names the range and its reason; ``force=True``
(``--force`` on the CLI) lets it through where research needs it.

Angles are not forced: an angle of repose, response or target, lies in (0°, 90°) by
definition (:func:`check_angle`).

This is a leaf module (it imports :mod:`demcal.errors` only), shared by the scene and
repose configs, the DOE verbs and the moisture verbs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from demcal.errors import InputError

__all__ = ["Range", "TABLE", "GAMMA_ZERO", "check", "check_angle", "is_angle_response",
           "ANGLE_RANGE_DEG"]


@dataclass(frozen=True)
class Range:
    """A plausible interval ``[low, high]`` (``low_open``: ``low`` itself excluded), SI units."""

    low: float
    high: float
    unit: str
    reason: str
    low_open: bool = False

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high

    def text(self) -> str:
        lo = "(" if self.low_open else "["
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{self.low:g}, {self.high:g}]{unit}"


#: The table. Keys are the config keys' last parts (``density``, ``static_friction``...).
TABLE: dict[str, Range] = {
    "density": Range(
        10.0, 25_000.0, "kg/m³",
        "from expanded-polystyrene beads and aerogel granules (~10-20 kg/m³) to osmium, the "
        "densest element (22 590 kg/m³)"),
    "shear_modulus": Range(
        1e3, 1e12, "Pa",
        "from soft gels and foams (~1 kPa; DEM often softens particles by 1e2-1e4, never below "
        "kPa) to diamond (4.8e11 Pa)"),
    "poisson": Range(
        -1.0, 0.5, "",
        "thermodynamic bounds of an isotropic elastic solid (ν = 0.5 is incompressible)",
        low_open=True),
    "restitution": Range(
        0.01, 1.0, "",
        "a rebound ratio; below 0.01 no measured granular contact rebounds and the damping "
        "formula tends to the critical one; above 1 a contact would create energy"),
    "static_friction": Range(
        0.0, 5.0, "",
        "measured sliding friction of dry, wet or cohesive granular contacts stays below ~2 "
        "(DEM calibrations use 0.1-1.5); 5 leaves room for research"),
    "rolling_friction": Range(
        0.0, 1.0, "",
        "EDEM's dimensionless μ_r (torque / (normal force × radius)); calibrated values are "
        "0.01-0.5, and μ_r ≥ 1 is a torque larger than the normal force times the radius"),
    "surface_energy": Range(
        0.0, 100.0, "J/m²",
        "JKR surface energies of moist soils, composts and powders are 0-20 J/m² in DEM "
        "calibrations; 100 leaves room for research (values below 1e-9 J/m² are taken as 0)"),
    "t_end": Range(
        1e-9, 1e4, "s",
        "from a single contact (~1e-7 s) to a long discharge; an AoR test settles in seconds "
        "and 1e4 s (2.8 h) of simulated time is ~1e9 steps for millimetre spheres",
        low_open=False),
    "radius": Range(
        1e-7, 1.0, "m",
        "from fine powders (0.1 µm) to boulders (1 m)"),
    "length": Range(
        1e-4, 100.0, "m",
        "an instrument's size (funnel, disc, cylinder), from a 0.1 mm micro-funnel to a "
        "100 m silo"),
    "speed": Range(
        0.0, 1e4, "m/s",
        "10 km/s is above any impact on granular matter studied with DEM (a rifle bullet "
        "flies at ~1 km/s; granular flows at a few m/s)"),
    "gravity": Range(
        0.0, 1e4, "m/s²",
        "from none (a test in space) to 1000 g, above the largest geotechnical centrifuges "
        "(~200 g)"),
    "angular_speed": Range(
        0.0, 1e6, "rad/s",
        "1e6 rad/s spins a 1 mm sphere's surface at 1 km/s"),
}

#: Surface energies below this are zero for the engine (J/m²): a cut-off gap below the
#: floating-point resolution of a contact, and a JKR branch the Ferrari root cannot resolve.
GAMMA_ZERO = 1e-9

#: The open interval an angle of repose lies in, degrees.
ANGLE_RANGE_DEG = (0.0, 90.0)


def check(name: str, value: float, where: str, *, force: bool = False) -> None:
    """Refuse ``value`` of parameter ``name`` (a :data:`TABLE` key) outside its range.

    ``where`` names the key in the message (``"material.density"``); ``force`` skips the
    check (a non-finite value is never let through).
    """
    rng = TABLE[name]
    if not math.isfinite(value):
        raise InputError(f"{where}: must be finite (got {value})")
    if force or rng.contains(value):
        return
    unit = f" {rng.unit}" if rng.unit else ""
    raise InputError(f"{where} = {value:.6g}{unit} is outside the plausible range "
                     f"{rng.text()} ({rng.reason}); --force to use it anyway")


def message(name: str, value: float) -> str | None:
    """The reason ``value`` of ``name`` is implausible, or None (for pydantic validators)."""
    rng = TABLE[name]
    if rng.contains(value):
        return None
    unit = f" {rng.unit}" if rng.unit else ""
    return (f"{value:.6g}{unit} is outside the plausible range {rng.text()} ({rng.reason}); "
            f"--force to use it anyway")


def is_angle_response(name: str) -> bool:
    """Whether a response named ``name`` is an angle of repose (degrees): ``*_deg``,
    ``angle*``, ``aor*``."""
    n = name.lower()
    return n.endswith("_deg") or n.startswith("angle") or n.startswith("aor")


def check_angle(value: float, where: str) -> None:
    """Refuse an angle of repose outside (0°, 90°) (no ``--force``: it is a definition)."""
    lo, hi = ANGLE_RANGE_DEG
    if not (math.isfinite(value) and lo < value < hi):
        raise InputError(f"{where} = {value:g}°: an angle of repose lies in (0°, 90°)")
