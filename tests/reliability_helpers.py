"""In-process CLI calls that map exceptions the way ``demcal.cli.main`` does (issue 13 tests)."""

from __future__ import annotations

import time

from typer.testing import CliRunner

from demcal.cli import app, error_line
from demcal.errors import InputError

runner = CliRunner()


def invoke(*args) -> tuple[int, str]:
    """Exit code and output of ``demcal ARGS``; an unexpected exception propagates (a bug)."""
    res = runner.invoke(app, [str(a) for a in args], catch_exceptions=True)
    exc = res.exception
    if exc is not None and not isinstance(exc, SystemExit):
        mapped = error_line(exc)
        if mapped is None or mapped[0] == 1:   # a bug, or a run that failed: not a user error
            raise exc
        return mapped
    return res.exit_code, res.output


def user_error(*args, within: float = 30.0) -> str:
    """``demcal ARGS`` must be a one-line ``error:`` with exit 2 within ``within`` s."""
    t0 = time.perf_counter()
    code, out = invoke(*args)
    assert time.perf_counter() - t0 < within
    assert code == 2, out
    assert out.startswith("error: ") and "\n" not in out.strip(), out
    return out


# ----------------------------------------------------------------------------- fuzzing
# Strategies and helpers of the property-based tests (tests/test_fuzz_*.py): a valid
# config with one value replaced by a value of the wrong type or range.

import copy  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402

from hypothesis import HealthCheck, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: Fixed seed and no example database: the same examples on every machine, every run.
#: DEMCAL_FUZZ_EXAMPLES=5000 DEMCAL_FUZZ_RANDOM=1 hunts longer with fresh examples.
FUZZ = settings(derandomize=not os.environ.get("DEMCAL_FUZZ_RANDOM"), database=None,
                deadline=None, max_examples=int(os.environ.get("DEMCAL_FUZZ_EXAMPLES", "60")),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

_TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=12)
_FLOATS = st.floats(allow_nan=True, allow_infinity=True)

#: Values of the wrong type or range for any key.
BAD_VALUES = st.one_of(
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.sampled_from([0, -1, 1, 10**9, 10**30, 0.0, -0.0, -1.0, 1e-300, 1e300, math.nan,
                     math.inf, -math.inf, "", "nan", "1e9"]),
    _FLOATS,
    _TEXT,
    st.lists(_FLOATS, max_size=4),
    st.lists(st.integers(-3, 10**6), max_size=4),
    st.dictionaries(st.sampled_from(["a", "name", "type", "x"]), st.integers(-2, 2), max_size=2),
    st.just([[[[]]]]),
)


def leaf_paths(data, prefix=()) -> list[tuple]:
    """Every path to a value in nested dicts and lists (the lists' items included)."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        path = prefix + (k,)
        out.append(path)
        if isinstance(v, (dict, list)) and v:
            out.extend(leaf_paths(v, path))
    return out


def mutate(data, path, value, action: str = "set"):
    """A deep copy of ``data`` with ``path`` set to ``value``, deleted, or given a sibling
    unknown key (``action`` = set, delete, extra)."""
    out = copy.deepcopy(data)
    node = out
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if action == "delete":
        del node[last]
    elif action == "extra" and isinstance(node, dict):
        node["unknown_key"] = value
    else:
        node[last] = value
    return out


def toml_value(v) -> str:
    """A value as TOML text (inline tables and arrays)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """A whole document: one ``key = inline value`` line per top-level key."""
    return "".join(f"{json.dumps(str(k))} = {toml_value(v)}\n" for k, v in data.items())


def one_line_or_ok(fn, *args, **kwargs):
    """Call ``fn``: it returns, or raises a one-line InputError; anything else propagates."""
    try:
        return fn(*args, **kwargs)
    except InputError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, msg
        return None


def exit_ok_or_2(*args) -> tuple[int, str]:
    """``demcal ARGS`` in-process: exit 0, or exit 2 with one ``error:`` line (usage errors
    from click, also exit 2, print their usage block)."""
    code, out = invoke(*args)
    assert code in (0, 2), (code, out)
    if code == 2 and out.startswith("error: "):
        assert "\n" not in out.strip(), out
    return code, out
