"""Smoothing during the sweep gives the same cloud as smoothing the whole sweep afterwards."""

from __future__ import annotations

import dataclasses

import numpy as np

from processing.cloud_smoothing import DEFAULT_SMOOTHING, smooth_cloud
from processing.streaming_smoothing import StreamingSmoother

RNG = np.random.default_rng(11)


def curled_stripes(count: int = 90, spacing: float = 0.44) -> list[tuple[np.ndarray, np.ndarray]]:
    """Stripes across a page curled about the y axis (radius 60 mm), 0.3 mm between points,
    with 0.05 mm noise and random weights, in sweep order (x increasing)."""
    stripes = []
    y = np.arange(-12.0, 12.0, 0.3)
    for i in range(count):
        angle = (i * spacing - 0.5 * count * spacing) / 60.0
        x = 60.0 * np.sin(angle) + RNG.normal(0.0, 0.02, len(y))
        z = 60.0 * (1.0 - np.cos(angle)) + RNG.normal(0.0, 0.05, len(y))
        stripes.append((np.column_stack([x, y, z]), RNG.uniform(0.5, 2.0, len(y))))
    return stripes


def streamed(stripes: list[tuple[np.ndarray, np.ndarray]], **options: int
             ) -> tuple[StreamingSmoother, np.ndarray, np.ndarray, np.ndarray]:
    smoother = StreamingSmoother(**options)
    for points, weights in stripes:
        smoother.add(points, weights)
    return smoother, *smoother.finish()


def test_a_sweep_in_order_is_smoothed_as_a_whole_would_be() -> None:
    stripes = curled_stripes()
    smoother, points, weights, smoothed = streamed(stripes)
    np.testing.assert_array_equal(points, np.concatenate([p for p, _ in stripes]))
    np.testing.assert_array_equal(weights, np.concatenate([w for _, w in stripes]))
    np.testing.assert_allclose(smoothed, smooth_cloud(points, weights), rtol=0, atol=1e-9)
    assert not np.allclose(smoothed, points)  # it did smooth
    assert smoother.reopened == 0


def test_the_wider_fits_on_dark_ink_made_when_the_sweep_ends_agree_too() -> None:
    stripes = []
    for points, weights in curled_stripes():
        ink = np.abs(points[:, 1]) < 5.0  # a band of dark ink: ten times the noise
        noisy = points.copy()
        noisy[ink, 2] += RNG.normal(0.0, 0.3, ink.sum())
        stripes.append((noisy, np.where(ink, 0.01, weights)))
    _, points, weights, smoothed = streamed(stripes)
    whole = smooth_cloud(points, weights)
    np.testing.assert_allclose(smoothed, whole, rtol=0, atol=1e-9)
    narrow = smooth_cloud(points, weights, dataclasses.replace(DEFAULT_SMOOTHING,
                                                               wider_factor=1.0))
    assert (np.abs(whole - narrow).max(axis=1) > 1e-6).mean() > 0.1  # wider fits were taken


def test_stripes_out_of_order_reopen_settled_points_and_still_agree() -> None:
    stripes = curled_stripes()
    order = RNG.permutation(len(stripes))
    shuffled = [stripes[i] for i in order]
    smoother, points, weights, smoothed = streamed(shuffled, batch=8, guard=2)
    assert smoother.reopened > 0
    np.testing.assert_allclose(smoothed, smooth_cloud(points, weights), rtol=0, atol=1e-9)


def test_most_points_are_settled_before_the_sweep_ends() -> None:
    stripes = curled_stripes()
    smoother = StreamingSmoother(batch=16, guard=12)
    for points, weights in stripes:
        smoother.add(points, weights)
    assert smoother.settled >= (len(stripes) - 16 - 12) * len(stripes[0][0])


def test_small_and_empty_sweeps() -> None:
    few = [(RNG.normal(0.0, 1.0, (5, 3)), np.ones(5)) for _ in range(20)]
    _, points, weights, smoothed = streamed(few, batch=4, guard=1)
    np.testing.assert_allclose(smoothed, smooth_cloud(points, weights), rtol=0, atol=1e-9)
    _, points, _, smoothed = streamed([])
    assert points.shape == smoothed.shape == (0, 3)
    _, points, _, smoothed = streamed([(np.ones((1, 3)), np.ones(1))])
    np.testing.assert_array_equal(smoothed, points)
