"""Walls: infinite plane, finite disc, cylinder, cone frustum (funnel), triangle mesh; static
or moved on a prescribed path (:class:`MovingWall`, :mod:`demcal.dem.motion`).

A wall is geometry plus the name of the material it is made of. For the kernels, walls are
flattened by :func:`pack_walls` into *elements* (a mesh gives one element per triangle),
each described by an integer ``kind`` and a row of 12 float64 ``params``; the scalar
:func:`wall_distance` (``numba.njit``, no arrays allocated, so the same source can compile as
a GPU device function) gives the distance from a particle centre to an element and the unit
contact normal.

Conventions (SI units, metres):

* **Plane** — one-sided: the particles live on the side the normal points to. The distance
  is signed (negative behind the plane) and the normal returned is the plane normal, so a
  particle that tunnelled through is still pushed back.
* **Disc, cylinder, cone, triangle** — thin two-sided shells, as a CAD surface in EDEM: the
  distance is the unsigned distance to the nearest point of the surface (rims and edges
  included) and the normal is the unit vector from that surface point towards the particle
  centre. A particle can therefore rest on either face (inside or outside a cylinder, on top
  of or under a disc). The ``inside`` flag of a cylinder or cone says which face the
  particles are meant to be on; it orients the normal in the degenerate case of a centre
  lying exactly on the surface (distance 0) and is kept for checks of a scene.

Element parameter rows (unused entries are 0):

=============  ====  ================================================================
kind           id    params
=============  ====  ================================================================
plane          0     point (3), unit normal (3)
disc           1     centre (3), unit normal (3), radius
cylinder       2     base-circle centre (3), unit axis (3), radius, length, inside (+1/-1)
cone           3     bottom-circle centre (3), unit axis (3), r_bottom, r_top, height,
                     inside (+1/-1)
triangle       4     vertices v0 (3), v1 (3), v2 (3)
=============  ====  ================================================================

Disc, cylinder and cone share one kernel: each is a surface of revolution whose meridian is a
straight segment in the (axial h, radial rho) half-plane, so the 3-D distance is the 2-D
distance from the point's (h, rho) to that segment (the nearest surface point lies in the
point's own meridian half-plane). The triangle uses the closest-point regions of Ericson,
*Real-Time Collision Detection* (2005), §5.1.5.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from demcal.errors import InputError

__all__ = [
    "PLANE",
    "DISC",
    "CYLINDER",
    "CONE",
    "TRIANGLE",
    "N_PARAMS",
    "Wall",
    "PlaneWall",
    "DiscWall",
    "CylinderWall",
    "ConeWall",
    "MeshWall",
    "MovingWall",
    "WallArrays",
    "pack_walls",
    "wall_distance",
]

PLANE = 0
DISC = 1
CYLINDER = 2
CONE = 3
TRIANGLE = 4
N_PARAMS = 12

# Relative tolerance below which a triangle counts as degenerate (area vs. longest edge²).
_DEGENERATE_REL = 1e-12


# --------------------------------------------------------------------------- validation


def _vec3(value, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise InputError(f"{what} must be 3 numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be finite, got {arr.tolist()}")
    return arr


def _unit(value, what: str) -> np.ndarray:
    arr = _vec3(value, what)
    big = float(np.abs(arr).max())
    if big == 0.0:
        raise InputError(f"{what} must not be the zero vector")
    arr = arr / big   # so that the norm of a huge (finite) vector does not overflow
    return arr / float(np.linalg.norm(arr))


def _positive(value, what: str, *, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        need = "non-negative" if allow_zero else "positive"
        raise InputError(f"{what} must be {need} and finite, got {x:g}")
    return x


def _material(name) -> str:
    if not isinstance(name, str) or not name:
        raise InputError(f"wall material must be a non-empty name, got {name!r}")
    return name


# --------------------------------------------------------------------------- wall types


class Wall:
    """Base of the wall types: a static surface made of ``material`` (a material name)."""

    material: str

    def elements(self) -> list[tuple[int, np.ndarray]]:
        """The wall's kernel elements as ``(kind, params)`` pairs (params: 12 float64)."""
        raise NotImplementedError

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds of each element, ``(E, 6)`` = (xmin, ymin, zmin, xmax, ymax, zmax)."""
        raise NotImplementedError


def _row(*values: float) -> np.ndarray:
    row = np.zeros(N_PARAMS, dtype=np.float64)
    row[: len(values)] = values
    return row


def _revolution_bounds(center: np.ndarray, axis: np.ndarray, rings: Sequence[tuple[float, float]]):
    """Bounds of circles (axial offset h, radius r) about ``axis`` through ``center``."""
    # A circle of radius r with unit normal a spans ±r·sqrt(1 - a_k²) along axis k.
    half = np.sqrt(np.clip(1.0 - axis**2, 0.0, None))
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for h, r in rings:
        c = center + h * axis
        lo = np.minimum(lo, c - r * half)
        hi = np.maximum(hi, c + r * half)
    return np.concatenate([lo, hi])[None, :]


@dataclass(frozen=True, eq=False)
class PlaneWall(Wall):
    """Infinite plane through ``point`` with unit ``normal``; one-sided (particles on the normal side).

    ``normal`` need not be unit length (it is normalised) but must not be zero.
    """

    point: np.ndarray
    normal: np.ndarray
    material: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _vec3(self.point, "plane point"))
        object.__setattr__(self, "normal", _unit(self.normal, "plane normal"))
        object.__setattr__(self, "material", _material(self.material))

    def elements(self):
        return [(PLANE, _row(*self.point, *self.normal))]

    def bounds(self):
        lo = np.full(3, -np.inf)
        hi = np.full(3, np.inf)
        # An axis-aligned plane is bounded along its normal axis.
        k = int(np.argmax(np.abs(self.normal)))
        if abs(self.normal[k]) == 1.0:
            lo[k] = hi[k] = self.point[k]
        return np.concatenate([lo, hi])[None, :]


@dataclass(frozen=True, eq=False)
class DiscWall(Wall):
    """Flat disc of ``radius`` (m) centred at ``center`` with ``normal``; both faces and the rim."""

    center: np.ndarray
    normal: np.ndarray
    radius: float
    material: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "disc center"))
        object.__setattr__(self, "normal", _unit(self.normal, "disc normal"))
        object.__setattr__(self, "radius", _positive(self.radius, "disc radius"))
        object.__setattr__(self, "material", _material(self.material))

    def elements(self):
        return [(DISC, _row(*self.center, *self.normal, self.radius))]

    def bounds(self):
        return _revolution_bounds(self.center, self.normal, [(0.0, self.radius)])


@dataclass(frozen=True, eq=False)
class CylinderWall(Wall):
    """Lateral surface of a cylinder (no end caps).

    ``center`` is the centre of the base circle, ``axis`` points from it to the other end,
    ``length`` is the extent along the axis (m). ``inside=True``: the particles are inside
    (a tube); ``False``: outside (a pillar). Both faces collide (see the module notes).
    """

    center: np.ndarray
    axis: np.ndarray
    radius: float
    length: float
    material: str
    inside: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "cylinder center"))
        object.__setattr__(self, "axis", _unit(self.axis, "cylinder axis"))
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "length", _positive(self.length, "cylinder length"))
        object.__setattr__(self, "material", _material(self.material))
        object.__setattr__(self, "inside", bool(self.inside))

    def elements(self):
        side = 1.0 if self.inside else -1.0
        return [(CYLINDER, _row(*self.center, *self.axis, self.radius, self.length, side))]

    def bounds(self):
        return _revolution_bounds(
            self.center, self.axis, [(0.0, self.radius), (self.length, self.radius)]
        )


@dataclass(frozen=True, eq=False)
class ConeWall(Wall):
    """Lateral surface of a cone frustum, e.g. a funnel.

    ``center`` is the centre of the bottom circle (radius ``radius_bottom``), ``axis`` points
    up to the top circle (radius ``radius_top``) at ``height`` (m). A funnel has
    ``radius_bottom`` (the outlet) < ``radius_top``. One radius may be 0 (a full cone).
    ``inside=True``: the particles are inside (a funnel). Both faces collide.
    """

    center: np.ndarray
    axis: np.ndarray
    radius_bottom: float
    radius_top: float
    height: float
    material: str
    inside: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "cone center"))
        object.__setattr__(self, "axis", _unit(self.axis, "cone axis"))
        rb = _positive(self.radius_bottom, "cone radius_bottom", allow_zero=True)
        rt = _positive(self.radius_top, "cone radius_top", allow_zero=True)
        if rb == 0.0 and rt == 0.0:
            raise InputError("cone radius_bottom and radius_top must not both be 0")
        object.__setattr__(self, "radius_bottom", rb)
        object.__setattr__(self, "radius_top", rt)
        object.__setattr__(self, "height", _positive(self.height, "cone height"))
        object.__setattr__(self, "material", _material(self.material))
        object.__setattr__(self, "inside", bool(self.inside))

    def elements(self):
        side = 1.0 if self.inside else -1.0
        return [
            (
                CONE,
                _row(*self.center, *self.axis, self.radius_bottom, self.radius_top,
                     self.height, side),
            )
        ]

    def bounds(self):
        return _revolution_bounds(
            self.center, self.axis, [(0.0, self.radius_bottom), (self.height, self.radius_top)]
        )


@dataclass(frozen=True, eq=False)
class MeshWall(Wall):
    """Triangle mesh: ``vertices`` (V, 3) m and ``faces`` (F, 3) vertex indices; two-sided."""

    vertices: np.ndarray
    faces: np.ndarray
    material: str
    name: str = field(default="mesh")

    def __post_init__(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=np.float64)
            f = np.asarray(self.faces)
        except (TypeError, ValueError):
            raise InputError(f"{self.name}: vertices and faces must be numeric arrays") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
            raise InputError(f"{self.name}: vertices must have shape (V, 3) with V >= 3, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputError(f"{self.name}: vertices must be finite")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1:
            raise InputError(f"{self.name}: faces must have shape (F, 3) with F >= 1, got {f.shape}")
        if not np.issubdtype(f.dtype, np.integer):
            if not np.all(np.mod(f, 1) == 0):
                raise InputError(f"{self.name}: faces must be integer vertex indices")
        f = f.astype(np.int64)
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise InputError(
                f"{self.name}: face vertex index out of range 0..{v.shape[0] - 1}"
            )
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        edge2 = np.max(
            np.stack([np.sum((b - a) ** 2, 1), np.sum((c - b) ** 2, 1), np.sum((a - c) ** 2, 1)]),
            axis=0,
        )
        bad = np.nonzero(~(area2 > _DEGENERATE_REL * edge2) | (edge2 == 0.0))[0]
        if bad.size:
            raise InputError(
                f"{self.name}: {bad.size} degenerate triangle(s) (zero area), first is face {bad[0]}"
            )
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "material", _material(self.material))

    @classmethod
    def from_stl(cls, path, material: str, scale: float = 1.0) -> "MeshWall":
        """Read a triangle mesh from an STL file (ASCII or binary, via trimesh).

        ``scale`` multiplies the coordinates (e.g. 1e-3 for a CAD file in millimetres).
        """
        import trimesh

        p = Path(path)
        if p.is_dir():
            raise InputError(f"{p}: is a directory, not an STL file")
        if not p.is_file():
            raise InputError(f"{p}: no such STL file")
        scale = _positive(scale, "mesh scale")
        _check_stl_layout(p)
        try:
            mesh = trimesh.load(p, file_type="stl", force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types on bad input
            detail = (str(exc).splitlines() or [type(exc).__name__])[0][:120]
            raise InputError(f"{p}: not an STL mesh ({detail})") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError(f"{p}: the STL file holds no triangles")
        if not np.isfinite(mesh.vertices).all():
            raise InputError(f"{p}: the STL mesh has non-finite vertex coordinates")
        return cls(np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces), material, name=str(p))

    def elements(self):
        tri = self.vertices[self.faces]  # (F, 3, 3)
        out = []
        for t in tri:
            out.append((TRIANGLE, _row(*t[0], *t[1], *t[2])))
        return out

    def bounds(self):
        tri = self.vertices[self.faces]
        return np.concatenate([tri.min(axis=1), tri.max(axis=1)], axis=1)


@dataclass(frozen=True, eq=False)
class MovingWall(Wall):
    """A wall on a prescribed path: ``wall`` (any of the types above, at its position at
    t = 0) moved by ``motion`` (a :class:`demcal.dem.motion.Motion`: a translation at a set
    speed, a tabulated path, a spin about its own axis). Contacts on it see its surface
    velocity (docs/engine.md, "Kinematic walls")."""

    wall: Wall
    motion: object

    def __post_init__(self) -> None:
        if not isinstance(self.wall, Wall) or isinstance(self.wall, MovingWall):
            raise InputError(f"a moving wall needs a static wall to move, got "
                             f"{type(self.wall).__name__}")
        # (duck-typed: demcal.dem.motion imports this module, not the other way round)
        if not all(callable(getattr(self.motion, name, None))
                   for name in ("displacement", "angular_velocity", "centre", "check_wall")):
            raise InputError(f"wall motion must be a demcal.dem.motion.Motion, got "
                             f"{type(self.motion).__name__}")
        self.motion.check_wall(self.wall)

    @property
    def material(self) -> str:  # type: ignore[override]
        return self.wall.material

    def elements(self):
        return self.wall.elements()

    def bounds(self):
        return self.wall.bounds()


def _check_stl_layout(p: Path) -> None:
    """Refuse a file that is neither a binary STL (an 80-byte header, a uint32 triangle count
    ``n`` and ``n`` 50-byte records: 84 + 50 n bytes) nor an ASCII one (``solid`` … ``facet``
    … ``vertex``), before trimesh guesses at it."""
    size = p.stat().st_size
    with p.open("rb") as fh:
        head = fh.read(84)
    if size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little"):
        return
    text = head.lstrip().lower()
    if text.startswith(b"solid"):
        return
    if size >= 84:
        n = int.from_bytes(head[80:84], "little")
        why = f"a binary STL with {n} triangles has {84 + 50 * n} bytes, this file {size}"
    else:
        why = f"{size} bytes, shorter than a binary STL header"
    raise InputError(f"{p}: not an STL mesh (not ASCII 'solid ...', and {why})")


# --------------------------------------------------------------------------- packing


@dataclass
class WallArrays:
    """Walls flattened into kernel elements (a mesh gives one element per triangle).

    ``kind`` (E,) int64, ``params`` (E, 12) float64, ``material`` (E,) int64 index into the
    simulation's material list, ``wall`` (E,) int64 index of the originating wall,
    ``bounds`` (E, 6) float64 axis-aligned element bounds (±inf where unbounded), for
    neighbour search; ``motion`` (E, 9) float64 the element's velocity (3), angular
    velocity (3) and a point of its axis of spin (3): zero for a static wall, set each
    step for a :class:`MovingWall` (:class:`demcal.dem.motion.WallMotions`).
    """

    kind: np.ndarray
    params: np.ndarray
    material: np.ndarray
    wall: np.ndarray
    bounds: np.ndarray = None  # type: ignore[assignment]
    motion: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.bounds is None:
            self.bounds = np.empty((len(self.kind), 6))
            self.bounds[:, :3] = -np.inf
            self.bounds[:, 3:] = np.inf
        if self.motion is None:
            self.motion = np.zeros((len(self.kind), 9))

    def __len__(self) -> int:
        return len(self.kind)


def pack_walls(walls: Sequence[Wall], material_index: Mapping[str, int]) -> WallArrays:
    """Flatten ``walls`` into :class:`WallArrays`; ``material_index`` maps material names to indices.

    A wall whose material is not in ``material_index`` is an :class:`InputError`.
    """
    kinds: list[int] = []
    rows: list[np.ndarray] = []
    mats: list[int] = []
    owners: list[int] = []
    bounds: list[np.ndarray] = []
    for w_i, wall in enumerate(walls):
        if not isinstance(wall, Wall):
            raise InputError(f"wall {w_i} is not a wall object: {type(wall).__name__}")
        if wall.material not in material_index:
            raise InputError(f"wall {w_i}: unknown material {wall.material!r}")
        m = int(material_index[wall.material])
        elems = wall.elements()
        for kind, params in elems:
            kinds.append(kind)
            rows.append(params)
            mats.append(m)
            owners.append(w_i)
        bounds.append(wall.bounds())
    n = len(kinds)
    return WallArrays(
        kind=np.asarray(kinds, dtype=np.int64).reshape(n),
        params=np.asarray(rows, dtype=np.float64).reshape(n, N_PARAMS),
        material=np.asarray(mats, dtype=np.int64).reshape(n),
        wall=np.asarray(owners, dtype=np.int64).reshape(n),
        bounds=np.concatenate(bounds, axis=0) if bounds else np.empty((0, 6)),
    )


# --------------------------------------------------------------------------- kernels


@numba.njit(cache=True)
def _perpendicular(ax, ay, az):
    """A unit vector perpendicular to the unit vector (ax, ay, az)."""
    # Cross with the coordinate axis least aligned with a.
    if abs(ax) <= abs(ay) and abs(ax) <= abs(az):
        ux, uy, uz = 0.0, -az, ay  # a × x̂
    elif abs(ay) <= abs(az):
        ux, uy, uz = az, 0.0, -ax  # a × ŷ
    else:
        ux, uy, uz = -ay, ax, 0.0  # a × ẑ
    s = math.sqrt(ux * ux + uy * uy + uz * uz)
    return ux / s, uy / s, uz / s


@numba.njit(cache=True)
def _revolution_distance(p, px, py, pz, h0, r0, h1, r1, side):
    """Distance to the surface of revolution whose meridian is the segment (h0, r0)-(h1, r1).

    ``p[0:3]`` is the origin on the axis, ``p[3:6]`` the unit axis; ``side`` = +1 orients the
    normal towards the axis when the point lies exactly on the surface, -1 away from it.
    """
    cx, cy, cz = p[0], p[1], p[2]
    ax, ay, az = p[3], p[4], p[5]
    dx, dy, dz = px - cx, py - cy, pz - cz
    h = dx * ax + dy * ay + dz * az
    qx, qy, qz = dx - h * ax, dy - h * ay, dz - h * az
    rho = math.sqrt(qx * qx + qy * qy + qz * qz)
    if rho > 0.0:
        ex, ey, ez = qx / rho, qy / rho, qz / rho
    else:  # on the axis: every meridian is nearest; take a fixed one
        ex, ey, ez = _perpendicular(ax, ay, az)
    # Closest point of the 2-D segment to (h, rho). Between the ends, use the perpendicular
    # distance to the meridian line so that the normal is exact (no round-off direction).
    sh, sr = h1 - h0, r1 - r0
    ln = math.sqrt(sh * sh + sr * sr)
    t = ((h - h0) * sh + (rho - r0) * sr) / (ln * ln)
    if t <= 0.0 or t >= 1.0:
        if t <= 0.0:
            wh, wr = h - h0, rho - r0
        else:
            wh, wr = h - h1, rho - r1
        dist = math.sqrt(wh * wh + wr * wr)
        if dist > 0.0:
            wh /= dist
            wr /= dist
        else:  # exactly on a rim: the outward rim direction within the surface's plane
            wh, wr = -sh / ln, -sr / ln
            if t >= 1.0:
                wh, wr = -wh, -wr
    else:
        # Unit normal of the meridian line, (sr, -sh)/ln; it points towards the axis when
        # the meridian runs up the axis (cylinder, cone) and along +axis for a disc.
        mh, mr = sr / ln, -sh / ln
        s = (h - h0) * mh + (rho - r0) * mr
        if s > 0.0:
            dist, wh, wr = s, mh, mr
        elif s < 0.0:
            dist, wh, wr = -s, -mh, -mr
        else:  # on the surface: orient by ``side`` (+1: towards the axis / +axis for a disc)
            dist, wh, wr = 0.0, mh, mr
            if mr * side > 0.0:
                wh, wr = -wh, -wr
    nx = wh * ax + wr * ex
    ny = wh * ay + wr * ey
    nz = wh * az + wr * ez
    return dist, nx, ny, nz


@numba.njit(cache=True)
def _triangle_distance(p, px, py, pz):
    """Distance to the triangle p[0:3], p[3:6], p[6:9] (Ericson 2005, §5.1.5)."""
    ax, ay, az = p[0], p[1], p[2]
    abx, aby, abz = p[3] - ax, p[4] - ay, p[5] - az
    acx, acy, acz = p[6] - ax, p[7] - ay, p[8] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    # Barycentric weights (v along ab, w along ac) of the closest point.
    if d1 <= 0.0 and d2 <= 0.0:
        v, w = 0.0, 0.0  # vertex a
    else:
        bpx, bpy, bpz = px - p[3], py - p[4], pz - p[5]
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        if d3 >= 0.0 and d4 <= d3:
            v, w = 1.0, 0.0  # vertex b
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
                v, w = d1 / (d1 - d3), 0.0  # edge ab
            else:
                cpx, cpy, cpz = px - p[6], py - p[7], pz - p[8]
                d5 = abx * cpx + aby * cpy + abz * cpz
                d6 = acx * cpx + acy * cpy + acz * cpz
                if d6 >= 0.0 and d5 <= d6:
                    v, w = 0.0, 1.0  # vertex c
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
                        v, w = 0.0, d2 / (d2 - d6)  # edge ac
                    else:
                        va = d3 * d6 - d5 * d4
                        if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
                            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))  # edge bc
                            v = 1.0 - w
                        else:
                            den = 1.0 / (va + vb + vc)  # face interior
                            v = vb * den
                            w = vc * den
    qx = ax + v * abx + w * acx
    qy = ay + v * aby + w * acy
    qz = az + v * abz + w * acz
    nx, ny, nz = px - qx, py - qy, pz - qz
    dist = math.sqrt(nx * nx + ny * ny + nz * nz)
    if dist > 0.0:
        return dist, nx / dist, ny / dist, nz / dist
    # On the triangle: the face normal (ab × ac).
    fx = aby * acz - abz * acy
    fy = abz * acx - abx * acz
    fz = abx * acy - aby * acx
    s = math.sqrt(fx * fx + fy * fy + fz * fz)
    return 0.0, fx / s, fy / s, fz / s


@numba.njit(cache=True, inline="always")
def wall_in_range(reach, ri, dist):
    """Could a wall element at ``dist`` (m, :func:`wall_distance`) exert a force on a sphere
    of radius ``ri``: δ = ri − dist ≥ −reach, or δ > 0 for a law without reach (m)?"""
    delta = ri - dist
    if reach <= 0.0:
        return delta > 0.0
    return delta >= -reach


@numba.njit(cache=True)
def wall_distance(kind, params, px, py, pz):
    """Distance from the point (px, py, pz) to a wall element and the contact normal.

    Returns ``(dist, nx, ny, nz)``: the distance (m) from the point to the nearest point of
    the element's surface and the unit vector from that surface point towards the point.
    For a plane the distance is signed (negative behind it) and n is the plane normal. The
    overlap of a sphere of radius r is ``r - dist``. ``params`` is the element's row of
    :attr:`WallArrays.params`; an unknown ``kind`` returns an infinite distance.
    """
    if kind == PLANE:
        d = (px - params[0]) * params[3] + (py - params[1]) * params[4] + (pz - params[2]) * params[5]
        return d, params[3], params[4], params[5]
    elif kind == DISC:
        # Meridian: from the centre (h = 0, rho = 0) out to the rim (0, R).
        return _revolution_distance(params, px, py, pz, 0.0, 0.0, 0.0, params[6], 1.0)
    elif kind == CYLINDER:
        return _revolution_distance(
            params, px, py, pz, 0.0, params[6], params[7], params[6], params[8]
        )
    elif kind == CONE:
        return _revolution_distance(
            params, px, py, pz, 0.0, params[6], params[8], params[7], params[9]
        )
    elif kind == TRIANGLE:
        return _triangle_distance(params, px, py, pz)
    return math.inf, 0.0, 0.0, 1.0
