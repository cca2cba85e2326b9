"""The Fig. 8 / Fig. 9 measures give known answers on constructed cases."""

import numpy as np
import pytest

from sim.evaluation import corner_accuracy, fit_similarity, gain_fitted, psnr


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
