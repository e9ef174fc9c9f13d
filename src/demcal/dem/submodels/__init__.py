"""Contact sub-models, one module each. :mod:`~demcal.dem.submodels.base` declares what a
sub-model is (``Param``, ``SubModel``, ``Registry``); the list is in
:mod:`~demcal.dem.submodels.registry`, the generated dispatch in
:mod:`~demcal.dem.submodels.dispatch`; :mod:`demcal.dem.slots` assembles the kernels."""
