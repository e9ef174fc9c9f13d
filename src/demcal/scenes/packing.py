"""Initial fill of the AoR funnel: polydisperse radii and a loose packing without overlaps.

The packing is geometric, not dynamic: a jittered face-centred-cubic lattice. Sites are
spaced ``s = 2 r_max (1 + gap)`` apart (the FCC nearest-neighbour distance), each site takes a
particle of radius ``r_i`` and moves it by a random vector of length at most
``s/2 - r_i``. Two particles on neighbouring sites are then at least
``s - (r_i + j_i) - (r_k + j_k) + r_i + r_k = r_i + r_k`` apart, so nothing overlaps by
construction; the lattice is shifted and turned about the axis at random, and the radii
are dealt to the sites at random, all from one seed. The volume fraction is about
``0.74 <r^3> / r_max^3`` (≈ 0.35 for a 10 % radius spread truncated at 3 sd): a loose fill
that the first instants of the discharge compact.

The fill occupies the cone frustum from the outlet up and, when the frustum is full, a
cylinder of the top diameter above it (particles there fall into the funnel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from demcal.errors import InputError


def truncated_normal_radii(
    n: int, mean: float, sd: float, truncation_sd: float, rng: np.random.Generator
) -> np.ndarray:
    """``n`` radii from a normal(mean, sd) truncated at mean ± truncation_sd·sd (rejection)."""
    if sd == 0.0:
        return np.full(n, float(mean))
    out = np.empty(0)
    while out.size < n:
        draw = rng.normal(mean, sd, size=max(2 * (n - out.size), 16))
        draw = draw[np.abs(draw - mean) <= truncation_sd * sd]
        out = np.concatenate([out, draw])
    return out[:n]


def sphere_mass(radius: np.ndarray | float, density: float) -> np.ndarray | float:
    """m = ρ·(4/3)πr³ (kg)."""
    return density * 4.0 / 3.0 * math.pi * np.asarray(radius) ** 3


def radii_for_mass(
    total_mass: float, density: float, mean: float, sd: float, truncation_sd: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Draw radii until their total mass first reaches ``total_mass`` (kg)."""
    m_mean = float(sphere_mass(mean, density))
    radii = truncated_normal_radii(int(total_mass / m_mean * 1.2) + 16, mean, sd, truncation_sd, rng)
    cum = np.cumsum(sphere_mass(radii, density))
    while cum[-1] < total_mass:
        more = truncated_normal_radii(radii.size, mean, sd, truncation_sd, rng)
        radii = np.concatenate([radii, more])
        cum = np.cumsum(sphere_mass(radii, density))
    n = int(np.searchsorted(cum, total_mass)) + 1
    return radii[:n]


@dataclass(frozen=True)
class Frustum:
    """A funnel's inside: a cone frustum with vertical axis through (0, 0) (m).

    ``z_bottom`` is the outlet plane; the radius grows linearly from ``radius_bottom`` to
    ``radius_top`` over ``height``.
    """

    z_bottom: float
    radius_bottom: float
    radius_top: float
    height: float

    @property
    def z_top(self) -> float:
        return self.z_bottom + self.height

    @property
    def cos_half_angle(self) -> float:
        return self.height / math.hypot(self.height, self.radius_top - self.radius_bottom)

    def radius_at(self, z: np.ndarray) -> np.ndarray:
        """Wall radius at height z, clamped to the frustum's ends."""
        t = np.clip((np.asarray(z) - self.z_bottom) / self.height, 0.0, 1.0)
        return self.radius_bottom + (self.radius_top - self.radius_bottom) * t

    def clearance(self, rho: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Distance from (ρ, z) to the nearest of: the funnel wall (the generatrix segment),
        the outlet plane and, above the top, the cylinder of the top radius; negative
        outside that region."""
        rho = np.asarray(rho, float)
        z = np.asarray(z, float)
        a = np.array([self.radius_bottom, self.z_bottom])
        b = np.array([self.radius_top, self.z_top])
        p = np.stack([rho, z], axis=-1)
        t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        to_wall = np.linalg.norm(p - (a + t[..., None] * (b - a)), axis=-1)
        inside = rho < self.radius_at(z)
        wall = np.where(inside, to_wall, -to_wall)
        column = np.where(z > self.z_top, self.radius_top - rho, np.inf)
        return np.minimum(np.minimum(wall, column), z - self.z_bottom)


def _fcc_sites(spacing: float, half_width: float, z0: float, z1: float, rng: np.random.Generator) -> np.ndarray:
    """FCC sites (nearest-neighbour distance ``spacing``) covering the box
    |x|, |y| ≤ half_width, z0 ≤ z ≤ z1, randomly shifted and turned about z."""
    a = spacing * math.sqrt(2.0)  # cubic lattice constant
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    reach = half_width * math.sqrt(2.0) + a  # covers the box after any turn
    n_xy = int(math.ceil(reach / a))
    n_z = int(math.ceil((z1 - z0) / a)) + 2
    i = np.arange(-n_xy, n_xy + 1)
    k = np.arange(-1, n_z)
    gi, gj, gk = np.meshgrid(i, i, k, indexing="ij")
    cells = np.stack([gi.ravel(), gj.ravel(), gk.ravel()], axis=1) * a
    pts = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    pts += rng.uniform(0.0, a, size=3)
    phi = rng.uniform(0.0, 2 * math.pi)
    c, s = math.cos(phi), math.sin(phi)
    x = c * pts[:, 0] - s * pts[:, 1]
    y = s * pts[:, 0] + c * pts[:, 1]
    return np.stack([x, y, pts[:, 2] + z0], axis=1)


def pack_in_funnel(
    radii: np.ndarray,
    funnel: Frustum,
    rng: np.random.Generator,
    *,
    gap: float = 0.01,
    z_max: float | None = None,
    obstacles: tuple[np.ndarray, np.ndarray] | None = None,
    order: str = "bottom",
) -> np.ndarray:
    """Place spheres of the given radii inside ``funnel`` without overlaps (m).

    Returns the centres of the first M of the spheres, shape (M, 3). ``gap`` widens the
    lattice spacing (fraction of the largest diameter) so no two spheres start touching.

    Without ``z_max`` all N are placed (M = N), filled from the outlet upwards and, when the
    frustum is full, into a cylinder of the top radius above it. With ``z_max`` only the
    sites below it are used and M ≤ N. ``obstacles`` = (centres, radii) of spheres already
    there, which the new ones must not overlap. ``order`` = "bottom" fills the lowest sites
    first, "random" picks sites anywhere in the region (a particle factory).
    """
    radii = np.asarray(radii, float)
    n = radii.size
    if n == 0:
        raise InputError("no particles to pack")
    if order not in ("bottom", "random"):
        raise ValueError(f"order must be 'bottom' or 'random', got {order!r}")
    r_max = float(radii.max())
    spacing = 2.0 * r_max * (1.0 + gap)
    half = spacing / 2.0
    if funnel.radius_top < half:
        raise InputError("the funnel is too narrow to hold one particle")
    obs_tree = None
    if obstacles is not None and len(obstacles[1]):
        from scipy.spatial import cKDTree

        obs_x, obs_r = np.asarray(obstacles[0], float), np.asarray(obstacles[1], float)
        obs_tree = cKDTree(obs_x)

    def free_sites(z1: float) -> np.ndarray:
        sites = _fcc_sites(spacing, funnel.radius_top, funnel.z_bottom, z1, rng)
        rho = np.hypot(sites[:, 0], sites[:, 1])
        sites = sites[(funnel.clearance(rho, sites[:, 2]) >= half) & (sites[:, 2] <= z1)]
        if obs_tree is not None and len(sites):
            # a site is free when every obstacle's surface is at least s/2 away
            near = obs_tree.query_ball_point(sites, half + float(obs_r.max()))
            ok = np.ones(len(sites), bool)
            for k, idx in enumerate(near):
                if idx:
                    d = np.linalg.norm(obs_x[idx] - sites[k], axis=1) - obs_r[idx]
                    ok[k] = bool(d.min() >= half)
            sites = sites[ok]
        return sites

    if z_max is not None:
        sites = free_sites(z_max)
    else:
        # grow the fill height until there are enough sites
        fcc_volume_per_site = spacing**3 / math.sqrt(2.0)
        z_span = funnel.height
        while True:
            sites = free_sites(funnel.z_bottom + z_span)
            if sites.shape[0] >= n:
                break
            missing = n - sites.shape[0]
            z_span += 1.2 * missing * fcc_volume_per_site / (math.pi * funnel.radius_top**2) + spacing
    m = min(n, sites.shape[0])
    if order == "bottom":
        # lowest sites first (random tie-break within a layer)
        pick = np.lexsort((rng.random(sites.shape[0]), np.round(sites[:, 2] / (1e-3 * spacing))))
    else:
        pick = rng.permutation(sites.shape[0])
    sites = sites[pick[:m]]
    r = radii[:m]  # radii keep the caller's order; the sites are dealt at random
    centres = sites[rng.permutation(m)]
    # jitter each sphere within a ball of radius s/2 - r_i around its site
    reach = np.maximum(half - r, 0.0) * (1.0 - 1e-9)
    direction = rng.normal(size=(m, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    length = reach * rng.random(m) ** (1.0 / 3.0)
    return centres + direction * length[:, None]
