"""The bundled example photos: what they show and how they were made.

``make_example_photos(out_dir)`` writes each photo with its known answer beside it
(``<name>.json``). ``examples/photos/make_photos.py`` calls it; so does the demo
when the package runs outside its source tree and the photos are not at hand.
"""

from __future__ import annotations

import json
from pathlib import Path

from demcal.aor import synthetic as syn
from demcal.aor.fit import gaussian_aor
from demcal.aor.render import heap_profile

__all__ = ["EXAMPLES", "make_example_photos", "find_example_photos"]

DISC_MM = 150.0
MM_PER_PX = 0.17

#: name → (profile kind, parameters, scene options). Three replicates of one material
#: (as the study photographed; one with the funnel in view), a lopsided heap, a light
#: heap on a dark background (funnel in view), and a heap of 1 mm spheres rendered as a
#: simulation would leave it.
EXAMPLES = {
    "replicate_1.jpg": ("gaussian", {"height_mm": 45.0, "w_mm": 70.0}, {"tilt_deg": 1.0, "seed": 11}),
    "replicate_2.jpg": ("gaussian", {"height_mm": 44.0, "w_mm": 71.5}, {"tilt_deg": -2.5, "seed": 12,
                                                                        "funnel_mm": 70.0}),
    "replicate_3.jpg": ("gaussian", {"height_mm": 46.5, "w_mm": 70.5}, {"tilt_deg": 4.0, "seed": 13}),
    "lopsided.jpg": ("split_gaussian", {"height_mm": 44.0, "w_left_mm": 58.0, "w_right_mm": 80.0,
                                        "xc_mm": -6.0}, {"tilt_deg": -3.0, "seed": 14}),
    "light_on_dark.jpg": ("rounded_cone", {"height_mm": 50.0, "angle_deg": 36.0,
                                           "tip_radius_mm": 15.0},
                          {"tilt_deg": 2.0, "seed": 15, "light_heap": True, "funnel_mm": 75.0}),
    "particle_heap.jpg": ("spheres", {"height_mm": 40.0, "w_mm": 65.0, "radius_m": 1.0e-3,
                                      "strays": 8}, {"seed": 16}),
}


def _profile_fn(kind: str, p: dict):
    if kind == "gaussian":
        return syn.gaussian_profile(p["height_mm"], p["w_mm"])
    if kind == "split_gaussian":
        return syn.split_gaussian_profile(p["height_mm"], p["w_left_mm"], p["w_right_mm"],
                                          xc_mm=p.get("xc_mm", 0.0))
    if kind == "rounded_cone":
        return syn.rounded_cone_profile(p["height_mm"], p["angle_deg"], p["tip_radius_mm"])
    raise ValueError(kind)


def _answer_from_fit(g) -> dict:
    return {"angle_deg": g.angle_deg, "left_deg": g.left_deg, "right_deg": g.right_deg}


def make_example_photos(out_dir, names=None) -> list[Path]:
    """Render the example photos (and ``<name>.json`` answers) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (kind, params, opts) in EXAMPLES.items():
        if names is not None and name not in names:
            continue
        scene = syn.Scene(mm_per_px=MM_PER_PX, disc_diameter_mm=DISC_MM,
                          extra={"heap_height_mm": params["height_mm"]}, **opts)
        info = {"photo": name, "model": kind, "params": params,
                "base_diameter_mm": DISC_MM, "mm_per_px": MM_PER_PX,
                "tilt_deg": scene.tilt_deg if kind != "spheres" else 0.0}
        if kind == "spheres":
            fn = syn.gaussian_profile(params["height_mm"], params["w_mm"])
            c, r = syn.sphere_heap(fn, params["radius_m"], DISC_MM, strays=params["strays"],
                                   seed=scene.seed)
            img = syn.particle_heap_photo(c, r, scene)
            side = gaussian_aor(heap_profile(c, r, pixel_mm=MM_PER_PX, azimuths_deg=(0,)))
            side_pf = gaussian_aor(heap_profile(c, r, pixel_mm=MM_PER_PX, azimuths_deg=(0,)),
                                   per_flank=True)
            four = gaussian_aor(heap_profile(c, r, pixel_mm=MM_PER_PX))
            info["n_spheres"] = int(c.shape[0])
            info["answer"] = {"gaussian": _answer_from_fit(side),
                              "per_flank": _answer_from_fit(side_pf),
                              "heap_profile_4_azimuths": _answer_from_fit(four),
                              "surface_analytic_deg": syn.gaussian_angle_deg(params["height_mm"],
                                                                             params["w_mm"])}
            info["how"] = ("spheres on body-centred layers under the Gaussian surface; answer = "
                           "heap_profile (same side view, azimuth 0) measured by gaussian_aor")
            # The base width seen is the heap's footprint, not the disc: give mm/px for it.
            info["base_diameter_mm"] = None
        else:
            fn = _profile_fn(kind, params)
            img = syn.render_photo(fn, scene)
            info["answer"] = syn.known_answer(fn, DISC_MM, MM_PER_PX)
            if kind == "gaussian":
                info["answer"]["analytic_deg"] = syn.gaussian_angle_deg(params["height_mm"],
                                                                        params["w_mm"])
            info["how"] = ("rendered from the exact profile on a 150 mm disc; answer = the "
                           "inflection method on the exact profile (analytic for a Gaussian)")
        syn.save_photo(out / name, img, quality=88)
        (out / (Path(name).stem + ".json")).write_text(json.dumps(info, indent=2) + "\n")
        written.append(out / name)
    return written


def find_example_photos() -> Path | None:
    """``examples/photos`` of the source tree this package runs from, if it is there."""
    import demcal

    root = Path(demcal.__file__).resolve().parents[2]
    d = root / "examples" / "photos"
    if d.is_dir() and all((d / n).is_file() for n in EXAMPLES):
        return d
    return None
