"""The table ``demcal repose`` and ``demcal cylinder`` print (no DEM run: the scene's run
function is replaced by a finished result, the paper-scale study run of
docs/campaigns/study whose feed stopped at the rim after 14 700 of at most 60 000)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from typer.testing import CliRunner

from demcal.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _result(**kw):
    base = dict(angle_deg=23.703, left_deg=23.5, right_deg=23.9, r_squared=0.991, heap_shape="heap",
                height_diameter_deg=17.79, line_fit_deg=20.51, n_particles=60000, n_inserted=14700,
                n_heap=14313, n_removed=363, n_in_funnel=0, bond_number={"particle_particle": 8.9,
                                                                           "particle_wall": 0.0},
                stopped_because="t_end", settled_time_s=1.2, simulated_time_s=3.0, steps=325939,
                dt_s=9.2e-6, wall_time_s=2112.0, engine_runs=1, notes=["feeding stopped at the rim"])
    base.update(kw)
    return SimpleNamespace(**base)


def test_repose_table_counts_what_was_poured(tmp_path, monkeypatch):
    import demcal.scenes.repose as repose

    monkeypatch.setattr(repose, "run_repose", lambda cfg, out, progress=True: _result())
    r = CliRunner().invoke(app, ["repose", str(EXAMPLES / "repose_quick.toml"), "--out", str(tmp_path / "o")],
                           env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    assert "23.70°" in r.output and "23.50° / 23.90°" in r.output and "0.9910" in r.output
    assert "14700 / 14313 / 363 / 0 (of at most 60000)" in r.output
    assert "quiet since 1.200 s" in r.output and "2112.0 s (1 engine run)" in r.output
    assert "note: feeding stopped at the rim" in r.output


def test_a_refused_heap_reads_n_a_and_a_full_feed_has_no_cap_note(tmp_path, monkeypatch):
    import demcal.scenes.repose as repose

    res = _result(angle_deg=None, left_deg=None, right_deg=None, r_squared=None, heap_shape="dome",
                  n_inserted=60000, settled_time_s=None)
    monkeypatch.setattr(repose, "run_repose", lambda cfg, out, progress=True: res)
    r = CliRunner().invoke(app, ["repose", str(EXAMPLES / "repose_quick.toml"), "--out", str(tmp_path / "o")],
                           env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    assert "n/a / n/a" in r.output and "dome" in r.output
    assert "60000 / 14313" in r.output and "of at most" not in r.output and "quiet since" not in r.output


def test_cylinder_table_has_the_bulk_density(tmp_path, monkeypatch):
    import demcal.scenes.cylinder as cylinder

    res = _result(heap_shape="truncated_above_inflection", bulk_density_kg_m3=678.1, fill_height_mm=41.5,
                  n_particles=20000, n_in_tube=12)
    monkeypatch.setattr(cylinder, "run_cylinder", lambda cfg, out, progress=True: res)
    r = CliRunner().invoke(app, ["cylinder", str(EXAMPLES / "cylinder_quick.toml"), "--out", str(tmp_path / "o")],
                           env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    assert "678.1 kg/m³ (fill 41.5 mm high)" in r.output
    assert "20000 / 14313 / 363 / 12" in r.output
    assert "20.51° (the fallback: cut above the inflection points)" in r.output
