"""Regenerate the example photos and their known answers (``<name>.json``) in this folder.

    python examples/photos/make_photos.py

What each photo shows and how its answer is known: ``demcal.aor.examples.EXAMPLES``
(the demo's photos), ``demcal.aor.examples.PHOTO_CASES`` (the harder cases of
docs/aor.md, "Photographing a heap and measuring it") and
``demcal.aor.auto_cases.AUTO_CASES`` (the cases of the automatic mode: polarity,
annotation marks, a bed covering the floor), and the ``how`` field of each JSON file.
"""

from pathlib import Path

from demcal.aor.auto_cases import make_auto_photos
from demcal.aor.examples import make_case_photos, make_example_photos

if __name__ == "__main__":
    here = Path(__file__).resolve().parent
    for p in make_example_photos(here) + make_case_photos(here) + make_auto_photos(here):
        print(p)
