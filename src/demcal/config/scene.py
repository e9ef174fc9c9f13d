"""Scene files (TOML, DESIGN §8): validation and building an engine :class:`Simulation`.

A scene gives the simulation settings, the materials, one interaction pair for every two
materials that can touch, the particles (explicit, and/or regular lattices) and the walls.
``load_scene`` reads and checks it completely, so that a bad scene fails before any
computing with a one-line :class:`~demcal.errors.InputError` naming the problem;
``build_simulation`` turns it into engine objects. The key reference is ``docs/simulate.md``.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field, PrivateAttr, model_validator

from demcal.config.base import StrictModel, read_toml, validate
from demcal.config.materials import ContactSpec, InteractionProperties, MaterialSpec
from demcal.errors import InputError
from demcal.resources import check_particles, check_run_length

__all__ = [
    "SimulationSettings",
    "MaterialSpec",
    "InteractionSpec",
    "ContactSpec",
    "ParticleSpec",
    "LatticeSpec",
    "PlaneSpec",
    "DiscSpec",
    "CylinderSpec",
    "ConeSpec",
    "MeshSpec",
    "Scene",
    "load_scene",
    "scene_from_dict",
    "build_particles",
    "build_walls",
    "build_simulation",
    "required_pairs",
]

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
FiniteVec3 = tuple[Finite, Finite, Finite]


class SimulationSettings(StrictModel):
    """``[simulation]``: time stepping, duration, gravity, output, rolling model, domain.

    ``rolling_model`` is the older way to pick the rolling slot of ``[contact]``.
    """

    t_end: PositiveFloat
    dt: PositiveFloat | None = None
    dt_rayleigh_fraction: Annotated[float, Field(gt=0, le=1)] | None = None
    gravity: FiniteVec3 = (0.0, 0.0, -9.81)
    output_every: PositiveFloat | None = None
    rolling_model: Literal["A", "C"] = "A"
    domain_min: FiniteVec3 | None = None
    domain_max: FiniteVec3 | None = None
    vtu: bool = True
    checkpoint_every: PositiveFloat | None = None

    @model_validator(mode="after")
    def _check(self) -> "SimulationSettings":
        if self.dt is not None and self.dt_rayleigh_fraction is not None:
            raise ValueError("give dt or dt_rayleigh_fraction, not both")
        if (self.domain_min is None) != (self.domain_max is None):
            raise ValueError("give both domain_min and domain_max, or neither")
        if self.domain_min is not None and not all(
            lo < hi for lo, hi in zip(self.domain_min, self.domain_max)
        ):
            raise ValueError("domain_min must be below domain_max on every axis")
        return self

    @property
    def fraction(self) -> float:
        """Fraction of the Rayleigh step used when ``dt`` is not given (default 0.1)."""
        return 0.1 if self.dt_rayleigh_fraction is None else self.dt_rayleigh_fraction

    @property
    def output_interval(self) -> float:
        """Trajectory sampling interval, s (default t_end / 100)."""
        return self.t_end / 100.0 if self.output_every is None else self.output_every


class InteractionSpec(InteractionProperties):
    """``[[interactions]]``: the contact properties of one (order-free) pair of materials."""

    pair: tuple[str, str]


class ParticleSpec(StrictModel):
    """``[[particles]]``: one sphere."""

    material: str
    radius: PositiveFloat
    position: FiniteVec3
    velocity: FiniteVec3 = (0.0, 0.0, 0.0)
    angular_velocity: FiniteVec3 = (0.0, 0.0, 0.0)
    fixed: bool = False


class LatticeSpec(StrictModel):
    """``[[lattices]]``: a block of spheres on a simple cubic lattice.

    ``counts`` spheres along x, y, z starting at ``origin`` (the first centre), centres
    ``spacing`` apart (default: 2.02 × the largest radius). Radii are ``radius`` or, with
    ``radius_sd`` > 0, normal with that sd truncated at ±3 sd (drawn from ``seed``).
    """

    material: str
    radius: PositiveFloat
    radius_sd: NonNegFloat = 0.0
    origin: FiniteVec3
    counts: tuple[
        Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]
    ]
    spacing: PositiveFloat | None = None
    velocity: FiniteVec3 = (0.0, 0.0, 0.0)
    seed: Annotated[int, Field(ge=0)] = 0

    @model_validator(mode="after")
    def _check(self) -> "LatticeSpec":
        if self.radius_sd and 3 * self.radius_sd >= self.radius:
            raise ValueError("radius_sd must be below radius / 3 (radii are truncated at ±3 sd)")
        if self.spacing is not None and self.spacing < 2 * self.max_radius:
            raise ValueError(
                f"spacing {self.spacing:g} m is below the largest diameter {2 * self.max_radius:g} m"
            )
        return self

    @property
    def max_radius(self) -> float:
        return self.radius + 3 * self.radius_sd

    @property
    def count(self) -> int:
        return int(np.prod(self.counts))


class PlaneSpec(StrictModel):
    """``type = "plane"``: infinite, one-sided; particles on the ``normal`` side."""

    type: Literal["plane"]
    material: str
    point: FiniteVec3
    normal: FiniteVec3


class DiscSpec(StrictModel):
    """``type = "disc"``: a flat disc (both faces and the rim)."""

    type: Literal["disc"]
    material: str
    center: FiniteVec3
    normal: FiniteVec3 = (0.0, 0.0, 1.0)
    radius: PositiveFloat


class CylinderSpec(StrictModel):
    """``type = "cylinder"``: lateral surface; ``center`` is the base-circle centre."""

    type: Literal["cylinder"]
    material: str
    center: FiniteVec3
    axis: FiniteVec3 = (0.0, 0.0, 1.0)
    radius: PositiveFloat
    length: PositiveFloat
    inside: bool = True


class ConeSpec(StrictModel):
    """``type = "cone"``: frustum lateral surface (a funnel); ``center`` = bottom-circle centre."""

    type: Literal["cone"]
    material: str
    center: FiniteVec3
    axis: FiniteVec3 = (0.0, 0.0, 1.0)
    radius_bottom: NonNegFloat
    radius_top: NonNegFloat
    height: PositiveFloat
    inside: bool = True


class MeshSpec(StrictModel):
    """``type = "mesh"``: a triangle mesh from an STL file (path relative to the scene file)."""

    type: Literal["mesh"]
    material: str
    file: Annotated[str, Field(min_length=1)]
    scale: PositiveFloat = 1.0


WallSpec = Annotated[
    Union[PlaneSpec, DiscSpec, CylinderSpec, ConeSpec, MeshSpec], Field(discriminator="type")
]


class Scene(StrictModel):
    """A whole scene file; :func:`load_scene` also checks what one table cannot check alone."""

    simulation: SimulationSettings
    contact: ContactSpec = Field(default_factory=ContactSpec)
    materials: Annotated[list[MaterialSpec], Field(min_length=1)]
    interactions: list[InteractionSpec] = []
    particles: list[ParticleSpec] = []
    lattices: list[LatticeSpec] = []
    walls: list[WallSpec] = []

    _base_dir: Path = PrivateAttr(default=Path("."))
    _source: str = PrivateAttr(default="<scene>")

    @property
    def base_dir(self) -> Path:
        """Directory that relative paths in the scene (mesh files) are relative to."""
        return self._base_dir

    @property
    def source(self) -> str:
        return self._source

    @property
    def n_particles(self) -> int:
        return len(self.particles) + sum(lat.count for lat in self.lattices)


# --------------------------------------------------------------------------- loading


def load_scene(path, *, force: bool = False) -> Scene:
    """Read, validate and check a scene file; every problem is a one-line :class:`InputError`.

    ``force`` lets through a scene that the resource guards refuse (more particles than the
    memory holds, more than 1e9 steps or 1e5 frames; :mod:`demcal.resources`).
    """
    p = Path(path)
    return scene_from_dict(read_toml(p), source=str(p), base_dir=p.parent, force=force)


def scene_from_dict(data: dict, *, source: str = "<scene>", base_dir=".",
                    force: bool = False) -> Scene:
    """Validate and check a scene given as a dict (the parsed TOML)."""
    scene = validate(Scene, data, source, force=force)
    scene._base_dir = Path(base_dir)
    scene._source = source
    _check_scene(scene, force=force)
    return scene


def required_pairs(scene: Scene) -> set[frozenset[str]]:
    """The material pairs that can touch: particle–particle and particle–wall (never wall–wall)."""
    pm = sorted({s.material for s in scene.particles} | {s.material for s in scene.lattices})
    wm = sorted({w.material for w in scene.walls})
    pairs = {frozenset(ab) for ab in itertools.combinations_with_replacement(pm, 2)}
    pairs |= {frozenset((a, b)) for a in pm for b in wm}
    return pairs


def _pair_name(pair: frozenset[str]) -> str:
    names = sorted(pair)
    return f"{names[0]}-{names[-1]}"


def _check_scene(scene: Scene, *, force: bool = False) -> None:
    src = scene.source
    names = [m.name for m in scene.materials]
    for name in names:
        if names.count(name) > 1:
            raise InputError(f"{src}: materials: {name!r} is defined twice")
    known = set(names)

    def need_material(name: str, where: str) -> None:
        if name not in known:
            raise InputError(
                f"{src}: {where}: unknown material {name!r} (defined: {', '.join(names)})"
            )

    seen: dict[frozenset[str], int] = {}
    for i, it in enumerate(scene.interactions):
        for name in it.pair:
            need_material(name, f"interactions.{i}.pair")
        key = frozenset(it.pair)
        if key in seen:
            raise InputError(
                f"{src}: interactions.{i}: pair {_pair_name(key)} is given twice "
                f"(also interactions.{seen[key]})"
            )
        seen[key] = i
    for i, s in enumerate(scene.particles):
        need_material(s.material, f"particles.{i}.material")
    for i, s in enumerate(scene.lattices):
        need_material(s.material, f"lattices.{i}.material")
    for i, w in enumerate(scene.walls):
        need_material(w.material, f"walls.{i}.material")
    if scene.n_particles == 0:
        raise InputError(f"{src}: the scene has no particles (give [[particles]] or [[lattices]])")

    missing = sorted(_pair_name(p) for p in required_pairs(scene) - set(seen))
    if missing:
        raise InputError(
            f"{src}: interactions: missing pair{'s' if len(missing) > 1 else ''} "
            f"{', '.join(missing)} (every particle-particle and particle-wall pair needs one)"
        )

    # The contact model, and the interaction keys its sub-models need.
    from demcal.dem.slots import required_keys
    from demcal.dem.submodels.registry import REGISTRY

    try:
        chosen = scene.contact.to_engine(rolling_model=scene.simulation.rolling_model)
    except InputError as exc:
        raise InputError(f"{src}: {exc}") from None
    for i, it in enumerate(scene.interactions):
        for model, key in required_keys(REGISTRY, chosen):
            if getattr(it, key) is None:
                raise InputError(
                    f"{src}: interactions.{i} ({_pair_name(frozenset(it.pair))}): missing key "
                    f"{key} (the {model.slot} model {model.name!r} needs it)")

    # Walls: build them now so that bad geometry fails here, with the wall's key path.
    build_walls(scene)

    # Fixed particles must not overlap one another: nothing would ever relieve the overlap.
    fixed = [(i, s) for i, s in enumerate(scene.particles) if s.fixed]
    if len(fixed) > 1:
        from scipy.spatial import cKDTree

        pos = np.array([s.position for _, s in fixed])
        rad = np.array([s.radius for _, s in fixed])
        tree = cKDTree(pos)
        for a, b in sorted(tree.query_pairs(2 * rad.max())):
            gap = np.linalg.norm(pos[a] - pos[b]) - rad[a] - rad[b]
            if gap < 0:
                raise InputError(
                    f"{src}: particles.{fixed[a][0]} and particles.{fixed[b][0]} are fixed and "
                    f"overlap by {-gap:.3g} m"
                )

    # Time step against the Rayleigh step of the smallest particle of each material.
    sim = scene.simulation
    t_r, label = _rayleigh_step(scene)
    if sim.dt is not None and sim.dt > t_r:
        raise InputError(
            f"{src}: simulation.dt = {sim.dt:.3g} s is above the Rayleigh time step "
            f"{t_r:.3g} s ({label}); use a smaller dt or dt_rayleigh_fraction"
        )
    if sim.output_every is not None and sim.output_every > sim.t_end:
        raise InputError(
            f"{src}: simulation.output_every = {sim.output_every:g} s is longer than t_end = "
            f"{sim.t_end:g} s"
        )
    _check_plausible(scene, force=force)
    # Resource guards: before anything is allocated (a 1000³ lattice is 1e9 spheres).
    dt = sim.dt if sim.dt is not None else sim.fraction * t_r
    check_run_length(sim.t_end, dt, sim.output_every, f"{src}: simulation", force=force)
    check_particles(scene.n_particles, f"{src}: the scene", force=force)


def _check_plausible(scene: Scene, *, force: bool = False) -> None:
    """The run's and the particles' values against :mod:`demcal.plausible` (the materials and
    interactions are checked by their own tables). Positions are not limited: two spheres
    1 km apart are a valid scene."""
    from demcal.plausible import check

    src = scene.source
    check("t_end", scene.simulation.t_end, f"{src}: simulation.t_end", force=force)
    check("gravity", math.hypot(*scene.simulation.gravity), f"{src}: simulation.gravity "
          "(magnitude)", force=force)
    groups = [("particles", scene.particles), ("lattices", scene.lattices)]
    for table, items in groups:
        for i, s in enumerate(items):
            check("radius", s.radius, f"{src}: {table}.{i}.radius", force=force)
            check("speed", math.hypot(*s.velocity), f"{src}: {table}.{i}.velocity "
                  "(speed)", force=force)
            omega = getattr(s, "angular_velocity", (0.0, 0.0, 0.0))
            check("angular_speed", math.hypot(*omega),
                  f"{src}: {table}.{i}.angular_velocity (magnitude)", force=force)


def _rayleigh_step(scene: Scene) -> tuple[float, str]:
    """Smallest Rayleigh time step over the particles (s) and a label naming where it is."""
    mats = {m.name: m for m in scene.materials}
    r_min: dict[str, float] = {}
    for s in scene.particles:
        r_min[s.material] = min(r_min.get(s.material, math.inf), s.radius)
    for lat in scene.lattices:
        r = lat.radius - 3 * lat.radius_sd
        r_min[lat.material] = min(r_min.get(lat.material, math.inf), r)
    best = (math.inf, "")
    for name, r in r_min.items():
        t = mats[name].to_engine().rayleigh_time_step(r)
        if t < best[0]:
            best = (t, f"material {name!r}, radius {r:.3g} m")
    return best


# --------------------------------------------------------------------------- building


def _lattice_particles(lat: LatticeSpec) -> tuple[np.ndarray, np.ndarray]:
    spacing = lat.spacing if lat.spacing is not None else 2.02 * lat.max_radius
    axes = [lat.origin[k] + spacing * np.arange(lat.counts[k]) for k in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    pos = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    if lat.radius_sd > 0:
        rng = np.random.default_rng(lat.seed)
        z = rng.standard_normal(pos.shape[0])
        bad = np.abs(z) > 3
        while bad.any():  # truncate at ±3 sd by redrawing
            z[bad] = rng.standard_normal(int(bad.sum()))
            bad = np.abs(z) > 3
        radius = lat.radius + lat.radius_sd * z
    else:
        radius = np.full(pos.shape[0], lat.radius)
    return pos, radius


def build_particles(scene: Scene):
    """The scene's particles (explicit ones first, then the lattices) as a ``ParticleSet``."""
    from demcal.dem.simulation import ParticleSet

    pos, rad, vel, omega, fixed, mat = [], [], [], [], [], []
    for s in scene.particles:
        pos.append(np.array([s.position]))
        rad.append(np.array([s.radius]))
        vel.append(np.array([s.velocity]))
        omega.append(np.array([s.angular_velocity]))
        fixed.append(np.array([s.fixed]))
        mat.append(s.material)
    for lat in scene.lattices:
        p, r = _lattice_particles(lat)
        pos.append(p)
        rad.append(r)
        vel.append(np.tile(lat.velocity, (len(r), 1)))
        omega.append(np.zeros((len(r), 3)))
        fixed.append(np.zeros(len(r), dtype=bool))
        mat.extend([lat.material] * len(r))
    return ParticleSet(
        position=np.concatenate(pos).astype(np.float64),
        radius=np.concatenate(rad).astype(np.float64),
        material=mat[0] if len(set(mat)) == 1 else mat,
        velocity=np.concatenate(vel).astype(np.float64),
        angular_velocity=np.concatenate(omega).astype(np.float64),
        fixed=np.concatenate(fixed),
    )


def build_walls(scene: Scene) -> list:
    """The scene's walls as :mod:`demcal.dem.walls` objects; bad geometry is an InputError."""
    from demcal.dem import walls as W

    out = []
    for i, w in enumerate(scene.walls):
        try:
            if w.type == "plane":
                out.append(W.PlaneWall(w.point, w.normal, w.material))
            elif w.type == "disc":
                out.append(W.DiscWall(w.center, w.normal, w.radius, w.material))
            elif w.type == "cylinder":
                out.append(
                    W.CylinderWall(w.center, w.axis, w.radius, w.length, w.material, w.inside)
                )
            elif w.type == "cone":
                out.append(
                    W.ConeWall(w.center, w.axis, w.radius_bottom, w.radius_top, w.height,
                               w.material, w.inside)
                )
            else:  # mesh
                path = Path(w.file)
                if not path.is_absolute():
                    path = scene.base_dir / path
                out.append(W.MeshWall.from_stl(path, w.material, scale=w.scale))
        except InputError as exc:
            raise InputError(f"{scene.source}: walls.{i} ({w.type}): {exc}") from None
    return out


def build_simulation(scene: Scene):
    """An engine :class:`~demcal.dem.simulation.Simulation` of the scene (time 0)."""
    from demcal.dem.simulation import Simulation

    sim = scene.simulation
    materials = [m.to_engine() for m in scene.materials]
    interactions = [it.to_engine(it.pair) for it in scene.interactions]
    kwargs = dict(
        dt=sim.dt,
        dt_rayleigh_fraction=sim.fraction,
        gravity=sim.gravity,
        contact=scene.contact.to_engine(rolling_model=sim.rolling_model),
    )
    if sim.domain_min is not None:
        kwargs.update(domain_min=sim.domain_min, domain_max=sim.domain_max)
    return Simulation(materials, interactions, build_particles(scene), build_walls(scene), **kwargs)
