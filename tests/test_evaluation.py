"""The Fig. 8 / Fig. 9 measures give known answers on constructed cases."""

import cv2
import numpy as np
import pytest

from sim.evaluation import corner_accuracy, fit_similarity, gain_fitted, outline_accuracy, psnr


def test_similarity_recovers_known_transform():
    rng = np.random.default_rng(1)
    src = rng.uniform(0, 100, (40, 2))
    angle = np.radians(3.0)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    dst = 1.7 * src @ rot.T + [5, -2]
    scale, got_angle, shift = fit_similarity(src, dst)
    assert scale == pytest.approx(1.7)
    assert got_angle == pytest.approx(angle)
    np.testing.assert_allclose(shift, [5, -2], atol=1e-9)


def test_corner_accuracy_of_a_perfect_restoration():
    mm = np.stack(np.meshgrid(np.arange(12) * 20.0, np.arange(8) * 20.0), -1).reshape(-1, 2) + 10
    dpi = 300.0
    restored = mm * dpi / 25.4
    acc = corner_accuracy(restored * 1.01, dpi, mm, restored)
    assert acc.mean_px == pytest.approx(0.0, abs=1e-4)
    assert acc.scale_error == pytest.approx(0.01, rel=1e-6)
    assert acc.orientation_error_deg == pytest.approx(0.0, abs=1e-9)


def test_psnr_and_gain():
    ref = np.full((10, 10, 3), 0.5)
    mask = np.ones((10, 10), bool)
    assert psnr(ref + 0.1, ref, mask) == pytest.approx(20.0)
    np.testing.assert_allclose(gain_fitted(ref * 0.8, ref, mask), ref)


def drawn_output(page_mm, ppi, degrees, *, clip_mm=0.0, spike_mm=0.0):
    """The alpha of a restored page: the true rectangle turned by ``degrees``, one corner cut
    by a ``clip_mm`` triangle and a ``spike_mm`` tooth on the right edge."""
    px = ppi / 25.4
    size = (int(page_mm[1] * px * 1.3), int(page_mm[0] * px * 1.3))
    centre = np.array([size[1], size[0]]) / 2.0
    a = np.radians(degrees)
    axes = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    def place(points_mm):
        return np.rint(centre + (np.asarray(points_mm) - np.array(page_mm) / 2) * px @ axes
                       ).astype(np.int32)
    alpha = np.zeros(size, np.uint8)
    w, h = page_mm
    cv2.fillPoly(alpha, [place([[0, 0], [w, 0], [w, h], [0, h]])], 1)
    if clip_mm:
        cv2.fillPoly(alpha, [place([[-5, -5], [clip_mm + 5, -5], [-5, clip_mm + 5]])], 0)
    if spike_mm:
        cv2.fillPoly(alpha, [place([[w, h / 2 - 2], [w + spike_mm, h / 2], [w, h / 2 + 2]])], 1)
    return alpha.astype(bool)


def test_a_whole_square_page_measures_complete_on_its_edge_and_unskewed():
    acc = outline_accuracy(drawn_output((280.0, 200.0), 50.0, 0.0), 50.0, (280.0, 200.0))
    assert acc.completeness > 0.995
    assert acc.outline_p95_mm < 0.6  # within a pixel (0.5 mm at 50 ppi)
    assert abs(acc.skew_deg) < 0.05


def test_a_skewed_page_with_a_clipped_corner_and_a_spike_measures_so():
    alpha = drawn_output((280.0, 200.0), 50.0, 1.1, clip_mm=40.0, spike_mm=9.0)
    acc = outline_accuracy(alpha, 50.0, (280.0, 200.0))
    assert acc.skew_deg == pytest.approx(1.1, abs=0.15)
    clipped = 0.5 * 40.0 * 40.0 / (280.0 * 200.0)  # 1.4 % of the page
    assert acc.completeness == pytest.approx(1.0 - clipped, abs=0.004)
    assert acc.outline_p95_mm > 5.0  # the clipped corner is far from the true edge
