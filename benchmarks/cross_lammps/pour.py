"""Heap for heap: one pour, defined once, for demcal and for LAMMPS (issue 10, item 4).

The pour
--------
``N`` spheres (radius 1 ± 0.1 mm, normal truncated at ±3 sd, ρ = 1200 kg/m³, G = 1 MPa,
ν = 0.3) start at rest in a vertical column above a 50 mm steel disc (face at z = 0) and
fall under gravity. The column is a stack of hexagonal layers (spacing s = 2 r_max + 0.1 mm,
layers s·√(2/3) apart) inside a circle of 13 mm, the lowest 6 mm above the disc, every site
jittered by at most 25 µm per axis, radii dealt to sites at random: no two spheres overlap,
and since all of them fall with the same acceleration none touch in flight. The bottom
layers land first (impacts up to ~1.2 m/s, the last at ~0.12 s) and build a heap on the
disc; spheres that roll off fall out of the box. Everything (radii, jitter, order) comes
from the seed, so both engines start from the identical state.

Both engines run the same contact law, LAMMPS's

    pair_style granular
    pair_coeff * * jkr E η_n0 ν γ damping viscoelastic tangential mindlin NULL 1.0 μ_s \
        rolling sds k_roll γ_roll μ_roll

(demcal: ``[contact] preset = "lammps_jkr"``), the same time step (a fraction of the
Rayleigh step of the smallest sphere), the same box (spheres that leave it are dropped) and
the same simulated time. LAMMPS treats a ``fix wall/gran`` wall as a body of the particles'
own material (E* = E/(2(1 - ν²)), G* = E/(4(2 - ν)(1 + ν))); the wall's E is chosen so that
its E* equals demcal's E* of a sphere on steel (with equal ν, G* then matches as well).

The final positions of either engine are measured by demcal's own estimator:
:func:`demcal.aor.heap_profile` (largest touching cluster, four azimuths) and the Gaussian
inflection, height/diameter and line-fit methods (:func:`demcal.scenes.repose.measure_heap`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from demcal.dem.materials import (
    Material,
    effective_youngs_modulus,
    rayleigh_time_step,
)
from demcal.scenes.packing import truncated_normal_radii

GRAVITY = 9.81  # m/s²


@dataclass(frozen=True)
class PourSpec:
    """Every input of the pour (SI units) except the surface energy and the seed."""

    n: int = 2500
    radius_mean: float = 1.0e-3
    radius_sd: float = 1.0e-4
    truncation_sd: float = 3.0
    density: float = 1200.0
    shear_modulus: float = 1.0e6
    poisson: float = 0.3
    steel_density: float = 7865.0
    steel_shear_modulus: float = 7.9e10
    steel_poisson: float = 0.3
    static_friction: float = 0.5        # particle-particle and particle-plate
    rolling_friction: float = 0.3       # μ_roll of sds, both contacts
    wall_surface_energy: float = 0.0    # particle-plate γ (J/m²); particle-particle γ varies
    restitution_target: float = 0.5     # fixes η_n0: head-on impact of two mean spheres at 1 m/s
    rolling_damping_ratio: float = 0.3  # γ_roll as a fraction of critical (mean pair)
    column_radius: float = 13.0e-3      # lattice sites within this distance of the axis (m)
    column_base: float = 0.006          # centre height of the lowest layer (m)
    jitter: float = 25e-6               # per-axis site jitter (m)
    dt_rayleigh_fraction: float = 0.15
    t_end: float = 0.5                  # simulated time (s)
    disc_diameter: float = 0.05         # the steel disc under the column (m), its face at z = 0
    disc_thickness: float = 1.0e-3      # LAMMPS's disc is a cylinder this thick (demcal's: a face)
    box_half_width: float = 0.04        # spheres beyond |x|, |y| of this leave (m)

    @property
    def material(self) -> Material:
        return Material("bulk", self.density, self.shear_modulus, self.poisson)

    @property
    def steel(self) -> Material:
        return Material("steel", self.steel_density, self.steel_shear_modulus, self.steel_poisson)

    @property
    def r_max(self) -> float:
        return self.radius_mean + self.truncation_sd * self.radius_sd

    @property
    def r_min(self) -> float:
        return self.radius_mean - self.truncation_sd * self.radius_sd

    @property
    def dt(self) -> float:
        """dt = fraction × Rayleigh step of the smallest possible sphere (s)."""
        return self.dt_rayleigh_fraction * rayleigh_time_step(self.r_min, self.density,
                                                              self.shear_modulus, self.poisson)

    @property
    def steps(self) -> int:
        return int(math.ceil(self.t_end / self.dt - 1e-9))


@dataclass(frozen=True)
class ContactCoefficients:
    """The coefficients of LAMMPS's ``jkr … viscoelastic … mindlin NULL 1.0 … sds`` law."""

    youngs_modulus: float        # E of the particles (Pa)
    wall_youngs_modulus: float   # E given to fix wall/gran so its E* is the sphere-steel E*
    poisson: float
    eta_n0: float                # viscoelastic η_n0 (1/(m·s)): F_d = -η_n0 a m* v_n
    static_friction: float
    rolling_stiffness: float     # k_roll (N/m)
    rolling_damping: float       # γ_roll (N·s/m)
    rolling_friction: float      # μ_roll
    surface_energy: float        # particle-particle γ (J/m²)
    wall_surface_energy: float   # particle-plate γ (J/m²)
    extras: dict = field(default_factory=dict)


def eta_for_restitution(spec: PourSpec, e_target: float) -> float:
    """η_n0 (1/(m·s)) such that two mean spheres hitting head-on at 1 m/s rebound with e.

    Hertz + viscoelastic (γ = 0): m* δ̈ = -(4/3)E*√R* δ^{3/2} - η_n0 m* √(R* δ) δ̇,
    integrated by velocity Verlet (4000 steps per elastic contact time), solved for η_n0 by
    bisection on ln η_n0.
    """
    from scipy.optimize import brentq

    from demcal.dem.materials import hertz_contact_time

    mat = spec.material
    e_eff = effective_youngs_modulus(mat, mat)
    r_eff = spec.radius_mean / 2.0
    m = spec.density * 4.0 / 3.0 * math.pi * spec.radius_mean**3
    m_eff = m / 2.0
    v0 = 1.0
    kn = 4.0 / 3.0 * e_eff * math.sqrt(r_eff) / m_eff
    h = hertz_contact_time(m_eff, r_eff, e_eff, v0) / 4000.0

    def rebound(eta: float) -> float:
        d, v = 0.0, v0
        acc = 0.0
        for _ in range(40000):
            v_half = v + 0.5 * h * acc
            d = d + h * v_half
            if d <= 0.0:
                return -v_half / v0
            acc = -kn * d**1.5 - eta * math.sqrt(r_eff * d) * v_half
            v = v_half + 0.5 * h * acc
        return 0.0

    return math.exp(brentq(lambda ln_eta: rebound(math.exp(ln_eta)) - e_target, 0.0, 20.0,
                           xtol=1e-6))


def coefficients(spec: PourSpec, surface_energy: float) -> ContactCoefficients:
    """The law's coefficients for this pour and particle-particle surface energy γ (J/m²)."""
    mat, steel = spec.material, spec.steel
    e_pp = effective_youngs_modulus(mat, mat)
    e_pw = effective_youngs_modulus(mat, steel)
    nu = spec.poisson
    r_eff = spec.radius_mean / 2.0
    m = spec.density * 4.0 / 3.0 * math.pi * spec.radius_mean**3
    # sds rolling spring: the mean pair's normal stiffness 2E*a at a contact radius of
    # 0.05 R* (a resting contact of these soft spheres), times 2.25 μ_r² as EDEM's type C
    k_n = 2.0 * e_pp * 0.05 * r_eff
    k_roll = 2.25 * k_n * spec.rolling_friction**2
    i_eff = 0.4 * m * spec.radius_mean**2 / 2.0
    gamma_roll = 2.0 * spec.rolling_damping_ratio * math.sqrt(k_roll * i_eff) / r_eff
    return ContactCoefficients(
        youngs_modulus=mat.youngs_modulus,
        wall_youngs_modulus=2.0 * (1.0 - nu**2) * e_pw,
        poisson=nu,
        eta_n0=eta_for_restitution(spec, spec.restitution_target),
        static_friction=spec.static_friction,
        rolling_stiffness=k_roll,
        rolling_damping=gamma_roll,
        rolling_friction=spec.rolling_friction,
        surface_energy=float(surface_energy),
        wall_surface_energy=spec.wall_surface_energy,
    )


# ----------------------------------------------------------------------------- the column

def column_sites(spec: PourSpec, n: int) -> np.ndarray:
    """(n, 3) lattice sites of the column, lowest layers first (m)."""
    s = 2.0 * spec.r_max + 1.0e-4
    dz = s * math.sqrt(2.0 / 3.0)
    k = int(math.ceil(spec.column_radius / s)) + 2
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    base = np.column_stack([(i + 0.5 * j).ravel() * s, (j * math.sqrt(3.0) / 2.0).ravel() * s])
    shifts = (np.zeros(2), np.array([0.5 * s, s / (2.0 * math.sqrt(3.0))]))
    layers = []
    for shift in shifts:
        xy = base + shift
        xy = xy[np.hypot(xy[:, 0], xy[:, 1]) <= spec.column_radius]
        layers.append(xy[np.lexsort((xy[:, 1], xy[:, 0]))])
    out, level = [], 0
    while sum(len(a) for a in out) < n:
        xy = layers[level % 2]
        out.append(np.column_stack([xy, np.full(len(xy), spec.column_base + level * dz)]))
        level += 1
    return np.concatenate(out)[:n]


def initial_state(spec: PourSpec, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3), radii (N,)) of the column for this seed (m)."""
    rng = np.random.default_rng(seed)
    radii = truncated_normal_radii(spec.n, spec.radius_mean, spec.radius_sd, spec.truncation_sd,
                                   rng)
    sites = column_sites(spec, spec.n)
    sites = sites + rng.uniform(-spec.jitter, spec.jitter, size=sites.shape)
    return sites, radii[rng.permutation(spec.n)]


def box(spec: PourSpec, positions: np.ndarray) -> tuple[tuple, tuple]:
    """The simulation box (lo, hi), m: spheres that leave it are dropped by both engines."""
    h = spec.box_half_width
    top = float(positions[:, 2].max()) + 0.02
    return (-h, -h, -0.02), (h, h, top)


# ----------------------------------------------------------------------------- measuring

def measure(position: np.ndarray, radius: np.ndarray) -> dict:
    """AoR of a final state by demcal's estimator: Gaussian, height/diameter, line fit (°)."""
    from demcal.scenes.repose import measure_heap

    ok = np.all(np.isfinite(position), axis=1) & (position[:, 2] > -2.0 * radius)
    m = measure_heap(position[ok], radius[ok], pixel_mm=0.5, azimuths_deg=(0.0, 45.0, 90.0, 135.0))
    from demcal.aor import heap_particles

    n_heap = int(len(heap_particles(position[ok], radius[ok], base_z=0.0)))
    fit, line = m.fit, m.line_fit
    nan = math.nan
    return {
        "gaussian_deg": fit.angle_deg if fit is not None else nan,
        "gaussian_r_squared": fit.r_squared if fit is not None else nan,
        "gaussian_error": m.error,
        "line_fit_deg": float(line.angle_deg) if line is not None else nan,
        "height_diameter_deg": m.height_diameter_deg,
        "heap_height_mm": float(np.max(m.profile.y_mm)) if m.profile is not None else nan,
        "n_heap": n_heap,
        "n_left": int(ok.sum()),
    }


def spec_dict(spec: PourSpec) -> dict:
    return asdict(spec)
