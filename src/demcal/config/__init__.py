"""Validated configuration files (TOML → pydantic models → library objects).

One module per file kind: ``scene`` (explicit DEM scenes, ``demcal simulate``),
``repose`` (the angle-of-repose test, ``demcal repose``). The library below
(``demcal.dem`` and friends) never reads TOML itself.
"""
