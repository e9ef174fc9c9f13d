"""The registered contact sub-models: one line each; the id is the place within its slot.

To add one: write its module (see ``docs/engine.md``, "Adding a contact sub-model"),
add its line here, then run ``python -m demcal.dem.slots`` to rewrite the dispatch.
The declarations (``SubModel``, ``Registry``) are in :mod:`demcal.dem.submodels.base`.
"""

from demcal.dem.submodels import (
    damping_edem, damping_viscoelastic, friction_marshall, friction_repulsive, normal_hertz,
    normal_jkr_edem_v1, normal_jkr_edem_v2, normal_jkr_lammps, rolling_a, rolling_c,
    rolling_sds, tangential_mindlin, tangential_mindlin_lammps,
)
from demcal.dem.submodels.base import Registry

REGISTRY = Registry((
    normal_jkr_edem_v1.MODEL,
    normal_hertz.MODEL,
    normal_jkr_edem_v2.MODEL,
    normal_jkr_lammps.MODEL,
    damping_edem.MODEL,
    damping_viscoelastic.MODEL,
    friction_repulsive.MODEL,
    friction_marshall.MODEL,
    tangential_mindlin.MODEL,
    tangential_mindlin_lammps.MODEL,
    rolling_a.MODEL,
    rolling_c.MODEL,
    rolling_sds.MODEL,
))
