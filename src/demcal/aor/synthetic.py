"""Synthetic heap photographs and sphere heaps with known answers (for tests, examples, demo).

A photo is rendered from a known profile ``y = f(x)`` (mm) of a heap standing on a
steel disc of diameter ``D``: the heap is cut off at the disc rim, shaded, given a
grain texture, set in front of a cluttered wall, rotated by a camera tilt,
noised, and (when saved as JPEG) compressed. Edges are antialiased by
supersampling, so the half-coverage threshold puts the edge where it is.

Because the heap profile is known, so is the answer: for Gaussian heaps
analytically, for other shapes from the Gaussian fit of the exact profile.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from demcal.aor.fit import Profile, gaussian_aor
from demcal.aor.render import silhouette_image

__all__ = ["Scene", "gaussian_profile", "split_gaussian_profile", "rounded_cone_profile",
           "render_photo", "sphere_heap", "gaussian_angle_deg", "particle_heap_photo",
           "known_answer", "save_photo", "Layer", "render_layers", "half_heap_layers",
           "heap_on_disc_layers", "funnel_stand_layers", "exact_answers"]


@dataclass
class Scene:
    """Camera and set: image size, scale, tilt, where the base centre is, tones."""

    width_px: int = 1200
    height_px: int = 800
    mm_per_px: float = 0.17
    tilt_deg: float = 0.0          # camera roll: base rises to the right when positive
    base_col: float | None = None  # image position of the base centre (default: centred)
    base_row: float | None = None  # (default: 62 % down)
    disc_diameter_mm: float = 150.0
    plate_mm: float = 3.0          # disc thickness
    light_heap: bool = False       # light heap on a dark background instead of dark on light
    dark_disc: bool = False        # disc as dark as the heap (it then joins the silhouette)
    funnel_mm: float | None = None  # draw the (heap-toned) funnel with its outlet this high
    noise: float = 0.015
    clutter: int = 12
    seed: int = 0
    supersample: int = 3           # antialiasing samples per pixel side
    extra: dict = field(default_factory=dict)

    @property
    def origin(self) -> tuple[float, float]:
        c0 = self.base_col if self.base_col is not None else (self.width_px - 1) / 2.0
        r0 = self.base_row if self.base_row is not None else 0.62 * self.height_px
        return c0, r0


def gaussian_profile(height_mm: float, w_mm: float, y0_mm: float = 0.0, xc_mm: float = 0.0
                     ) -> Callable[[np.ndarray], np.ndarray]:
    """``y = y0 + H exp(-2 (x - xc)^2 / w^2)``: the study's form with ``A = H w sqrt(pi/2)``."""
    return lambda x: y0_mm + height_mm * np.exp(-2.0 * (np.asarray(x) - xc_mm) ** 2 / w_mm**2)


def split_gaussian_profile(height_mm: float, w_left_mm: float, w_right_mm: float,
                           xc_mm: float = 0.0, y0_mm: float = 0.0):
    """Two half-Gaussians joined at the crest (flanks of different steepness)."""
    def f(x):
        x = np.asarray(x, dtype=float)
        w = np.where(x < xc_mm, w_left_mm, w_right_mm)
        return y0_mm + height_mm * np.exp(-2.0 * (x - xc_mm) ** 2 / w**2)
    return f


def rounded_cone_profile(height_mm: float, angle_deg: float, tip_radius_mm: float = 15.0):
    """A cone of slope ``angle_deg`` with a rounded crest (hyperbola), as real heaps look."""
    t = math.tan(math.radians(angle_deg))
    return lambda x: height_mm - t * (np.sqrt(np.asarray(x, float) ** 2 + tip_radius_mm**2)
                                      - tip_radius_mm)


def gaussian_angle_deg(height_mm: float, w_mm: float) -> float:
    """Analytic answer of the inflection method for ``gaussian_profile``: arctan(2 H e^-1/2 / w)."""
    return math.degrees(math.atan(2.0 * height_mm * math.exp(-0.5) / w_mm))


def _scene_xy(scene: Scene, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scene coordinates (mm; x along the base, y up) of image points (row, col)."""
    c0, r0 = scene.origin
    s = scene.mm_per_px
    right = (cols - c0) * s
    up = (r0 - rows) * s
    p = math.radians(scene.tilt_deg)
    return right * math.cos(p) + up * math.sin(p), -right * math.sin(p) + up * math.cos(p)


def _coverage(scene: Scene, inside: Callable[[np.ndarray, np.ndarray], np.ndarray]
              ) -> np.ndarray:
    """Fraction of each pixel inside a region given as a test on scene (x, y), by ss×ss samples."""
    H, W = scene.height_px, scene.width_px
    ss = max(1, int(scene.supersample))
    cov = np.zeros((H, W), dtype=np.float32)
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    cols = np.arange(W, dtype=float)
    for r0 in range(0, H, 128):
        rows = np.arange(r0, min(H, r0 + 128), dtype=float)
        acc = np.zeros((rows.size, W), dtype=np.float32)
        for dr in offs:
            for dc in offs:
                R, C = np.meshgrid(rows + dr, cols + dc, indexing="ij")
                x, y = _scene_xy(scene, R, C)
                acc += inside(x, y)
        cov[r0:r0 + rows.size] = acc / (ss * ss)
    return cov


def _smooth_noise(rng, shape, sigma: float) -> np.ndarray:
    n = ndimage.gaussian_filter(rng.standard_normal(shape).astype(np.float32), sigma)
    return n / (n.std() + 1e-12)


def _compose(scene: Scene, heap_cov: np.ndarray) -> np.ndarray:
    """The photo (uint8 RGB): wall with clutter, stand, disc, then the heap over them."""
    rng = np.random.default_rng(scene.seed)
    H, W = scene.height_px, scene.width_px
    R = scene.disc_diameter_mm / 2.0
    t = scene.plate_mm
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    light = scene.light_heap
    # Wall: gradient and a light fall-off from the upper left.
    grad = (1.0 - 0.12 * yy / H) * (1.0 - 0.10 * xx / W)
    wall = (np.array([0.15, 0.15, 0.17]) if light else np.array([0.86, 0.84, 0.80]))
    img = grad[..., None] * wall.astype(np.float32)[None, None, :]
    # Clutter: rectangles and ellipses on the wall, kept away from the heap and the stand.
    x_s, y_s = _scene_xy(scene, yy, xx)
    top = float(scene.extra.get("heap_height_mm", 80.0))
    keep_out = (np.abs(x_s) < R + 6.0) & (y_s > -t - 6.0) & (y_s < top + 8.0)
    for _ in range(scene.clutter):
        cw, ch = rng.uniform(0.03, 0.14) * W, rng.uniform(0.03, 0.2) * H
        cx, cy = rng.uniform(0, W), rng.uniform(0, H)
        if light:
            tone = rng.uniform(0.05, 0.35, 3)
        else:
            tone = rng.uniform(0.55, 0.95, 3) if rng.random() < 0.8 else rng.uniform(0.2, 0.4, 3)
        if rng.random() < 0.5:
            m = (np.abs(xx - cx) < cw / 2) & (np.abs(yy - cy) < ch / 2)
        else:
            m = ((xx - cx) / (cw / 2)) ** 2 + ((yy - cy) / (ch / 2)) ** 2 < 1.0
        m &= ~keep_out
        img[m] = tone * grad[m][:, None]
    # Stand (a post under the disc) and the steel disc seen edge-on.
    stand_cov = _coverage(scene, lambda x, y: (np.abs(x) < 9.0) & (y < -t))
    plate_cov = _coverage(scene, lambda x, y: (np.abs(x) < R + 1.5) & (y < 0) & (y >= -t))
    steel = np.array([0.30, 0.30, 0.33]) if light else np.array([0.70, 0.71, 0.74])
    if scene.dark_disc:
        steel = np.array([0.80, 0.80, 0.82]) if light else np.array([0.20, 0.20, 0.22])
    post = np.array([0.26, 0.26, 0.28]) if light else np.array([0.64, 0.64, 0.66])
    img = img * (1 - stand_cov[..., None]) + stand_cov[..., None] * post
    img = img * (1 - plate_cov[..., None]) + plate_cov[..., None] * steel
    if scene.funnel_mm is not None:
        # A funnel in the heap's tone above it: a separate region the measurement must ignore.
        h0 = scene.funnel_mm
        fun_cov = _coverage(scene, lambda x, y: (y >= h0) & (y <= h0 + 70.0)
                            & (np.abs(x) <= 6.0 + 0.7 * (y - h0)))
        tone = np.array([0.80, 0.76, 0.66]) if light else np.array([0.24, 0.24, 0.26])
        img = img * (1 - fun_cov[..., None]) + fun_cov[..., None] * tone
    # Heap: base colour, side lighting (brighter on the left flank) and grain texture.
    base = np.array([0.86, 0.78, 0.58]) if light else np.array([0.30, 0.22, 0.15])
    gx = ndimage.sobel(ndimage.gaussian_filter(heap_cov, 4.0), axis=1)
    shade = 1.0 + np.clip(-4.0 * gx, -0.15, 0.15)
    tex = 1.0 + 0.08 * _smooth_noise(rng, (H, W), 1.2) + 0.05 * _smooth_noise(rng, (H, W), 6.0)
    heap_rgb = base.astype(np.float32)[None, None, :] * (shade * tex)[..., None]
    img = img * (1 - heap_cov[..., None]) + heap_cov[..., None] * heap_rgb
    img += np.float32(scene.noise) * rng.standard_normal(img.shape, dtype=np.float32)
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def render_photo(profile_fn: Callable[[np.ndarray], np.ndarray], scene: Scene) -> np.ndarray:
    """Photo (uint8 RGB, rows × cols × 3) of a heap with profile ``y = profile_fn(x)`` (mm)
    standing on the scene's disc, cut at the disc rim."""
    R = scene.disc_diameter_mm / 2.0
    heap_cov = _coverage(scene, lambda x, y: (np.abs(x) <= R) & (y >= 0)
                         & (y <= profile_fn(np.clip(x, -R, R))))
    return _compose(scene, heap_cov)


def known_answer(profile_fn, base_diameter_mm: float, mm_per_px: float) -> dict:
    """The inflection method applied to the exact profile, sampled once per pixel."""
    R = base_diameter_mm / 2.0
    n = int(round(base_diameter_mm / mm_per_px))
    x = (np.arange(n) - (n - 1) / 2.0) * (base_diameter_mm / n)
    prof = Profile(x, np.clip(profile_fn(np.clip(x, -R, R)), 0.0, None))
    g = gaussian_aor(prof)
    pf = gaussian_aor(prof, per_flank=True)
    return {"gaussian": {"angle_deg": g.angle_deg, "left_deg": g.left_deg,
                         "right_deg": g.right_deg},
            "per_flank": {"angle_deg": pf.angle_deg, "left_deg": pf.left_deg,
                          "right_deg": pf.right_deg}}


def sphere_heap(profile_fn: Callable[[np.ndarray], np.ndarray], radius_m: float,
                base_diameter_mm: float, *, strays: int = 0, seed: int = 0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Touching spheres of one radius (m) filling an axisymmetric heap ``z = f(rho)`` (mm).

    Body-centred layers (each layer shifted by ``r`` in x and y, ``r√2`` above the
    last), so every sphere touches its neighbours; a sphere is kept when its top lies
    under the surface. ``strays`` lone spheres are scattered on the base beyond the
    heap and in the air above it (as a simulation leaves them). Returns
    ``(centers (N, 3), radii (N,))`` in m, base at z = 0.
    """
    r = radius_m * 1e3
    R = base_diameter_mm / 2.0
    zmax = float(profile_fn(np.array([0.0]))[0])
    pts = []
    for k in range(int(zmax / (r * math.sqrt(2))) + 1):
        z = r + k * r * math.sqrt(2)
        sh = r if k % 2 else 0.0
        g = np.arange(-R - 2 * r, R + 2 * r, 2 * r) + sh
        X, Y = np.meshgrid(g, g, indexing="ij")
        rho = np.hypot(X, Y)
        m = (rho <= R - r) & (z + r <= profile_fn(np.clip(rho, 0, R)))
        pts.append(np.c_[X[m], Y[m], np.full(m.sum(), z)])
    c = np.vstack(pts)
    if strays:
        rng = np.random.default_rng(seed)
        a = rng.uniform(0, 2 * math.pi, strays)
        d = rng.uniform(R + 10 * r, R + 40 * r, strays)
        zs = np.where(rng.random(strays) < 0.5, r, zmax + rng.uniform(10 * r, 30 * r, strays))
        c = np.vstack([c, np.c_[d * np.cos(a), d * np.sin(a), zs]])
    return c * 1e-3, np.full(c.shape[0], radius_m)


def particle_heap_photo(centers: np.ndarray, radii: np.ndarray, scene: Scene, *,
                        ss: int = 3, azimuth_deg: float = 0.0) -> np.ndarray:
    """Photo (uint8 RGB) of a heap of spheres seen from the side at ``azimuth_deg``.

    The silhouette is rendered ``ss`` times finer and block-averaged (antialiasing);
    the base centre lands on ``scene.origin``. ``scene.tilt_deg`` is ignored (the
    silhouette is drawn upright).
    """
    if ss % 2 == 0:
        raise ValueError("ss must be odd")
    fine, geo = silhouette_image(centers, radii, mm_per_px=scene.mm_per_px / ss,
                                 azimuth_deg=azimuth_deg, margin_px=2 * ss)
    col0, row0 = geo["col0"], geo["row0"]
    # Pad so that the base is an output-pixel boundary and x = 0 an output-pixel centre.
    pad_top = (-(row0 + 1)) % ss
    pad_left = ((ss - 1) // 2 - col0) % ss
    fine = np.pad(fine, ((pad_top, 0), (pad_left, 0)))
    row0 += pad_top
    col0 += pad_left
    fine = np.pad(fine, ((0, (-fine.shape[0]) % ss), (0, (-fine.shape[1]) % ss)))
    h, w = fine.shape[0] // ss, fine.shape[1] // ss
    cov = fine.reshape(h, ss, w, ss).mean(axis=(1, 3)).astype(np.float32)
    base_row_out = (row0 + 1) // ss - 0.5      # the base line, in output-pixel coordinates
    col_out = (col0 - (ss - 1) // 2) // ss     # output column of x = 0
    c0, r0 = scene.origin
    off_r = int(round(r0 - base_row_out))
    off_c = int(round(c0 - col_out))
    scene = Scene(**{**scene.__dict__, "tilt_deg": 0.0,
                     "base_col": col_out + off_c, "base_row": base_row_out + off_r})
    H, W = scene.height_px, scene.width_px
    heap_cov = np.zeros((H, W), dtype=np.float32)
    # Paste the part that falls inside the frame (far strays may not).
    r_a, c_a = max(0, off_r), max(0, off_c)
    r_b, c_b = min(H, off_r + h), min(W, off_c + w)
    if r_b <= r_a or c_b <= c_a:
        raise ValueError("the heap is outside the scene's frame")
    heap_cov[r_a:r_b, c_a:c_b] = cov[r_a - off_r:r_b - off_r, c_a - off_c:c_b - off_c]
    return _compose(scene, heap_cov)


def save_photo(path, img: np.ndarray, quality: int = 88) -> None:
    """Write PNG/TIFF losslessly, JPEG at ``quality``."""
    import imageio.v3 as iio

    p = str(path)
    if p.lower().endswith((".jpg", ".jpeg")):
        iio.imwrite(p, img, quality=quality)
    else:
        iio.imwrite(p, img)


# --- Layered scenes for the harder cases: half heaps, gradients, stands, several panels ---

@dataclass(frozen=True)
class Layer:
    """A region of a layered scene: ``inside(x, y)`` (scene mm) drawn in ``rgb`` (0-1).

    ``heap`` layers get side lighting and grain texture, and ``outline_px`` darkens
    (by ``outline_factor``) a band of that width inside their silhouette, as a
    rendered heap's particle edges do. With ``tint`` the layer is what is behind it
    times ``tint`` (a glass or polished plate reflecting the wall) instead of ``rgb``.
    """

    inside: Callable[[np.ndarray, np.ndarray], np.ndarray]
    rgb: tuple[float, float, float]
    heap: bool = False
    outline_px: float = 0.0
    outline_factor: float = 0.6
    tint: float | None = None


def render_layers(scene: Scene, layers: list[Layer], background_rgb=(0.86, 0.84, 0.80),
                  gradient=(0.0, 0.0)) -> np.ndarray:
    """Photo (uint8 RGB) of ``layers`` drawn in order over a background.

    The background is ``background_rgb + gx (col/W - 1/2) + gy (row/H - 1/2)`` (an
    additive brightness gradient, ``gradient = (gx, gy)``) with ``scene.clutter``
    rectangles kept off the middle third. Coverage is supersampled (antialiased);
    noise is ``scene.noise``.
    """
    rng = np.random.default_rng(scene.seed)
    H, W = scene.height_px, scene.width_px
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    grad = gradient[0] * (xx / W - 0.5) + gradient[1] * (yy / H - 0.5)
    img = np.asarray(background_rgb, np.float32)[None, None, :] + grad[..., None]
    for _ in range(scene.clutter):
        cw, ch = rng.uniform(0.03, 0.1) * W, rng.uniform(0.03, 0.12) * H
        cx = rng.choice([rng.uniform(0, W / 3), rng.uniform(2 * W / 3, W)])
        cy = rng.uniform(0, 0.35 * H)
        m = (np.abs(xx - cx) < cw / 2) & (np.abs(yy - cy) < ch / 2)
        img[m] = img[m] * rng.uniform(0.85, 1.1, 3).astype(np.float32)
    for layer in layers:
        cov = _coverage(scene, layer.inside)
        rgb = np.asarray(layer.rgb, np.float32)[None, None, :]
        if layer.tint is not None:
            rgb = img * np.float32(layer.tint)
        if layer.heap:
            gx = ndimage.sobel(ndimage.gaussian_filter(cov, 4.0), axis=1)
            shade = 1.0 + np.clip(-4.0 * gx, -0.15, 0.15)
            tex = (1.0 + 0.08 * _smooth_noise(rng, (H, W), 1.2)
                   + 0.05 * _smooth_noise(rng, (H, W), 6.0))
            f = shade * tex
            if layer.outline_px > 0:
                depth = ndimage.distance_transform_edt(cov > 0.5)
                f = f * np.where(depth <= layer.outline_px, layer.outline_factor, 1.0)
            rgb = rgb * f[..., None]
        img = img * (1 - cov[..., None]) + cov[..., None] * rgb
    img += np.float32(scene.noise) * rng.standard_normal(img.shape, dtype=np.float32)
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def half_heap_layers(profile_fn, *, wall_side: str, run_mm: float, heap_rgb,
                     wall_rgb, floor_rgb, wall_mm: float = 6.0, floor_mm: float = 3.0,
                     wall_top_mm: float = 1e4) -> list[Layer]:
    """Layers of a half heap against a wall (a lifting-box or column-collapse deposit).

    The crest is at the wall face, x = 0; the heap ``0 ≤ y ≤ profile_fn(x)`` extends
    ``run_mm`` away from the wall (to the left of a wall on the right, ``wall_side =
    "right"``, or to the right of one on the left) over a floor plate ``floor_mm`` thick.
    """
    sgn = -1.0 if wall_side == "right" else 1.0     # the heap side of the wall

    def heap(x, y):
        d = sgn * x
        return (d >= 0) & (d <= run_mm) & (y >= 0) & (y <= profile_fn(np.clip(d, 0, run_mm)))

    def wall(x, y):
        d = sgn * x
        return (d < 0) & (d >= -wall_mm) & (y >= -floor_mm) & (y <= wall_top_mm)

    def floor(x, y):
        d = sgn * x
        return (d >= -wall_mm) & (d <= run_mm + 40.0) & (y < 0) & (y >= -floor_mm)

    return [Layer(floor, floor_rgb), Layer(wall, wall_rgb), Layer(heap, heap_rgb, heap=True)]


def heap_on_disc_layers(profile_fn, *, disc_mm: float, heap_rgb, disc_rgb, post_rgb,
                        plate_mm: float = 3.0, outline_px: float = 0.0,
                        disc_tint: float | None = None, post_mm: float = 18.0) -> list[Layer]:
    """Layers of a heap ``0 ≤ y ≤ profile_fn(x)`` on a disc (cut at its rim) on a post."""
    R = disc_mm / 2.0
    return [
        Layer(lambda x, y: (np.abs(x) < post_mm / 2) & (y < -plate_mm), post_rgb),
        Layer(lambda x, y: (np.abs(x) < R + 1.5) & (y < 0) & (y >= -plate_mm), disc_rgb,
              tint=disc_tint),
        Layer(lambda x, y: (np.abs(x) <= R) & (y >= 0) & (y <= profile_fn(np.clip(x, -R, R))),
              heap_rgb, heap=True, outline_px=outline_px),
    ]


def funnel_stand_layers(*, disc_mm: float, funnel_outlet_mm: float, rgb, plate_mm: float = 3.0
                        ) -> list[Layer]:
    """A retort stand beside the disc holding a funnel over the heap, all in one tone.

    A foot bar from the disc's post to a rod beside the disc, the rod up out of the
    frame, an arm over the heap and a funnel with its outlet ``funnel_outlet_mm``
    above the base: one object joined to the post (and, if the disc is as dark, to
    the heap).
    """
    R = disc_mm / 2.0
    rod = (R + 17.0, R + 31.0)
    h0 = funnel_outlet_mm
    arm = (h0 + 30.0, h0 + 36.0)

    def stand(x, y):
        foot = (x >= 0) & (x <= rod[1]) & (y <= -plate_mm - 37.0) & (y >= -plate_mm - 45.0)
        r = (x >= rod[0]) & (x <= rod[1]) & (y >= -plate_mm - 45.0)
        a = (x >= 0) & (x <= rod[1]) & (y >= arm[0]) & (y <= arm[1])
        f = (y >= h0) & (y <= arm[0]) & (np.abs(x) <= 6.0 + 0.7 * (y - h0))
        return foot | r | a | f

    return [Layer(stand, rgb)]


def exact_answers(profile_fn, x_lo_mm: float, x_hi_mm: float, mm_per_px: float,
                  flank: str = "both") -> dict:
    """Each estimator on the exact profile over ``[x_lo, x_hi]`` sampled once per pixel.

    Only points higher than half a pixel are kept: a column shows in a photo's mask
    when its bottom pixel is more than half covered, so that is the footprint a
    photo's measurement sees. ``flank`` "both" gives the Gaussian, per-flank,
    line-fit (20-80 %) and height/diameter angles; "left"/"right" the half-Gaussian
    (crest pinned), line-fit and height/run angles of that flank.
    """
    from demcal.aor.fit import (half_gaussian_aor, height_diameter_aor, height_run_aor,
                                line_fit_aor, line_fit_flank)

    n = int(round((x_hi_mm - x_lo_mm) / mm_per_px))
    x = x_lo_mm + (np.arange(n) + 0.5) * ((x_hi_mm - x_lo_mm) / n)
    y = np.asarray(profile_fn(x), dtype=float)
    keep = y > 0.5 * mm_per_px
    prof = Profile(x[keep], y[keep])
    if flank == "both":
        g = gaussian_aor(prof)
        pf = gaussian_aor(prof, per_flank=True)
        line = line_fit_aor(prof)
        return {"gaussian": {"angle_deg": g.angle_deg, "left_deg": g.left_deg,
                             "right_deg": g.right_deg},
                "per_flank": {"angle_deg": pf.angle_deg, "left_deg": pf.left_deg,
                              "right_deg": pf.right_deg},
                "line": {"left_deg": line.left_deg, "right_deg": line.right_deg},
                "height_diameter_deg": height_diameter_aor(prof)}
    g = half_gaussian_aor(prof, flank)
    return {"gaussian": {"angle_deg": g.angle_deg, f"{flank}_deg": g.angle_deg},
            "line": {f"{flank}_deg": line_fit_flank(prof, flank)[0]},
            "height_run_deg": height_run_aor(prof, flank)}
