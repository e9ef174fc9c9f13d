"""The paper-scale heap frame by frame: when is it a heap the Gaussian method measures?

    PYTHONPATH=src python docs/figures/make_paper_frames.py RUN_DIR     # a `demcal repose` paper run

Reads ``RUN_DIR/trajectory.npz`` (frames every ``run.output_every``) and
``RUN_DIR/final_state.npz``. For each frame: the spheres falling in the stream (faster than
0.3 m/s above 30 mm) are left out, the heap is selected and measured as the run measures its
final state (``heap_selection``, ``measure_heap``), and a line gives the fed count, the heap,
the rim occupancy (what ``stop_feed = "rim"`` compares with ``rim_fraction``), the Gaussian
angle or the refusal, the fit's asymptote y0 and the height of its inflection points.
Writes ``docs/figures/paper_frame_<t>.png`` for the frames named in ``FIGURES`` and
``docs/figures/heap_dome_paper.png`` (the final state, with the refused best Gaussian).
"""

import sys
from pathlib import Path

import numpy as np

from demcal.config.repose import build_config
from demcal.scenes.repose import heap_selection, measure_heap, plot_heap_side, rim_occupancy

HERE = Path(__file__).resolve().parent
FIGURES = (1.0, 1.25)          # s: the frames drawn
STREAM_SPEED = 0.3             # m/s: faster spheres above STREAM_Z are still falling
STREAM_Z = 0.03                # m


def describe(m) -> str:
    best = m.fit if m.fit is not None else m.refused_fit
    if best is None:
        return f"{m.heap_shape}: {m.error}"
    h = min(y for _, y in best.inflection_mm)
    ang = f"Gaussian {m.fit.angle_deg:.1f}° (R² {m.fit.r_squared:.3f})" if m.fit else "refused"
    return (f"{m.heap_shape:5s} {ang}, y0 {best.y0:6.1f} mm, inflection points "
            f"{h / m.profile.height_mm:5.0%} of the crest, line fit {m.line_fit.angle_deg:.1f}°")


def main(run: Path) -> None:
    cfg = build_config(preset="paper")
    disc = cfg.disc.diameter
    with np.load(run / "trajectory.npz") as t:
        ts, xs, vs, radius = t["t"], t["x"], t["v"], t["radius"]
    for k, tt in enumerate(ts):
        ok = np.isfinite(xs[k][:, 0])
        c, r, v = xs[k][ok], radius[ok], vs[k][ok]
        occ = rim_occupancy(cfg, c, r, v)
        in_funnel = c[:, 2] > cfg.funnel.outlet_height
        still = (np.linalg.norm(v, axis=1) < STREAM_SPEED) | (c[:, 2] < STREAM_Z)
        c, r = c[still], r[still]
        on, _ = heap_selection(cfg, c, r)
        if on.sum() < 100:
            continue
        m = measure_heap(c[on], r[on], disc_diameter=disc)
        print(f"t = {tt:4.2f} s  fed {ok.sum():6d}  heap {on.sum():6d}  funnel {in_funnel.sum():5d}  "
              f"rim {occ:4.2f}  H {m.profile.height_mm:4.1f} mm  {describe(m)}")
        if any(abs(tt - f) < 1e-3 for f in FIGURES):
            plot_heap_side(c[on], r[on], m, HERE / f"paper_frame_{tt:.2f}s.png", disc_diameter=disc,
                           title=f"paper preset, frame t = {tt:.2f} s (stream left out)")
    with np.load(run / "final_state.npz") as d:
        c, r = d["position"], d["radius"]
        on = d["on_disc"] if "on_disc" in d.files else heap_selection(cfg, c, r)[0]
        t_end = float(d["time"]) if "time" in d.files else float("nan")
    m = measure_heap(c[on], r[on], disc_diameter=disc)
    print(f"final (t = {t_end:.2f} s): {describe(m)}")
    plot_heap_side(c[on], r[on], m, HERE / "heap_dome_paper.png", disc_diameter=disc,
                   title=f"paper preset, t = {t_end:.2f} s")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: make_paper_frames.py RUN_DIR")
    main(Path(sys.argv[1]))
