"""Kernel assembly: the force loops bound to a registry's sub-models.

:mod:`demcal.dem.submodels.base` *declares* (``Param``, ``SubModel``, ``Registry``, the
contact choice and the per-pair table); this file *assembles*: :func:`dispatch_source`
writes, from a registry, the dispatch functions the force loops call (an ``if model == id``
chain per slot, which numba compiles to a jump; the default registry's copy is
:mod:`demcal.dem.submodels.dispatch`), and :func:`kernels_for` gives the force kernels of a
registry (the package's :mod:`demcal.dem.forces` for the default one, else the same loops
compiled against a dispatch written for it). The force loops never name a sub-model; the
generated dispatch reads each sub-model's columns of the per-pair table and passes them to
its kernel as plain floats. See ``docs/engine.md``, "Adding a contact sub-model".

The declarations are re-exported here (``slots.ContactModel``, ``slots.Param``, ...), as
before the split, for callers that import them from this module.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

from demcal.dem.submodels.base import (  # noqa: F401  (re-exported, see the docstring)
    BASE_COLUMNS,
    C_DEFINED,
    C_E,
    C_G,
    HISTORY_ORDER,
    PRESETS,
    SLOTS,
    ContactModel,
    Param,
    Registry,
    SubModel,
    contact_model,
    fill_table,
    hertz_contact_time_of,
    largest_reach,
    required_keys,
)

_KERNEL_NAME = {"normal": "force", "damping": "coefficients", "friction_limit": "limit",
                "tangential": "force", "rolling": "torque"}


# --------------------------------------------------------------------------- dispatch


def _call(m: SubModel, registry: Registry, fixed: str, hist: bool = True,
          fn: str | None = None) -> str:
    mod = m.module.rsplit(".", 1)[-1]
    args = [fixed] if fixed else []
    args += [f"t[mi, mj, {registry.column(p.col)}]" for p in m.params]
    if hist and m.history:
        args.append(f"h, k, {registry.history_offset[(m.slot, m.name)]}")
    return f"{mod}.{fn or _KERNEL_NAME[m.slot]}({', '.join(args)})"


def _chain(registry: Registry, slot: str, build, default: str) -> list[str]:
    lines = []
    for i, m in enumerate(registry.in_slot(slot)):
        lines.append(f"    {'if' if i == 0 else 'elif'} model == {i}:")
        lines.append(f"        return {build(m)}")
    lines.append(f"    return {default}")
    return lines


def dispatch_source(registry: Registry) -> str:
    """Python source of the dispatch functions for ``registry`` (one if-chain per slot)."""
    mods = sorted({m.module for m in registry.models})
    out = ['"""Contact sub-model dispatch, written by ``demcal.dem.slots.dispatch_source``.',
           "",
           "Do not edit: regenerate with ``python -m demcal.dem.slots`` after changing",
           "``demcal.dem.submodels.registry`` (a test checks that this file is current).",
           '"""', "", "import numba", ""]
    out += [f"import {m} as {m.rsplit('.', 1)[-1]}" for m in mods]
    out += ["", f"N_HISTORY = {registry.n_history}", f"COLUMNS = {registry.columns!r}", ""]
    deco = "@numba.njit(cache=True, inline=\"always\")"

    def fn(sig, body):
        out.extend(["", deco, f"def {sig}:"] + body + [""])

    fn("normal_force(model, t, mi, mj, h, k, delta, r_eff, pre)",
       _chain(registry, "normal", lambda m: _call(m, registry, "delta, r_eff, t[mi, mj, 0], pre"),
              "False, 0.0, 0.0, 0.0, 0.0"))
    fn("normal_prepare(model, t, mi, mj, r_eff)",
       _chain(registry, "normal",
              lambda m: _call(m, registry, "r_eff, t[mi, mj, 0]", hist=False, fn="prepare"),
              "0.0"))
    fn("normal_reach(model, t, mi, mj, r_eff, pre)",
       _chain(registry, "normal",
              lambda m: _call(m, registry, "r_eff, t[mi, mj, 0], pre", hist=False, fn="reach"),
              "0.0"))
    fn("damping_coefficients(model, t, mi, mj, a, m_eff)",
       _chain(registry, "damping",
              lambda m: _call(m, registry, "a, t[mi, mj, 0], t[mi, mj, 1], m_eff"), "0.0, 0.0"))
    fn("friction_limit(model, t, mi, mj, f_el, f_rep, f_pulloff, f_n)",
       _chain(registry, "friction_limit",
              lambda m: _call(m, registry, "f_el, f_rep, f_pulloff, f_n"), "0.0"))
    fn("tangential_force(model, t, mi, mj, h, k, nx, ny, nz, vtx, vty, vtz, a, c_t, f_crit, dt)",
       _chain(registry, "tangential",
              lambda m: _call(m, registry,
                              "nx, ny, nz, vtx, vty, vtz, a, t[mi, mj, 1], c_t, f_crit, dt"),
              "0.0, 0.0, 0.0"))
    fn("rolling_torque(model, t, mi, mj, h, k, nx, ny, nz, wrx, wry, wrz, a, r_eff, i_roll, "
       "f_crit, dt)",
       _chain(registry, "rolling",
              lambda m: _call(m, registry, "nx, ny, nz, wrx, wry, wrz, a, t[mi, mj, 0], r_eff, "
                              "i_roll, f_crit, dt"),
              "0.0, 0.0, 0.0, 0.0"))
    needs = [i for i, m in enumerate(registry.in_slot("rolling")) if m.needs_inertia]
    fn("rolling_needs_inertia(model)",
       [f"    return {' or '.join(f'model == {i}' for i in needs) or 'False'}"])
    return "\n".join(out).rstrip() + "\n"


@dataclass
class Kernels:
    """The engine's force kernels compiled for one registry."""

    contact: Callable
    pair_forces: Callable
    pair_prepare: Callable
    wall_prepare: Callable
    wall_forces: Callable
    gather: Callable


def kernels_for(registry: Registry) -> Kernels:
    """The force kernels for ``registry``: the package's for the default registry, else the
    same loops compiled against a dispatch written for it (:func:`_rebound`)."""
    from demcal.dem import forces
    from demcal.dem.submodels.registry import REGISTRY

    if registry.fingerprint() == REGISTRY.fingerprint():
        return Kernels(forces.contact, forces.pair_forces, forces.pair_prepare,
                       forces.wall_prepare, forces.wall_forces, forces.gather)
    return _rebound(registry)


def kernel_cache_dir() -> "Path":
    """Where the force loops of other registries are written and cached
    (``$DEMCAL_KERNEL_CACHE``, else ``~/.cache/demcal/kernels``)."""
    import os
    from pathlib import Path

    env = os.environ.get("DEMCAL_KERNEL_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "demcal" / "kernels"


def _rebound(registry: Registry) -> Kernels:
    """The force loops (``forces.py``) written into one module with ``registry``'s dispatch.

    The module is a real file under :func:`kernel_cache_dir`, named by a hash of everything
    compiled into it (the engine's sources, the sub-models' modules, the dispatch), so
    numba caches it on disk like the package's own kernels and a changed source gets a new
    file: the compilation is paid once per machine.
    """
    import importlib.util
    import inspect
    import os
    import re
    import sys

    from demcal.dem import _kernel_cache, forces

    loops = inspect.getsource(forces)
    loops, n = re.subn(r"from demcal\.dem\.submodels\.dispatch import \([^)]*\)\n", "", loops)
    if n != 1:
        raise RuntimeError("forces.py: the dispatch import was not found")
    source = loops + "\n\n# ---- dispatch ----\n" + dispatch_source(registry)
    h = hashlib.sha256(source.encode())
    h.update(_kernel_cache.sources_hash().encode())
    for mod in sorted({m.module for m in registry.models}):
        h.update(inspect.getsource(importlib.import_module(mod)).encode())
    name = f"demcal_forces_{h.hexdigest()[:20]}"
    if name in sys.modules:
        mod = sys.modules[name]
    else:
        folder = kernel_cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.py"
        if not path.is_file():
            tmp = folder / f".{name}.{os.getpid()}.tmp"
            tmp.write_text(source)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return Kernels(mod.contact, mod.pair_forces, mod.pair_prepare, mod.wall_prepare,
                   mod.wall_forces, mod.gather)


def _write_default_dispatch() -> None:
    from pathlib import Path

    from demcal.dem.submodels.registry import REGISTRY

    path = Path(__file__).with_name("submodels") / "dispatch.py"
    path.write_text(dispatch_source(REGISTRY))
    print(f"wrote {path}")


if __name__ == "__main__":
    _write_default_dispatch()
