"""Isolated outliers of a scanned cloud are found; surface points, folds and edges are kept."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from processing.cloud_outliers import remove_outliers
from processing.errors import InputError


def folded_cloud(rng: np.random.Generator, spacing: float = 0.6, noise: float = 0.05):
    """Jittered grid on a 60 x 40 mm page folded by 35 degrees along u = 30 mm."""
    u, v = np.meshgrid(np.arange(0, 60, spacing), np.arange(0, 40, spacing))
    u = u.ravel() + rng.uniform(-0.2, 0.2, u.size) * spacing
    v = v.ravel() + rng.uniform(-0.2, 0.2, v.size) * spacing
    a = np.radians(35.0)
    s = np.maximum(u - 30.0, 0.0)
    x = np.minimum(u, 30.0) + s * np.cos(a)
    z = s * np.sin(a)
    normal = np.where(u[:, None] > 30.0, [-np.sin(a), 0.0, np.cos(a)], [0.0, 0.0, 1.0])
    return np.column_stack([x, v, z]) + rng.normal(0.0, noise, (u.size, 1)) * normal, normal


def with_outliers(points, normal, rng, fraction=0.005):
    chosen = rng.choice(len(points), int(fraction * len(points)), replace=False)
    moved = points.copy()
    moved[chosen] += normal[chosen] * rng.choice([-1, 1], (len(chosen), 1)) * rng.uniform(
        3.0, 10.0, (len(chosen), 1)
    )
    truth = np.zeros(len(points), dtype=bool)
    truth[chosen] = True
    return moved, truth


def test_outliers_found_and_surface_kept():
    rng = np.random.default_rng(0)
    points, normal = folded_cloud(rng)
    moved, truth = with_outliers(points, normal, rng)
    keep = remove_outliers(moved)
    assert not keep[truth].any()
    assert keep[~truth].mean() > 0.999


def test_explicit_threshold_in_mm():
    rng = np.random.default_rng(1)
    points, normal = folded_cloud(rng, noise=0.0)
    moved = points.copy()
    moved[100] += normal[100] * 1.0
    assert not remove_outliers(moved, threshold_mm=0.5)[100]
    assert remove_outliers(moved, threshold_mm=1.5)[100]


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.3, 3.0))
def test_invariant_to_rigid_motion_and_scale(seed, scale):
    rng = np.random.default_rng(seed)
    points, normal = folded_cloud(rng, spacing=1.0)
    moved, _ = with_outliers(points, normal, rng)
    rotation = Rotation.random(random_state=seed).as_matrix()
    transformed = scale * moved @ rotation.T + rng.uniform(-500, 500, 3)
    np.testing.assert_array_equal(remove_outliers(transformed), remove_outliers(moved))


def test_bad_shape_is_an_input_error():
    with pytest.raises(InputError):
        remove_outliers(np.zeros((10, 2)))
