"""Field-by-field comparison of JSON-like answers with a stated float tolerance.

A bundled answer file holds floats computed by iterative fits and transcendental functions;
another CPU of the same kind (other SIMD paths in numpy, libm, BLAS) changes their last bits.
Compare strings, integers, booleans and the structure exactly, and floats within ``abs_tol``.
"""

from __future__ import annotations

import math

# The bundled answers are angles (deg), lengths (mm) and scales (mm/px) of order 0.1-100. Their
# generators reach them by scipy's least squares (xtol 1e-8 relative) and by arctan/exp, so the
# machine-to-machine spread is <= ~1e-8; 1e-6 in the unit of the field is 100x that and still
# 1e-4 of the smallest tolerance any estimator test uses (0.01 deg).
ANSWER_ABS_TOL = 1e-6


def json_mismatches(new, old, abs_tol: float = ANSWER_ABS_TOL, path: str = "") -> list[str]:
    """Where ``new`` and ``old`` differ: paths and values; floats within ``abs_tol`` agree."""
    if isinstance(old, bool) or isinstance(new, bool):
        return [] if new is old else [f"{path or '.'}: {new!r} != {old!r}"]
    if isinstance(old, (int, float)) and isinstance(new, (int, float)):
        if isinstance(old, int) and isinstance(new, int):
            return [] if new == old else [f"{path}: {new!r} != {old!r}"]
        if math.isfinite(old) and math.isfinite(new) and abs(new - old) <= abs_tol:
            return []
        if new == old:                          # equal infinities
            return []
        return [f"{path}: {new!r} != {old!r} (|diff| > {abs_tol:g})"]
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new), key=str):
            if k not in new or k not in old:
                out.append(f"{path}.{k}: only in {'old' if k in old else 'new'}")
            else:
                out += json_mismatches(new[k], old[k], abs_tol, f"{path}.{k}")
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(new)} != {len(old)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old)):
            out += json_mismatches(a, b, abs_tol, f"{path}[{i}]")
        return out
    return [] if new == old and type(new) is type(old) else [f"{path or '.'}: {new!r} != {old!r}"]


def assert_json_close(new, old, abs_tol: float = ANSWER_ABS_TOL) -> None:
    bad = json_mismatches(new, old, abs_tol)
    assert not bad, "answers differ:\n" + "\n".join(bad[:20])


def perturbed(obj, eps: float):
    """``obj`` with every float moved by ``eps`` (integers, strings and booleans kept)."""
    if isinstance(obj, bool) or isinstance(obj, int) or not isinstance(obj, (float, dict, list)):
        return obj
    if isinstance(obj, float):
        return obj + eps
    if isinstance(obj, dict):
        return {k: perturbed(v, eps) for k, v in obj.items()}
    return [perturbed(v, eps) for v in obj]
