"""Designs: Plackett-Burman generators, Box-Behnken structure, coding, seeds, factor files."""

from itertools import combinations
from pathlib import Path

import numpy as np
import pytest
from pyDOE3 import bbdesign

from demcal.doe import (Factor, bbd_matrix, box_behnken, load_factors, pb_matrix, plackett_burman,
                        steepest_ascent)
from demcal.doe.designs import PB_GENERATORS
from demcal.doe.model import model_matrix, quadratic_terms
from demcal.errors import InputError

EX = Path(__file__).resolve().parents[1] / "examples"

# Plackett & Burman (1946), first rows, written out independently of the module's table
PUBLISHED_FIRST_ROWS = {
    8: "+ + + - + - -",
    12: "+ + - + + + - - - + -",
    16: "+ + + + - + - + + - - + - - -",
    20: "+ + - - + + + + - + - + - - - - + + -",
    24: "+ + + + + - + - + + - - + + - - + - + - - - -",
}


@pytest.mark.parametrize("n", sorted(PUBLISHED_FIRST_ROWS))
def test_pb_matrix_is_the_cyclic_plackett_burman_design(n):
    m = pb_matrix(n)
    g = np.array([1 if c == "+" else -1 for c in PUBLISHED_FIRST_ROWS[n].split()])
    assert m.shape == (n, n - 1)
    np.testing.assert_array_equal(m[0], g)
    for i in range(1, n - 1):  # each row is the previous one shifted right by one place
        np.testing.assert_array_equal(m[i], np.roll(m[i - 1], 1))
    np.testing.assert_array_equal(m[-1], -np.ones(n - 1))
    X = np.column_stack([np.ones(n), m])
    np.testing.assert_array_equal(X.T @ X, n * np.eye(n))  # orthogonal and balanced


def test_pb_rejects_unsupported_sizes_and_too_many_factors():
    with pytest.raises(InputError, match="one of"):
        pb_matrix(10)
    fs = [Factor(f"x{i}", 0, 1) for i in range(8)]
    with pytest.raises(InputError, match="at most 7"):
        plackett_burman(fs, 8)
    assert set(PB_GENERATORS) == {8, 12, 16, 20, 24}


def test_pb_table_actual_units_dummies_and_default_size():
    fs = [Factor("A", 0.2, 1.2), Factor("B", 1e6, 1e8, unit="Pa"), Factor("C", 0.0, 1.5)]
    df = plackett_burman(fs)  # 3 factors: 8 runs, 4 dummy columns
    assert len(df) == 8
    assert [c for c in df.columns if c.startswith("dummy_")] == [f"dummy_{i}" for i in range(1, 5)]
    m = pb_matrix(8)
    for j, f in enumerate(fs):
        np.testing.assert_allclose(df[f.name], np.where(m[:, j] > 0, f.high, f.low))
    np.testing.assert_array_equal(df[[f"dummy_{i}" for i in range(1, 5)]].to_numpy(), m[:, 3:])


def _rows(a):
    return sorted(map(tuple, np.asarray(a, dtype=float).tolist()))


@pytest.mark.parametrize("k", [3, 4, 5])
def test_bbd_3_to_5_factors_matches_pydoe3_as_a_set(k):
    ours = bbd_matrix(k, 3)
    assert _rows(ours) == _rows(bbdesign(k, center=3))


@pytest.mark.parametrize("k, n_edge, per_row", [(3, 12, 2), (4, 24, 2), (5, 40, 2), (6, 48, 3), (7, 56, 3)])
def test_bbd_structure_and_full_quadratic_estimable(k, n_edge, per_row):
    m = bbd_matrix(k, 3)
    assert m.shape == (n_edge + 3, k)
    edge = m[:n_edge]
    assert np.all((np.abs(edge) > 0).sum(axis=1) == per_row)
    assert np.all(m[n_edge:] == 0)
    assert set(np.unique(m)) == {-1.0, 0.0, 1.0}
    # balanced: each factor equally often at -1 and +1, and every pair of factors varied together
    assert np.all((edge == 1).sum(axis=0) == (edge == -1).sum(axis=0))
    for a, b in combinations(range(k), 2):
        assert np.any((edge[:, a] != 0) & (edge[:, b] != 0))
    X = model_matrix(m, quadratic_terms(k))
    assert np.linalg.matrix_rank(X) == X.shape[1]


def test_bbd_table_levels_centre_and_minitab_defaults():
    fs = [Factor("A", 0.2, 1.2), Factor("B", 0.02, 0.2), Factor("C", 0.0, 1.5, center=0.5)]
    df = box_behnken(fs)
    assert len(df) == 15 and (df.point_type == 0).sum() == 3  # Minitab: 3 centre points for 3 factors
    assert sorted(df.C.unique()) == [0.0, 0.5, 1.5]          # the given centre is the middle level
    assert sorted(df.A.unique()) == [0.2, 0.7, 1.2]
    assert len(box_behnken([Factor(f"x{i}", 0, 1) for i in range(6)])) == 54
    with pytest.raises(InputError, match="3 to 7"):
        box_behnken(fs[:2])


def test_seeds_distinct_per_row_and_replicate_and_randomisation_reproducible():
    fs = [Factor("A", 0, 1), Factor("B", 0, 1), Factor("C", 0, 1)]
    df = box_behnken(fs, 3, replicates=2, seed=7)
    assert len(df) == 30 and df.seed.is_unique
    assert (df.replicate == 2).sum() == 15
    r1 = box_behnken(fs, 3, replicates=2, randomize=True, seed=7)
    r2 = box_behnken(fs, 3, replicates=2, randomize=True, seed=7)
    assert r1.equals(r2)
    assert list(r1.run_order) == list(range(1, 31))
    assert sorted(r1.std_order) == list(range(1, 31))
    assert list(r1.std_order) != list(range(1, 31))
    # randomised within each replicate
    assert set(r1.std_order[:15]) == set(range(1, 16))
    # the same design points, each with the same seed as in standard order
    merged = r1.sort_values("std_order").reset_index(drop=True)
    np.testing.assert_array_equal(merged[["A", "B", "C", "seed"]].to_numpy(), df[["A", "B", "C", "seed"]].to_numpy())


def test_coding_round_trip():
    f = Factor("G", 1e6, 1e8, unit="Pa")
    x = np.array([1e6, 5.05e7, 1e8, 2.5e7])
    np.testing.assert_allclose(f.to_coded(x), [-1, 0, 1, (2.5e7 - 5.05e7) / 4.95e7])
    np.testing.assert_allclose(f.to_actual(f.to_coded(x)), x)


def test_steepest_ascent_moves_in_proportion_to_the_coefficients():
    fs = [Factor("A", 0.0, 2.0), Factor("B", 10.0, 20.0)]
    path = steepest_ascent({"A": 2.0, "B": -1.0, "Intercept": 5.0}, fs, n_steps=3, step=0.25)
    # coded step: A +0.25, B -0.125 per step; actual: A +0.25*1, B -0.125*5
    np.testing.assert_allclose(path.A, [1.0, 1.25, 1.5, 1.75])
    np.testing.assert_allclose(path.B, [15.0, 14.375, 13.75, 13.125])
    short = steepest_ascent({"A": 1.0}, fs, n_steps=10, step=0.4)
    assert len(short) == 3  # coded 0, 0.4, 0.8; 1.2 would leave the box


def test_factor_validation():
    with pytest.raises(InputError, match="below high"):
        Factor("A", 1.0, 1.0)
    with pytest.raises(InputError, match="term names"):
        Factor("A*B", 0, 1)
    with pytest.raises(InputError, match="between low and high"):
        Factor("A", 0, 1, center=2)
    with pytest.raises(InputError, match="unique"):
        plackett_burman([Factor("A", 0, 1), Factor("A", 0, 2)])


def test_load_factors_example_and_errors(tmp_path):
    fs, spec = load_factors(str(EX / "doe/factors.toml"))
    names = [f.name for f in fs]
    assert len(fs) == 10 and "surface_energy" in names
    assert spec.factors == ["pp_static_friction", "pp_rolling_friction", "surface_energy"]
    assert all(f.key for f in fs)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[factors]]\nname = "A"\nlow = 1.0\nhigh = 0.5\n')
    with pytest.raises(InputError, match="low"):
        load_factors(bad)
    bad.write_text('[[factors]]\nname = "A"\nlow = 0.0\nhigh = 0.5\nhgih = 3\n')
    with pytest.raises(InputError, match="unknown key"):
        load_factors(bad)
    bad.write_text('[[factors]]\nname = "A"\nlow = "x"\nhigh = 0.5\n')
    with pytest.raises(InputError, match="low"):
        load_factors(bad)
