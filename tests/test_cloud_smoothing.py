"""Crease-preserving cloud smoothing against surfaces with known distance functions."""

from __future__ import annotations

import dataclasses

import numpy as np

from processing.cloud_smoothing import DEFAULT_SMOOTHING, smooth_cloud

RNG = np.random.default_rng(7)


def grid(spacing: float = 0.4, half: float = 15.0) -> np.ndarray:
    u = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(u, u)
    return np.column_stack([x.ravel(), y.ravel()])


def test_noise_on_a_plane_is_reduced_several_times() -> None:
    xy = grid()
    points = np.column_stack([xy, RNG.normal(0.0, 0.1, len(xy))])
    smoothed = smooth_cloud(points)
    inner = np.abs(xy).max(axis=1) < 13.0
    assert np.sqrt(np.mean(smoothed[inner, 2] ** 2)) < 0.1 / 4.0
    # Points move along the normal only.
    np.testing.assert_allclose(smoothed[inner, :2], points[inner, :2], atol=0.02)


def roof_height(x: np.ndarray) -> np.ndarray:
    """A sharp fold along y: two facets inclined by 30 degrees either side."""
    return np.tan(np.radians(30.0)) * -np.abs(x)


def roof_distance(points: np.ndarray) -> np.ndarray:
    n = np.array([np.sin(np.radians(30.0)), np.cos(np.radians(30.0))])
    x, z = np.abs(points[:, 0]), points[:, 2]
    return np.abs(x * n[0] + z * n[1])


def test_a_sharp_fold_is_rounded_less_than_by_a_plane_fit() -> None:
    xy = grid()
    clean = np.column_stack([xy, roof_height(xy[:, 0])])
    noisy = clean + np.column_stack([np.zeros((len(xy), 2)), RNG.normal(0.0, 0.05, len(xy))])
    smoothed = smooth_cloud(noisy)
    near = np.abs(xy[:, 0]) < 0.6
    inner = np.abs(xy[:, 1]) < 13.0
    # A plane through the centroid of the neighbourhood disc on the crease lies below it by the
    # mean |x| over the disc (4 r / 3 pi) times the slope; the robust fit stays well above it.
    plane_fit = 4.0 * DEFAULT_SMOOTHING.radius_mm / (3.0 * np.pi) * np.tan(np.radians(30.0))
    assert roof_distance(smoothed[near & inner]).max() < 0.5 * plane_fit
    assert np.sqrt(np.mean(roof_distance(smoothed[inner & ~near]) ** 2)) < 0.02


def test_weighted_points_dominate_and_outliers_are_pulled_onto_the_surface() -> None:
    xy = grid()
    # Every other point is noisy and weighs 1/100 of a clean one (ten times the error).
    noisy = np.arange(len(xy)) % 2 == 0
    z = np.where(noisy, RNG.normal(0.0, 0.3, len(xy)), RNG.normal(0.0, 0.03, len(xy)))
    points = np.column_stack([xy, z])
    points[len(xy) // 2 + 20, 2] = 1.2  # an isolated outlier
    weights = np.where(noisy, 0.01, 1.0)
    inner = np.abs(xy).max(axis=1) < 13.0
    narrow = dataclasses.replace(DEFAULT_SMOOTHING, wider_factor=1.0)  # the weights alone
    weighted = smooth_cloud(points, weights, narrow)
    unweighted = smooth_cloud(points, None, narrow)
    assert abs(weighted[len(xy) // 2 + 20, 2]) < 0.05
    rms = np.sqrt(np.mean(weighted[inner & noisy, 2] ** 2))
    assert rms < 0.5 * np.sqrt(np.mean(unweighted[inner & noisy, 2] ** 2))


def test_a_curved_surface_keeps_its_shape() -> None:
    radius = 80.0  # a tight curl of a page
    xy = grid()
    z = np.sqrt(radius**2 - (xy**2).sum(axis=1)) - radius
    smoothed = smooth_cloud(np.column_stack([xy, z]))
    centre = np.array([0.0, 0.0, -radius])
    error = np.linalg.norm(smoothed - centre, axis=1) - radius
    assert np.abs(error).max() < 0.01


def test_isolated_points_and_tiny_clouds_are_left_alone() -> None:
    points = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 1.0]])
    np.testing.assert_array_equal(smooth_cloud(points), points)
    np.testing.assert_array_equal(smooth_cloud(points[:1]), points[:1])
    assert smooth_cloud(np.zeros((0, 3))).shape == (0, 3)


def test_points_of_a_single_stripe_are_left_alone() -> None:
    # One noisy stripe, neighbours only along it: no surface normal to move along.
    y = np.arange(-20.0, 20.0, 0.45)
    points = np.column_stack([np.zeros_like(y), y, RNG.normal(0.0, 0.1, len(y))])
    np.testing.assert_array_equal(smooth_cloud(points), points)


def ink_patch(xy: np.ndarray) -> np.ndarray:
    """Points inside a 16 mm square of dark ink: their stripes are ten times noisier."""
    return np.abs(xy).max(axis=1) < 8.0


def test_noisy_points_take_the_wider_fit_on_a_plane() -> None:
    xy = grid()
    dark = ink_patch(xy)
    z = np.random.default_rng(11).normal(0.0, np.where(dark, 0.2, 0.02))
    weights = np.where(dark, 0.01, 1.0)
    points = np.column_stack([xy, z])
    narrow = smooth_cloud(points, weights, dataclasses.replace(DEFAULT_SMOOTHING,
                                                               wider_factor=1.0))
    widened = smooth_cloud(points, weights)
    inside = np.abs(xy).max(axis=1) < 4.0  # the wider fit's disc all on the ink
    # twice the radius, four times the neighbours: half the noise where the wider fit is
    # taken; it is refused where the two disagree by chance, so a quarter less at least
    assert np.sqrt(np.mean(widened[inside, 2] ** 2)) < 0.75 * np.sqrt(np.mean(
        narrow[inside, 2] ** 2))


def test_noisy_points_beside_a_fold_keep_the_narrow_fit() -> None:
    xy = grid()
    dark = ink_patch(xy)
    height = roof_height(xy[:, 0])
    noise = np.random.default_rng(11).normal(0.0, np.where(dark, 0.2, 0.02))
    points = np.column_stack([xy, height + noise])
    weights = np.where(dark, 0.01, 1.0)

    def error(options, lo: float, hi: float) -> float:
        """Height error (RMS, mm) on the ink from ``lo`` to ``hi`` mm off the crease."""
        band = dark & (np.abs(xy[:, 0]) >= lo) & (np.abs(xy[:, 0]) < hi)
        smoothed = smooth_cloud(points, weights, options)
        return float(np.sqrt(np.mean((smoothed[band, 2] - height[band]) ** 2)))

    narrow = dataclasses.replace(DEFAULT_SMOOTHING, wider_factor=1.0)
    always_wide = dataclasses.replace(DEFAULT_SMOOTHING, wider_agreement=np.inf)
    # within 1 mm of the crease the wider disc reaches over it and would round it off
    assert error(always_wide, 0.0, 1.0) > 2.0 * error(narrow, 0.0, 1.0)
    assert error(DEFAULT_SMOOTHING, 0.0, 1.0) < 1.1 * error(narrow, 0.0, 1.0)
    # farther off the ink still gets the wider, quieter fit
    assert error(DEFAULT_SMOOTHING, 4.0, 7.0) < 0.95 * error(narrow, 4.0, 7.0)
