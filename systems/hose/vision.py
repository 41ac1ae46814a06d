"""OpenCV image work of the hose microscope (thesis Sec. 1.3.4, Eq. 1.11-1.16) and the optics.

Images are ``(H, W, 3)`` uint8 RGB arrays (row j, column i), the layout of Drake's
``ImageRgba8U`` without its alpha channel.

* :func:`rgb_threshold_mask` - Eq. 1.11: component-wise ``I_min <= I(p) <= I_max`` -> 1
  (``cv2.inRange``); the default bounds keep the blue hose and reject the white backlight and the
  blue/white mixed pixels of a blurred rim.
* :func:`mask_centroid` - Eq. 1.12-1.13: image centre ``(W/2, H/2)`` and the centroid
  ``(M10/M00, M01/M00)`` from ``cv2.moments`` of the binary mask.
* :func:`centring_correction` - Eq. 1.14-1.15: ``Delta = (i_b - i_c, j_b - j_c)`` [px] and the
  hose displacement ``dp_C = -k_p Delta`` [m] in the camera frame C (X_C right = +i, Y_C down =
  +j, Z_C along the optical axis): a hose seen right of the centre must move left. The thesis's
  ``Delta r = k_p Delta`` leaves the sign in k_p and the robot frame; here k_p > 0 [m/px].
* :func:`focus_measure` - Eq. 1.16: ``F = Var(L)``, L the 3x3 ``cv2.Laplacian`` (ksize 1:
  [[0,1,0],[1,-4,1],[0,1,0]]) of the grey image on the 0-255 scale (``CV_64F``).
* :func:`inspect_section` - the burr check (Fig. 1.23b's failure): the material region with its
  lumens filled is compared with its largest inscribed circle (``cv2.distanceTransform``); a clean
  cut is a disk (area excess < 4 % from pixelisation, centroid on the circle centre), burrs
  protrude (excess > 7 %)
  and pull the centroid that Algorithm 1 centres away from the section's centre.
* :func:`circle_of_confusion` / :func:`defocus_blur` - the thin-lens depth of field used by the
  simulated microscope (below).

Thin lens (focal length f, aperture diameter A = f / N, focused at distance s_f): a point at
distance s images to a blur disk on the sensor of diameter ``c = A f |s - s_f| / (s (s_f - f))``
[m]; in pixels ``c / pitch``. The blur applied is a Gaussian of standard deviation
``sigma = sqrt(sigma_0^2 + (c_px / 4)^2)`` [px] (stated simplification: the uniform blur disk
replaced by the Gaussian of the same second moment, sigma = c / 4), where sigma_0 is the lens's
in-focus point spread (diffraction, aberrations). The cut face is a plane facing the camera, so
one blur (the face's distance) applies to the whole frame; the white backlight is uniform and
its own defocus does not show. How these numbers scale F so that the
thesis's T_f = 400 means the same is stated in :mod:`ura.systems.hose.microscope`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

# Eq. 1.11 bounds (RGB, 0-255): blue hose under white backlight
I_MIN = (0, 0, 90)
I_MAX = (110, 150, 255)


def _rgb(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3|4) uint8 RGB image, got {img.shape} {img.dtype}")
    return img[:, :, :3]


def rgb_threshold_mask(image: np.ndarray, i_min: tuple[int, int, int] = I_MIN,
                       i_max: tuple[int, int, int] = I_MAX) -> np.ndarray:
    """Eq. 1.11: (H, W) uint8 mask, 1 where I_min <= I(p) <= I_max component-wise, else 0."""
    rgb = np.ascontiguousarray(_rgb(image))
    m = cv2.inRange(rgb, np.array(i_min, np.uint8), np.array(i_max, np.uint8))
    return (m > 0).astype(np.uint8)


def image_centre(shape: tuple[int, ...]) -> tuple[float, float]:
    """Eq. 1.12: (i_c, j_c) = (W / 2, H / 2) [px] for an image of shape (H, W, ...)."""
    return shape[1] / 2.0, shape[0] / 2.0


def mask_centroid(mask: np.ndarray) -> tuple[float, float] | None:
    """Eq. 1.13: (i_b, j_b) = (M10 / M00, M01 / M00) [px]; None for an empty mask."""
    m = cv2.moments(np.asarray(mask, np.uint8), binaryImage=True)
    if m["m00"] <= 0:
        return None
    return m["m10"] / m["m00"], m["m01"] / m["m00"]


def centring_correction(centroid: tuple[float, float], shape: tuple[int, ...], k_p: float
                        ) -> tuple[np.ndarray, float]:
    """Eq. 1.14-1.15: (dp_C (3,) [m], D_c [px]); dp_C = -k_p [di, dj, 0] (module docstring)."""
    i_c, j_c = image_centre(shape)
    di, dj = centroid[0] - i_c, centroid[1] - j_c
    return -k_p * np.array([di, dj, 0.0]), math.hypot(di, dj)


def focus_measure(image: np.ndarray) -> float:
    """Eq. 1.16: F = Var(Laplacian(grey image)) on the 0-255 scale."""
    grey = cv2.cvtColor(np.ascontiguousarray(_rgb(image)), cv2.COLOR_RGB2GRAY)
    lap = cv2.Laplacian(grey, cv2.CV_64F, ksize=1)
    return float(lap.var())


@dataclass(frozen=True)
class SectionQuality:
    """Result of :func:`inspect_section`.

    area_px: filled section area [px]; radius_px: inscribed-circle radius [px]; excess: area
    beyond the inscribed disk / disk area [-]; offset_px: moment centroid of the filled region to
    the inscribed-circle centre [px]; burr: whether the section is judged burred; in_view: the
    section does not touch the image border (a cropped section cannot be judged); reason: text.
    """

    area_px: float
    radius_px: float
    excess: float
    offset_px: float
    burr: bool
    reason: str
    in_view: bool = True

    @property
    def passed(self) -> bool:
        """A clean section, fully in view."""
        return self.in_view and not self.burr


def inspect_section(mask: np.ndarray, max_excess: float = 0.07, max_offset_px: float = 4.0
                    ) -> SectionQuality:
    """Burr check on an Eq. 1.11 mask (module docstring). Thresholds: see the arguments."""
    m = np.asarray(mask, np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return SectionQuality(0.0, 0.0, 0.0, 0.0, True, "no hose section in the image")
    big = max(contours, key=cv2.contourArea)
    filled = np.zeros_like(m)
    cv2.drawContours(filled, [big], -1, 1, thickness=cv2.FILLED)
    dist = cv2.distanceTransform(filled, cv2.DIST_L2, 5)
    _, r, _, (ci, cj) = cv2.minMaxLoc(dist)
    area = float(filled.sum())
    disk = math.pi * r * r
    excess = area / disk - 1.0 if disk > 0 else math.inf
    c = mask_centroid(filled)
    off = math.hypot(c[0] - ci, c[1] - cj) if c is not None else math.inf
    x, y, w, h = cv2.boundingRect(big)
    in_view = x > 0 and y > 0 and x + w < m.shape[1] and y + h < m.shape[0]
    burr = in_view and (excess > max_excess or off > max_offset_px)
    why = (f"section {area:.0f} px, {100 * excess:.1f} % beyond its inscribed disk (r = {r:.1f} "
           f"px), centroid {off:.1f} px from the disk centre")
    if burr:
        why = "burrs on the cut edge: " + why
    if not in_view:
        why = "section not fully in view (touches the image border): " + why
    return SectionQuality(area, float(r), float(excess), float(off), bool(burr), why,
                          bool(in_view))


def circle_of_confusion(s: float, s_focus: float, focal_length: float, f_number: float
                        ) -> float:
    """Thin-lens blur-disk diameter on the sensor [m] for an object at distance s [m]."""
    if not (s > 0 and s_focus > focal_length > 0 and f_number > 0):
        raise ValueError(f"thin lens needs s > 0, s_focus > f > 0, N > 0; got s={s!r}, "
                         f"s_focus={s_focus!r}, f={focal_length!r}, N={f_number!r}")
    aperture = focal_length / f_number
    return aperture * focal_length * abs(s - s_focus) / (s * (s_focus - focal_length))


def defocus_blur(image: np.ndarray, coc_px: float, sigma0_px: float) -> np.ndarray:
    """Gaussian depth-of-field blur: sigma = sqrt(sigma0^2 + (coc / 4)^2) [px] (module doc)."""
    sigma = math.sqrt(sigma0_px ** 2 + (coc_px / 4.0) ** 2)
    if sigma < 1e-3:
        return np.array(image, copy=True)
    return cv2.GaussianBlur(np.ascontiguousarray(image), (0, 0), sigmaX=sigma, sigmaY=sigma,
                            borderType=cv2.BORDER_REPLICATE)
