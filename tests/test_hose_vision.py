"""OpenCV image work of the hose microscope (thesis Eq. 1.11-1.16), the burr check, the thin-lens
optics and the hose-section models, on synthetic images drawn with OpenCV."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from ura.systems.hose import vision as V
from ura.systems.hose.microscope_models import (
    SECTIONS,
    model_paths,
    section_mesh,
    write_hose_models,
)

BLUE = (30, 80, 210)  # RGB inside the Eq. 1.11 bounds
WHITE = (255, 255, 255)


def _annulus(w=640, h=480, centre=(350.0, 200.0), r_out=120, r_in=60, burrs=()):
    """An RGB annulus (sub-pixel centre via cv2's shift) with optional rectangular burrs."""
    img = np.full((h, w, 3), WHITE, np.uint8)
    sh = 4
    c = (int(round(centre[0] * 2 ** sh)), int(round(centre[1] * 2 ** sh)))
    cv2.circle(img, c, r_out * 2 ** sh, BLUE, -1, cv2.LINE_8, sh)
    cv2.circle(img, c, r_in * 2 ** sh, WHITE, -1, cv2.LINE_8, sh)
    for ang in burrs:
        d = np.array([math.cos(ang), math.sin(ang)])
        n = np.array([-d[1], d[0]])
        p0 = np.array(centre) + (r_out - 3) * d
        pts = np.array([p0 - 10 * n, p0 + 10 * n, p0 + 10 * n + 60 * d, p0 - 10 * n + 60 * d])
        cv2.fillPoly(img, [pts.round().astype(np.int32)], BLUE)
    return img


def test_mask_eq_1_11_componentwise_bounds():
    img = np.array([[[30, 80, 210], [255, 255, 255], [110, 150, 255], [111, 150, 255],
                     [0, 0, 89], [150, 170, 240]]], np.uint8)  # last: blurred rim mix
    m = V.rgb_threshold_mask(img)
    assert m.tolist() == [[1, 0, 1, 0, 0, 0]]
    with pytest.raises(ValueError, match="uint8 RGB"):
        V.rgb_threshold_mask(np.zeros((4, 4), np.uint8))


def test_centroid_eq_1_12_1_13_and_correction_eq_1_14_1_15():
    img = _annulus(centre=(350.25, 200.5))
    c = V.mask_centroid(V.rgb_threshold_mask(img))
    assert c is not None
    # a symmetric annulus: the moment centroid is its centre (raster error < 0.3 px)
    assert abs(c[0] - 350.25) < 0.3 and abs(c[1] - 200.5) < 0.3
    assert V.image_centre(img.shape) == (320.0, 240.0)
    dp, d_c = V.centring_correction(c, img.shape, k_p=1e-5)
    assert d_c == pytest.approx(math.hypot(c[0] - 320, c[1] - 240), rel=1e-12)
    # seen right of and above the centre: the hose moves left (-x_C) and down (+y_C)
    assert dp[0] < 0 and dp[1] > 0 and dp[2] == 0.0
    assert dp[0] == pytest.approx(-1e-5 * (c[0] - 320), rel=1e-12)
    assert V.mask_centroid(np.zeros((10, 10), np.uint8)) is None


def test_focus_measure_eq_1_16_decreases_with_blur():
    img = _annulus()
    f = [V.focus_measure(V.defocus_blur(img, coc, 0.0)) for coc in (0.0, 2.0, 4.0, 8.0, 16.0)]
    assert all(a > b for a, b in zip(f, f[1:], strict=False)), f
    # same numbers as the definition: variance of the 4-neighbour Laplacian of the grey image
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(float)
    lap = (grey[:-2, 1:-1] + grey[2:, 1:-1] + grey[1:-1, :-2] + grey[1:-1, 2:]
           - 4 * grey[1:-1, 1:-1])
    full = np.zeros_like(grey)  # the white border rows/columns have a zero Laplacian
    full[1:-1, 1:-1] = lap
    assert f[0] == pytest.approx(full.var(), rel=1e-9)  # float64 sums in a different order


def test_thin_lens_circle_of_confusion():
    f, n, sf = 0.010, 40.0, 0.100
    assert V.circle_of_confusion(sf, sf, f, n) == 0.0  # exactly: |s - s_f| = 0
    c1 = V.circle_of_confusion(0.110, sf, f, n)
    assert c1 == pytest.approx((f / n) * f * 0.010 / (0.110 * (sf - f)), rel=1e-12)
    assert V.circle_of_confusion(0.130, sf, f, n) > c1 > V.circle_of_confusion(0.101, sf, f, n)
    with pytest.raises(ValueError, match="thin lens"):
        V.circle_of_confusion(0.1, 0.005, f, n)


def test_inspect_section_flags_burrs_only():
    clean = V.inspect_section(V.rgb_threshold_mask(_annulus()))
    assert not clean.burr and clean.excess < 0.04 and clean.offset_px < 1.0
    burred = V.inspect_section(V.rgb_threshold_mask(_annulus(burrs=(0.5, 1.3))))
    assert burred.burr and "burrs" in burred.reason
    assert burred.excess > 0.07 and burred.offset_px > 4.0
    # the burrs pull the moment centroid Algorithm 1 centres away from the section's centre
    c_clean = V.mask_centroid(V.rgb_threshold_mask(_annulus()))
    c_burr = V.mask_centroid(V.rgb_threshold_mask(_annulus(burrs=(0.5, 1.3))))
    assert math.hypot(c_burr[0] - c_clean[0], c_burr[1] - c_clean[1]) > 4.0
    empty = V.inspect_section(np.zeros((20, 20), np.uint8))
    assert empty.burr and "no hose" in empty.reason
    cropped = V.inspect_section(V.rgb_threshold_mask(_annulus(centre=(320.0, 60.0))))
    assert not cropped.in_view and not cropped.passed and "not fully in view" in cropped.reason
    assert clean.passed and not burred.passed


def test_hose_models_committed_match_generator(tmp_path):
    written = write_hose_models(tmp_path)
    assert len(written) == 2 * len(SECTIONS)
    import trimesh

    for kind, sec in SECTIONS.items():
        sdf, obj = model_paths(kind)
        assert sdf.is_file() and obj.is_file(), f"models/hose/ lacks {kind}"
        committed = trimesh.load(obj, force="mesh", process=False)
        fresh = section_mesh(sec)
        np.testing.assert_allclose(committed.bounds, fresh.bounds, atol=1e-7)  # OBJ 8 digits
        width = committed.bounds[1, 1] - committed.bounds[0, 1]
        if not sec.burr_angles:
            assert width == pytest.approx(sec.outer_diameter, rel=1e-3)  # 96 facets
        assert "vn " in obj.read_text()[:200000]  # normals for Drake's VTK renderer
        assert f"hose_section_{kind}.obj" in sdf.read_text()
    assert SECTIONS["single"].lumens[0].diameter == pytest.approx(0.00125)  # thesis
    assert SECTIONS["double"].lumens[0].diameter == pytest.approx(0.0016)  # thesis
    with pytest.raises(ValueError, match="unknown hose section"):
        model_paths("triple")
