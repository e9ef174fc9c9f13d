"""``demcal demo``: measure the bundled example photos and compare with their known answers.

The photos live in ``examples/photos/`` of the source tree (found relative to the
installed package, so any working directory will do). When the package runs
without its source tree, the demo renders the same photos into a temporary folder.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import typer


def _run_demo(as_json: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    from demcal.aor.examples import EXAMPLES, find_example_photos, make_example_photos
    from demcal.aor.measure import measure_photo, summarize

    console = Console()
    tmp = None
    folder = find_example_photos()
    if folder is None:
        tmp = tempfile.TemporaryDirectory(prefix="demcal-demo-")
        folder = Path(tmp.name)
        console.print(f"example photos not found next to the package: rendering them in {folder}")
        make_example_photos(folder)
    rows = []
    for name in EXAMPLES:
        info = json.loads((folder / (Path(name).stem + ".json")).read_text())
        scale = ({"base_diameter_mm": info["base_diameter_mm"]} if info["base_diameter_mm"]
                 else {"mm_per_px": info["mm_per_px"]})
        rec, _, _ = measure_photo(folder / name, **scale)
        rec_pf, _, _ = measure_photo(folder / name, per_flank=True, **scale)
        ans = info["answer"]
        rows.append({"photo": name, "known_deg": ans["gaussian"]["angle_deg"],
                     "measured_deg": rec["angle_deg"],
                     "known_left_deg": ans["per_flank"]["left_deg"],
                     "left_deg": rec_pf["left_deg"],
                     "known_right_deg": ans["per_flank"]["right_deg"],
                     "right_deg": rec_pf["right_deg"],
                     "known_tilt_deg": info["tilt_deg"], "tilt_deg": rec["tilt_deg"],
                     "r_squared": rec["r_squared"]})
    reps = [r["measured_deg"] for r in rows if r["photo"].startswith("replicate_")]
    mean, sd = summarize(reps)
    if as_json:
        from demcal.jsonio import dumps

        typer.echo(dumps({"photos": rows, "replicates": {"mean_deg": mean, "sd_deg": sd,
                                                         "n": len(reps)},
                          "folder": str(folder)}))
    else:
        from rich import box

        t = Table(title="demcal demo: angle of repose of the example photos (°)",
                  caption="Gaussian inflection method; left, right, tilt: known/measured "
                          "(flanks from per-flank fits)",
                  box=box.SIMPLE_HEAD, padding=(0, 1), pad_edge=False)
        for col in ("photo", "known", "meas.", "error", "left", "right", "tilt"):
            t.add_column(col, justify="left" if col == "photo" else "right", no_wrap=True)
        for r in rows:
            t.add_row(Path(r["photo"]).stem, f"{r['known_deg']:.2f}", f"{r['measured_deg']:.2f}",
                      f"{r['measured_deg'] - r['known_deg']:+.2f}",
                      f"{r['known_left_deg']:.2f}/{r['left_deg']:.2f}",
                      f"{r['known_right_deg']:.2f}/{r['right_deg']:.2f}",
                      f"{r['known_tilt_deg']:+.1f}/{r['tilt_deg']:+.1f}")
        console.print(t)
        console.print(f"replicates: mean {mean:.2f}°, sd {sd:.2f}° (n = {len(reps)})")
        console.print(f"photos: {folder}")
        console.print("your own: demcal aor image PHOTO... --base-diameter-mm D --plot fit.png")
    if tmp is not None:
        tmp.cleanup()


def register(app: typer.Typer) -> None:
    """Add ``demcal demo`` to the root app."""

    @app.command("demo")
    def demo(as_json: bool = typer.Option(False, "--json", help="Print the table as JSON.")
             ) -> None:
        """Run the demonstration: measure the bundled example photos against their known answers."""
        _run_demo(as_json)
