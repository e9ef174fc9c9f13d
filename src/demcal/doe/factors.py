"""Experimental factors: their box, coding and the factors TOML file.

A factor is a DEM parameter varied in a design, with a low and a high level in SI units.
Coded units map the box linearly onto [-1, +1]:

    x_coded = (x - m) / h,   m = (high + low) / 2,   h = (high - low) / 2

(Montgomery, *Design and Analysis of Experiments*, 8th ed., §14.3). An optional ``center``
sets the middle level that three-level designs (Box-Behnken) and centre points use; it
defaults to the midpoint ``m``. A centre other than ``m`` keeps the linear coding (so it is
not at coded 0) and makes the design non-symmetric: say why you want it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
from pydantic import Field, ValidationInfo, field_validator, model_validator

from demcal import plausible
from demcal.config.base import StrictModel, read_toml, validate
from demcal.errors import InputError

#: a factor name must be usable in term names such as ``A^2`` and ``A*B``
NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: design-table columns that are bookkeeping, never factors or responses
META_COLUMNS = ("std_order", "run_order", "replicate", "point_type", "block", "seed")
DUMMY_PREFIX = "dummy_"


@dataclass(frozen=True)
class Factor:
    """One factor of a design.

    Parameters
    ----------
    name : str
        Column name (letters, digits, ``_``; no ``*`` or ``^``).
    low, high : float
        Levels in actual (SI) units, ``low < high``.
    unit : str
        Unit label for tables and plots (e.g. ``"J/m^2"``, ``"-"``).
    center : float, optional
        Middle level; defaults to ``(low + high) / 2``.
    key : str, optional
        The config key this factor sets in a run (e.g. ``"particle_particle.static_friction"``
        of a repose config), for the calibration campaign; not used by the analysis.
    """

    name: str
    low: float
    high: float
    unit: str = "-"
    center: float | None = None
    key: str | None = None

    def __post_init__(self) -> None:
        if not NAME_PATTERN.match(self.name):
            raise InputError(
                f"factor name {self.name!r} is not usable in term names "
                "(letters, digits and _ only, not starting with a digit)"
            )
        if not (np.isfinite(self.low) and np.isfinite(self.high)):
            raise InputError(f"factor {self.name}: low and high must be finite numbers")
        if not self.low < self.high:
            raise InputError(f"factor {self.name}: low ({self.low}) must be below high ({self.high})")
        if self.center is not None and not self.low < self.center < self.high:
            raise InputError(f"factor {self.name}: center ({self.center}) must lie between low and high")

    @property
    def mid(self) -> float:
        """Midpoint of the box, coded 0."""
        return 0.5 * (self.low + self.high)

    @property
    def half_range(self) -> float:
        """Half the range, one coded unit."""
        return 0.5 * (self.high - self.low)

    @property
    def middle_level(self) -> float:
        """The level used for 0 in three-level designs and for centre points."""
        return self.mid if self.center is None else float(self.center)

    def to_coded(self, x):
        """Actual → coded units."""
        return (np.asarray(x, dtype=float) - self.mid) / self.half_range

    def to_actual(self, c):
        """Coded → actual units."""
        return self.mid + np.asarray(c, dtype=float) * self.half_range

    def to_dict(self) -> dict:
        d = {"name": self.name, "unit": self.unit, "low": self.low, "high": self.high}
        if self.center is not None:
            d["center"] = self.center
        if self.key is not None:
            d["key"] = self.key
        return d


def check_factors(factors: Sequence[Factor]) -> list[Factor]:
    """Return the factors as a list after checking that names are unique."""
    factors = list(factors)
    if not factors:
        raise InputError("no factors given")
    names = [f.name for f in factors]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"factor names must be unique: {', '.join(dup)} repeated")
    for n in names:
        if n in META_COLUMNS or n.startswith(DUMMY_PREFIX) or n == "Intercept":
            raise InputError(f"factor name {n!r} is reserved for design bookkeeping")
    return factors


def coded_frame(df: pd.DataFrame, factors: Sequence[Factor]) -> pd.DataFrame:
    """The factor columns of ``df`` (actual units) in coded units."""
    return pd.DataFrame({f.name: f.to_coded(df[f.name].to_numpy(float)) for f in factors}, index=df.index)


def actual_frame(coded: pd.DataFrame, factors: Sequence[Factor]) -> pd.DataFrame:
    """The factor columns of ``coded`` (coded units) in actual units."""
    return pd.DataFrame({f.name: f.to_actual(coded[f.name].to_numpy(float)) for f in factors}, index=coded.index)


# ---------------------------------------------------------------- the TOML file


class FactorSpec(StrictModel):
    name: str
    low: float
    high: float
    unit: str = "-"
    center: float | None = None
    key: str | None = None
    description: str = ""

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not NAME_PATTERN.match(v):
            raise ValueError("letters, digits and _ only, not starting with a digit")
        return v

    @model_validator(mode="after")
    def _box(self) -> "FactorSpec":
        if not self.low < self.high:
            raise ValueError(f"low ({self.low}) must be below high ({self.high})")
        if self.center is not None and not self.low < self.center < self.high:
            raise ValueError(f"center ({self.center}) must lie between low and high")
        return self

    @model_validator(mode="after")
    def _plausible(self, info: ValidationInfo) -> "FactorSpec":
        """A factor that sets a known parameter (``key`` ending in ``density``,
        ``static_friction``...) keeps its box inside :data:`demcal.plausible.TABLE`."""
        ctx = info.context
        if self.key is None or (isinstance(ctx, dict) and ctx.get("force")):
            return self
        name = self.key.rsplit(".", 1)[-1]
        if name in plausible.TABLE:
            for end in ("low", "high"):
                msg = plausible.message(name, getattr(self, end))
                if msg is not None:
                    raise ValueError(f"{end} of {self.key}: {msg}")
        return self


class DesignSpec(StrictModel):
    """Optional ``[design]`` table: defaults for ``demcal doe design``."""

    pb_runs: int | None = Field(default=None, ge=4)
    center_points: int | None = Field(default=None, ge=0)      # Box-Behnken
    pb_center_points: int = Field(default=0, ge=0)
    replicates: int = Field(default=1, ge=1)
    randomize: bool = False
    seed: int = Field(default=0, ge=0)
    factors: list[str] | None = None   # subset (by name) for the Box-Behnken stage


class FactorsFile(StrictModel):
    factors: list[FactorSpec] = Field(min_length=1)
    design: DesignSpec = DesignSpec()


def load_factors(path: str | Path, *, force: bool = False) -> tuple[list[Factor], DesignSpec]:
    """Read a factors TOML file (``[[factors]]`` tables with name, unit, low, high, center).

    Returns the factors and the optional ``[design]`` defaults. A factor whose ``key`` sets
    a parameter of :data:`demcal.plausible.TABLE` must keep its box inside the plausible
    range unless ``force``.
    """
    spec = validate(FactorsFile, read_toml(path), str(path), force=force)
    factors = check_factors(
        Factor(name=s.name, low=s.low, high=s.high, unit=s.unit, center=s.center, key=s.key)
        for s in spec.factors
    )
    return factors, spec.design


def factors_from_dicts(items: Sequence[dict]) -> list[Factor]:
    """Factors from ``{"name", "low", "high", "unit"?, "center"?}`` mappings (model JSON)."""
    try:
        return check_factors(
            Factor(name=str(d["name"]), low=float(d["low"]), high=float(d["high"]),
                   unit=str(d.get("unit", "-")), center=d.get("center"), key=d.get("key"))
            for d in items
        )
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"bad factor entry: {exc}") from None
