"""demcal.dem: the DEM engine (Hertz-Mindlin + JKR cohesion + rolling friction)."""

from demcal.dem._kernel_cache import invalidate_stale_cache as _invalidate_stale_cache

_invalidate_stale_cache()
