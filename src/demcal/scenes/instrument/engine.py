"""Building a test's engine: the time step and the :class:`~demcal.dem.Simulation`.

Every test (:class:`~demcal.config.instrument.InstrumentConfig`) runs the same engine with
its own walls and box: the bulk material and steel with their two pairs, the contact model
of ``[contact]`` and ``run.rolling_model``, the neighbour skin of ``run.skin_fraction``.
"""

from __future__ import annotations

import warnings

import numpy as np

#: Spheres that fall past the base (disc or plate) leave the run this far below it (m).
DROP_OUT_DEPTH = 0.02


def time_step(cfg, radii: np.ndarray) -> float:
    """dt = ``run.dt_rayleigh_fraction`` × the Rayleigh step of the smallest sphere (s),
    T_R = πR√(ρ/G)/(0.1631ν + 0.8766) (DESIGN §3)."""
    return cfg.run.dt_rayleigh_fraction * cfg.material.to_engine().rayleigh_time_step(
        float(np.min(radii)))


def build_engine(cfg, position, radius, walls: list, *, dt: float, domain: tuple,
                 max_impact_speed: float, velocity=None, angular_velocity=None):
    """``(sim, warnings)``: a :class:`demcal.dem.Simulation` of the test's spheres (of
    ``cfg.material``) among ``walls`` in the box ``domain = (lo, hi)`` (m), and the engine's
    warnings as text (a time step above the contact-time check, say), caught so that the
    test's result can carry them. ``max_impact_speed`` (m/s) is the engine's contact-time
    check's speed."""
    from demcal.dem.simulation import ParticleSet, Simulation

    materials, interactions = cfg.engine_materials()
    rc = cfg.run
    particles = ParticleSet(position=position, radius=radius, material=cfg.material.name,
                            velocity=velocity, angular_velocity=angular_velocity)
    lo, hi = domain
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = Simulation(materials, interactions, particles, walls, dt=dt,
                         contact=cfg.contact_model(), domain_min=lo, domain_max=hi,
                         max_impact_speed=max_impact_speed,
                         skin=rc.skin_fraction * cfg.particles.radius_min,
                         sleep=sleep_rule(rc))
    return sim, [str(w.message) for w in caught]


def sleep_rule(rc):
    """The engine's :class:`~demcal.dem.sleep.SleepRule` of the ``[run]`` table ``rc`` with
    ``sleep = true``, else None (no sphere sleeps)."""
    if not rc.sleep:
        return None
    from demcal.dem.sleep import SleepRule

    return SleepRule(speed=rc.sleep_speed, hold_time=rc.sleep_hold_time,
                     wake_speed=rc.wake_speed)
