"""Sliding and rolling of a sphere on a plane (DESIGN §3 analytic results)."""

import math

import numpy as np
import pytest

from demcal.dem.materials import InteractionPair, Material, effective_youngs_modulus
from demcal.dem.simulation import ParticleSet, Simulation
from demcal.dem.walls import PlaneWall

RUBBER = Material("rubber", density=2000.0, shear_modulus=1.0e7, poisson=0.3)
STEEL = Material("steel", density=7865.0, shear_modulus=7.9e10, poisson=0.3)
R = 5e-3
G = 9.81
MASS = 4 / 3 * math.pi * R**3 * RUBBER.density


def resting_sphere(mu_s, mu_r, *, v=(0, 0, 0), w=(0, 0, 0), rolling_model="A", slope=0.0):
    """A sphere resting on a plane at its Hertz equilibrium overlap; ``slope`` (rad) tilts
    gravity by that angle towards +x (the plane then is an incline of that angle)."""
    e_eff = effective_youngs_modulus(RUBBER, STEEL)
    delta = (MASS * G * math.cos(slope) / (4 / 3 * e_eff * math.sqrt(R))) ** (2 / 3)
    ips = [InteractionPair(("rubber", "rubber"), 0.5, mu_s, mu_r),
           InteractionPair(("rubber", "steel"), 0.5, mu_s, mu_r)]
    ps = ParticleSet(position=[[0, 0, R - delta]], radius=[R], material="rubber",
                     velocity=[v], angular_velocity=[w])
    return Simulation([RUBBER, STEEL], ips, ps,
                      [PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel")],
                      rolling_model=rolling_model,
                      gravity=(G * math.sin(slope), 0.0, -G * math.cos(slope)))


def record(sim, t_end, every):
    ts, vs, ws = [], [], []

    def probe(s):
        ts.append(s.time)
        vs.append(s.velocities[0].copy())
        ws.append(s.angular_velocities[0].copy())
        return False

    probe(sim)
    sim.run(t_end, check_every=every, stop_when=probe)
    return np.array(ts), np.array(vs), np.array(ws)


def test_sliding_sphere_ends_rolling_at_five_sevenths():
    v0, mu = 1.0, 0.3
    sim = resting_sphere(mu, 0.0, v=(v0, 0, 0))
    t_roll = 2 * v0 / (7 * mu * G)
    t, v, w = record(sim, 1.6 * t_roll, 2e-4)
    slip = v[:, 0] - w[:, 1] * R                  # contact-point slip speed
    assert v[-1, 0] == pytest.approx(5 / 7 * v0, rel=0.005)
    assert w[-1, 1] * R == pytest.approx(5 / 7 * v0, rel=0.005)
    t_stick = t[np.argmax(slip < 1e-3 * v0)]
    assert t_stick == pytest.approx(t_roll, rel=0.03)
    # during sliding the sphere decelerates at μ g
    sel = (t > 0.1 * t_roll) & (t < 0.9 * t_roll)
    assert -np.polyfit(t[sel], v[sel, 0], 1)[0] == pytest.approx(mu * G, rel=0.01)


@pytest.mark.parametrize("model", ["A", "C"])
def test_rolling_friction_deceleration(model):
    """Rolling without slip against rolling friction: dv/dt = -(5/7) μ_r g.

    Type C (EPSD) gives the same once its spring is fully mobilised (torque μ_r R* F_n).
    """
    v0, mu_r = 1.0, 0.05
    sim = resting_sphere(0.5, mu_r, v=(v0, 0, 0), w=(0, v0 / R, 0), rolling_model=model)
    t, v, _ = record(sim, 0.4, 1e-3)
    sel = t > 0.05
    decel = -np.polyfit(t[sel], v[sel, 0], 1)[0]
    assert decel == pytest.approx(5 / 7 * mu_r * G, rel=0.03)


def test_type_a_rolling_friction_only_brakes_a_spin():
    """A sphere spinning about the vertical: type A stops the spin and never reverses it."""
    w0, mu_r = 10.0, 0.1
    sim = resting_sphere(0.5, mu_r, w=(0, 0, w0))
    rate = mu_r * MASS * G * R / (0.4 * MASS * R**2)          # μ_r F R / I
    t_stop = w0 / rate
    t, _, w = record(sim, 2 * t_stop, 1e-4)
    wz = w[:, 2]
    sel = t < 0.8 * t_stop
    assert -np.polyfit(t[sel], wz[sel], 1)[0] == pytest.approx(rate, rel=0.03)
    assert wz.min() >= -1e-12 * w0                            # never reversed (to round-off)
    assert np.all(np.abs(wz[t > 1.1 * t_stop]) < 1e-9 * w0)   # and no chatter at rest


@pytest.mark.parametrize("model", ["A", "C"])
def test_rolling_friction_holds_a_sphere_on_a_gentle_incline(model):
    """On an incline with tan θ < μ_r (and < μ_s) rolling friction holds the sphere at rest.

    Type A used to oppose the spin alone and left a sphere under a steady torque τ
    spinning at dt τ / I: here a creep of 2.5 g sin θ dt ≈ 3e-5 m/s, never at rest.
    """
    mu_r = 0.1
    slope = math.atan(0.5 * mu_r)
    sim = resting_sphere(0.5, mu_r, rolling_model=model, slope=slope)
    sim.run(0.1)                                      # the start's small bounce dies out
    x0 = sim.positions[0, 0]
    t, v, w = record(sim, 0.4, 1e-3)
    assert abs(sim.positions[0, 0] - x0) < 1e-9       # m over 0.3 s (creep: ~1e-5 m)
    assert np.abs(v[-50:]).max() < 1e-9 and np.abs(w[-50:]).max() * R < 1e-9


def test_type_a_sphere_rolls_down_a_steeper_incline():
    """tan θ > μ_r: it rolls without slip at a = (5/7) g (sin θ - μ_r cos θ)."""
    mu_r = 0.05
    slope = math.atan(2 * mu_r)
    sim = resting_sphere(0.5, mu_r, slope=slope)
    t, v, w = record(sim, 0.3, 1e-3)
    sel = t > 0.05
    a = np.polyfit(t[sel], v[sel, 0], 1)[0]
    assert a == pytest.approx(5 / 7 * G * (math.sin(slope) - mu_r * math.cos(slope)), rel=0.01)
    assert np.allclose(w[sel, 1] * R, v[sel, 0], rtol=1e-3, atol=1e-6)   # no slip
