"""The lifting-cylinder test's config, its helpers and its CLI's bad input (cheap: no DEM run)."""

import math
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import run as run_cli
from demcal.config.cylinder import (CylinderSettings, build_config, cylinder_for,
                                    cylinder_parameter_keys, load_cylinder_config)
from demcal.errors import InputError
from demcal.scenes.base import get_scene, scene_names
from demcal.scenes.cylinder import heap_on_plate
from demcal.scenes.cylinder_lift import bed_height, build_walls, tube_zone

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_presets_load_and_layer():
    quick = load_cylinder_config(EXAMPLES / "cylinder_quick.toml")
    assert quick.preset == "quick" and quick.particles.count == 1000
    assert quick.cylinder.diameter == pytest.approx(0.024)
    paper = load_cylinder_config(EXAMPLES / "cylinder_paper.toml")
    assert paper.cylinder.height / paper.cylinder.diameter == pytest.approx(2.0)
    assert paper.plate.diameter == pytest.approx(3 * paper.cylinder.diameter)
    with pytest.warns(UserWarning, match=r"--preset paper: .* sets run\.t_end itself"):
        over = load_cylinder_config(EXAMPLES / "cylinder_quick.toml", preset="paper",
                                    sets=["cylinder.lift_speed=0.02"])
    assert over.preset == "paper" and over.cylinder.lift_speed == 0.02
    assert over.run.t_end == quick.run.t_end   # the file's own value, as the warning says


@pytest.mark.parametrize("sets, match", [
    (["cylinder.diameter=0.005"], "narrower than 6 particle diameters"),
    (["plate.diameter=0.02"], "must exceed cylinder.diameter"),
    (["cylinder.lift_speed=-0.1"], "lift_speed"),
    (["cylinder.lift_speed=50"], "not a lift"),
    (["particles.count=0"], "count"),
    (["particles.count=100000"], "do not fit in the tube"),
    (["run.fill_time_max=5.0"], "leaves no time"),
    (["particle_particle.static_friction=-1"], "static_friction"),
    (["cylinder.colour=2"], "colour"),
    (["particles.radius_sd=0.5e-3"], "radii would not stay positive"),
])
def test_user_mistakes_are_one_line_input_errors(sets, match):
    with pytest.raises(InputError, match=match) as info:
        build_config(preset="quick", sets=sets)
    assert "\n" not in str(info.value)


def test_unknown_preset():
    with pytest.raises(InputError, match="unknown preset"):
        build_config(preset="fast")


def test_cli_exit_2_on_bad_input(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "quick"\n[cylinder]\ndiameter = -1.0\n')
    code, out, err = run_cli(["cylinder", bad, "--out", tmp_path / "o"], capsys, monkeypatch)
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(["cylinder", tmp_path / "missing.toml", "--out", tmp_path / "o"],
                           capsys, monkeypatch)
    assert code == 2 and err.startswith("error:")
    code, _, err = run_cli(["cylinder", EXAMPLES / "cylinder_quick.toml", "--out",
                            tmp_path / "o", "--set", "plate.diameter=0.01"], capsys, monkeypatch)
    assert code == 2 and "plate.diameter" in err


def test_bed_height_of_a_flat_layer_is_its_top():
    """One layer of spheres on a square lattice of spacing 2r (one per column): the bed's
    top is z + r everywhere."""
    r, z = 1e-3, 3e-3
    g = (np.arange(-12, 12) + 0.5) * 2 * r
    x, y = np.meshgrid(g, g)
    keep = np.hypot(x, y) < 0.012
    c = np.column_stack([x[keep], y[keep], np.full(keep.sum(), z)])
    assert bed_height(c, np.full(len(c), r), 0.012, 2 * r) == pytest.approx(z + r, rel=1e-12)
    # half the columns empty (every other row) → half the height
    half = c[np.isclose(np.mod(np.round(c[:, 1] / (2 * r) - 0.5), 2), 0)]
    assert bed_height(half, np.full(len(half), r), 0.012, 2 * r) == pytest.approx(
        (z + r) / 2, rel=0.1)


def test_walls_zone_and_heap_selection():
    cfg = build_config(preset="quick")
    plate, tube, motion = build_walls(cfg)
    assert tube.wall.radius == pytest.approx(0.012) and plate.radius == pytest.approx(0.04)
    assert np.array_equal(motion.displacement(10.0), np.zeros(3))   # not started
    motion.start_at(1.0, 0.5)
    assert motion.displacement(2.0)[2] == pytest.approx(0.5 * cfg.cylinder.lift_speed)
    zone = tube_zone(cfg)
    assert zone.z_top == pytest.approx(cfg.cylinder.height)
    assert zone.radius_bottom == zone.radius_top == pytest.approx(0.012)
    # a touching pile on the plate, one sphere stuck up in the tube, one apart
    r = 1e-3
    c = np.array([[0, 0, r], [2 * r, 0, r], [r, 0, r + math.sqrt(3) * r], [0, 0, 0.05],
                  [0.03, 0, r]])
    heap, in_tube = heap_on_plate(c, np.full(5, r), tube_bottom=0.04)
    assert heap.tolist() == [True, True, True, False, False]
    assert in_tube.tolist() == [False, False, False, True, False]


def test_campaign_scene_is_registered():
    assert "cylinder" in scene_names()
    scene = get_scene("cylinder")
    assert scene.table == "cylinder"
    assert set(scene.responses) == {"angle_deg", "height_diameter_deg", "line_fit_deg",
                                    "bulk_density_kg_m3"}
    keys = scene.parameter_keys(CylinderSettings())
    assert "particle_particle.rolling_friction" in keys and "particles.seed" not in keys
    cfg = scene.run_config(CylinderSettings(preset="quick"), Path("."),
                           {"particle_particle.static_friction": np.float64(0.3)}, 7)
    assert cfg["particle_particle"]["static_friction"] == 0.3
    assert cfg["particles"]["seed"] == 7
    assert cylinder_parameter_keys() == keys
    with pytest.raises(InputError, match="static_friction"):
        cylinder_for(CylinderSettings(preset="quick"), Path("."),
                     {"particle_particle.static_friction": -2.0}, 0)


def test_a_campaign_can_name_the_cylinder_scene(tmp_path):
    from demcal.config.campaign import load_campaign
    from demcal.calibrate.conditions import check_campaign_scenes as check_campaign

    text = '''name = "lift"
scene = "cylinder"
strategy = "bayes"
response = "angle_deg"

[cylinder]
preset = "quick"
set = ["particles.count=500"]

[target]
angle_deg = 26.0

[[factors]]
name = "mu_r"
key = "particle_particle.rolling_friction"
low = 0.05
high = 0.2
'''
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    cfg, here = load_campaign(path)
    check_campaign(cfg, here)
    scene = get_scene("cylinder")
    run = scene.run_config(cfg.cylinder, here, {"particle_particle.rolling_friction": 0.1}, 3)
    assert run["particles"]["count"] == 500 and run["particles"]["seed"] == 3
    path.write_text(text.replace("particle_particle.rolling_friction", "particles.count"))
    cfg, here = load_campaign(path)
    with pytest.raises(InputError, match="not a physical parameter"):
        check_campaign(cfg, here)
    path.write_text(text.replace("high = 0.2", "high = -0.2").replace("low = 0.05", "low = -0.5"))
    cfg, here = load_campaign(path)
    with pytest.raises(InputError, match="rolling_friction"):
        check_campaign(cfg, here)
    path.write_text(text.replace('response = "angle_deg"', 'response = "bulk_density_kg_m3"'))
    cfg, here = load_campaign(path)
    check_campaign(cfg, here)
