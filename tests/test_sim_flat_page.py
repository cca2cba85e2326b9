"""Flat ground-truth page: checkerboard truth, exact box filtering, raster antialiasing."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.content import INK, PAPER, Checkerboard, MapArt
from sim.flat_page import render_flat_page


def test_detected_corners_match_the_truth_on_a_small_flat_page() -> None:
    board = Checkerboard()
    page = render_flat_page(board, dpi=60.0)
    assert page.image.shape == (473, 662, 3)
    grey = cv2.cvtColor(page.image, cv2.COLOR_RGB2GRAY)
    found, corners = cv2.findChessboardCorners(np.round(grey * 255).astype(np.uint8),
                                               board.inner_corners)
    assert found
    # A light blur removes cornerSubPix's pixel locking on sharp, exactly box-filtered edges.
    corners = cv2.cornerSubPix(cv2.GaussianBlur(grey, (0, 0), 2.0), corners, (7, 7), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6))
    detected = corners.reshape(-1, 2)
    truth = page.corners_px
    assert truth.shape == (96, 2)
    nearest = np.linalg.norm(detected[:, None] - truth[None], axis=2).min(axis=1)
    assert nearest.max() < 0.03


def test_corner_truth_is_the_board_geometry() -> None:
    board = Checkerboard()
    corners = board.corners_mm()
    assert board.inner_corners == (12, 8)
    np.testing.assert_allclose(corners[0], [30.0, 30.0])  # 10 mm margin + one 20 mm square
    np.testing.assert_allclose(corners[-1], [250.0, 170.0])
    page = render_flat_page(board, dpi=25.4)  # 1 mm pixels, pixel (0, 0) centred at 0.5 mm
    np.testing.assert_allclose(page.corners_px[0], [29.5, 29.5])
    assert page.image.shape == (200, 280, 3)


@settings(max_examples=15, deadline=None)
@given(dpi=st.floats(20.0, 90.0))
def test_box_filter_preserves_the_dark_area(dpi: float) -> None:
    board = Checkerboard()
    page = render_flat_page(board, dpi=dpi, supersample=1)
    paper, ink = np.asarray(PAPER)[0], np.asarray(INK)[0]
    darkness = (paper - page.image[..., 0].astype(np.float64)) / (paper - ink)
    # Pixels hanging past the page edge are blended with white; only board squares are dark.
    dark_area = darkness.clip(0.0, None).sum() * page.mm_per_pixel**2
    assert dark_area == pytest.approx(59 * 20.0 * 20.0, rel=1e-5)  # 59 of 117 squares dark


def test_raster_content_is_antialiased_like_an_area_average() -> None:
    art = MapArt(seed=3, px_per_mm=6.0)
    fine = render_flat_page(art, dpi=4 * 25.4)  # 0.25 mm pixels
    coarse = render_flat_page(art, dpi=25.4)  # 1 mm pixels
    rows, cols = coarse.image.shape[:2]
    averaged = fine.image[: 4 * rows, : 4 * cols].reshape(rows, 4, cols, 4, 3).mean(axis=(1, 3))
    error = np.abs(averaged - coarse.image)
    assert error.mean() < 0.02
    point_sampled = fine.image[1::4, 1::4][:rows, :cols]
    assert error.mean() < 0.5 * np.abs(averaged - point_sampled).mean()
