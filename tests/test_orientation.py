"""Upright, unmirrored placement of a flat map against the still image."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_conformal import plane_grid

from processing.orientation import (
    deskewed,
    image_alignment,
    rectangle_skew_deg,
    upright,
    uv_to_pixel_jacobians,
)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.booleans(),
    st.floats(0.5, 20.0),
    st.tuples(st.floats(-500, 500), st.floats(-500, 500)),
)
def test_rotated_or_mirrored_copy_comes_out_aligned(angle, mirror, scale, shift):
    page, faces = plane_grid(7, 6, jitter=0.2)
    cos, sin = np.cos(angle), np.sin(angle)
    turn = np.array([[cos, -sin], [sin, cos]])
    if mirror:
        turn = turn @ np.diag([1.0, -1.0])
    uv = page @ turn.T
    pixels = scale * page + np.array(shift)
    out = upright(uv, pixels, faces)
    np.testing.assert_allclose(out, page - page.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(out.min(axis=0), 0.0, atol=1e-12)
    jac = uv_to_pixel_jacobians(out, pixels, faces)
    assert np.all(np.linalg.det(jac) > 0)


def test_alignment_ignores_non_rigid_image_distortion():
    page, faces = plane_grid(9, 7)
    # Foreshortened along x (a curl seen from above) and sheared slightly by perspective.
    pixels = np.column_stack([3.0 * page[:, 0] - 0.02 * page[:, 0] ** 2, 3.0 * page[:, 1]])
    alignment = image_alignment(page, pixels, faces)
    np.testing.assert_allclose(alignment, np.eye(2), atol=1e-12)


def turned(uv: np.ndarray, degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return uv @ np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]).T


@settings(max_examples=30, deadline=None)
@given(st.floats(-9.5, 9.5))
def test_a_rectangular_page_lying_askew_comes_out_square(degrees):
    page, faces = plane_grid(11, 8)
    askew = turned(page, degrees) + np.array([3.0, -2.0])
    assert rectangle_skew_deg(askew, faces) == pytest.approx(degrees, abs=1e-3)
    out, turn = deskewed(askew, faces)
    assert turn == pytest.approx(-degrees, abs=1e-3)
    np.testing.assert_allclose(out, page, atol=1e-3)  # the page's corners on the axes


def test_a_page_that_is_not_a_rectangle_keeps_the_stills_up():
    page, faces = plane_grid(11, 8)
    # a page with its top-right quarter torn away
    torn = faces[~np.all((page[faces][:, :, 0] > 5.0 - 1e-9) & (page[faces][:, :, 1] < 3.5 + 1e-9),
                         axis=1)]
    askew = turned(page, 4.0)
    assert rectangle_skew_deg(askew, torn) is None
    out, turn = deskewed(askew, torn)
    assert turn == 0.0
    np.testing.assert_array_equal(out, askew)


def test_a_page_far_askew_is_left_as_the_still_shows_it():
    page, faces = plane_grid(11, 8)
    askew = turned(page, 25.0)
    assert rectangle_skew_deg(askew, faces) == pytest.approx(25.0, abs=1e-3)
    out, turn = deskewed(askew, faces)
    assert turn == 0.0
    np.testing.assert_array_equal(out, askew)
