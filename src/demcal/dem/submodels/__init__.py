"""Contact sub-models, one module each (see :mod:`demcal.dem.slots`); the list is in
:mod:`demcal.dem.submodels.registry`, the generated dispatch in
:mod:`demcal.dem.submodels.dispatch`."""
