"""Scene files: validation of every table and of the checks across tables."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from demcal.config.scene import (
    _lattice_particles,
    build_walls,
    load_scene,
    required_pairs,
    scene_from_dict,
)
from demcal.dem import walls as W
from demcal.errors import InputError

GLASS = {"name": "glass", "density": 2500.0, "shear_modulus": 2.0e8, "poisson": 0.25}
STEEL = {"name": "steel", "density": 7865.0, "shear_modulus": 7.9e10, "poisson": 0.3}


def pair(a, b, **kw):
    d = {"pair": [a, b], "restitution": 0.5, "static_friction": 0.5, "rolling_friction": 0.05}
    d.update(kw)
    return d


def base_scene():
    return {
        "simulation": {"t_end": 1e-3, "dt": 1e-7},
        "materials": [dict(GLASS), dict(STEEL)],
        "interactions": [pair("glass", "glass"), pair("glass", "steel")],
        "particles": [{"material": "glass", "radius": 0.01, "position": [0.0, 0.0, 0.02]}],
        "walls": [
            {"type": "plane", "material": "steel", "point": [0, 0, 0], "normal": [0, 0, 1]}
        ],
    }


def fails(data, *words):
    with pytest.raises(InputError) as info:
        scene_from_dict(data, source="s.toml")
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


def test_valid_scene_and_defaults():
    scene = scene_from_dict(base_scene())
    sim = scene.simulation
    assert sim.gravity == (0.0, 0.0, -9.81)
    assert sim.rolling_model == "A"
    assert sim.output_interval == pytest.approx(1e-5)  # t_end / 100
    assert sim.fraction == 0.1
    p = scene.particles[0]
    assert p.velocity == (0, 0, 0) and p.angular_velocity == (0, 0, 0) and p.fixed is False
    assert scene.interactions[0].surface_energy == 0.0
    assert scene.n_particles == 1


def test_load_scene_from_file_and_mesh_path_relative_to_it(tmp_path):
    import trimesh

    trimesh.creation.box(extents=[100.0, 100.0, 10.0]).export(tmp_path / "tray.stl")
    text = """
[simulation]
t_end = 1e-3
dt_rayleigh_fraction = 0.2
rolling_model = "C"
[[materials]]
name = "glass"
density = 2500.0
shear_modulus = 2.0e8
poisson = 0.25
[[materials]]
name = "steel"
density = 7865.0
shear_modulus = 7.9e10
poisson = 0.3
[[interactions]]
pair = ["glass", "glass"]
restitution = 0.5
static_friction = 0.5
rolling_friction = 0.1
surface_energy = 0.5
[[interactions]]
pair = ["steel", "glass"]
restitution = 0.6
static_friction = 0.4
rolling_friction = 0.1
[[lattices]]
material = "glass"
radius = 1e-3
origin = [0.0, 0.0, 0.01]
counts = [2, 3, 4]
[[walls]]
type = "mesh"
material = "steel"
file = "tray.stl"
scale = 1e-3
[[walls]]
type = "cone"
material = "steel"
center = [0.0, 0.0, 0.05]
radius_bottom = 0.005
radius_top = 0.03
height = 0.04
"""
    (tmp_path / "scene.toml").write_text(text)
    scene = load_scene(tmp_path / "scene.toml")
    assert scene.base_dir == tmp_path
    assert scene.n_particles == 24
    assert scene.simulation.fraction == 0.2 and scene.simulation.rolling_model == "C"
    walls = build_walls(scene)
    assert isinstance(walls[0], W.MeshWall) and walls[0].faces.shape == (12, 3)
    np.testing.assert_allclose(walls[0].vertices.max(axis=0), [0.05, 0.05, 0.005])
    assert isinstance(walls[1], W.ConeWall) and walls[1].inside


def test_lattice_positions_and_radii():
    scene = base_scene()
    scene["particles"] = []
    scene["lattices"] = [
        {"material": "glass", "radius": 1e-3, "radius_sd": 1e-4, "origin": [0, 0, 0.01],
         "counts": [10, 10, 10], "spacing": 2.7e-3, "seed": 3}
    ]
    s = scene_from_dict(scene)
    pos, rad = _lattice_particles(s.lattices[0])
    assert pos.shape == (1000, 3)
    np.testing.assert_allclose(pos.min(axis=0), [0, 0, 0.01])
    np.testing.assert_allclose(pos.max(axis=0), [9 * 2.7e-3, 9 * 2.7e-3, 0.01 + 9 * 2.7e-3])
    assert np.all(np.abs(rad - 1e-3) <= 3e-4)
    assert rad.mean() == pytest.approx(1e-3, abs=2e-5)  # 3 sd of the mean of 1000
    assert rad.std() == pytest.approx(1e-4, rel=0.1)
    # Same seed → same radii.
    np.testing.assert_array_equal(rad, _lattice_particles(s.lattices[0])[1])


def test_required_pairs_ignore_wall_wall():
    data = base_scene()
    data["materials"].append({"name": "rubber", "density": 1100.0, "shear_modulus": 1e6,
                              "poisson": 0.45})
    data["walls"].append({"type": "disc", "material": "rubber", "center": [0, 0, 0.1],
                          "radius": 0.05})
    data["interactions"].append(pair("rubber", "glass"))
    scene = scene_from_dict(data)  # no steel-rubber, steel-steel or rubber-rubber pair needed
    assert required_pairs(scene) == {
        frozenset({"glass"}), frozenset({"glass", "steel"}), frozenset({"glass", "rubber"})
    }


# --------------------------------------------------------------------------- bad scenes


def test_unknown_key_anywhere():
    for where in ("simulation", "particles", "walls", "interactions", "materials"):
        data = base_scene()
        target = data[where] if where == "simulation" else data[where][0]
        target["colour"] = "red"
        fails(data, "s.toml", "colour", "unknown key")
    data = base_scene()
    data["extras"] = {}
    fails(data, "extras", "unknown key")


def test_missing_interaction_pairs():
    data = base_scene()
    del data["interactions"][1]
    fails(data, "missing pair glass-steel")
    data = base_scene()
    del data["interactions"][0]
    fails(data, "missing pair glass-glass")


def test_duplicate_pair_and_material():
    data = base_scene()
    data["interactions"].append(pair("steel", "glass"))
    fails(data, "glass-steel", "given twice")
    data = base_scene()
    data["materials"].append(dict(GLASS))
    fails(data, "'glass' is defined twice")


def test_unknown_material_names():
    for where, key in (("particles", "material"), ("walls", "material")):
        data = base_scene()
        data[where][0][key] = "glas"
        fails(data, f"{where}.0.material", "unknown material 'glas'")
    data = base_scene()
    data["interactions"][0]["pair"] = ["glass", "glas"]
    fails(data, "interactions.0.pair", "unknown material 'glas'")


@pytest.mark.parametrize(
    "path, value, words",
    [
        (("particles", 0, "radius"), -0.01, ["particles.0.radius", "greater than 0"]),
        (("particles", 0, "radius"), 0.0, ["particles.0.radius"]),
        (("particles", 0, "position"), [0, 0], ["particles.0.position"]),
        (("materials", 0, "density"), -1.0, ["materials.0.density"]),
        (("materials", 0, "poisson"), 0.5, ["materials.0.poisson"]),
        (("interactions", 0, "restitution"), 0.0, ["interactions.0.restitution"]),
        (("interactions", 0, "restitution"), 1.2, ["interactions.0.restitution"]),
        (("interactions", 0, "static_friction"), -0.1, ["interactions.0.static_friction"]),
        (("interactions", 0, "surface_energy"), -1.0, ["interactions.0.surface_energy"]),
        (("simulation", "t_end"), -1.0, ["simulation.t_end"]),
        (("simulation", "rolling_model"), "B", ["simulation.rolling_model"]),
        (("simulation", "dt"), float("nan"), ["simulation.dt"]),
    ],
)
def test_bad_values(path, value, words):
    data = base_scene()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    fails(data, *words)


def test_missing_required_keys():
    data = base_scene()
    del data["particles"][0]["radius"]
    fails(data, "particles.0.radius", "missing key")
    data = base_scene()
    del data["simulation"]
    fails(data, "simulation", "missing key")


def test_simulation_table_checks():
    data = base_scene()
    data["simulation"]["dt_rayleigh_fraction"] = 0.1
    fails(data, "dt or dt_rayleigh_fraction, not both")
    data = base_scene()
    del data["simulation"]["dt"]
    data["simulation"]["dt_rayleigh_fraction"] = 1.5
    fails(data, "dt_rayleigh_fraction")
    data = base_scene()
    data["simulation"]["domain_min"] = [0, 0, 0]
    fails(data, "domain_min and domain_max")
    data["simulation"]["domain_max"] = [1, -1, 1]
    fails(data, "below domain_max")
    data = base_scene()
    data["simulation"]["output_every"] = 1.0
    fails(data, "output_every", "longer than t_end")


def test_no_particles():
    data = base_scene()
    data["particles"] = []
    fails(data, "no particles")


def test_overlapping_fixed_particles():
    data = base_scene()
    data["particles"] = [
        {"material": "glass", "radius": 0.01, "position": [0, 0, 0.02], "fixed": True},
        {"material": "glass", "radius": 0.01, "position": [0.019, 0, 0.02], "fixed": True},
        {"material": "glass", "radius": 0.01, "position": [0.5, 0, 0.02], "fixed": True},
    ]
    fails(data, "particles.0 and particles.1", "fixed", "overlap by 0.001 m")
    # Touching but not overlapping is fine, as is a free particle overlapping a fixed one.
    data["particles"][1]["position"] = [0.02, 0, 0.02]
    data["particles"].append({"material": "glass", "radius": 0.01, "position": [0.51, 0, 0.02]})
    scene_from_dict(data)


def test_time_step_above_rayleigh():
    g, rho, nu, r = GLASS["shear_modulus"], GLASS["density"], GLASS["poisson"], 0.01
    t_r = math.pi * r * math.sqrt(rho / g) / (0.1631 * nu + 0.8766)  # DESIGN §3
    data = base_scene()
    data["simulation"]["dt"] = 0.99 * t_r
    scene_from_dict(data)
    data["simulation"]["dt"] = 1.01 * t_r
    msg = fails(data, "simulation.dt", "above the Rayleigh time step")
    assert f"{t_r:.3g}" in msg
    # The smallest particle sets the limit.
    data["particles"].append({"material": "glass", "radius": 0.001, "position": [0.1, 0, 0.02]})
    data["simulation"]["dt"] = 0.2 * t_r
    fails(data, "radius 0.001 m")


@pytest.mark.parametrize(
    "wall, words",
    [
        ({"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 0]}, ["walls.0", "zero vector"]),
        ({"type": "disc", "center": [0, 0, 0], "radius": -1.0}, ["walls.0.disc.radius"]),
        ({"type": "disc", "center": [0, 0, 0], "normal": [0, 0, 0], "radius": 1.0},
         ["walls.0 (disc)", "zero vector"]),
        ({"type": "cylinder", "center": [0, 0, 0], "radius": 0.1, "length": 0.0},
         ["walls.0.cylinder.length"]),
        ({"type": "cone", "center": [0, 0, 0], "radius_bottom": 0.0, "radius_top": 0.0,
          "height": 0.1}, ["walls.0 (cone)", "both be 0"]),
        ({"type": "cone", "center": [0, 0, 0], "radius_bottom": -0.1, "radius_top": 0.1,
          "height": 0.1}, ["walls.0.cone.radius_bottom"]),
        ({"type": "mesh", "file": "nowhere.stl"}, ["walls.0 (mesh)", "no such STL"]),
        ({"type": "sphere", "center": [0, 0, 0]}, ["walls.0", "sphere"]),
        ({"point": [0, 0, 0], "normal": [0, 0, 1]}, ["walls.0", "type"]),
    ],
)
def test_bad_wall_geometry(wall, words, tmp_path):
    data = base_scene()
    data["walls"] = [dict(wall, material="steel")]
    with pytest.raises(InputError) as info:
        scene_from_dict(data, source="s.toml", base_dir=tmp_path)
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_bad_lattice():
    data = base_scene()
    data["lattices"] = [{"material": "glass", "radius": 1e-3, "origin": [0, 0, 0],
                         "counts": [2, 2, 2], "spacing": 1.5e-3}]
    fails(data, "lattices.0", "below the largest diameter")
    data["lattices"][0].update(spacing=3e-3, radius_sd=4e-4)
    fails(data, "radius_sd")
    data["lattices"][0].update(radius_sd=0.0, counts=[0, 1, 1])
    fails(data, "lattices.0.counts")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_scene(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scene(bad)


def test_scene_is_not_modified_by_checks():
    data = base_scene()
    before = copy.deepcopy(data)
    scene_from_dict(data)
    assert data == before


def test_build_simulation_from_scene():
    from demcal.config.scene import build_simulation

    data = base_scene()
    del data["simulation"]["dt"]
    data["simulation"].update(dt_rayleigh_fraction=0.2, rolling_model="C", gravity=[0, 0, -1.0])
    data["particles"][0].update(fixed=True, velocity=[1.0, 0, 0])
    data["lattices"] = [{"material": "glass", "radius": 2e-3, "origin": [0.1, 0.1, 0.1],
                         "counts": [3, 2, 1], "velocity": [0, 0, -0.5]}]
    data["walls"].append({"type": "cone", "material": "steel", "center": [0, 0, 0.2],
                          "radius_bottom": 0.01, "radius_top": 0.05, "height": 0.05})
    sim = build_simulation(scene_from_dict(data))
    assert sim.n_particles == 7
    assert sim.rolling_model == "C"
    # dt = 0.2 × Rayleigh step of the smallest particle (r = 2 mm), DESIGN §3.
    g, rho, nu = GLASS["shear_modulus"], GLASS["density"], GLASS["poisson"]
    t_r = math.pi * 2e-3 * math.sqrt(rho / g) / (0.1631 * nu + 0.8766)
    assert sim.dt == pytest.approx(0.2 * t_r, rel=1e-12)
    pos = sim.positions
    np.testing.assert_allclose(pos[0], [0, 0, 0.02])
    np.testing.assert_allclose(pos[1:, 2], 0.1)
    np.testing.assert_allclose(sorted(set(np.round(pos[1:, 0], 9))), [0.1, 0.10404, 0.10808])
    np.testing.assert_allclose(sim.radii, [0.01] + [2e-3] * 6)
    v = sim.velocities
    np.testing.assert_allclose(v[0], 0.0)  # a fixed particle does not move
    np.testing.assert_allclose(v[1:], np.tile([0, 0, -0.5], (6, 1)))
