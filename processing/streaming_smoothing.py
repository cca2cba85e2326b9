"""Cloud smoothing done while a sweep runs, with exactly the result of smoothing afterwards.

A point's smoothed position (processing.cloud_smoothing) depends only on the cloud's points
within the smoothing radius of it. A sweep delivers the cloud one stripe at a time, and a
point's neighbours come from stripes close to its own, so most points can be smoothed long
before the sweep ends. Every ``batch`` stripes, the points of stripes at least ``guard``
stripes old are smoothed against the cloud so far. A settled point is re-opened if a later
stripe brings a point within the radius of it, whatever the geometry (a grazing stripe, a
stripe out of order), so the final cloud is the same as ``smooth_cloud`` of the whole sweep
(the radius here is the farthest a point's fit reaches, the wider one's);
what is left when the sweep ends is fewer than the last ``guard + batch`` stripes and any
re-opened points.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from processing.cloud_smoothing import (
    DEFAULT_SMOOTHING,
    SmoothingOptions,
    influence_radius_mm,
    neighbour_count,
    smoothed_positions,
)


def _inside(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.all((points >= low) & (points <= high), axis=1)


class StreamingSmoother:
    """Smooths a cloud that arrives stripe by stripe (see module doc)."""

    def __init__(self, options: SmoothingOptions = DEFAULT_SMOOTHING, batch: int = 16,
                 guard: int = 12):
        self.options = options
        self.batch = batch
        self.guard = guard
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # stripes not yet appended
        self._points = np.zeros((0, 3))
        self._weights = np.zeros(0)
        self._stripe = np.zeros(0, dtype=np.int64)  # each point's stripe number
        self._smoothed = np.zeros((0, 3))
        self._settled = np.zeros(0, dtype=bool)
        self._taken = 0  # stripes appended to the arrays
        self.reopened = 0  # settled points re-opened by a later stripe

    def add(self, points: np.ndarray, weights: np.ndarray) -> None:
        """Take one stripe's points (n, 3) and weights (n,)."""
        self._pending.append((np.asarray(points, np.float64), np.asarray(weights, np.float64)))
        if len(self._pending) == self.batch:
            self._settle(final=False)

    @property
    def settled(self) -> int:
        """Points smoothed so far (and not re-opened since)."""
        return int(self._settled.sum())

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All points in arrival order: raw (n, 3), weights (n,) and smoothed (n, 3)."""
        self._settle(final=True)
        return self._points, self._weights, self._smoothed

    def _take_new_stripes(self) -> np.ndarray:
        """Append the stripes added since the last settling; returns the new points' indices."""
        first = len(self._points)
        new, self._pending = self._pending, []
        if new:
            counts = [len(p) for p, _ in new]
            self._points = np.concatenate([self._points, *(p for p, _ in new)])
            self._weights = np.concatenate([self._weights, *(w for _, w in new)])
            self._stripe = np.concatenate([self._stripe, np.repeat(
                np.arange(self._taken, self._taken + len(new)), counts)])
            self._smoothed = np.concatenate([self._smoothed, *(p for p, _ in new)])
            self._settled = np.concatenate([self._settled, np.zeros(sum(counts), bool)])
            self._taken += len(new)
        return np.arange(first, len(self._points))

    def _reopen_near(self, new: np.ndarray) -> None:
        """Settled points within reach of the ``new`` points are no longer settled."""
        radius = influence_radius_mm(self.options)
        if not len(new) or not self._settled.any():
            return
        fresh = self._points[new]
        candidates = np.flatnonzero(self._settled & _inside(
            self._points, fresh.min(axis=0) - radius, fresh.max(axis=0) + radius))
        if not len(candidates):
            return
        distance, _ = cKDTree(fresh).query(self._points[candidates], k=1,
                                           distance_upper_bound=radius)
        near = candidates[np.isfinite(distance)]
        self._settled[near] = False
        self.reopened += len(near)

    def _settle(self, final: bool) -> None:
        self._reopen_near(self._take_new_stripes())
        total = len(self._points)
        if total < 2:
            self._settled[:] = True
            return
        if not final and total <= self.options.neighbours:
            return  # the neighbour count is not yet the final cloud's
        ready = ~self._settled if final else ~self._settled & (
            self._stripe <= self._taken - 1 - self.guard)
        chosen = np.flatnonzero(ready)
        if not len(chosen):
            return
        here = self._points[chosen]
        radius = influence_radius_mm(self.options)
        window = np.flatnonzero(_inside(self._points, here.min(axis=0) - radius,
                                        here.max(axis=0) + radius))
        local = self._points[window]
        self._smoothed[chosen] = smoothed_positions(
            local, self._weights[window], cKDTree(local), here,
            neighbour_count(total, self.options), self.options)
        self._settled[chosen] = True
