"""The one material / interaction / contact-model schema of scene files and repose configs.

Scene files (``[[materials]]``, ``[[interactions]]``, ``[contact]``) and repose configs
(``[material]``, ``[steel]``, ``[particle_particle]``, ``[particle_steel]``, ``[contact]``)
use these models; the engine objects are made from them by :meth:`MaterialSpec.to_engine`,
:meth:`InteractionProperties.to_engine` and :meth:`ContactSpec.to_engine` (the keys are
the engine's field names, so nothing is copied field by field). See ``docs/simulate.md``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, ValidationInfo, field_validator, model_validator

from demcal import plausible
from demcal.config.base import StrictModel
from demcal.errors import InputError

__all__ = ["MaterialSpec", "InteractionProperties", "ContactSpec"]

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]


def forced(info: ValidationInfo) -> bool:
    """Whether validation runs with ``force`` (``--force``): the plausibility table's
    ranges (:mod:`demcal.plausible`) are then not enforced."""
    ctx = info.context
    return bool(ctx.get("force")) if isinstance(ctx, dict) else False


def plausible_value(name: str, value, info: ValidationInfo):
    """A field validator's body: ``value`` checked against :data:`demcal.plausible.TABLE`."""
    if value is None or forced(info) or not isinstance(value, (int, float)):
        return value
    msg = plausible.message(name, float(value))
    if msg is not None:
        raise ValueError(msg)
    return value


class MaterialSpec(StrictModel):
    """A solid: name, density ρ (kg/m³), shear modulus G (Pa), Poisson ratio ν."""

    name: Annotated[str, Field(min_length=1)]
    density: PositiveFloat
    shear_modulus: PositiveFloat
    poisson: Annotated[float, Field(gt=-1.0, lt=0.5)]

    @field_validator("density", "shear_modulus")
    @classmethod
    def _plausible(cls, v: float, info: ValidationInfo) -> float:
        return plausible_value(info.field_name, v, info)

    def to_engine(self):
        """The engine's :class:`~demcal.dem.materials.Material`."""
        from demcal.dem.materials import Material

        return Material(**self.model_dump())


class InteractionProperties(StrictModel):
    """The contact coefficients of one pair of materials (DESIGN §3).

    ``restitution`` feeds the ``edem`` damping, ``eta_n0`` the ``viscoelastic`` one
    (LAMMPS's η_n0: F_d = -η_n0 a m* v_n); ``rolling_stiffness`` (k_roll, N/m) and
    ``rolling_damping_coefficient`` (γ_roll, N·s/m) with ``rolling_friction`` (μ_roll) the
    ``sds`` rolling model. A key the chosen sub-models need but the pair lacks is an error
    when the simulation is built.
    """

    restitution: Annotated[float, Field(gt=0, le=1)] | None = None
    static_friction: NonNegFloat
    rolling_friction: NonNegFloat
    surface_energy: NonNegFloat = 0.0
    eta_n0: NonNegFloat | None = None
    rolling_stiffness: PositiveFloat | None = None
    rolling_damping_coefficient: NonNegFloat | None = None

    @field_validator("restitution", "static_friction", "rolling_friction", "surface_energy")
    @classmethod
    def _plausible(cls, v, info: ValidationInfo):
        v = plausible_value(info.field_name, v, info)
        if info.field_name == "surface_energy" and v is not None and 0 < v < plausible.GAMMA_ZERO:
            return 0.0   # behaves as 0 (Hertz), not as a cut-off below floating resolution
        return v

    def to_engine(self, materials: tuple[str, str]):
        """The engine's :class:`~demcal.dem.materials.InteractionPair` for ``materials``."""
        from demcal.dem.materials import InteractionPair

        props = self.model_dump(include=set(InteractionProperties.model_fields))
        return InteractionPair(materials=tuple(materials), **props)


class ContactSpec(StrictModel):
    """``[contact]``: the sub-model of each slot, or a named combination (``preset``).

    Keys ``normal``, ``damping``, ``friction_limit``, ``tangential``, ``rolling`` override
    the preset's (default ``edem``: ``jkr_edem_v1``, ``edem``, ``repulsive``, ``mindlin``,
    ``A``). ``preset = "lammps_jkr"`` is LAMMPS's ``pair_style granular jkr ... damping
    viscoelastic tangential mindlin NULL 1.0 μ_s rolling sds ...``.
    """

    preset: str | None = None
    normal: str | None = None
    damping: str | None = None
    friction_limit: str | None = None
    tangential: str | None = None
    rolling: str | None = None

    @model_validator(mode="after")
    def _known(self) -> "ContactSpec":
        try:
            self.to_engine()
        except InputError as exc:
            raise ValueError(str(exc).removeprefix("contact: ")) from None
        return self

    def to_engine(self, rolling_model: str | None = None):
        """The :class:`~demcal.dem.slots.ContactModel`; ``rolling_model`` is the older key."""
        from demcal.dem import slots
        from demcal.dem.submodels.registry import REGISTRY

        chosen = slots.contact_model(
            self.preset, rolling_model=rolling_model, normal=self.normal,
            damping=self.damping, friction_limit=self.friction_limit,
            tangential=self.tangential, rolling=self.rolling)
        chosen.ids(REGISTRY)
        return chosen
