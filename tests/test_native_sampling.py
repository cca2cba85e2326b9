"""The still camera's native sampling on the flat page (processing.native_sampling), against
meshes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from processing.native_sampling import native_ppi, triangle_areas


def grid_mesh(columns: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """A flat grid of 1 mm squares, two triangles each: vertices (n, 2) mm, faces (m, 3)."""
    u, v = np.meshgrid(np.arange(columns + 1.0), np.arange(rows + 1.0))
    uv = np.column_stack([u.ravel(), v.ravel()])
    faces = []
    for r in range(rows):
        for c in range(columns):
            i = r * (columns + 1) + c
            faces += [(i, i + 1, i + columns + 2), (i, i + columns + 2, i + columns + 1)]
    return uv, np.array(faces)


def test_triangle_areas() -> None:
    points = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]])
    assert triangle_areas(points, np.array([[0, 1, 2], [0, 2, 1]])).tolist() == [3.0, 3.0]


def test_a_page_seen_at_4_px_per_mm_is_sampled_at_101_6_ppi() -> None:
    uv, faces = grid_mesh(10, 8)
    native = native_ppi(uv * 4.0, uv, faces)
    assert native == pytest.approx({"min": 101.6, "median": 101.6, "max": 101.6})


def test_a_part_seen_more_coarsely_lowers_the_low_end_by_its_area() -> None:
    """The right 30 % of the page seen at half the sampling (a curl turning away)."""
    uv, faces = grid_mesh(10, 8)
    pixels = uv * 4.0
    right = uv[:, 0] > 7.0
    pixels[right, 0] = 28.0 + (uv[right, 0] - 7.0) * 2.0  # along u only: sqrt(4 * 2) px/mm
    native = native_ppi(pixels, uv, faces)
    assert native["median"] == pytest.approx(101.6)
    assert native["min"] == pytest.approx(25.4 * np.sqrt(8.0))
    with pytest.raises(ValueError, match="no area"):
        native_ppi(pixels, np.zeros_like(uv), faces)
