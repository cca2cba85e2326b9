"""Per-triangle angle and area distortion of a flat map."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_conformal import embed, plane_grid

from processing.distortion import corner_angles, distortion_report


def test_isometric_map_has_no_distortion():
    uv, faces = plane_grid(6, 5, jitter=0.3)
    report = distortion_report(embed(uv, 4), faces, uv)
    np.testing.assert_allclose(report.angle_deg, 0.0, atol=1e-6)
    np.testing.assert_allclose(report.area_ratio, 1.0, rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.2, 5.0), st.floats(0.2, 5.0))
def test_stretch_of_right_triangle_is_analytic(a, b):
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2]])
    report = distortion_report(vertices, faces, vertices[:, :2] * np.array([a, b]))
    # Angles become 90, atan(b / a), atan(a / b) instead of 90, 45, 45.
    expected = abs(np.degrees(np.arctan2(b, a)) - 45.0)
    assert report.angle_deg[0] == pytest.approx(expected, abs=1e-9)
    assert report.area_ratio[0] == pytest.approx(a * b)


def test_flipped_triangle_is_counted():
    uv, faces = plane_grid(4, 4)
    flipped = uv.copy()
    flipped[5] = [5.0, 5.0]
    summary = distortion_report(embed(uv, 0), faces, flipped).summary()
    assert summary["flipped_triangles"] >= 1
    assert summary["area_ratio_min"] < 0
    assert summary["angle_max_deg"] > 1.0


def test_corner_angles_sum_to_180():
    points = np.random.default_rng(1).standard_normal((50, 3, 3))
    np.testing.assert_allclose(corner_angles(points).sum(axis=1), 180.0)
