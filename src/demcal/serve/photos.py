"""``POST /api/aor``: uploaded photos → the JSON of ``demcal aor image --json``, same code.

The form carries the photos (field ``photos``, one or several files) and the CLI's options
under the CLI's names without the dashes (``mm-per-px``, ``base-diameter-mm``, ``roi``,
``flank``, ``per-flank``, ``threshold``, ``heap``, ``tilt-deg``, ``no-tilt-correction``,
``base-row``, ``segmentation``, ``background``; ``_`` may stand for ``-``). ``roi`` given
once applies to every photo, as on the command line; given once per photo (in upload
order) each photo has its own. The photos are measured by
:func:`demcal.aor.photos.measure_batch` (one ROI) or :func:`demcal.aor.photos.measure_one`
and :func:`demcal.aor.measure.summarize` (a ROI per photo): the records, the mean and the
sd are the CLI's. ``plot=1`` adds ``plot_png``, the CLI's ``--plot`` figure as a data URL.

Limits (each refusal a 4xx with one line): the request body (:data:`MAX_UPLOAD_BYTES`),
the number of photos (:data:`MAX_PHOTOS`), and the pixel count of each photo
(:data:`demcal.aor.image.MAX_PIXELS`, the CLI's limit, read from the file's header before
anything is decoded).
"""

from __future__ import annotations

import base64
import re
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demcal.errors import InputError
from demcal.numlist import parse_numbers

__all__ = ["MAX_UPLOAD_BYTES", "MAX_PHOTOS", "OPTION_NAMES", "UploadError", "options_from_form",
           "check_header", "measure_uploads", "safe_name"]

#: Largest request body accepted by ``POST /api/aor`` (bytes).
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
#: Most photos in one request.
MAX_PHOTOS = 20
#: The CLI options the form may carry (``demcal aor image --NAME``); ``force`` where the
#: installed :class:`demcal.aor.photos.PhotoOptions` has it.
OPTION_NAMES = ("base-diameter-mm", "mm-per-px", "per-flank", "threshold", "heap", "tilt-deg",
                "no-tilt-correction", "base-row", "roi", "flank", "segmentation", "background",
                "force")
_FLAGS = ("per-flank", "no-tilt-correction", "force")


def supports_force() -> bool:
    """True if :class:`demcal.aor.photos.PhotoOptions` takes ``force`` (``--force``)."""
    import dataclasses

    from demcal.aor.photos import PhotoOptions

    return any(f.name == "force" for f in dataclasses.fields(PhotoOptions))


def option_names() -> tuple[str, ...]:
    """The options this installation's ``demcal aor image`` takes (see :data:`OPTION_NAMES`)."""
    return OPTION_NAMES if supports_force() else tuple(n for n in OPTION_NAMES if n != "force")

_measure_lock = threading.Lock()     # one measurement at a time: the machine is shared


@dataclass
class UploadError(Exception):
    """A refused request: the HTTP ``status`` (4xx) and a one-line ``message``."""

    status: int
    message: str

    def __str__(self) -> str:
        return self.message


def safe_name(name: str | None, index: int) -> str:
    """The upload's file name reduced to a safe base name (letters, digits, ``._-``)."""
    base = Path((name or "").replace("\\", "/")).name
    base = re.sub(r"[^A-Za-z0-9._-]+", "_", base).lstrip(".")[:100]
    return base or f"photo_{index + 1}"


def _numbers(text: str, n: int, name: str, kind: type) -> tuple:
    """Parse "a,b,..." (``n`` numbers) like the CLI's option parser."""
    return parse_numbers(text, n, f"--{name}", kind)


def _float(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--{name} must be a number, got {text!r}") from None


def _flag(text: str, name: str) -> bool:
    t = text.strip().lower()
    if t in ("", "1", "true", "on", "yes"):
        return True
    if t in ("0", "false", "off", "no"):
        return False
    raise InputError(f"--{name} is a flag: give 1/true or 0/false, got {text!r}")


def options_from_form(fields: dict[str, list[str]], n_photos: int) -> list:
    """The :class:`demcal.aor.photos.PhotoOptions` of each photo from the form's text fields.

    ``fields`` maps a field name to its values (a field may repeat). Unknown fields, a
    repeated option (but ``roi``, once per photo) and bad values are :class:`InputError`
    with the CLI's message.
    """
    from demcal.aor.photos import PhotoOptions

    names = option_names()
    known = {n.replace("-", "_"): n for n in names}
    opts: dict[str, Any] = {}
    rois: list[str] = []
    for raw, values in fields.items():
        key = raw.replace("-", "_")
        if key == "plot":
            continue
        if key not in known:
            raise InputError(f"unknown option {raw!r}; the options are "
                             f"{', '.join(names)} (as for demcal aor image) and plot")
        name = known[key]
        values = [v for v in values if v.strip() != ""] if name not in _FLAGS else values
        if not values:
            continue
        if name == "roi":
            rois = values
            continue
        if len(values) > 1:
            raise InputError(f"--{name} given {len(values)} times; give it once")
        v = values[0].strip()
        if name in _FLAGS:
            opts[name] = _flag(v, name)
        elif name in ("heap", "flank", "segmentation"):
            opts[name] = v
        elif name == "background":
            opts[name] = _numbers(v, 2, name, float)
        else:
            opts[name] = _float(v, name)
    if rois and len(rois) not in (1, n_photos):
        raise InputError(f"--roi given {len(rois)} times for {n_photos} photos: give it once "
                         "(every photo) or once per photo")
    base = dict(base_diameter_mm=opts.get("base-diameter-mm"), mm_per_px=opts.get("mm-per-px"),
                per_flank=opts.get("per-flank", False), threshold=opts.get("threshold"),
                heap=opts.get("heap", "auto"), tilt_deg=opts.get("tilt-deg"),
                correct_tilt=not opts.get("no-tilt-correction", False),
                base_row=opts.get("base-row"), flank=opts.get("flank", "both"),
                segmentation=opts.get("segmentation", "auto"),
                background_xy=opts.get("background"))
    if "force" in names:
        base["force"] = opts.get("force", False)
    roi_each = [_numbers(r, 4, "roi", int) for r in rois] or [None]
    if len(roi_each) == 1:
        roi_each = roi_each * n_photos
    return [PhotoOptions(**base, roi=r) for r in roi_each]


def check_header(path: Path, shown: str) -> None:
    """Refuse (413) a photo whose header says more pixels than the CLI reads, before decoding."""
    import sys

    from PIL import Image

    from demcal.aor.image import read_image

    limit = sys.modules[read_image.__module__].MAX_PIXELS    # the limit read_image applies
    try:
        with Image.open(path) as im:
            w, h = im.size
    except Image.DecompressionBombError:
        raise UploadError(413, f"{shown}: image too large (at most {limit / 1e6:.0f} "
                               "megapixels are read)") from None
    except Exception:
        return          # not something Pillow knows: read_image gives the error
    if w * h > limit:
        raise UploadError(413, f"{shown}: image too large ({w}×{h} px; at most "
                               f"{limit / 1e6:.0f} megapixels are read)")


def measure_uploads(files: list[tuple[str, bytes]], fields: dict[str, list[str]],
                    *, plot: bool = False) -> tuple[int, dict]:
    """Measure uploaded photos ``[(name, content)]``: (HTTP status, the CLI's JSON).

    200 when at least one photo was measured (failed ones carry their ``error``, as in the
    CLI's JSON with exit 1); 422 with ``error`` when none could be (the CLI's exit 2).
    Raises :class:`UploadError` for a refused request, :class:`InputError` for bad options.
    """
    from demcal.aor.measure import summarize
    from demcal.aor.photos import measure_batch, measure_one

    if not files:
        raise UploadError(400, "no photo uploaded: send one or more files in the field 'photos'")
    if len(files) > MAX_PHOTOS:
        raise UploadError(413, f"{len(files)} photos in one request; at most {MAX_PHOTOS}")
    options = options_from_form(fields, len(files))
    names = []
    for i, (name, _) in enumerate(files):
        n = safe_name(name, i)
        while n in names:
            n = f"{i + 1}_{n}"
        names.append(n)
    with tempfile.TemporaryDirectory(prefix="demcal-serve-") as tmp, _measure_lock:
        paths = []
        for n, (_, content) in zip(names, files):
            p = Path(tmp) / n
            p.write_bytes(content)
            check_header(p, n)
            paths.append(p)
        if all(o == options[0] for o in options):
            result, results = measure_batch(paths, options[0])
        else:
            results = [measure_one(p, o) for p, o in zip(paths, options)]
            angles = [r.record["angle_deg"] for r in results if r.ok]
            mean, sd = summarize(angles) if angles else (None, None)
            result = {"photos": [r.record for r in results], "mean_deg": mean, "sd_deg": sd,
                      "n": len(angles), "n_failed": len(results) - len(angles)}
        prefix = str(Path(tmp)) + "/"
        for rec, res in zip(result["photos"], results):
            rec["path"] = Path(res.path).name
            if isinstance(rec.get("error"), str):
                rec["error"] = rec["error"].replace(prefix, "")
        if plot:
            from demcal.aor.plot import plot_photo_results

            out = Path(tmp) / "_fit.png"
            plot_photo_results(results, out, titles=names)
            result["plot_png"] = "data:image/png;base64," + base64.b64encode(
                out.read_bytes()).decode("ascii")
    if result["n"] == 0:
        errors = [r["error"] for r in result["photos"] if r.get("error")]
        result["error"] = errors[0] if len(errors) == 1 else "no photo could be measured: " + \
            "; ".join(errors)
        return 422, result
    return 200, result
