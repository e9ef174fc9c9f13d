"""Regenerate the example photos and their known answers (``<name>.json``) in this folder.

    python examples/photos/make_photos.py

What each photo shows and how its answer is known: ``demcal.aor.examples.EXAMPLES``
and the ``how`` field of each JSON file.
"""

from pathlib import Path

from demcal.aor.examples import make_example_photos

if __name__ == "__main__":
    for p in make_example_photos(Path(__file__).resolve().parent):
        print(p)
