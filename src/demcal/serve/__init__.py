"""``demcal serve``: a local web app over campaign folders and the photo measurement.

- :mod:`demcal.serve.campaigns`: read campaign folders (run store read-only, status.json,
  calibration.json, figures), every file optional;
- :mod:`demcal.serve.photos`: uploads → the JSON of ``demcal aor image --json``;
- :mod:`demcal.serve.paths`: only files under the served folder;
- :mod:`demcal.serve.pages`: the server-rendered HTML;
- :mod:`demcal.serve.app`: the Starlette app (:func:`create_app`).

Same layer as :mod:`demcal.cli`: it reads what :mod:`demcal.calibrate` writes and calls
:mod:`demcal.aor`; nothing below imports it. See docs/serve.md.
"""

from __future__ import annotations

__all__ = ["create_app"]


def create_app(root, *, allowed_hosts=None):
    """The ASGI app serving ``root`` (see :func:`demcal.serve.app.create_app`)."""
    from demcal.serve.app import create_app as _create

    return _create(root, allowed_hosts=allowed_hosts)
