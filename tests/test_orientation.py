"""Upright, unmirrored placement of a flat map against the still image."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from test_conformal import plane_grid

from processing.orientation import image_alignment, upright, uv_to_pixel_jacobians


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
