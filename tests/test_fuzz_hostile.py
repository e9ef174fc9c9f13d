"""Issue 26: property-based tests of each class of hostile input or fault.

write targets, depth, plausibility, special files, streams, processes and locale (the
blown-up run is in test_reliability_blowup.py: it needs the engine). Each property failed
on the main branch of 18 Dec. Example counts are small (``FUZZ_FEW``) so the suite stays
fast; ``DEMCAL_FUZZ_EXAMPLES`` raises them.
"""

from __future__ import annotations

import math
import os
import string
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reliability_helpers import FUZZ, invoke

EX = Path(__file__).resolve().parents[1] / "examples"
FUZZ_FEW = settings(FUZZ, max_examples=int(os.environ.get("DEMCAL_FUZZ_EXAMPLES", "15")))


def _moisture_csv(folder: Path) -> Path:
    p = folder / "m.csv"
    if not p.exists():
        p.write_text("moisture,aor_deg\n0.05,30\n0.10,33\n0.15,36.5\n0.20,40\n0.25,42\n")
    return p


def _one_line_error(code: int, out: str) -> None:
    assert code == 2, out
    assert out.startswith("error: ") and "\n" not in out.strip(), out


# ------------------------------------------------------------------ write targets

_NAME = st.one_of(
    st.text(alphabet=string.ascii_letters + string.digits + "._-", min_size=1, max_size=20),
    st.integers(200, 400).map(lambda n: "n" * n),          # over NAME_MAX
    st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="/\0"),
            min_size=1, max_size=8),
)


@FUZZ_FEW
@given(name=_NAME, under_file=st.booleans())
def test_any_output_name_is_written_or_refused_in_one_line(tmp_path_factory, name, under_file):
    root = tmp_path_factory.mktemp("w")
    data = _moisture_csv(root)
    base = data if under_file else root          # a name under a file can never be written
    target = base / (name + ".json")
    code, out = invoke("moisture", "fit", data, "--save", target)
    if code == 0:
        assert target.is_file()
    else:
        _one_line_error(code, out)
        assert not os.path.lexists(target) if len(os.fsencode(target.name)) <= 255 else True


# ------------------------------------------------------------------ depth

@FUZZ_FEW
@given(depth=st.integers(65, 4000), kind=st.sampled_from(["array", "object"]))
def test_deep_json_names_the_limit(tmp_path_factory, depth, kind):
    p = tmp_path_factory.mktemp("d") / "m.json"
    o, c = ("[", "]") if kind == "array" else ('{"a":', "}")
    p.write_text(o * depth + "1" + c * depth)
    code, out = invoke("doe", "optimize", p, "--target", "40")
    _one_line_error(code, out)
    assert f"nested too deeply ({depth} levels, more than the limit 64)" in out


@FUZZ_FEW
@given(depth=st.integers(65, 4000), how=st.sampled_from(["dotted", "header", "array", "inline"]))
def test_deep_toml_names_the_limit(tmp_path_factory, depth, how):
    p = tmp_path_factory.mktemp("t") / "f.toml"
    if how == "dotted":
        text = ".".join(["k"] * depth) + " = 1\n"
    elif how == "header":
        text = "[" + ".".join(["k"] * depth) + "]\n"
    elif how == "array":
        text = "k = " + "[" * depth + "]" * depth + "\n"
    else:
        text = "k = " + "{a = " * depth + "1" + "}" * depth + "\n"
    p.write_text(text)
    code, out = invoke("doe", "design", "pb", p, "--out", p.parent / "d.csv")
    _one_line_error(code, out)
    assert "64" in out and "nested" in out
    assert not (p.parent / "d.csv").exists()


@FUZZ_FEW
@given(depth=st.integers(1, 64))
def test_nesting_within_the_limit_is_not_a_depth_error(depth):
    from demcal.jsonio import loads_checked

    value = loads_checked("[" * depth + "]" * depth, "x")
    for _ in range(depth - 1):
        value = value[0]
    assert value == []


# ------------------------------------------------------------------ plausibility

def _outside(rng):
    below = [rng.low / 10 if rng.low > 0 else -1.0] if not rng.low_open else [rng.low - 1.0]
    return st.sampled_from(below + [rng.high * 10 + 1.0, 1e300, -1e300])


@FUZZ_FEW
@given(data=st.data(), key=st.sampled_from(["density", "shear_modulus", "restitution",
                                             "static_friction", "rolling_friction",
                                             "surface_energy"]))
def test_implausible_material_values_are_refused_unless_forced(data, key):
    from demcal.config.base import validate
    from demcal.config.materials import InteractionProperties, MaterialSpec
    from demcal.errors import InputError
    from demcal.plausible import TABLE

    rng = TABLE[key]
    bad = data.draw(_outside(rng))
    if key in ("density", "shear_modulus"):
        model, base = MaterialSpec, {"name": "m", "density": 1500.0, "shear_modulus": 1e7,
                                     "poisson": 0.3}
    else:
        model, base = InteractionProperties, {"restitution": 0.5, "static_friction": 0.5,
                                              "rolling_friction": 0.1, "surface_energy": 0.1}
    with pytest.raises(InputError) as info:
        validate(model, {**base, key: bad}, "t")
    msg = str(info.value)
    assert "\n" not in msg and (("plausible range" in msg and "--force" in msg)
                                or "greater than" in msg or "less than" in msg)
    good = data.draw(st.floats(rng.low, rng.high, exclude_min=rng.low_open))
    assert getattr(validate(model, {**base, key: good}, "t"), key) == pytest.approx(
        good if key != "surface_energy" or good >= 1e-9 else 0.0)


@FUZZ_FEW
@given(target=st.one_of(st.floats(-1e300, 0.0), st.floats(90.0, 1e300)))
def test_angle_targets_outside_0_90_are_refused(tmp_path_factory, target):
    model = tmp_path_factory.mktemp("o") / "m.json"
    code, out = invoke("doe", "analyze", "rsm", EX / "doe/bbd_results.csv", "--response",
                       "aor_deg", "--save-model", model, "--json")
    assert code == 0, out
    code, out = invoke("doe", "optimize", model, "--target", repr(target))
    _one_line_error(code, out)
    assert "(0°, 90°)" in out


@FUZZ_FEW
@given(alpha=st.one_of(st.floats(allow_nan=True), st.just(math.nan)).filter(
    lambda a: not (0 < a < 1)))
def test_alpha_outside_0_1_is_refused(alpha):
    code, out = invoke("doe", "analyze", "screening", EX / "doe/pb_results.csv",
                       "--response", "aor_deg", "--alpha", repr(alpha))
    if code == 2 and not out.startswith("error: "):   # click refuses "nan"/"inf" itself
        return
    _one_line_error(code, out)


# ------------------------------------------------------------------ special files

@FUZZ_FEW
@given(verb=st.sampled_from(["model", "fit", "csv", "toml", "scene"]))
def test_fifo_inputs_are_refused_at_once(tmp_path_factory, verb):
    d = tmp_path_factory.mktemp("f")
    fifo = d / {"model": "m.json", "fit": "f.json", "csv": "r.csv", "toml": "f.toml",
                "scene": "s.toml"}[verb]
    os.mkfifo(fifo)
    args = {"model": ["doe", "optimize", fifo, "--target", "40"],
            "fit": ["moisture", "predict", fifo, "--moisture", "0.1"],
            "csv": ["moisture", "fit", fifo],
            "toml": ["doe", "design", "pb", fifo, "--out", d / "d.csv"],
            "scene": ["simulate", fifo, "--out", d / "o"]}[verb]
    code, out = invoke(*args)   # would block for ever reading the FIFO
    _one_line_error(code, out)


# ------------------------------------------------------------------ streams

@FUZZ_FEW
@given(n=st.integers(0, 3_000_000), stream=st.sampled_from(["stdout", "stderr"]))
def test_command_streams_are_bounded_tails(tmp_path_factory, n, stream):
    from demcal.scenes.command import SCENE, TAIL_BYTES

    d = tmp_path_factory.mktemp("s")
    script = d / "talk.py"
    script.write_text(
        "import json, os, sys\n"
        f"sys.{stream}.write('a' * {n - 1} + 'Z' if {n} else '')\n"
        "json.dump({'responses': {'angle_deg': 40.0}}, "
        "open(os.path.join(sys.argv[1], 'result.json'), 'w'))\n")
    cfg = {"argv": [sys.executable, str(script), "{out}"], "cwd": str(d), "parameters": {},
           "seed": 1, "timeout_s": 60, "responses": ["angle_deg"], "measure": {}}
    res = SCENE.run(cfg, d / "run")
    assert res["responses"]["angle_deg"] == 40.0
    kept = (d / "run" / f"{stream}.txt").read_bytes()
    assert len(kept) <= TAIL_BYTES + 100
    if n:
        assert kept.endswith(b"Z")
    if n > TAIL_BYTES:
        assert kept.startswith(b"[demcal kept the last")


# ------------------------------------------------------------------ result.json garbage

_GARBAGE = st.one_of(
    st.binary(max_size=40).map(lambda b: b.decode("latin-1")),
    st.sampled_from(['{"responses": {"angle_deg": "x"}}', '{"responses": {"angle_deg": true}}',
                     '{"responses": {"angle_deg": 40}, "refused": "no"}',
                     '{"responses": {"angle_deg": 40}, "refused": [1]}',
                     '{"responses": {"angle_deg": 40}, "notes": "n"}',
                     '{"responses": []}', "[]", "null", '{"responses": {"angle_deg": [1]}}']),
    st.integers(65, 3000).map(lambda k: '{"responses": ' + "[" * k + "]" * k + "}"),
)


@FUZZ_FEW
@given(text=_GARBAGE)
def test_result_json_garbage_fails_the_run_with_a_reason(tmp_path_factory, text):
    from demcal.errors import SimulationError
    from demcal.scenes.command import read_result_json

    p = tmp_path_factory.mktemp("r") / "result.json"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        res = read_result_json(p, ["angle_deg"])
    except SimulationError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("result.json")
        return
    assert set(res["responses"]) == {"angle_deg"}


@FUZZ_FEW
@given(angle=st.one_of(st.floats(-1e300, 0.0), st.floats(90.0, 1e300)))
def test_command_angles_outside_0_90_are_refused(tmp_path_factory, angle):
    import json

    from demcal.scenes.command import read_result_json

    p = tmp_path_factory.mktemp("a") / "result.json"
    p.write_text(json.dumps({"responses": {"angle_deg": angle, "other": angle}}))
    res = read_result_json(p, ["angle_deg", "other"])
    assert res["responses"]["angle_deg"] is None
    assert "(0°, 90°)" in res["refused"]["angle_deg"]
    assert res["responses"]["other"] == angle   # not an angle by name: taken as given


# ------------------------------------------------------------------ locale

@FUZZ_FEW
@given(text=st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=40))
def test_ascii_fallback_encodes_anything(text):
    from demcal.cli._stream import HANDLER

    out = text.encode("ascii", errors=HANDLER).decode("ascii")
    assert ("°" not in text) or "deg" in out


# ------------------------------------------------------------------ blown up

@FUZZ_FEW
@given(n=st.integers(1, 6), data=st.data())
def test_blown_up_names_an_active_particle_and_removes_outputs(tmp_path_factory, n, data):
    import types

    import numpy as np

    from demcal.cli.simulate import blown_up
    from demcal.errors import SimulationError

    vals = st.sampled_from([0.0, 1.0, -3.0, 1e300, -1e300, math.inf, math.nan])
    v = np.array(data.draw(st.lists(st.lists(vals, min_size=3, max_size=3), min_size=n,
                                    max_size=n)), dtype=float)
    active = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    active[data.draw(st.integers(0, n - 1))] = True
    ids = np.array(data.draw(st.permutations(range(n))))
    sim = types.SimpleNamespace(_x=np.zeros((n, 3)), _v=v, _active=active, _ids=ids,
                                step_count=7, time=1.5e-6)
    out = tmp_path_factory.mktemp("b")
    (out / "vtk").mkdir()
    (out / "trajectory.npz").write_bytes(b"x")
    err = blown_up(sim, SimulationError("simulation blew up at t = 1.5e-06 s (step 7): x"),
                   out, Path("s.toml"))
    msg = str(err)
    assert "\n" not in msg and "step 7" in msg
    particle = int(msg.rsplit("particle ", 1)[1].split()[0])
    assert particle in set(ids[active].tolist())
    assert not (out / "vtk").exists() and not (out / "trajectory.npz").exists()


# ------------------------------------------------------------------ processes

@settings(FUZZ_FEW, max_examples=min(FUZZ_FEW.max_examples, 4))
@given(in_group=st.integers(0, 2), outside=st.integers(0, 2))
def test_command_leftovers_are_ended_and_counted(tmp_path_factory, in_group, outside):
    import uuid

    from demcal.scenes.command import SCENE

    d = tmp_path_factory.mktemp("p")
    token = f"demcal-fuzz-{uuid.uuid4().hex}"
    script = d / "spawn.py"
    script.write_text(
        "import json, os, subprocess, sys\n"
        f"for k in range({in_group} + {outside}):\n"
        "    subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)', "
        f"'{token}'], start_new_session=k >= {in_group})\n"
        "json.dump({'responses': {'angle_deg': 40.0}}, "
        "open(os.path.join(sys.argv[1], 'result.json'), 'w'))\n")
    cfg = {"argv": [sys.executable, str(script), "{out}"], "cwd": str(d), "parameters": {},
           "seed": 1, "timeout_s": 60, "responses": ["angle_deg"], "measure": {}}
    res = SCENE.run(cfg, d / "run")
    notes = " ".join(res.get("notes", []))
    alive = []
    for pid in os.listdir("/proc"):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
            state = Path(f"/proc/{pid}/stat").read_bytes().rsplit(b")", 1)[-1].split()[0]
        except (OSError, ValueError):
            continue
        if token.encode() in cmd and state != b"Z":
            alive.append(int(pid))
    for pid in alive:   # never leave them, even when the assertion fails
        os.kill(pid, 9)
    assert alive == []
    assert (f"{outside} process(es) started by the command left" in notes) == (outside > 0)
