"""Regenerate the figures of docs/aor.md, "Photographing a heap and measuring it".

    .venv/bin/python docs/figures/make_photo_figures.py

Runs ``demcal aor image`` on each case of ``examples/photos`` (the options in its
``<name>.json``) with ``--plot``, shrinks each plot to 760 px wide (256 colours, octree palette),
and prints the measured angles next to the known ones (the numbers quoted in the docs).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
PHOTOS = ROOT / "examples" / "photos"
OUT = Path(__file__).resolve().parent

#: figure name → (photo, extra options); the case's own options come from its JSON.
FIGURES = {
    "aor_half_heap_left": ("half_heap_left.jpg", []),
    "aor_half_heap_right": ("half_heap_right.jpg", []),
    "aor_beads_on_gradient": ("beads_on_gradient.jpg", []),
    "aor_light_on_white": ("light_on_white.jpg", []),
    "aor_funnel_stand_roi": ("funnel_stand.jpg", []),
    "aor_funnel_stand_no_roi": ("funnel_stand.jpg", ["no-roi"]),
    "aor_two_panel_a": ("two_panel.jpg", ["panel", "0"]),
    "aor_two_panel_b": ("two_panel.jpg", ["panel", "1"]),
}


def _args(photo: str, extra: list[str]) -> list[str]:
    info = json.loads((PHOTOS / (Path(photo).stem + ".json")).read_text())
    if extra[:1] == ["panel"]:
        return info["panels"][int(extra[1])]["args"]
    args = list(info["args"])
    if extra == ["no-roi"]:
        i = args.index("--roi")
        del args[i:i + 2]
    return args


def _shrink(path: Path, width: int = 760) -> None:
    im = Image.open(path).convert("RGB")
    im = im.resize((width, round(im.height * width / im.width)), Image.LANCZOS)
    im.quantize(256, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)


def main() -> None:
    for name, (photo, extra) in FIGURES.items():
        args = _args(photo, extra)
        with tempfile.TemporaryDirectory() as d:
            png = Path(d) / "fig.png"
            cmd = [sys.executable, "-m", "demcal", "aor", "image", str(PHOTOS / photo), *args,
                   "--plot", str(png), "--json"]
            res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
            rec = json.loads(res.stdout)["photos"][0]
            (OUT / f"{name}.png").write_bytes(png.read_bytes())
        _shrink(OUT / f"{name}.png")
        keys = ("left_deg", "right_deg", "line_left_deg", "line_right_deg",
                "height_diameter_deg", "height_run_deg")
        vals = {k: (None if rec.get(k) is None else round(rec[k], 2)) for k in keys}
        print(f"{name}: exit {res.returncode}; {' '.join(args)}; flank {rec.get('flank')}; "
              f"segmentation {(rec.get('segmentation') or {}).get('method')}; {vals}; "
              f"warnings {rec.get('warnings')}; error {rec.get('error')}")


if __name__ == "__main__":
    main()
