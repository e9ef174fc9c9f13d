"""The three cases of a simulated heap on a disc, drawn for docs/aor.md.

    PYTHONPATH=src python docs/figures/make_heap_cases.py      # writes docs/figures/heap_*.png

1 mm spheres under one Gaussian surface (H = 30 mm, w = 50 mm: inflection points at ±25 mm,
18.2 mm high, 36.05°) on discs of 100, 80 and 44 mm: complete, cut by the rim below its
inflection points, cut above them. Prints what `measure_heap` makes of each.
"""

from pathlib import Path

from demcal.aor.synthetic import gaussian_profile, sphere_heap
from demcal.scenes.repose import measure_heap, plot_heap_side

HERE = Path(__file__).resolve().parent
CASES = {"complete": 100.0, "cut_below": 80.0, "cut_above": 44.0}

if __name__ == "__main__":
    fn = gaussian_profile(30.0, 50.0)
    for name, disc_mm in CASES.items():
        c, r = sphere_heap(fn, 1e-3, disc_mm)
        m = measure_heap(c, r, pixel_mm=0.25, disc_diameter=disc_mm * 1e-3)
        plot_heap_side(c, r, m, HERE / f"heap_{name}.png", disc_diameter=disc_mm * 1e-3,
                       title=f"{name.replace('_', ' ')}, {disc_mm:.0f} mm disc")
        gauss = f"{m.fit.angle_deg:.2f}°" if m.fit else "undefined"
        print(f"{name:10s} disc {disc_mm:5.0f} mm  heap_shape {m.heap_shape:27s} Gaussian {gauss:9s} "
              f"line fit {m.line_fit.angle_deg:.2f}°  ends {m.edge_mm[0]:.1f} / {m.edge_mm[1]:.1f} mm")
