"""How every test's config is built: layers of tables, later ones winning key by key.

1. the test's model defaults;
2. a preset (by ``--preset`` or a top-level ``preset = "..."`` key in the file);
3. the tables of the TOML file;
4. ``--set key=value`` overrides with dotted keys (``particle_particle.static_friction=0.2``).

:func:`layer_config` does it for any test's pydantic model; every user mistake is a
one-line :class:`~demcal.errors.InputError`.
"""

from __future__ import annotations

import copy
import tomllib
from typing import TypeVar

from pydantic import BaseModel

from demcal.config.base import validate
from demcal.errors import InputError
from demcal.jsonio import MAX_DEPTH, text_depth

M = TypeVar("M", bound=BaseModel)


def deep_merge(base: dict, over: dict) -> dict:
    """``over`` laid over ``base`` table by table (copies; neither is changed).

    ``particles.count`` and ``particles.total_mass`` are alternatives: a layer that gives
    one drops the other below it."""
    out = copy.deepcopy(base)
    p_over = over.get("particles")
    if isinstance(p_over, dict) and isinstance(out.get("particles"), dict):
        for key, other in (("count", "total_mass"), ("total_mass", "count")):
            if p_over.get(key) is not None and p_over.get(other) is None:
                out["particles"].pop(other, None)
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def parse_set(item: str) -> tuple[list[str], object]:
    """Parse one ``key.path=value`` override; the value is read as a TOML value
    (``0.2``, ``true``, ``[0, 90]``, ``"x.stl"``), or else taken as a bare string."""
    if "=" not in item:
        raise InputError(f"--set {item!r}: expected key=value")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise InputError(f"--set {item[:60]!r}: empty key")
    if key.count(".") + 1 > MAX_DEPTH:
        raise InputError(f"--set {key[:40]}...: key nested too deeply ({key.count('.') + 1} "
                         f"parts, more than the limit {MAX_DEPTH})")
    raw = raw.strip()
    if text_depth(raw, toml=True) > MAX_DEPTH:
        raise InputError(f"--set {key}: value nested too deeply (more than the limit "
                         f"{MAX_DEPTH} levels)")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:
        raise InputError(f"--set {key}: value nested too deeply") from None
    return key.split("."), value


def apply_sets(data: dict, sets: list[str] | tuple[str, ...]) -> dict:
    """Lay ``--set`` overrides over a config dict (validated later, so typos are caught)."""
    out = copy.deepcopy(data)
    for item in sets:
        path, value = parse_set(item)
        node = out
        for part in path[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise InputError(f"--set {item!r}: {part} is not a table")
            node = nxt
        node[path[-1]] = value
    return out


def preset_data(presets: dict[str, dict], name: str) -> dict:
    """The partial config of a named preset (a copy)."""
    if name not in presets:
        raise InputError(f"unknown preset {name!r} (choose one of: {', '.join(presets)})")
    return copy.deepcopy(presets[name])


def _leaves(d: dict, prefix: str = ""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _warn_shadowed(preset: str, file_preset: str, preset_tables: dict, data: dict,
                   source: str) -> None:
    """Warn when ``--preset`` names another preset than the file's and the file sets some of
    that preset's keys itself: the file wins (defaults ← preset ← file), so those keep the
    file's values and the run is not the preset the user named."""
    import warnings

    flat = dict(_leaves({k: v for k, v in data.items() if k != "preset"}))
    shadowed = [k for k, v in _leaves(preset_tables) if k in flat and flat[k] != v]
    if shadowed:
        more = f" and {len(shadowed) - 4} more" if len(shadowed) > 4 else ""
        warnings.warn(
            f"--preset {preset}: {source} was written for preset {file_preset!r} and sets "
            f"{', '.join(shadowed[:4])}{more} itself, so these keep the file's values, not the "
            f"{preset} preset's (a file's tables override its preset); for the {preset} preset "
            f"as shipped, use a file with preset = \"{preset}\" and only the tables you change",
            stacklevel=3)


def layer_config(model: type[M], presets: dict[str, dict], data: dict | None, *,
                 preset: str | None, sets: list[str] | tuple[str, ...], source: str,
                 force: bool, preset_hint: str) -> M:
    """Layer ``model``'s defaults ← preset ← ``data`` (a file's tables) ← ``sets`` and
    validate. ``preset`` (from the CLI) wins over the file's own ``preset`` key;
    ``preset_hint`` names the presets in the error for a preset that is not a name."""
    data = dict(data or {})
    name = preset if preset is not None else data.get("preset")
    if name is not None and not isinstance(name, str):
        raise InputError(f"{source}: preset: expected a name ({preset_hint})")
    defaults = model().model_dump(exclude={"preset"})
    base = deep_merge(defaults, preset_data(presets, name)) if name is not None else defaults
    if preset is not None and data.get("preset") not in (None, preset):
        _warn_shadowed(preset, str(data["preset"]), preset_data(presets, preset), data, source)
    merged = deep_merge(base, data)
    merged = deep_merge(merged, apply_sets({}, sets))
    if name is not None:
        merged["preset"] = name
    return validate(model, merged, source, force=force)
