"""True scale and as-rigid-as-possible refinement: developable surfaces map isometrically."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_conformal import embed, plane_grid

from processing.conformal import diameter_pins, lscm, triangle_frames
from processing.isometric import (
    arap_energy,
    arap_refine,
    nearest_rotations,
    scale_to_area,
    signed_areas,
)


def edge_lengths(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points[faces] - points[np.roll(faces, 1, axis=1)], axis=2)


def flattened(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int]:
    pins, target = diameter_pins(vertices, faces)
    conformal = scale_to_area(vertices, faces, lscm(vertices, faces, pins, target))
    refined = arap_refine(vertices, faces, conformal)
    return refined.uv, refined.iterations


def cylinder_strip(arc_mm: float, radius: float, n_arc: int):
    """Strip of a cylinder (axis along y) whose grid lines follow the rulings."""
    uv, faces = plane_grid(n_arc, 5)
    angle = uv[:, 0] / 10.0 * arc_mm / radius
    vertices = np.stack([radius * np.sin(angle), uv[:, 1], radius * (1.0 - np.cos(angle))], axis=1)
    return vertices, faces


def test_plane_maps_isometrically():
    uv, faces = plane_grid(12, 9, jitter=0.3)
    vertices = embed(uv, 7)
    flat, _ = flattened(vertices, faces)
    np.testing.assert_allclose(edge_lengths(flat, faces), edge_lengths(vertices, faces), rtol=1e-6)


def test_cylinder_unrolls_to_its_arc_length():
    arc, radius, n_arc = 150.0, 40.0, 80
    vertices, faces = cylinder_strip(arc, radius, n_arc)
    flat, _ = flattened(vertices, faces)
    np.testing.assert_allclose(edge_lengths(flat, faces), edge_lengths(vertices, faces), rtol=1e-6)
    left, right = np.arange(0, len(vertices), n_arc), np.arange(n_arc - 1, len(vertices), n_arc)
    unrolled = np.linalg.norm(flat[right] - flat[left], axis=1)
    assert np.all(np.abs(unrolled / arc - 1.0) < 5e-4)


def test_scale_to_area_gives_the_surface_area():
    vertices, faces = cylinder_strip(20.0, 15.0, 20)
    scaled = scale_to_area(vertices, faces, 0.01 * vertices[:, [0, 1]] + 3.0)
    area = 0.5 * triangle_frames(vertices, faces)[1].sum()
    assert signed_areas(scaled, faces).sum() == pytest.approx(area)


def test_arap_lowers_the_energy_of_a_curved_surface():
    uv, faces = plane_grid(15, 12)
    centred = uv - uv.mean(axis=0)
    vertices = np.column_stack([uv, 8.0 - np.sqrt(100.0 - np.sum(centred**2, axis=1))])
    pins, target = diameter_pins(vertices, faces)
    start = scale_to_area(vertices, faces, lscm(vertices, faces, pins, target))
    result = arap_refine(vertices, faces, start, max_iterations=30)
    assert result.energies[0] == pytest.approx(arap_energy(vertices, faces, start))
    assert np.all(np.diff(result.energies) <= 1e-12 * result.energies[0])
    assert result.energies[-1] < 0.5 * result.energies[0]
    assert result.energies[-1] == pytest.approx(arap_energy(vertices, faces, result.uv))


def test_isometric_start_needs_no_iteration():
    uv, faces = plane_grid(6, 5, jitter=0.2)
    result = arap_refine(embed(uv, 2), faces, uv)
    assert result.iterations == 0
    np.testing.assert_array_equal(result.uv, uv)


@settings(max_examples=30, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(0.1, 10.0),
    st.lists(st.floats(-3, 3), min_size=4, max_size=4),
)
def test_nearest_rotation_of_2x2(angle, scale, entries):
    cos, sin = np.cos(angle), np.sin(angle)
    rotation = np.array([[cos, -sin], [sin, cos]])
    np.testing.assert_allclose(nearest_rotations((scale * rotation)[None])[0], rotation, atol=1e-9)
    jac = np.array(entries).reshape(1, 2, 2)
    best = nearest_rotations(jac)[0]
    assert np.linalg.det(best) == pytest.approx(1.0)
    trials = np.linspace(-np.pi, np.pi, 721)
    (a, b), (c, d) = jac[0]
    traces = (a + d) * np.cos(trials) + (c - b) * np.sin(trials)
    assert np.trace(best.T @ jac[0]) >= traces.max() - 1e-9
