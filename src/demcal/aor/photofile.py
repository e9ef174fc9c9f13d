"""Photo files → pixel arrays: reading (PNG/JPEG/TIFF, 8 or 16 bit, grey or colour; EXIF
orientation; CMYK and palettes converted; the header's size checked before decoding) and
the grey level (Rec. 601 luma).
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

import numpy as np

from demcal.errors import InputError

__all__ = ["MAX_PIXELS", "read_image", "check_regular_file", "full_scale", "to_gray",
           "to_gray_u8"]

#: Largest photo accepted (pixels); checked from the file's header before decoding.
MAX_PIXELS = 150_000_000


def _header_size(p: Path) -> tuple[int, int] | None:
    """(width, height) from the file's header without decoding it, or None if unknown."""
    from PIL import Image

    try:
        with Image.open(p) as im:
            return im.size
    except Image.DecompressionBombError:
        return (MAX_PIXELS + 1, 1)
    except Exception:
        pass
    try:
        import imageio.v3 as iio

        with warnings.catch_warnings():       # plugin probing warns on non-images
            warnings.simplefilter("ignore")
            props = iio.improps(p)
        if len(props.shape) >= 2:
            return int(props.shape[1]), int(props.shape[0])
    except Exception:
        pass
    return None


def _pil_array(p: Path) -> np.ndarray:
    """Decode with Pillow: EXIF orientation applied; CMYK (and palette) converted to RGB."""
    from PIL import Image, ImageOps

    with Image.open(p) as im:
        im.load()
        ImageOps.exif_transpose(im, in_place=True)    # no copy when there is nothing to turn
        if im.mode == "CMYK":
            # Pillow undoes the inversion of Adobe CMYK JPEGs; its conversion gives RGB
            # with the right polarity (a raw 4-channel array would read as inverted RGBA).
            im = im.convert("RGB")
        elif im.mode in ("P", "PA"):
            im = im.convert("RGBA")
        elif im.mode == "1":
            im = im.convert("L")
        elif im.mode in ("YCbCr", "LAB", "HSV"):
            im = im.convert("RGB")
        return np.asarray(im)


def check_regular_file(path, what: str = "a file") -> Path:
    """``path`` as a Path if it names a regular file; else a one-line :class:`InputError`.

    A directory, a missing file and a FIFO, device or socket (reading one would block or
    never end) are refused from ``stat``, without opening them.
    """
    p = Path(path)
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    if stat.S_ISDIR(mode):
        raise InputError(f"{p}: is a directory, not {what}")
    if not stat.S_ISREG(mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket"
                if stat.S_ISSOCK(mode) else "a device" if stat.S_ISCHR(mode) or
                stat.S_ISBLK(mode) else "not a regular file")
        raise InputError(f"{p}: is {kind}, not {what}: give a regular file")
    return p


def read_image(path) -> np.ndarray:
    """Read a PNG/JPEG/TIFF (or any format imageio reads) as an array; one-line errors.

    A directory, a FIFO, device or socket, an unreadable file, a non-image, a fully
    transparent image and an image larger than :data:`MAX_PIXELS` (read from its header,
    before decoding: no decompression bombs) are :class:`InputError`. CMYK JPEGs are
    converted to RGB; an alpha channel is composited over white.
    """
    import imageio.v3 as iio

    p = check_regular_file(path, "an image")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    size = _header_size(p)
    if size is not None and size[0] * size[1] > MAX_PIXELS:
        dims = f"{size[0]}×{size[1]} px" if size[1] > 1 else "its header says"
        raise InputError(f"{p}: image too large ({dims}; at most {MAX_PIXELS / 1e6:.0f} "
                         "megapixels are read)")
    try:
        with warnings.catch_warnings():       # imageio's plugin probing warns on non-images
            warnings.simplefilter("ignore")
            try:
                img = _pil_array(p)
                if img.dtype == object or img.ndim < 2:
                    raise ValueError("unsupported mode")
            except Exception:
                img = iio.imread(p)           # e.g. 16-bit colour TIFF via tifffile
    except Exception:  # imageio raises many types for undecodable data
        raise InputError(f"{p}: not an image or unreadable (cannot decode it as PNG, JPEG, "
                         "TIFF or another image format)") from None
    img = np.asarray(img)
    if img.ndim == 4:             # multi-page TIFF / animation: first frame
        img = img[0]
    if img.ndim == 3 and img.shape[0] in (3, 4) and img.shape[-1] not in (3, 4):
        img = np.moveaxis(img, 0, -1)
    if img.ndim not in (2, 3) or min(img.shape[:2]) < 8:
        raise InputError(f"{p}: not a usable image (shape {img.shape})")
    if img.ndim == 3 and img.shape[2] in (2, 4):
        img = _flatten_alpha(img, p)
    return img


def _flatten_alpha(img: np.ndarray, p: Path) -> np.ndarray:
    """An image with alpha, composited over white (what a viewer shows); a fully
    transparent one is an :class:`InputError` (it shows nothing to measure)."""
    alpha = img[..., -1]
    if not np.any(alpha):
        raise InputError(f"{p}: the image is fully transparent: nothing to measure")
    scale = full_scale(img)
    if np.all(alpha >= scale):
        return np.ascontiguousarray(img[..., :-1])           # opaque: alpha dropped
    a = alpha.astype(np.float32)[..., None] / np.float32(scale)
    out = img[..., :-1].astype(np.float32) * a + np.float32(scale) * (1.0 - a)
    return (out + 0.5).astype(img.dtype) if np.issubdtype(img.dtype, np.integer) else out


def full_scale(img: np.ndarray) -> float:
    if img.dtype == np.uint8:
        return 255.0
    if img.dtype == np.uint16:
        return 65535.0
    if np.issubdtype(img.dtype, np.integer):
        return float(np.iinfo(img.dtype).max)
    if img.dtype == bool:
        return 1.0
    m = float(np.nanmax(img)) if img.size else 1.0
    return 1.0 if m <= 1.0 else m


def to_gray(img: np.ndarray) -> np.ndarray:
    """Grey level in [0, 1] (float32): Rec. 601 luma for colour, alpha dropped."""
    scale = full_scale(img)
    if img.ndim == 3:
        if img.shape[2] >= 3:
            g = (0.299 * img[..., 0].astype(np.float32) + 0.587 * img[..., 1]
                 + 0.114 * img[..., 2])
        else:
            g = img[..., 0].astype(np.float32)
    else:
        g = img.astype(np.float32)
    g *= np.float32(1.0 / scale)
    if not np.all(np.isfinite(g[:: max(1, g.shape[0] // 64), :: max(1, g.shape[1] // 64)])):
        g = np.nan_to_num(g)
    return g


def to_gray_u8(img: np.ndarray) -> np.ndarray:
    """8-bit luma of an 8-bit image, in integer arithmetic (about 4x faster than float)."""
    if img.ndim == 2:
        return img
    if img.shape[2] < 3:
        return np.ascontiguousarray(img[..., 0])
    # Rec. 601 weights in 1/256: 77, 150, 29 (sum 256), rounded.
    g = img[..., 0].astype(np.uint16) * np.uint16(77)
    g += img[..., 1].astype(np.uint16) * np.uint16(150)
    g += img[..., 2].astype(np.uint16) * np.uint16(29)
    g += np.uint16(128)
    return (g >> np.uint16(8)).astype(np.uint8)
