"""Epipolar stripe matching and triangulation (paper Sec. 3) against known geometry."""

from __future__ import annotations

import numpy as np
import pytest

from processing.camera import Camera
from processing.stripe_stereo import (
    StereoOptions,
    essential_matrix,
    match_stripe,
    triangulate_stripe,
)
from sim.rig_cameras import video_cameras

LEFT, RIGHT = video_cameras()


def homogeneous_normalised(camera: Camera, points: np.ndarray) -> np.ndarray:
    x = camera.to_camera(points)
    return x / x[:, 2:3]


def test_essential_matrix_satisfies_the_epipolar_constraint() -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform([-120, -90, 0], [120, 90, 120], (50, 3))
    xl = homogeneous_normalised(LEFT, points)
    xr = homogeneous_normalised(RIGHT, points)
    residual = np.einsum("ni,ij,nj->n", xr, essential_matrix(LEFT, RIGHT), xl)
    assert np.abs(residual).max() < 1e-12


def per_row_stripe(camera: Camera, start: np.ndarray, end: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Pixels where the 3D segment start-end crosses each integer image row, and those rows."""
    s = np.linspace(0.0, 1.0, 20001)
    pix = camera.project(start + s[:, None] * (end - start))
    order = np.argsort(pix[:, 1])
    rows = np.arange(np.ceil(pix[:, 1].min()), np.floor(pix[:, 1].max()) + 1)
    cols = np.interp(rows, pix[order, 1], pix[order, 0])
    return np.column_stack([cols, rows]), rows.astype(np.int64)


@pytest.mark.parametrize("slant", [0.0, 60.0, 150.0])
def test_triangulated_stripe_lies_on_the_true_line(slant: float) -> None:
    # The stripe: the straight line where a laser plane meets a tilted plane of the page.
    start = np.array([10.0, -80.0, 20.0])
    end = start + np.array([slant, 160.0, 30.0])
    left_pixels, _ = per_row_stripe(LEFT, start, end)
    right_pixels, right_rows = per_row_stripe(RIGHT, start, end)
    points = triangulate_stripe(LEFT, RIGHT, left_pixels, right_pixels, right_rows,
                                StereoOptions(max_column_jump=5.0))
    assert len(points) > 0.95 * len(left_pixels)
    direction = (end - start) / np.linalg.norm(end - start)
    offset = points - start
    distance = np.linalg.norm(offset - (offset @ direction)[:, None] * direction, axis=1)
    assert distance.max() < 0.01


def test_matches_lie_on_the_epipolar_lines() -> None:
    start, end = np.array([-40.0, -70.0, 5.0]), np.array([-20.0, 80.0, 45.0])
    left_pixels, _ = per_row_stripe(LEFT, start, end)
    right_pixels, right_rows = per_row_stripe(RIGHT, start, end)
    matched, index = match_stripe(LEFT, RIGHT, left_pixels, right_pixels, right_rows)
    xl = LEFT.pixel_rays(left_pixels[index]) @ LEFT.R.T
    xr = RIGHT.pixel_rays(matched) @ RIGHT.R.T
    E = essential_matrix(LEFT, RIGHT)
    # Residual of unit rays with a unit-norm E: an angle, here below 1e-4 pixel at f ~ 1000.
    residual = np.einsum("ni,ij,nj->n", xr, E / np.linalg.norm(E), xl)
    assert len(index) > 0.95 * len(left_pixels)
    assert np.abs(residual).max() < 1e-7


def test_gaps_and_depth_range_filter_points() -> None:
    start, end = np.array([0.0, -80.0, 20.0]), np.array([0.0, 80.0, 20.0])
    left_pixels, _ = per_row_stripe(LEFT, start, end)
    right_pixels, right_rows = per_row_stripe(RIGHT, start, end)
    # A gap in the right stripe leaves the left points whose epipolar lines fall in it unmatched.
    keep = (right_rows < 200) | (right_rows > 240)
    _, index = match_stripe(LEFT, RIGHT, left_pixels, right_pixels[keep], right_rows[keep])
    assert len(left_pixels) - 50 < len(index) < len(left_pixels) - 30
    options = StereoOptions(z_range_mm=(25.0, 100.0))
    assert len(triangulate_stripe(LEFT, RIGHT, left_pixels, right_pixels, right_rows,
                                  options)) == 0
    assert len(triangulate_stripe(LEFT, RIGHT, left_pixels[:0], right_pixels, right_rows)) == 0
