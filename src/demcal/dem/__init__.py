"""demcal.dem: the DEM engine (Hertz-Mindlin + JKR cohesion + rolling friction).

``from demcal.dem import Simulation`` (also ``ParticleSet``, ``RunResult``) works; the
engine modules are imported on first use, so importing a light module of the package
(``demcal.dem.walls``, ``demcal.dem.materials``) does not load the force kernels.
"""

from demcal.dem._kernel_cache import invalidate_stale_cache as _invalidate_stale_cache

_invalidate_stale_cache()

_LAZY = ("ParticleSet", "RunResult", "Simulation", "SleepRule")


def __getattr__(name: str):
    if name in _LAZY:
        from demcal.dem import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module 'demcal.dem' has no attribute {name!r}")
