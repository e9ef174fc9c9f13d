"""Contact formulas of EDEM's "Hertz-Mindlin with JKR Cohesion" (DESIGN §3).

The sub-models of :mod:`demcal.dem.submodels` are built from these formulas; the force
loops compose them through the slots (:mod:`demcal.dem.slots`). Every function here is a plain scalar function of floats (no arrays, no allocation), so
that the same source compiles with ``numba.njit`` for the CPU loops and could compile
with ``numba.cuda.jit(device=True)`` for a GPU later. Vectors are passed and returned as
separate components. Sign convention: a positive normal force is repulsive.

Reduced JKR variables
---------------------
With the length L = (πγR*²/E*)^{1/3}, a = L α and δ = (L²/R*) Δ, the JKR relations
(Johnson, Kendall & Roberts 1971)

    δ = a²/R* - √(4πγa/E*),      F = 4E*a³/(3R*) - 4√(πγE*) a^{3/2}

become the universal curve  Δ = α² - 2√α,  F/(πγR*) = (4/3)α³ - 4α^{3/2}.
The stable (large-a) branch is the largest root of the quartic
α⁴ - 2Δα² - 4α + Δ² = 0, solved in closed form (Ferrari) below.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Reduced cut-off contact radius α_c = [(9/2)(3/4 - 1/√2)]^{1/3}; a_c = L α_c.
ALPHA_CUTOFF = (4.5 * (0.75 - 1.0 / math.sqrt(2.0))) ** (1.0 / 3.0)
#: Reduced cut-off overlap Δ_c = α_c² - 2√α_c (≈ -1.186); δ_c = Δ_c L²/R*.
DELTA_CUTOFF = ALPHA_CUTOFF**2 - 2.0 * math.sqrt(ALPHA_CUTOFF)

_SQRT_5_6 = math.sqrt(5.0 / 6.0)


@numba.njit(cache=True, inline="always")
def jkr_length(r_eff: float, e_eff: float, surface_energy: float) -> float:
    """JKR length scale L = (πγR*²/E*)^{1/3}, m."""
    return (math.pi * surface_energy * r_eff * r_eff / e_eff) ** (1.0 / 3.0)


@numba.njit(cache=True, inline="always")
def jkr_cutoff_scaled(r_eff: float, ell: float) -> float:
    """Cut-off overlap δ_c = Δ_c L²/R* (≤ 0), m, from the JKR length ``ell`` = L."""
    return DELTA_CUTOFF * ell * ell / r_eff


@numba.njit(cache=True)
def jkr_cutoff(r_eff: float, e_eff: float, surface_energy: float) -> float:
    """Cut-off overlap δ_c = a_c²/R* - √(4πγa_c/E*) (≤ 0), m; 0 for γ = 0.

    a_c = [9πγR*²/(2E*) (3/4 - 1/√2)]^{1/3} (EDEM's JKR V1), i.e. Δ_c L²/R*.
    """
    if surface_energy <= 0.0:
        return 0.0
    return jkr_cutoff_scaled(r_eff, jkr_length(r_eff, e_eff, surface_energy))


@numba.njit(cache=True, inline="always")
def jkr_reduced_radius(big_delta: float) -> float:
    """Stable-branch reduced contact radius α(Δ), the largest root of α⁴ - 2Δα² - 4α + Δ² = 0.

    Ferrari: the resolvent cubic of this quartic reduces to y²(y - 2Δ) = 2, which has a
    single positive root for Δ > -(27/16)^{1/3} (the end of the curve), found by Cardano
    with the discriminant written without cancellation, D = 1 + 16Δ³/27. With s = √(2y)
    the largest root is α = (s + √(8/s - 4/y²))/2, using 4Δ - 2y = -4/y² (exact on the
    root) to avoid cancellation when Δ is large.
    """
    d3 = big_delta * big_delta * big_delta
    disc = 1.0 + 16.0 * d3 / 27.0
    if disc < 0.0:
        disc = 0.0
    u = 1.0 + 8.0 * d3 / 27.0 + math.sqrt(disc)     # -Q/2 + √D > 0 on the curve
    c = u ** (1.0 / 3.0)
    # Cardano t = ∛u + ∛w with u w = (8Δ³/27)², so ∛w = (2Δ/3)²/∛u: one cube root only,
    # and no cancellation in w
    t = c + (4.0 * big_delta * big_delta / 9.0) / c
    y = t + 2.0 * big_delta / 3.0
    s = math.sqrt(2.0 * y)
    arg = 8.0 / s - 4.0 / (y * y)
    if arg < 0.0:
        arg = 0.0
    return 0.5 * (s + math.sqrt(arg))


#: α(Δ) tabulated by the closed form on a uniform grid (:data:`ALPHA_TABLE_LO`, step
#: :data:`ALPHA_TABLE_STEP`): the nodes of the cubic start of
#: :func:`jkr_reduced_radius_fast`. Below -0.9 the curve nears its end (Δ ≈ -1.19, where
#: dΔ/dα = 0 and Newton slows) and beyond the table the closed form is used.
ALPHA_TABLE_LO = -0.9
ALPHA_TABLE_STEP = 0.01
ALPHA_TABLE = np.array([jkr_reduced_radius.py_func(ALPHA_TABLE_LO + k * ALPHA_TABLE_STEP)
                        for k in range(4091)])          # up to Δ = 40
_ALPHA_INV_STEP = 1.0 / ALPHA_TABLE_STEP


def _cubic_hermite_coefficients(alpha: np.ndarray, step: float) -> np.ndarray:
    """Per interval of the table, the coefficients c0..c3 of α ≈ c0 + c1 t + c2 t² + c3 t³
    (t ∈ [0, 1) across the interval): the cubic Hermite interpolant through the nodes and
    the exact slopes dα/dΔ = 1/(2α - α^{-1/2}) (from Δ = α² - 2√α), scaled by the step.
    Its error is below 2e-9 relative over the table, so one Newton step lands on the root."""
    slope = step * np.sqrt(alpha) / (2.0 * alpha**1.5 - 1.0)
    a0, a1 = alpha[:-1], alpha[1:]
    s0, s1 = slope[:-1], slope[1:]
    return np.ascontiguousarray(np.stack(
        [a0, s0, 3.0 * (a1 - a0) - 2.0 * s0 - s1, 2.0 * (a0 - a1) + s0 + s1], axis=1))


#: :func:`_cubic_hermite_coefficients` of :data:`ALPHA_TABLE` (one row per interval).
ALPHA_CUBIC = _cubic_hermite_coefficients(ALPHA_TABLE, ALPHA_TABLE_STEP)


@numba.njit(cache=True, inline="always")
def jkr_reduced_radius_fast(big_delta: float) -> float:
    """:func:`jkr_reduced_radius` without its cube root and chain of roots and divisions.

    One Newton step on the quartic g(α) = α⁴ - 2Δα² - 4α + Δ² from the cubic Hermite
    interpolant of :data:`ALPHA_TABLE` (:data:`ALPHA_CUBIC`; start within 2e-9, so the
    step lands within an ulp or two of the root: quadratic convergence), the closed form
    outside the table. A function of Δ alone, so a force depends on the overlap only, as
    before. In the pair loop it is on the longest chain of dependent operations: one
    division instead of the closed form's cube root, four roots and three divisions.
    """
    x = (big_delta - ALPHA_TABLE_LO) * _ALPHA_INV_STEP
    if not (x >= 0.0 and x < ALPHA_CUBIC.shape[0]):
        return jkr_reduced_radius(big_delta)
    k = int(x)
    t = x - k
    a = ALPHA_CUBIC[k, 0] + t * (ALPHA_CUBIC[k, 1] + t * (ALPHA_CUBIC[k, 2]
                                                          + t * ALPHA_CUBIC[k, 3]))
    a2 = a * a
    g = (a2 - 2.0 * big_delta) * a2 - 4.0 * a + big_delta * big_delta
    dg = 4.0 * ((a2 - big_delta) * a - 1.0)
    return a - g / dg


@numba.njit(cache=True, inline="always")
def normal_jkr(delta: float, r_eff: float, e_eff: float, surface_energy: float
               ) -> tuple[float, float, float]:
    """JKR normal contact: ``(a, F, F_rep)`` at overlap ``delta`` (m).

    a is the stable-branch contact radius (m), F = 4E*a³/(3R*) - 4√(πγE*)a^{3/2} the
    normal force (N, positive = repulsive) and F_rep = 4E*a³/(3R*) its repulsive part.
    Out of contact (δ < δ_c; δ ≤ 0 for γ = 0) all three are 0. With γ = 0 this is Hertz:
    a = √(R*δ), F = F_rep = (4/3)E*√R* δ^{3/2}.
    """
    ell = jkr_length(r_eff, e_eff, surface_energy) if surface_energy > 0.0 else 0.0
    return normal_jkr_scaled(delta, r_eff, e_eff, surface_energy, ell)


@numba.njit(cache=True, inline="always")
def normal_jkr_scaled(delta: float, r_eff: float, e_eff: float, surface_energy: float,
                      ell: float) -> tuple[float, float, float]:
    """:func:`normal_jkr` with the JKR length ``ell`` = L given (precomputed per pair)."""
    if surface_energy <= 0.0:
        if delta <= 0.0:
            return 0.0, 0.0, 0.0
        a = math.sqrt(r_eff * delta)
        f = 4.0 * e_eff * a * a * a / (3.0 * r_eff)
        return a, f, f
    scale = ell * ell / r_eff
    big_delta = delta / scale
    if big_delta < DELTA_CUTOFF:
        return 0.0, 0.0, 0.0
    alpha = jkr_reduced_radius_fast(big_delta)
    a = ell * alpha
    f_scale = math.pi * surface_energy * r_eff
    a3 = alpha * alpha * alpha
    f_rep = f_scale * (4.0 / 3.0) * a3
    f = f_rep - f_scale * 4.0 * alpha * math.sqrt(alpha)
    return a, f, f_rep


@numba.njit(cache=True, inline="always")
def jkr_contact(delta: float, r_eff: float, e_eff: float, surface_energy: float,
                ell: float) -> tuple[bool, float, float, float, float]:
    """A JKR normal sub-model's answer on the stable branch: ``(touch, a, F, F_rep, F_pulloff)``.

    :func:`normal_jkr_scaled` at ``delta``; ``touch`` is False (and the rest 0) beyond the
    branch's end δ_c. F_pulloff = 3πγR*, the largest tension (for the friction-limit slot).
    The JKR sub-models differ only in when they ask (at any δ ≥ δ_c, or once touched).
    """
    a, f, f_rep = normal_jkr_scaled(delta, r_eff, e_eff, surface_energy, ell)
    if a <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    return True, a, f, f_rep, 3.0 * math.pi * surface_energy * r_eff


@numba.njit(cache=True, inline="always")
def damping_coefficient(beta: float, stiffness: float, m_eff: float) -> float:
    """EDEM damping coefficient c = -2√(5/6) β √(S m*) ≥ 0, N·s/m (force = -c v).

    β = ln e / √(ln² e + π²); S is S_n = 2E*a (normal) or S_t = 8G*a (tangential). With
    γ = 0 a binary impact rebounds with exactly e.
    """
    return -2.0 * _SQRT_5_6 * beta * math.sqrt(stiffness * m_eff)


@numba.njit(cache=True, inline="always")
def rotate_into_tangent_plane(sx: float, sy: float, sz: float,
                              nx: float, ny: float, nz: float
                              ) -> tuple[float, float, float]:
    """A stored spring ``s`` rotated into the plane normal to the unit ``n``, same length.

    Its normal part is removed, s - (s·n) n, and the rest rescaled to |s| (left as it
    is when nothing remains); used for the tangential and the rolling spring, whose
    contact normal turns between steps.
    """
    old2 = sx * sx + sy * sy + sz * sz
    dot = sx * nx + sy * ny + sz * nz
    sx -= dot * nx
    sy -= dot * ny
    sz -= dot * nz
    new2 = sx * sx + sy * sy + sz * sz
    if new2 > 0.0:
        k = math.sqrt(old2 / new2)
        sx *= k
        sy *= k
        sz *= k
    return sx, sy, sz


@numba.njit(cache=True, inline="always")
def tangential_mindlin(xix: float, xiy: float, xiz: float,
                       nx: float, ny: float, nz: float,
                       vtx: float, vty: float, vtz: float,
                       s_t: float, c_t: float, limit: float, dt: float
                       ) -> tuple[float, float, float, float, float, float]:
    """Mindlin no-slip tangential force with history and the Coulomb limit.

    ``xi`` is the stored tangential spring (m), ``n`` the contact normal, ``v_t`` the
    tangential relative velocity (m/s), ``s_t = 8G*a`` (N/m), ``c_t`` the damping
    coefficient, ``limit = μ_s F_rep`` (N). The spring is first rotated into the current
    tangent plane keeping its length, then advanced by v_t dt; the force is
    F_t = s_t ξ + c_t v_t, and if |F_t| > limit it is scaled to the limit and ξ reset so
    that the spring force alone equals it (sliding). Returns ``(F_t, ξ_new)`` components.
    """
    xix, xiy, xiz = rotate_into_tangent_plane(xix, xiy, xiz, nx, ny, nz)
    xix += vtx * dt
    xiy += vty * dt
    xiz += vtz * dt
    fx = s_t * xix + c_t * vtx
    fy = s_t * xiy + c_t * vty
    fz = s_t * xiz + c_t * vtz
    f2 = fx * fx + fy * fy + fz * fz
    if f2 > limit * limit:
        if f2 > 0.0:
            k = limit / math.sqrt(f2)
        else:
            k = 0.0
        fx *= k
        fy *= k
        fz *= k
        if s_t > 0.0:
            xix = fx / s_t
            xiy = fy / s_t
            xiz = fz / s_t
        else:
            xix = 0.0
            xiy = 0.0
            xiz = 0.0
    return fx, fy, fz, xix, xiy, xiz


#: A stored spring is rotated into the tangent plane only when its normal part would
#: change the force by more than this fraction of the cap (LAMMPS's GRANULAR EPSILON).
SLIDER_ROTATE_EPSILON = 1e-10


@numba.njit(cache=True, inline="always")
def spring_dashpot_slider(sx: float, sy: float, sz: float,
                          nx: float, ny: float, nz: float,
                          vx: float, vy: float, vz: float,
                          k: float, c: float, cap: float, dt: float
                          ) -> tuple[float, float, float, float, float, float]:
    """LAMMPS's history spring with a dashpot and a slider (``tangential mindlin``,
    ``rolling sds``; ``gran_sub_mod_tangential.cpp``, ``gran_sub_mod_rolling.cpp``).

    ``s`` is the stored displacement (m), ``n`` the plane's normal, ``v`` the relative
    velocity in the plane (m/s), ``k`` the stiffness (N/m), ``c`` the dashpot (N·s/m),
    ``cap`` the slider's limit (N). The spring is rotated into the plane (keeping its
    length) only when its normal part matters (|s·n| k > :data:`SLIDER_ROTATE_EPSILON`
    cap), then advanced by v dt; G = k s + c v. If |G| > cap, G is scaled to the cap and
    s reset so that spring plus dashpot carry it, s = (G - c v)/k (G = 0 when s = 0 or
    k = 0). Returns ``(G, s_new)`` components; the caller applies its sign (the
    tangential force is +G, the rolling pseudo-force -G).
    """
    if abs(sx * nx + sy * ny + sz * nz) * k > SLIDER_ROTATE_EPSILON * cap:
        sx, sy, sz = rotate_into_tangent_plane(sx, sy, sz, nx, ny, nz)
    sx += vx * dt
    sy += vy * dt
    sz += vz * dt
    gx = k * sx + c * vx
    gy = k * sy + c * vy
    gz = k * sz + c * vz
    g2 = gx * gx + gy * gy + gz * gz
    if g2 > cap * cap:
        if sx * sx + sy * sy + sz * sz != 0.0 and k > 0.0:
            scale = cap / math.sqrt(g2)
            gx *= scale
            gy *= scale
            gz *= scale
            sx = (gx - c * vx) / k
            sy = (gy - c * vy) / k
            sz = (gz - c * vz) / k
        else:
            gx = 0.0
            gy = 0.0
            gz = 0.0
    return gx, gy, gz, sx, sy, sz


@numba.njit(cache=True, inline="always")
def rolling_type_c(mx: float, my: float, mz: float,
                   nx: float, ny: float, nz: float,
                   wrx: float, wry: float, wrz: float,
                   k_r: float, m_max: float, c_r: float, dt: float
                   ) -> tuple[float, float, float, float, float, float]:
    """Elastic-plastic spring-dashpot rolling resistance (type C, EPSD; Ai et al. 2011).

    ``m`` is the stored spring torque (N·m), ``w_r = ω_i - ω_j`` the relative angular
    velocity, ``k_r = 2.25 S_n μ_r² R*²`` the rolling stiffness (N·m/rad), ``m_max =
    μ_r R* F_rep`` its cap and ``c_r`` the viscous coefficient (N·m·s). Only rolling (the
    tangential part of w_r) is resisted. The spring is rotated into the tangent plane,
    advanced by -k_r w_r dt and capped at m_max; the dashpot -c_r w_r acts only while the
    spring is below the cap (Ai et al.'s f = 0 at full mobilisation). Returns the torque on
    body i (body j gets its negative) and the new spring.
    """
    wn = wrx * nx + wry * ny + wrz * nz
    wrx -= wn * nx
    wry -= wn * ny
    wrz -= wn * nz
    mx, my, mz = rotate_into_tangent_plane(mx, my, mz, nx, ny, nz)
    mx -= k_r * wrx * dt
    my -= k_r * wry * dt
    mz -= k_r * wrz * dt
    m2 = mx * mx + my * my + mz * mz
    if m2 > m_max * m_max:
        k = m_max / math.sqrt(m2) if m2 > 0.0 else 0.0
        mx *= k
        my *= k
        mz *= k
        return mx, my, mz, mx, my, mz
    return mx - c_r * wrx, my - c_r * wry, mz - c_r * wrz, mx, my, mz
