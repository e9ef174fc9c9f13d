"""What a contact sub-model declares, the registry's layout, the choice and the per-pair table.

This file *declares*; :mod:`demcal.dem.slots` *assembles* (writes the dispatch and binds
the force loops to it). A sub-model module imports :class:`Param` and :class:`SubModel`
from here and nothing of the force loops, so declaring never pulls in the kernels it will
be compiled into.

The contact law is composed of five slots (after LAMMPS's ``granular_model``):

=================  =====================================================  ==================
slot               job                                                    default
=================  =====================================================  ==================
``normal``         elastic normal force, contact radius, reach, touch     ``jkr_edem_v1``
``damping``        normal and tangential damping coefficients             ``edem``
``friction_limit`` the normal force F_crit the Coulomb / rolling caps use  ``repulsive``
``tangential``     tangential spring with history, Coulomb limit          ``mindlin``
``rolling``        rolling resistance torque                              ``A``
=================  =====================================================  ==================

A sub-model is one module in :mod:`demcal.dem.submodels` holding a :class:`SubModel`
(``MODEL``) and its ``numba.njit`` kernels; :data:`demcal.dem.submodels.registry.REGISTRY`
lists them, one line each, and gives each its integer id (its place in its slot). The
per-pair table (:func:`fill_table`) has one column per parameter the registered sub-models
declare. See ``docs/engine.md``, "Adding a contact sub-model".

Kernel signatures, per slot (``*params``: the sub-model's declared parameters, in order;
``h, k, o``: the history array, the contact's row and the sub-model's first column, passed
only when the sub-model declares history):

* normal ``force(delta, r_eff, e_eff, pre, *params[, h, k, o]) -> (touch, a, F_el, F_rep,
  F_pulloff)``; ``prepare(r_eff, e_eff, *params) -> pre`` (a per-pair constant computed at
  neighbour rebuilds); ``reach(r_eff, e_eff, pre, *params) -> m`` (how far beyond touch,
  ≥ 0, non-decreasing in R*).
* damping ``coefficients(a, e_eff, g_eff, m_eff, *params) -> (c_n, c_t)`` (N·s/m).
* friction_limit ``limit(F_el, F_rep, F_pulloff, F_n, *params) -> F_crit`` (N).
* tangential ``force(nx, ny, nz, vtx, vty, vtz, a, g_eff, c_t, F_crit, dt, *params, h, k,
  o) -> (F_t(3))``.
* rolling ``torque(nx, ny, nz, wrx, wry, wrz, a, e_eff, r_eff, i_roll, F_crit, dt, *params
  [, h, k, o]) -> (M(3), T_a)``.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from demcal.errors import InputError

SLOTS = ("normal", "damping", "friction_limit", "tangential", "rolling")
#: Table columns every contact has (filled from the two materials), then a defined flag.
BASE_COLUMNS = ("e_eff", "g_eff", "defined")
C_E, C_G, C_DEFINED = 0, 1, 2
#: Order of the slots' history blocks (each as wide as the widest of its sub-models; the
#: sub-models of one slot share the block, since only one of them is active).
HISTORY_ORDER = ("tangential", "rolling", "normal", "damping", "friction_limit")


@dataclass(frozen=True)
class Param:
    """A per-pair parameter a sub-model reads: an interaction key (or a run option).

    ``name`` is the key looked up on the :class:`~demcal.dem.materials.InteractionPair`
    (or in the simulation's options, e.g. ``rolling_damping``); ``column`` the table column
    it fills (default ``name``; two sub-models naming the same column share it);
    ``convert`` maps the key's value to the column's (e.g. restitution → β).
    """

    name: str
    column: str | None = None
    convert: Callable[[float], float] | None = None
    doc: str = ""
    option: bool = False        # a run option of the Simulation, not an interaction key

    @property
    def col(self) -> str:
        return self.column or self.name


@dataclass(frozen=True)
class SubModel:
    """What one contact sub-model declares.

    Parameters
    ----------
    slot : str
        One of :data:`SLOTS`.
    name : str
        The name scene files and configs select it by (``[contact] normal = "hertz"``).
    module : str
        Import path of the module holding its kernels (``force``, ``prepare``, ``reach``,
        ``coefficients``, ``limit`` or ``torque``, as the slot asks).
    params : tuple of Param
        Per-pair parameters, passed to its kernels in this order after the slot's own
        arguments.
    history : tuple of float
        One entry per history float it keeps per contact: -1 for a component of a vector
        that flips sign when the pair's order is swapped, +1 for a scalar (a flag).
    needs_inertia : bool
        (rolling) whether its kernel uses the rolling inertia ``i_roll``.
    contact_torque : bool
        (rolling) whether its kernel returns a contact torque M (type C, sds); False for
        one that acts only through the type-A magnitude, so the pair loop need not store M.
    doc : str
        One line for the docs and error messages.
    """

    slot: str
    name: str
    module: str
    params: tuple[Param, ...] = ()
    history: tuple[float, ...] = ()
    needs_inertia: bool = False
    doc: str = ""
    contact_torque: bool = True

    def __post_init__(self) -> None:
        if self.slot not in SLOTS:
            raise ValueError(f"sub-model {self.name!r}: unknown slot {self.slot!r}")

    @property
    def kernels(self) -> "types.ModuleType":
        import importlib

        return importlib.import_module(self.module)


@dataclass(frozen=True)
class Registry:
    """The registered sub-models, in id order within each slot; table and history layout."""

    models: tuple[SubModel, ...]
    columns: tuple[str, ...] = field(init=False)
    history_offset: Mapping[tuple[str, str], int] = field(init=False)
    n_history: int = field(init=False)

    def __post_init__(self) -> None:
        seen = set()
        for m in self.models:
            if (m.slot, m.name) in seen:
                raise ValueError(f"sub-model {m.slot} {m.name!r} registered twice")
            seen.add((m.slot, m.name))
        cols = list(BASE_COLUMNS)
        for m in self.models:
            for p in m.params:
                if p.col not in cols:
                    cols.append(p.col)
        object.__setattr__(self, "columns", tuple(cols))
        offsets: dict[tuple[str, str], int] = {}
        width_total = 0
        for slot in HISTORY_ORDER:
            for m in self.models:
                if m.slot == slot:
                    offsets[(slot, m.name)] = width_total
            width_total += max([len(m.history) for m in self.models if m.slot == slot] + [0])
        object.__setattr__(self, "history_offset", offsets)
        object.__setattr__(self, "n_history", width_total)

    def history_flip(self, chosen: "ContactModel") -> np.ndarray:
        """Per history column, the factor applied when a pair's order is swapped (i ↔ j)."""
        flip = np.ones(self.n_history)
        for m in chosen.sub_models(self):
            o = self.history_offset[(m.slot, m.name)]
            flip[o:o + len(m.history)] = m.history
        return flip

    def with_model(self, model: SubModel) -> "Registry":
        """A new registry with ``model`` appended (the existing ids and columns unchanged)."""
        return Registry(self.models + (model,))

    def in_slot(self, slot: str) -> list[SubModel]:
        return [m for m in self.models if m.slot == slot]

    def get(self, slot: str, name: str) -> SubModel:
        for m in self.in_slot(slot):
            if m.name == name:
                return m
        names = ", ".join(m.name for m in self.in_slot(slot))
        raise InputError(f"contact: unknown {slot} model {name!r} (choose one of: {names})")

    def model_id(self, slot: str, name: str) -> int:
        return self.in_slot(slot).index(self.get(slot, name))

    def column(self, name: str) -> int:
        return self.columns.index(name)

    def fingerprint(self) -> str:
        """A short hash of the layout and the kernel modules (names a generated dispatch)."""
        h = hashlib.sha256()
        for m in self.models:
            h.update(f"{m.slot}:{m.name}:{m.module}:{[p.col for p in m.params]}:{m.history}"
                     .encode())
        return h.hexdigest()[:16]


# --------------------------------------------------------------------------- selection


@dataclass(frozen=True)
class ContactModel:
    """The sub-model chosen for each slot (names as in the registry)."""

    normal: str = "jkr_edem_v1"
    damping: str = "edem"
    friction_limit: str = "repulsive"
    tangential: str = "mindlin"
    rolling: str = "A"

    def ids(self, registry: Registry) -> np.ndarray:
        """The integer ids the kernels dispatch on, in :data:`SLOTS` order."""
        return np.array([registry.model_id(s, getattr(self, s)) for s in SLOTS], np.int64)

    def sub_models(self, registry: Registry) -> list[SubModel]:
        return [registry.get(s, getattr(self, s)) for s in SLOTS]


#: Named combinations. ``lammps_jkr`` is LAMMPS's ``pair_style granular jkr E η_n0 ν γ
#: damping viscoelastic tangential mindlin NULL 1.0 μ_s rolling sds k_roll γ_roll μ_roll``.
PRESETS: dict[str, ContactModel] = {
    "edem": ContactModel(),
    "lammps_jkr": ContactModel(normal="jkr_lammps", damping="viscoelastic",
                               friction_limit="marshall", tangential="mindlin_lammps",
                               rolling="sds"),
}


def contact_model(preset: str | None = None, *, rolling_model: str | None = None,
                  **slots: str | None) -> ContactModel:
    """The :class:`ContactModel` of a ``[contact]`` table.

    ``preset`` gives all slots (default ``edem``); ``slots`` (``normal=...``) override it
    one by one. ``rolling_model`` is the older ``[simulation] rolling_model`` key ("A",
    its default, or "C"): it sets the rolling slot when neither ``preset`` nor ``rolling``
    does; when they do, they win, and a ``rolling_model = "C"`` that contradicts them is an
    error.
    """
    name = preset or "edem"
    if name not in PRESETS:
        raise InputError(f"contact: unknown preset {name!r} (choose one of: {', '.join(PRESETS)})")
    chosen = PRESETS[name]
    over = {k: v for k, v in slots.items() if v is not None}
    for k in over:
        if k not in SLOTS:
            raise InputError(f"contact: unknown slot {k!r} (slots: {', '.join(SLOTS)})")
    if rolling_model is not None:
        if preset is None and "rolling" not in over:
            over["rolling"] = rolling_model
        else:
            rolling = over.get("rolling", chosen.rolling)
            if rolling_model != "A" and rolling_model != rolling:
                raise InputError(
                    f"contact: rolling_model = {rolling_model!r} contradicts the contact "
                    f"model's rolling = {rolling!r}; give one of them")
    return ContactModel(**{**chosen.__dict__, **over})


# --------------------------------------------------------------------------- table


def required_keys(registry: Registry, chosen: ContactModel) -> list[tuple[SubModel, str]]:
    """The interaction keys the chosen sub-models read, with the sub-model reading each."""
    return [(m, p.name) for m in chosen.sub_models(registry) for p in m.params if not p.option]


def fill_table(registry: Registry, chosen: ContactModel, n_materials: int,
               pairs: Sequence[tuple[int, int, float, float, Mapping[str, float | None]]]
               ) -> np.ndarray:
    """The per-pair table ``(M, M, n_columns)`` (both orders filled) for the chosen models.

    ``pairs``: ``(a, b, E*, G*, values)`` per interaction, ``values`` mapping parameter
    names (interaction keys and run options) to numbers or None. A parameter a chosen
    sub-model needs but the pair lacks is an :class:`InputError` naming both.
    """
    table = np.zeros((n_materials, n_materials, len(registry.columns)))
    needed = [(m, p) for m in chosen.sub_models(registry) for p in m.params]
    for a, b, e_eff, g_eff, values in pairs:
        row = np.zeros(len(registry.columns))
        row[C_E] = e_eff
        row[C_G] = g_eff
        row[C_DEFINED] = 1.0
        for m, p in needed:
            val = values.get(p.name)
            if val is None:
                raise InputError(
                    f"interaction {values.get('_name', f'{a}-{b}')}: the {m.slot} model "
                    f"{m.name!r} needs {p.name!r}")
            row[registry.column(p.col)] = p.convert(val) if p.convert else float(val)
        table[a, b] = row
        table[b, a] = row
    return table


def largest_reach(registry: Registry, chosen: ContactModel, table: np.ndarray,
                  r_max: float) -> float:
    """Largest reach beyond touch (m) of the chosen normal model over the defined pairs.

    Evaluated at R* = ``r_max`` (a particle on a wall), the largest R* that can occur.
    """
    model = registry.get("normal", chosen.normal)
    k = model.kernels
    cols = [registry.column(p.col) for p in model.params]
    reach = 0.0
    mm = table.shape[0]
    for a in range(mm):
        for b in range(mm):
            if table[a, b, C_DEFINED]:
                params = [float(table[a, b, c]) for c in cols]
                e_eff = float(table[a, b, C_E])
                pre = k.prepare(r_max, e_eff, *params)
                reach = max(reach, float(k.reach(r_max, e_eff, pre, *params)))
    return reach


def hertz_contact_time_of(model: SubModel) -> Callable:
    """The sub-model's contact-time estimate for the time-step check (Hertz by default)."""
    fn = getattr(model.kernels, "contact_time", None)
    if fn is not None:
        return fn
    from demcal.dem.materials import hertz_contact_time

    return hertz_contact_time
