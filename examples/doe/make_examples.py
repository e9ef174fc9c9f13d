"""Write the example result tables of examples/doe/ (synthetic, reproducible).

The study's result tables did not survive, so these AoR values are *synthetic*: its fitted
quadratic (Luo et al. 2018, eq. 8, actual units)

    θ = 10.39 + 3.66A + 115.01B + 30.447C − 6.34A² − 56.31B² − 3.477C²
        + 2.17AB + 1.632AC − 22.25BC

(A = particle-particle static friction, B = rolling friction, C = surface energy, J/m²)
plus small effects of the other factors and Gaussian noise standing in for the packing
seed. examples/moisture.csv is synthetic too: AoR = 31.1·exp(0.528·Cm) + noise (wet
basis, fraction), a trend like the study's Fig. 6 (its eq. 10 did not survive).
Run:  python examples/doe/make_examples.py
"""

from pathlib import Path

import numpy as np
import pandas as pd

from demcal.doe import box_behnken, load_factors, plackett_burman

HERE = Path(__file__).parent


def paper_model(a, b, c):
    return (10.39 + 3.66 * a + 115.01 * b + 30.447 * c - 6.34 * a**2 - 56.31 * b**2 - 3.477 * c**2
            + 2.17 * a * b + 1.632 * a * c - 22.25 * b * c)


def main() -> None:
    factors, spec = load_factors(HERE / "factors.toml")
    rng = np.random.default_rng(spec.seed)
    pb = plackett_burman(factors, spec.pb_runs, seed=spec.seed)
    small = {"poisson": 0.1, "shear_modulus": -0.05, "density": 0.15, "pp_restitution": -0.1,
             "ps_restitution": 0.05, "ps_static_friction": 0.15, "ps_rolling_friction": 0.1}
    by = {f.name: f for f in factors}
    aor = paper_model(pb.pp_static_friction, pb.pp_rolling_friction, pb.surface_energy)
    for name, half_effect in small.items():
        aor = aor + half_effect * by[name].to_coded(pb[name])
    pb["aor_deg"] = np.round(aor + rng.normal(0.0, 0.5, len(pb)), 2)
    pb.to_csv(HERE / "pb_results.csv", index=False, float_format="%.10g")

    sub = [by[n] for n in spec.factors]
    bbd = box_behnken(sub, spec.center_points, seed=spec.seed)
    aor = paper_model(bbd.pp_static_friction, bbd.pp_rolling_friction, bbd.surface_energy)
    bbd["aor_deg"] = np.round(aor + rng.normal(0.0, 0.3, len(bbd)), 2)
    bbd.to_csv(HERE / "bbd_results.csv", index=False, float_format="%.10g")

    cm = np.repeat(np.round(np.linspace(0.15, 0.60, 8), 3), 3)
    moist = pd.DataFrame({"moisture": cm,
                          "aor_deg": np.round(31.1 * np.exp(0.528 * cm) + rng.normal(0.0, 0.4, cm.size), 2)})
    moist.to_csv(HERE.parent / "moisture.csv", index=False)


if __name__ == "__main__":
    main()
