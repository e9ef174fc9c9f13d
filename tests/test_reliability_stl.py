"""Issue 13, STL walls: a garbage file says it is not an STL mesh (not a module error)."""

import os
from pathlib import Path

import pytest

from demcal.dem.walls import MeshWall
from demcal.errors import InputError
from reliability_helpers import user_error

EX = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("content", [os.urandom(500), b"", b"not a mesh\n",
                                     b"\0" * 80 + (1000).to_bytes(4, "little") + b"\0" * 50])
def test_garbage_stl(tmp_path, content):
    p = tmp_path / "bad.stl"
    p.write_bytes(content)
    with pytest.raises(InputError) as info:
        MeshWall.from_stl(p, "steel")
    msg = str(info.value)
    assert "not an STL mesh" in msg and "ModuleNotFoundError" not in msg and "\n" not in msg


def test_garbage_stl_in_scene(tmp_path):
    (tmp_path / "bad.stl").write_bytes(os.urandom(300))
    text = (EX / "scenes/bounce.toml").read_text()
    text += '\n[[walls]]\ntype = "mesh"\nmaterial = "steel"\nfile = "bad.stl"\n'
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    msg = user_error("simulate", scene, "--out", tmp_path / "o")
    assert "walls.1 (mesh)" in msg and "not an STL mesh" in msg


def test_stl_directory(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        MeshWall.from_stl(tmp_path, "steel")
