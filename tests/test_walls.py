"""Wall geometry: distances and normals against analytic values and brute-force searches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from demcal.dem.walls import (
    CONE,
    CYLINDER,
    DISC,
    PLANE,
    TRIANGLE,
    ConeWall,
    CylinderWall,
    DiscWall,
    MeshWall,
    PlaneWall,
    pack_walls,
    wall_distance,
)
from demcal.errors import InputError


def dist(wall, point):
    """(dist, n) of a single-element wall at ``point``."""
    (kind, params), = wall.elements()
    d, nx, ny, nz = wall_distance(kind, params, *map(float, point))
    return d, np.array([nx, ny, nz])


def check_normal_points_to(point, d, n, surface_point):
    """n is unit and surface_point + d n = point (the normal goes from the surface to the point)."""
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(surface_point + d * n, point, atol=1e-12)


def revolution_samples(center, axis, h0, r0, h1, r1, n_theta=1441, n_t=801):
    """Points densely covering the surface of revolution of the meridian (h0,r0)-(h1,r1)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    u = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(u) < 0.1:
        u = np.cross(axis, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    th = np.linspace(0.0, 2 * np.pi, n_theta)[:, None]
    t = np.linspace(0.0, 1.0, n_t)[None, :]
    h = h0 + t * (h1 - h0)
    r = r0 + t * (r1 - r0)
    pts = (
        np.asarray(center, float)[None, None, :]
        + h[..., None] * axis
        + (r * np.cos(th))[..., None] * u
        + (r * np.sin(th))[..., None] * w
    )
    return pts.reshape(-1, 3)


def brute_distance(samples, point):
    return float(np.min(np.linalg.norm(samples - point, axis=1)))


# --------------------------------------------------------------------------- plane


def test_plane_signed_distance_both_sides():
    wall = PlaneWall([0.0, 0.0, 0.5], [0.0, 0.0, 2.0], "steel")  # normal is normalised
    d, n = dist(wall, [3.0, -1.0, 0.75])
    assert d == pytest.approx(0.25)
    np.testing.assert_allclose(n, [0, 0, 1])
    d, n = dist(wall, [3.0, -1.0, 0.25])  # behind: negative, normal still the plane normal
    assert d == pytest.approx(-0.25)
    np.testing.assert_allclose(n, [0, 0, 1])


def test_tilted_plane():
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    point = np.array([0.1, 0.2, 0.3])
    wall = PlaneWall(point, normal * 7, "steel")
    p = point + 0.04 * normal + np.array([2.0, -1.0, 0.0])  # offset in-plane (⊥ normal)
    d, n = dist(wall, p)
    assert d == pytest.approx(0.04, abs=1e-14)
    np.testing.assert_allclose(n, normal, atol=1e-15)


# --------------------------------------------------------------------------- disc


@pytest.fixture
def disc():
    return DiscWall([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], 0.1, "steel")


def test_disc_faces_and_axis(disc):
    c = np.array([1.0, 2.0, 3.0])
    for off in (0.03, -0.02):  # above and under the disc, over its face
        p = c + [0.05, -0.04, off]
        d, n = dist(disc, p)
        assert d == pytest.approx(abs(off))
        np.testing.assert_allclose(n, [0, 0, math.copysign(1.0, off)])
    d, n = dist(disc, c + [0, 0, 0.2])  # on the axis
    assert d == pytest.approx(0.2)
    np.testing.assert_allclose(n, [0, 0, 1])
    d, n = dist(disc, c + [0.03, 0.04, 0.0])  # in the disc: distance 0, normal = disc normal
    assert d == 0.0
    np.testing.assert_allclose(n, [0, 0, 1])


def test_disc_rim(disc):
    c = np.array([1.0, 2.0, 3.0])
    # Beyond the rim in the disc's plane: the rim is nearest, normal radial.
    p = c + [0.0, 0.15, 0.0]
    d, n = dist(disc, p)
    assert d == pytest.approx(0.05)
    np.testing.assert_allclose(n, [0, 1, 0], atol=1e-12)
    # Beyond the rim and above: distance to the rim circle.
    p = c + [0.12 * 0.6, 0.12 * 0.8, 0.01]
    d, n = dist(disc, p)
    assert d == pytest.approx(math.hypot(0.02, 0.01))
    rim = c + [0.1 * 0.6, 0.1 * 0.8, 0.0]
    check_normal_points_to(p, d, n, rim)
    # Just inside the rim radius, above: the face is nearest.
    d, _ = dist(disc, c + [0.0, 0.0999, 0.01])
    assert d == pytest.approx(0.01)


def test_tilted_disc_vs_brute_force():
    rng = np.random.default_rng(1)
    center = np.array([0.2, -0.1, 0.05])
    normal = np.array([0.3, -0.5, 0.8])
    wall = DiscWall(center, normal, 0.08, "steel")
    samples = revolution_samples(center, normal, 0.0, 0.0, 0.0, 0.08)
    for _ in range(25):
        p = center + rng.uniform(-0.15, 0.15, 3)
        d, n = dist(wall, p)
        assert d == pytest.approx(brute_distance(samples, p), abs=2e-4)
        # The surface point p - d n lies on the disc.
        q = p - d * n
        unit = normal / np.linalg.norm(normal)
        assert abs(np.dot(q - center, unit)) < 1e-12
        assert np.linalg.norm(q - center) <= 0.08 + 1e-12


# --------------------------------------------------------------------------- cylinder


def test_cylinder_inside_outside_axis_and_ends():
    wall = CylinderWall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.1, 0.3, "steel", inside=True)
    # Inside, mid-height: distance R - rho, normal towards the axis.
    d, n = dist(wall, [0.06, 0.0, 0.15])
    assert d == pytest.approx(0.04)
    np.testing.assert_allclose(n, [-1, 0, 0], atol=1e-12)
    # Outside: rho - R, normal outward.
    d, n = dist(wall, [0.0, -0.13, 0.2])
    assert d == pytest.approx(0.03)
    np.testing.assert_allclose(n, [0, -1, 0], atol=1e-12)
    # On the axis: every direction is nearest; distance R, normal ⊥ axis.
    d, n = dist(wall, [0.0, 0.0, 0.1])
    assert d == pytest.approx(0.1)
    assert abs(n[2]) < 1e-12 and np.linalg.norm(n) == pytest.approx(1.0)
    # Above the top end: nearest is the top rim.
    d, n = dist(wall, [0.07, 0.0, 0.34])
    assert d == pytest.approx(math.hypot(0.03, 0.04))
    check_normal_points_to(np.array([0.07, 0.0, 0.34]), d, n, np.array([0.1, 0.0, 0.3]))
    # Below the base, outside radius.
    d, n = dist(wall, [0.0, 0.14, -0.03])
    assert d == pytest.approx(0.05)
    check_normal_points_to(np.array([0.0, 0.14, -0.03]), d, n, np.array([0.0, 0.1, 0.0]))


def test_cylinder_on_surface_normal_follows_inside_flag():
    p = [0.1, 0.0, 0.1]
    d, n = dist(CylinderWall([0, 0, 0], [0, 0, 1], 0.1, 0.3, "s", inside=True), p)
    assert d == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(n, [-1, 0, 0], atol=1e-12)
    d, n = dist(CylinderWall([0, 0, 0], [0, 0, 1], 0.1, 0.3, "s", inside=False), p)
    np.testing.assert_allclose(n, [1, 0, 0], atol=1e-12)


def test_tilted_cylinder_vs_brute_force():
    rng = np.random.default_rng(2)
    center = np.array([0.01, 0.02, -0.03])
    axis = np.array([1.0, 1.0, 0.5])
    wall = CylinderWall(center, axis * 3, 0.05, 0.2, "steel")
    unit = axis / np.linalg.norm(axis)
    samples = revolution_samples(center, axis, 0.0, 0.05, 0.2, 0.05)
    for _ in range(25):
        p = center + unit * rng.uniform(-0.05, 0.25) + rng.uniform(-0.09, 0.09, 3)
        d, n = dist(wall, p)
        assert d == pytest.approx(brute_distance(samples, p), abs=2e-4)
        q = p - d * n  # the surface point: at radius R and within the length
        h = np.dot(q - center, unit)
        assert -1e-12 <= h <= 0.2 + 1e-12
        assert np.linalg.norm(q - center - h * unit) == pytest.approx(0.05, abs=1e-12)


# --------------------------------------------------------------------------- cone


def test_funnel_analytic():
    # Funnel: outlet radius 0.02 at z = 0, top radius 0.12 at z = 0.1 → 45° walls.
    wall = ConeWall([0, 0, 0], [0, 0, 1], 0.02, 0.12, 0.1, "steel")
    # Inside at z = 0.05 (wall radius 0.07), rho = 0.03: distance (0.07 - 0.03) cos 45°.
    p = np.array([0.0, 0.03, 0.05])
    d, n = dist(wall, p)
    assert d == pytest.approx(0.04 / math.sqrt(2))
    np.testing.assert_allclose(n, [0, -1 / math.sqrt(2), 1 / math.sqrt(2)], atol=1e-12)
    # Outside the funnel, same height.
    p = np.array([-0.09, 0.0, 0.05])
    d, n = dist(wall, p)
    assert d == pytest.approx(0.02 / math.sqrt(2))
    np.testing.assert_allclose(n, [-1 / math.sqrt(2), 0, -1 / math.sqrt(2)], atol=1e-12)
    # On the axis below the outlet: the outlet rim is nearest.
    d, n = dist(wall, [0.0, 0.0, -0.03])
    assert d == pytest.approx(math.hypot(0.02, 0.03))
    # On the axis inside the funnel at z = 0.05: the perpendicular to the meridian line
    # r = 0.02 + z has its foot within the funnel; distance |z + 0.02| / sqrt(2).
    d, _ = dist(wall, [0.0, 0.0, 0.05])
    assert d == pytest.approx((0.05 + 0.02) / math.sqrt(2))
    # At z = 0.01 on the axis that foot falls below the outlet: the outlet rim is nearest.
    d, _ = dist(wall, [0.0, 0.0, 0.01])
    assert d == pytest.approx(math.hypot(0.02, 0.01))
    # Above the top rim, outside its extension.
    d, n = dist(wall, [0.15, 0.0, 0.13])
    assert d == pytest.approx(math.hypot(0.03, 0.03))
    check_normal_points_to(np.array([0.15, 0.0, 0.13]), d, n, np.array([0.12, 0.0, 0.1]))


def test_cone_vs_brute_force_including_apex():
    rng = np.random.default_rng(3)
    for rb, rt in ((0.03, 0.1), (0.0, 0.06), (0.08, 0.02)):
        center = np.array([0.0, 0.1, 0.2])
        axis = np.array([0.2, -0.1, 1.0])
        unit = axis / np.linalg.norm(axis)
        wall = ConeWall(center, axis, rb, rt, 0.12, "steel")
        samples = revolution_samples(center, axis, 0.0, rb, 0.12, rt)
        for _ in range(20):
            p = center + unit * rng.uniform(-0.04, 0.16) + rng.uniform(-0.12, 0.12, 3)
            d, n = dist(wall, p)
            assert d == pytest.approx(brute_distance(samples, p), abs=3e-4)
            assert np.linalg.norm(n) == pytest.approx(1.0)


def test_cylinder_is_a_cone_with_equal_radii():
    cyl = CylinderWall([0, 0, 0], [0, 1, 0], 0.05, 0.1, "s")
    cone = ConeWall([0, 0, 0], [0, 1, 0], 0.05, 0.05, 0.1, "s")
    for p in ([0.01, 0.02, 0.03], [0.2, -0.1, 0.0], [0.0, 0.11, 0.06]):
        np.testing.assert_allclose(dist(cyl, p)[0], dist(cone, p)[0], rtol=1e-14)


# --------------------------------------------------------------------------- triangles


def segment_distance(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * (b - a)))


def reference_triangle_distance(p, a, b, c):
    """Independent check: projection inside → plane distance, else nearest edge."""
    nrm = np.cross(b - a, c - a)
    nrm /= np.linalg.norm(nrm)
    q = p - np.dot(p - a, nrm) * nrm
    # Inside test via same-side cross products.
    inside = all(
        np.dot(np.cross(e1 - e0, q - e0), nrm) >= 0 for e0, e1 in ((a, b), (b, c), (c, a))
    )
    if inside:
        return abs(np.dot(p - a, nrm))
    return min(segment_distance(p, a, b), segment_distance(p, b, c), segment_distance(p, c, a))


def test_triangle_regions_hand_picked():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    wall = MeshWall(v, [[0, 1, 2]], "steel")
    cases = [
        ([0.2, 0.2, 0.5], 0.5, [0, 0, 1]),  # face, above
        ([0.2, 0.2, -0.3], 0.3, [0, 0, -1]),  # face, below (two-sided)
        ([-0.3, -0.4, 0.0], 0.5, [-0.6, -0.8, 0]),  # vertex a
        ([1.3, -0.4, 0.0], 0.5, [0.6, -0.8, 0]),  # vertex b
        ([0.0, 1.5, 0.0], 0.5, [0, 1, 0]),  # vertex c
        ([0.5, -0.2, 0.0], 0.2, [0, -1, 0]),  # edge ab
        ([-0.1, 0.5, 0.0], 0.1, [-1, 0, 0]),  # edge ac
        ([0.6, 0.6, 0.0], math.sqrt(0.02), [1 / math.sqrt(2), 1 / math.sqrt(2), 0]),  # edge bc
        ([0.25, 0.25, 0.0], 0.0, [0, 0, 1]),  # on the face: the face normal
    ]
    for p, d_ref, n_ref in cases:
        d, n = dist(wall, p)
        assert d == pytest.approx(d_ref, abs=1e-14), p
        np.testing.assert_allclose(n, n_ref, atol=1e-12, err_msg=str(p))


def test_triangle_vs_reference_random():
    rng = np.random.default_rng(4)
    for _ in range(20):
        a, b, c = rng.normal(size=(3, 3))
        wall = MeshWall(np.array([a, b, c]), [[0, 1, 2]], "steel")
        for p in rng.normal(scale=1.5, size=(20, 3)):
            d, n = dist(wall, p)
            assert d == pytest.approx(reference_triangle_distance(p, a, b, c), abs=1e-12)
            # p - d n is on the triangle: barycentric coordinates within [0, 1].
            q = p - d * n
            m = np.column_stack([b - a, c - a])
            vw, *_ = np.linalg.lstsq(m, q - a, rcond=None)
            assert vw.min() >= -1e-9 and vw.sum() <= 1 + 1e-9
            np.testing.assert_allclose(m @ vw + a, q, atol=1e-9)


def test_triangle_vs_brute_force_sampling():
    rng = np.random.default_rng(7)
    k = 400  # barycentric grid: spacing 1/400 of the edges
    u, v = np.meshgrid(np.linspace(0, 1, k + 1), np.linspace(0, 1, k + 1))
    keep = (u + v) <= 1.0
    u, v = u[keep], v[keep]
    for _ in range(3):
        a, b, c = rng.normal(size=(3, 3))
        samples = a + u[:, None] * (b - a) + v[:, None] * (c - a)
        wall = MeshWall(np.array([a, b, c]), [[0, 1, 2]], "steel")
        scale = max(np.linalg.norm(b - a), np.linalg.norm(c - a))
        for p in rng.normal(scale=1.5, size=(15, 3)):
            d, _ = dist(wall, p)
            ref = brute_distance(samples, p)
            assert d <= ref + 1e-12  # the exact distance is never above a sampled one
            assert d == pytest.approx(ref, abs=2e-3 * scale)


def test_mesh_elements_and_bounds():
    # A unit square of two triangles at z = 0.
    v = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    wall = MeshWall(v, [[0, 1, 2], [0, 2, 3]], "steel")
    arrays = pack_walls([PlaneWall([0, 0, 0], [0, 0, 1], "glass"), wall], {"glass": 0, "steel": 1})
    assert arrays.kind.tolist() == [PLANE, TRIANGLE, TRIANGLE]
    assert arrays.material.tolist() == [0, 1, 1]
    assert arrays.wall.tolist() == [0, 1, 1]
    assert arrays.params.shape == (3, 12) and arrays.params.dtype == np.float64
    np.testing.assert_allclose(arrays.bounds[1], [0, 0, 0, 1, 1, 0])
    # Distance to the square = min over its triangles.
    p = (0.8, 0.3, 0.2)
    ds = [wall_distance(k, arrays.params[i], *p)[0] for i, k in enumerate(arrays.kind) if i > 0]
    assert min(ds) == pytest.approx(0.2)


def test_pack_walls_kinds_and_bounds():
    walls = [
        DiscWall([0, 0, 0], [0, 0, 1], 0.075, "steel"),
        CylinderWall([0, 0, 0], [0, 0, 1], 0.05, 0.2, "steel", inside=False),
        ConeWall([0, 0, 0.15], [0, 0, 1], 0.01, 0.04, 0.06, "steel"),
    ]
    arrays = pack_walls(walls, {"steel": 3})
    assert arrays.kind.tolist() == [DISC, CYLINDER, CONE]
    assert arrays.material.tolist() == [3, 3, 3]
    assert arrays.params[1, 8] == -1.0  # outside
    np.testing.assert_allclose(arrays.bounds[0], [-0.075, -0.075, 0, 0.075, 0.075, 0])
    np.testing.assert_allclose(arrays.bounds[2], [-0.04, -0.04, 0.15, 0.04, 0.04, 0.21])
    assert len(pack_walls([], {})) == 0


def test_from_stl_roundtrip(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=[20.0, 10.0, 4.0])  # millimetres
    path = tmp_path / "box.stl"
    box.export(path)
    wall = MeshWall.from_stl(path, "steel", scale=1e-3)
    assert wall.faces.shape == (12, 3)
    np.testing.assert_allclose(wall.vertices.min(axis=0), [-0.01, -0.005, -0.002])
    arrays = pack_walls([wall], {"steel": 0})
    p = (0.0, 0.0, 0.005)  # 3 mm above the top face
    d = min(wall_distance(k, arrays.params[i], *p)[0] for i, k in enumerate(arrays.kind))
    assert d == pytest.approx(0.003)


def test_wall_distance_is_callable_from_njit():
    import numba

    @numba.njit
    def nearest(kinds, params, x):
        best = np.inf
        for i in range(kinds.shape[0]):
            d, _, _, _ = wall_distance(kinds[i], params[i], x[0], x[1], x[2])
            best = min(best, d)
        return best

    arrays = pack_walls(
        [PlaneWall([0, 0, 0], [0, 0, 1], "s"), CylinderWall([0, 0, 0], [0, 0, 1], 0.1, 1, "s")],
        {"s": 0},
    )
    assert nearest(arrays.kind, arrays.params, np.array([0.07, 0.0, 0.5])) == pytest.approx(0.03)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: PlaneWall([0, 0, 0], [0, 0, 0], "s"), "zero vector"),
        (lambda: PlaneWall([0, 0], [0, 0, 1], "s"), "3 numbers"),
        (lambda: PlaneWall([0, 0, float("nan")], [0, 0, 1], "s"), "finite"),
        (lambda: DiscWall([0, 0, 0], [0, 0, 1], -0.1, "s"), "disc radius"),
        (lambda: DiscWall([0, 0, 0], [0, 0, 1], 0.0, "s"), "disc radius"),
        (lambda: DiscWall([0, 0, 0], [0, 0, 0], 0.1, "s"), "zero vector"),
        (lambda: CylinderWall([0, 0, 0], [0, 0, 1], -1, 1, "s"), "cylinder radius"),
        (lambda: CylinderWall([0, 0, 0], [0, 0, 1], 1, 0, "s"), "cylinder length"),
        (lambda: CylinderWall([0, 0, 0], [0, 0, 0], 1, 1, "s"), "zero vector"),
        (lambda: ConeWall([0, 0, 0], [0, 0, 1], -0.01, 0.1, 0.1, "s"), "radius_bottom"),
        (lambda: ConeWall([0, 0, 0], [0, 0, 1], 0.0, 0.0, 0.1, "s"), "both be 0"),
        (lambda: ConeWall([0, 0, 0], [0, 0, 1], 0.01, 0.1, -1.0, "s"), "cone height"),
        (lambda: PlaneWall([0, 0, 0], [0, 0, 1], ""), "material"),
        (lambda: MeshWall([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], "s"), "degenerate"),
        (lambda: MeshWall([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1]], "s"), "degenerate"),
        (lambda: MeshWall([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "s"), "out of range"),
        (lambda: MeshWall([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], "s"), "shape"),
        (lambda: MeshWall([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], "s"), "shape"),
    ],
)
def test_bad_geometry_is_an_input_error(make, words):
    with pytest.raises(InputError, match=words) as info:
        make()
    assert "\n" not in str(info.value)


def test_unknown_wall_material():
    with pytest.raises(InputError, match="unknown material 'steel'"):
        pack_walls([PlaneWall([0, 0, 0], [0, 0, 1], "steel")], {"glass": 0})


def test_bad_stl(tmp_path):
    with pytest.raises(InputError, match="no such STL"):
        MeshWall.from_stl(tmp_path / "missing.stl", "steel")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError):
        MeshWall.from_stl(bad, "steel")
