"""Parse an option's "a,b,..." list of numbers (the CLI and the web page share it)."""

from __future__ import annotations

from demcal.errors import InputError


def parse_numbers(text: str, n: int, label: str, kind: type = float) -> tuple:
    """``n`` comma- (or semicolon-) separated numbers of type ``kind`` from ``text``.

    Integers may be written as floats with no fraction ("3.0"). A wrong count or a
    non-number is an :class:`InputError` naming ``label`` (e.g. "--roi").
    """
    parts = [t.strip() for t in text.replace(";", ",").split(",")]
    try:
        vals = tuple(kind(float(t)) if kind is int and float(t).is_integer() else kind(t)
                     for t in parts)
    except (ValueError, OverflowError):
        raise InputError(f"{label} must be {n} {'integers' if kind is int else 'numbers'} "
                         f"separated by commas, got {text!r}") from None
    if len(vals) != n:
        raise InputError(f"{label} needs {n} comma-separated values, got {len(vals)}: {text!r}")
    return vals
