"""The drum test's config, its walls' kinematics, its campaign scene and its CLI's bad input
(cheap: no DEM run)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import run as run_cli
from demcal.config.drum import (BED_SOLID_FRACTION, DrumSettings, build_config, drum_for,
                                drum_parameter_keys, load_drum_config)
from demcal.errors import InputError
from demcal.scenes.base import get_scene, scene_names
from demcal.scenes.drum_spin import bed_rotation_ratio, build_walls, lattice_fill

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_presets_layer_and_count_the_fill():
    quick = build_config(preset="quick")
    d = quick.drum
    assert quick.n_spheres <= 3000
    # N = fill · π R² L · φ / (4/3 π r³), by hand for the quick drum: 50 mm, 10 mm, r = 1 mm
    by_hand = 0.5 * math.pi * 0.025 ** 2 * 0.01 * BED_SOLID_FRACTION / (4 / 3 * math.pi * 1e-9)
    assert quick.n_spheres == round(by_hand)
    assert quick.run.t_end == pytest.approx(quick.run.spin_up_time + quick.run.window_time)
    assert d.omega == pytest.approx(math.pi)           # 30 rpm = π rad/s
    assert d.froude == pytest.approx(math.pi ** 2 * 0.025 / 9.81)
    over = build_config(preset="quick", sets=["run.spin_up_time=0.4", "particles.count=200",
                                              "run.t_end=99"])
    assert over.run.t_end == pytest.approx(1.9) and over.n_spheres == 200
    paper = build_config(preset="paper")
    assert paper.drum.diameter == pytest.approx(0.084)
    # a cohesive bed under type A stands as a lump the bore slides under: the paper drum is C
    assert paper.particle_particle.surface_energy > 0 and paper.run.rolling_model == "C"
    assert paper.drum.depth >= 8 * 2 * paper.particles.radius_mean
    assert load_drum_config(EXAMPLES / "drum_quick.toml").drum.diameter == pytest.approx(0.05)
    # the paper example is the preset as shipped, key for key
    assert load_drum_config(EXAMPLES / "drum_paper.toml").model_dump() == paper.model_dump()


@pytest.mark.parametrize("sets, match", [
    (["drum.diameter=0.01"], "under 10 particle diameters"),
    (["drum.depth=0.002"], "under 2 particle diameters"),
    (["drum.speed_rpm=-3"], "speed_rpm"),
    (["drum.fill_fraction=0.95"], "fill_fraction"),
    (["run.frame_interval=1.0"], "fewer than 2 frames"),
    (["drum.colour=2"], "colour"),
    (["particles.count=100000"], "more than 90 %"),
])
def test_bad_values_are_one_line_errors(sets, match):
    with pytest.raises(InputError, match=match) as exc:
        build_config(preset="quick", sets=sets)
    assert "\n" not in str(exc.value)


def test_the_walls_surface_speed_is_omega_r():
    """The packed walls' motion rows: the surface velocity u(q) = v_w + ω × (q − c) of any
    point q of the bore has |u| = ω R, is tangential, and moves the bottom to +x (the
    camera's right: the drum turns anticlockwise in the view); the end discs turn alike."""
    from demcal.dem.motion import WallMotions
    from demcal.dem.walls import pack_walls

    cfg = build_config(preset="quick")
    walls = build_walls(cfg)
    wa = pack_walls(walls, {cfg.steel.name: 0})
    wm = WallMotions(wa, [(i, w.motion) for i, w in enumerate(walls)])
    wm.update(0.3, 1e-5)
    R, w = cfg.drum.diameter / 2, cfg.drum.omega
    rng = np.random.default_rng(1)
    for e in range(len(wa.kind)):
        v, om, c = wa.motion[e, :3], wa.motion[e, 3:6], wa.motion[e, 6:9]
        assert np.allclose(v, 0.0)
        for th, y in zip(rng.uniform(0, 2 * math.pi, 8), rng.uniform(0, cfg.drum.depth, 8)):
            q = np.array([R * math.cos(th), y, R * math.sin(th)])
            u = v + np.cross(om, q - c)
            assert np.linalg.norm(u) == pytest.approx(w * R, rel=1e-12)
            assert abs(u @ np.array([q[0], 0.0, q[2]])) < 1e-12        # tangential
            assert abs(u[1]) < 1e-15                                   # no axial slip
        bottom = np.array([0.0, 0.0, -R])
        assert (np.cross(om, bottom - c))[0] == pytest.approx(w * R)
    assert wm.moved_since_rebuild() == 0.0     # a spin about the own axis moves no geometry


def test_lattice_fill_is_clear_of_walls_and_lowest_first():
    rng = np.random.default_rng(0)
    r = np.full(300, 1e-3)
    x = lattice_fill(r, 0.02, 0.008, rng)
    assert x.shape == (300, 3)
    assert np.all(np.hypot(x[:, 0], x[:, 2]) + r <= 0.02)
    assert np.all((x[:, 1] - r >= 0) & (x[:, 1] + r <= 0.008))
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) + np.eye(300)
    assert d.min() > 2e-3                        # no two spheres touch
    assert np.median(x[:, 2]) < 0                # the lowest sites
    with pytest.raises(InputError, match="do not fit"):
        lattice_fill(np.full(5000, 1e-3), 0.02, 0.008, rng)


def test_bed_rotation_ratio_of_a_rigid_turn():
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.02, 0.02, (50, 3))
    c = np.array([0.0, 0.005, 0.0])
    om = np.array([0.0, -2.0, 0.0])
    v = np.cross(om, x - c)
    assert bed_rotation_ratio(x, v, c, 2.0) == pytest.approx(1.0)
    assert bed_rotation_ratio(x, 0.5 * v, c, 2.0) == pytest.approx(0.5)


def test_campaign_scene_is_registered():
    assert "drum" in scene_names()
    scene = get_scene("drum")
    assert set(scene.responses) == {"drum_angle_deg", "cohesive_index"}
    keys = scene.parameter_keys(DrumSettings())
    assert "particle_particle.rolling_friction" in keys and "particles.seed" not in keys
    cfg = scene.run_config(DrumSettings(preset="quick"), Path("."),
                           {"particle_particle.rolling_friction": np.float64(0.2)}, 7)
    assert cfg["particle_particle"]["rolling_friction"] == 0.2 and cfg["particles"]["seed"] == 7
    assert drum_parameter_keys() == keys
    with pytest.raises(InputError, match="static_friction"):
        drum_for(DrumSettings(preset="quick"), Path("."),
                 {"particle_particle.static_friction": -2.0}, 0)
    r, refused = scene.responses_from({"drum_angle_deg": 31.5, "cohesive_index_mm": 0.12})
    assert r == {"drum_angle_deg": 31.5, "cohesive_index": 0.12} and not refused
    r, refused = scene.responses_from({"drum_angle_deg": float("nan"), "notes": ["no frame"]})
    assert r["drum_angle_deg"] is None and refused["drum_angle_deg"] == "no frame"


def test_a_campaign_can_target_the_drum_beside_the_funnel(tmp_path):
    from demcal.calibrate.conditions import check_campaign_scenes
    from demcal.config.campaign import load_campaign

    text = '''name = "drum"
strategy = "bayes"

[scenes.drum]
preset = "quick"
set = ["particles.count=300"]

[[targets]]
name = "funnel"
response = "height_diameter_deg"
value = 40.0

[[targets]]
name = "drum"
scene = "drum"
response = "drum_angle_deg"
value = 30.0

[[targets]]
name = "index"
scene = "drum"
response = "cohesive_index"
value = 0.2

[[factors]]
name = "mu_r"
key = "particle_particle.rolling_friction"
low = 0.05
high = 0.2
'''
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    cfg, here = load_campaign(path)
    check_campaign_scenes(cfg, here)
    path.write_text(text.replace('response = "cohesive_index"', 'response = "angle_deg"'))
    cfg, here = load_campaign(path)
    with pytest.raises(InputError, match="the drum scene gives"):
        check_campaign_scenes(cfg, here)


def test_unknown_preset():
    with pytest.raises(InputError, match="unknown preset"):
        build_config(preset="fast")


def test_cli_exit_2_on_bad_input(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "quick"\n[drum]\ndiameter = -1.0\n')
    code, out, err = run_cli(["drum", bad, "--out", tmp_path / "o"], capsys, monkeypatch)
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(["drum", tmp_path / "missing.toml", "--out", tmp_path / "o"],
                           capsys, monkeypatch)
    assert code == 2 and err.startswith("error:")
    code, _, err = run_cli(["drum", EXAMPLES / "drum_quick.toml", "--out", tmp_path / "o",
                            "--set", "drum.depth=0.001"], capsys, monkeypatch)
    assert code == 2 and "drum.depth" in err


@pytest.mark.parametrize("name", ["campaign_drum.toml", "campaign_drum_funnel.toml"])
def test_the_example_campaigns_validate(name):
    from demcal.calibrate.conditions import check_campaign_scenes, used_scenes
    from demcal.calibrate.targets import measure_targets
    from demcal.config.campaign import load_campaign

    cfg, here = load_campaign(EXAMPLES / name)
    check_campaign_scenes(cfg, here)
    targets = measure_targets(cfg, here)
    if name == "campaign_drum.toml":
        assert used_scenes(cfg) == ["repose", "drum"]
        assert [t["response"] for t in targets] == ["height_diameter_deg", "drum_angle_deg",
                                                    "cohesive_index"]
        run = get_scene("drum").run_config(DrumSettings(preset="quick", set=["run.rolling_model=C"]),
                                           here, {}, 1)
        assert run["run"]["rolling_model"] == "C"
    else:
        assert used_scenes(cfg) == ["repose"]


def test_a_preset_the_file_shadows_is_warned_of():
    """``--preset paper`` on a file written out for the quick preset keeps the file's own
    values (a file's tables override its preset): say so, once, naming the keys."""
    import warnings

    from demcal.config.base import read_toml
    from demcal.config.drum import build_config as drum_config
    from demcal.config.repose import build_config as repose_config

    quick = read_toml(EXAMPLES / "drum_quick.toml")
    with pytest.warns(UserWarning, match=r"--preset paper: .*drum\.diameter.*preset = \"paper\""):
        cfg = drum_config(quick, preset="paper")
    assert cfg.drum.diameter == quick["drum"]["diameter"]            # the file's value won
    with pytest.warns(UserWarning, match=r"particles\.stop_feed"):
        repose_config(read_toml(EXAMPLES / "repose_quick.toml"), preset="paper")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        drum_config({"preset": "quick"}, preset="paper")             # nothing shadowed
        drum_config(quick, preset="quick")                           # the file's own preset
        drum_config(quick)


def test_a_campaign_whose_tests_run_different_rolling_models_is_warned(tmp_path):
    """rolling_friction is the coefficient of a different law under A and C: a campaign
    whose funnel runs A (the default) and whose drum runs C (the paper drum) says so."""
    from demcal.calibrate.conditions import rolling_model_lines
    from demcal.config.campaign import load_campaign

    text = (EXAMPLES / "campaign_drum.toml").read_text().replace(
        'set = ["run.rolling_model=C"]\n', "", 2)
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text.replace('[scenes.drum]\npreset = "quick"', '[scenes.drum]\npreset = "paper"'))
    lines = rolling_model_lines(*load_campaign(mixed))
    assert len(lines) == 1 and "repose A, drum C" in lines[0]
    alike = tmp_path / "alike.toml"
    alike.write_text(text)                                   # both quick, both A
    assert rolling_model_lines(*load_campaign(alike)) == []
    assert rolling_model_lines(*load_campaign(EXAMPLES / "campaign_drum.toml")) == []   # both C
