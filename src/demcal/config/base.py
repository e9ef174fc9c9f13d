"""Shared pieces of the config models: strict models and one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from demcal.errors import InputError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """A config table: unknown keys are errors (a typo must not be silently ignored)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def format_validation_error(exc: ValidationError, source: str) -> str:
    """The first problem of a pydantic error as one line: ``source: key.path: message``."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"]) or "<root>"
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "missing":
        msg = "missing key"
    more = len(exc.errors()) - 1
    tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    return f"{source}: {loc}: {msg}{tail}"


def read_toml(path: str | Path) -> dict:
    """Read a TOML file; a missing or malformed file is an :class:`InputError`."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text (TOML) file") from None


def validate(model: type[M], data: dict, source: str) -> M:
    """Validate ``data`` against ``model``; errors become one-line :class:`InputError`."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputError(format_validation_error(exc, source)) from None


def load_toml(path: str | Path, model: type[M]) -> M:
    """Read and validate a TOML file in one step."""
    return validate(model, read_toml(path), str(path))
