"""The side view of a heap test's spheres with its measurement (``heap_side.png``).

The funnel heap and the lifting cylinder draw their heap the same way: the spheres seen
along y, coloured by depth, the disc or plate, the azimuth-averaged profile, the Gaussian
fit with its inflection tangents (or the refused fit), and the line fit.
"""

from __future__ import annotations

import math

import numpy as np

from demcal.scenes.repose_measure import HeapMeasurement


def plot_heap_side(centres: np.ndarray, radii: np.ndarray, measurement: HeapMeasurement, path,
                   *, disc_diameter: float, title: str | None = None) -> None:
    """Side view (along y) of the heap's spheres with the averaged profile, the Gaussian fit
    (drawn by the fit's own :meth:`~demcal.aor.GaussianAoR.evaluate`, so per-flank fits show
    as fitted) and its inflection tangents drawn over it (mm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    c = np.asarray(centres) * 1e3
    r = np.asarray(radii) * 1e3
    x0 = float(c[:, 0].mean()) if len(c) else 0.0
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    if len(c):
        order = np.argsort(c[:, 1])  # far spheres first
        ec = EllipseCollection(2 * r[order], 2 * r[order], 0.0, units="xy",
                               offsets=np.column_stack([c[order, 0] - x0, c[order, 2]]),
                               offset_transform=ax.transData, cmap="copper",
                               edgecolors="none", alpha=0.9)
        ec.set_array(c[order, 1])
        ax.add_collection(ec)
    half = disc_diameter * 1e3 / 2
    ax.plot([-half - x0, half - x0], [0, 0], color="0.3", lw=3, solid_capstyle="butt", label="disc")
    prof, fit = measurement.profile, measurement.fit
    if prof is not None:
        ax.plot(prof.x_mm, prof.y_mm, color="tab:blue", lw=1.2, label="profile (azimuth mean)")
    if fit is not None:
        xs = np.linspace(float(prof.x_mm.min()), float(prof.x_mm.max()), 400)
        ax.plot(xs, fit.evaluate(xs), color="tab:red", lw=1.5,
                label=f"Gaussian fit, R² = {fit.r_squared:.3f}")
        for (xi, yi), slope, ang, sign in zip(fit.inflection_mm, fit.slopes,
                                              (fit.left_deg, fit.right_deg), (-1, 1)):
            dx = np.array([-0.35, 0.35]) * fit.w
            ax.plot(xi + dx, yi + slope * dx, color="k", lw=1, ls="--")
            ax.annotate(f"{ang:.1f}°", (xi, yi), textcoords="offset points",
                        xytext=(sign * 14, 6), ha="center", fontsize=9)
    refused = measurement.refused_fit
    if refused is not None and prof is not None:
        xs = np.linspace(float(prof.x_mm.min()), float(prof.x_mm.max()), 400)
        (xl, _), (xr, _) = refused.inflection_mm
        ax.plot(xs, refused.evaluate(xs), color="tab:red", lw=1, ls=":",
                label=f"best Gaussian (refused), inflections at {xl:.0f} / {xr:.0f} mm")
    line = measurement.line_fit
    if line is not None:
        for (x0s, x1s), (slope, icpt), lab in ((line.left_segment_mm, line.left_line, f"line fit {line.angle_deg:.1f}°"),
                                                (line.right_segment_mm, line.right_line, None)):
            if math.isfinite(slope):
                xs = np.array([x0s, x1s])
                ax.plot(xs, slope * xs + icpt, color="tab:green", lw=1.5, label=lab)
    ax.set_aspect("equal")
    ax.set_xlim(-half * 1.25, half * 1.25)
    top = max(float((c[:, 2] + r).max()) if len(c) else 1.0, 1.0)
    ax.set_ylim(-0.08 * half, top * 1.3 + 2)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    if fit is not None:
        head = f"AoR {fit.angle_deg:.1f}° (left {fit.left_deg:.1f}°, right {fit.right_deg:.1f}°)"
        if measurement.heap_shape == "tower":
            head += ", heap_shape tower"
    elif measurement.heap_shape == "truncated_above_inflection":
        head = "cut above its inflection points" + (
            f": line fit {line.angle_deg:.1f}° (fallback)" if line is not None else "")
    elif measurement.heap_shape in ("tower", "dome"):
        head = measurement.heap_shape + (f": height/diameter {measurement.height_diameter_deg:.1f}°"
                                         if math.isfinite(measurement.height_diameter_deg) else "")
    else:
        head = measurement.error or "no fit"
    ax.set_title(f"{title}: {head}" if title else head, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def measure_selected(cfg, centres: np.ndarray, radii: np.ndarray, heap: np.ndarray, *,
                     base_diameter: float, density: float | None = None) -> HeapMeasurement:
    """The heap (the spheres of the mask ``heap``) measured by ``cfg.measurement``."""
    from demcal.scenes.repose_measure import measure_heap

    ms = cfg.measurement
    return measure_heap(centres[heap], radii[heap], pixel_mm=ms.pixel_mm,
                        azimuths_deg=ms.azimuths_deg, per_flank=ms.per_flank,
                        disc_diameter=base_diameter, density=density)


def measure_and_draw(cfg, centres: np.ndarray, radii: np.ndarray, heap: np.ndarray, out, *,
                     base_diameter: float, label: str, mask_name: str, time_s: float,
                     density: float | None = None) -> tuple[HeapMeasurement, dict[str, str]]:
    """Measure the heap (the spheres of the mask ``heap``) by ``cfg.measurement``
    (:func:`measure_selected`), save ``final_state.npz`` (every sphere's centre and radius,
    m, the mask under ``mask_name``, the time) and draw ``heap_side.png``; the measurement
    and the files written."""
    m = measure_selected(cfg, centres, radii, heap, base_diameter=base_diameter, density=density)
    np.savez_compressed(out / "final_state.npz", position=centres, radius=radii,
                        **{mask_name: heap}, time=time_s)
    plot_heap_side(centres[heap], radii[heap], m, out / "heap_side.png",
                   disc_diameter=base_diameter, title=label)
    return m, {"final_state": "final_state.npz", "heap_side_png": "heap_side.png"}
